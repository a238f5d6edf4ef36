"""The commands quoted in the docs still run: subcommands, options, presets, scripts and files exist.

``scripts/check_doc_commands.py`` parses every command in README.md, docs/*.md, docs/results/**/README.md and the
``command`` of every results summary.json against the current CLI (nothing is run). A renamed option, a removed
preset or script, or a moved results file fails here.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def checker_module():
    spec = importlib.util.spec_from_file_location("check_doc_commands", ROOT / "scripts" / "check_doc_commands.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def checker(checker_module):
    return checker_module.Checker(ROOT)


def test_every_command_in_the_docs_matches_the_cli(checker_module, checker):
    files = checker_module.default_files(ROOT)
    assert len(files) > 20 and ROOT / "docs" / "evaluation.md" in files
    problems = [str(p) for f in files for p in checker.check_file(f)]
    assert problems == []


def test_the_docs_quote_many_commands(checker_module):
    # guards the parser: if it stopped seeing commands, the test above would pass on nothing
    words = [w for f in checker_module.default_files(ROOT)
             for s in (checker_module.json_snippets if f.suffix == ".json" else checker_module.markdown_snippets)(
                 f.read_text(), f.name)
             for w in checker_module.commands(s.text)]
    subcommands = {c[c.index("premonitor") + 1] for c in words if "premonitor" in c[:-1]}
    assert {"evaluate", "calibrate", "precompute", "replay", "demo"} <= subcommands
    assert sum("premonitor" in c for c in words) > 100


def test_a_renamed_option_in_a_real_doc_is_caught(checker):
    # the README of a committed results folder, with one option renamed as a refactor might have left it
    path = ROOT / "docs" / "results" / "fixed-wing-lofo-tight2" / "README.md"
    text = path.read_text()
    assert checker.check_text(text, "README.md") == []
    renamed = text.replace("scripts/fixed_wing_lofo.sh", "scripts/fixed_wing_lofo_v2.sh", 1)
    assert [p.message for p in checker.check_text(renamed, "README.md")] == [
        "no script scripts/fixed_wing_lofo_v2.sh", "no file scripts/fixed_wing_lofo_v2.sh"]
    readme = (ROOT / "README.md").read_text()
    assert "--placement unselected" in readme
    broken = readme.replace("--placement unselected", "--placements unselected")
    assert [p.message for p in checker.check_text(broken, "README.md")] == ["premonitor evaluate: no option --placements"]


@pytest.mark.parametrize("text, message", [
    ("`premonitor calibrate --data a.csv --coverag 0.9 --out s.toml`", "premonitor calibrate: no option --coverag"),
    ("```\npremonitor precompute --preset paper-cx --out t.npz\n```", "premonitor precompute: no preset 'paper-cx'"),
    ("`premonitor evaluate --data d --placement chosen --out o`",
     "premonitor evaluate: --placement 'chosen' not one of paper, unselected"),
    ("```\npremonitor frobnicate --x\n```", "premonitor: no subcommand 'frobnicate'"),
    ("```\nPAPER_CTX=0 scripts/fixed_wing_lofo.sh out t 0.7\n```", "scripts/fixed_wing_lofo.sh: does not read PAPER_CTX"),
    ("`python scripts/pool_folds.py a b > docs/results/no-such-folder/pooled.md`", None),
    ("`python benchmarks/bench_fleet.py --vehicle 10`", "benchmarks/bench_fleet.py: no option --vehicle"),
    ("```\npremonitor replay t.csv \\\n  --obstacles o.toml --tabel T\n```", "premonitor replay: no option --tabel"),
])
def test_each_kind_of_stale_command_is_caught(checker, text, message):
    problems = [p.message for p in checker.check_text(text, "t.md")]
    if message is None:  # a redirection target is written by the command, not read: not checked
        assert problems == []
    else:
        assert len(problems) == 1 and problems[0].startswith(message), problems


def test_precompute_help_names_every_preset(checker):
    parser = checker.subparsers["precompute"]
    preset_help = next(a.help for a in parser._actions if "--preset" in a.option_strings)
    for name in checker.presets:
        assert name in parser.description and name in preset_help, name
