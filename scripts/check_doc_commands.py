"""Check that the shell commands quoted in the docs still match the code.

The project rule is that every figure in a note, a README or ``docs/`` comes from a command named beside it that
anyone can rerun. This script collects the commands quoted in ``README.md``, ``docs/*.md``,
``docs/results/**/README.md`` (fenced code blocks and inline code spans) and the ``command`` fields of
``docs/results/**/summary.json``, and checks, without running anything:

- ``premonitor SUB ...``: ``SUB`` is a subcommand and every option after it is one of ``SUB``'s options (exactly,
  not an abbreviation); a ``--preset`` value is a built-in preset; a value of an option with ``choices`` is one of
  them;
- ``python scripts/X.py ...``, ``benchmarks/X.py``, ``scripts/X.sh``: the file exists, every option after it
  and every environment variable set before it (``PAPER_CT=0 scripts/x.sh``) occurs in its source;
- a repository path in a command (``docs/...``, ``scripts/...``, ``benchmarks/...``, ``tests/...``, ``src/...``)
  without a shell variable or placeholder in it exists.

Usage: ``python scripts/check_doc_commands.py [FILE...]`` (from the repository root; default the files above).
Prints one line per problem (``file:line: problem``) and exits 1 if there is any, 0 otherwise.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: Tokens that end one command: shell control operators and redirections.
_SEPARATORS = ("&&", "||", "|", ";", ">", "<", "`", "$(", ")")
#: Placeholder words written in upper case in usage lines (``premonitor SUB --help``).
_PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_.]*$")
#: Upper-case words that are real file names, not placeholders.
_UPPER_NAMES = ("README", "ATTRIBUTION", "LICENSE")
_OPTION = re.compile(r"^--?[A-Za-z][A-Za-z0-9_-]*$")
_REPO_PATH = re.compile(r"^(docs|scripts|benchmarks|tests|src)/[A-Za-z0-9_./+-]+$")
_SCRIPT = re.compile(r"(?:^|/)((?:scripts|benchmarks)/[A-Za-z0-9_]+\.(?:py|sh))$")


@dataclass(frozen=True)
class Snippet:
    """One quoted piece of shell text: its file, the line it starts on, and the text."""

    path: str
    line: int
    text: str


@dataclass(frozen=True)
class Problem:
    """One mismatch between a quoted command and the code."""

    path: str
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}: {self.message}"


def default_files(root: Path = ROOT) -> list[Path]:
    """The files whose commands are checked by default."""
    files = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    files += sorted((root / "docs" / "results").glob("**/README.md"))
    files += sorted((root / "docs" / "results").glob("**/summary.json"))
    return [f for f in files if f.is_file()]


def markdown_snippets(text: str, path: str) -> list[Snippet]:
    """Fenced code blocks (one snippet per logical line) and inline code spans of a markdown text."""
    snippets: list[Snippet] = []
    lines = text.split("\n")
    prose: list[tuple[int, str]] = []
    i = 0
    while i < len(lines):
        fence = re.match(r"^\s*(```+|~~~+)", lines[i])
        if not fence:
            prose.append((i + 1, lines[i]))
            i += 1
            continue
        marker = fence.group(1)
        i += 1
        pending, start = "", 0
        while i < len(lines) and not lines[i].strip().startswith(marker):
            line = lines[i]
            if not pending:
                start = i + 1
            if line.rstrip().endswith("\\"):
                pending += line.rstrip()[:-1] + " "
            else:
                snippets.append(Snippet(path, start, pending + line))
                pending = ""
            i += 1
        if pending:
            snippets.append(Snippet(path, start, pending))
        i += 1  # the closing fence
        prose.append((i, ""))  # a fence ends a paragraph
    # inline code spans, which may wrap over lines within a paragraph
    paragraph: list[tuple[int, str]] = []
    for number, line in prose + [(len(lines) + 1, "")]:
        if line.strip():
            paragraph.append((number, line))
            continue
        if paragraph:
            snippets.extend(_inline_spans(paragraph, path))
        paragraph = []
    return snippets


def _inline_spans(paragraph: list[tuple[int, str]], path: str) -> list[Snippet]:
    joined, starts = "", []
    for number, line in paragraph:
        starts.append((len(joined), number))
        joined += line + "\n"
    spans = []
    for match in re.finditer(r"(`+)(.+?)\1", joined, flags=re.S):
        line = max(n for offset, n in starts if offset <= match.start())
        spans.append(Snippet(path, line, match.group(2).replace("\n", " ")))
    return spans


def json_snippets(text: str, path: str) -> list[Snippet]:
    """The ``command`` field of a results ``summary.json`` (if any)."""
    try:
        data = json.loads(text)
    except ValueError:
        return [Snippet(path, 1, "")]
    command = data.get("command") if isinstance(data, dict) else None
    return [Snippet(path, 1, command)] if isinstance(command, str) else []


def commands(snippet: str) -> list[list[str]]:
    """The simple commands of a piece of shell text, each a list of words (quotes removed)."""
    text = snippet.replace("\\|", " ")  # an escaped pipe in a markdown table: alternatives in a usage line
    pieces, current, quote, i = [], "", "", 0
    while i < len(text):
        ch = text[i]
        if quote:
            current += ch
            if ch == quote:
                quote = ""
            i += 1
            continue
        if ch in "'\"":
            quote = ch
            current += ch
            i += 1
            continue
        if text.startswith("2>&1", i) or text.startswith("2>", i):
            pieces.append(current)
            current = ""
            i += 2
            continue
        separator = next((s for s in _SEPARATORS if text.startswith(s, i)), None)
        if separator:
            pieces.append(current)
            current = ""
            i += len(separator)
            if separator in (">", "<"):  # skip the redirection's target
                rest = text[i:].lstrip()
                skip = re.match(r"^\S*", rest).group(0)
                i = len(text) - len(rest) + len(skip)
            continue
        current += ch
        i += 1
    pieces.append(current)
    out = []
    for piece in pieces:
        try:
            words = shlex.split(piece)
        except ValueError:
            words = piece.split()
        if words:
            out.append(words)
    return out


def _placeholder_path(path: str) -> bool:
    """Whether a path is a pattern (``fold-X``, ``coverage-C``, ``...``) rather than a file name."""
    segments = re.split(r"[/_.-]", path)
    return "..." in path or any(_PLACEHOLDER.match(s) and s not in _UPPER_NAMES for s in segments if s)


def _strip(word: str) -> str:
    return word.strip("[](){},")


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    from premonitor.cli.main import build_parser

    parser = build_parser()
    for action in parser._actions:  # noqa: SLF001 - argparse has no public accessor for subparsers
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            return dict(action.choices)
    return {}


class Checker:
    """Checks commands against the current CLI, scripts and repository files."""

    def __init__(self, root: Path = ROOT) -> None:
        from premonitor.table.spec import PRESETS

        self.root = root
        self.subparsers = _subparsers()
        self.presets = set(PRESETS)
        self._sources: dict[str, str | None] = {}

    def check_words(self, words: list[str], where: tuple[str, int]) -> list[Problem]:
        """Problems of one simple command (a list of words)."""
        problems: list[Problem] = []
        for k, word in enumerate(words):
            base = _strip(word)
            if base == "premonitor" or base.endswith("/premonitor"):
                if k + 1 < len(words) and base == "premonitor" and k > 0 and words[k - 1] in ("install", "show"):
                    continue  # ``pip install premonitor``
                problems += self._check_premonitor(words[k + 1:], where)
                break
            script = _SCRIPT.search(base)
            if script:
                problems += self._check_script(script.group(1), words[k + 1:], where)
                source = self._source(script.group(1)) or ""
                for assignment in words[:k]:  # ``SPEC_FORWARD=... PAPER_CT=0 scripts/x.sh``: variables it reads
                    name = re.match(r"^([A-Z_][A-Z0-9_]*)=", assignment)
                    if name and source and name.group(1) not in source:
                        problems.append(Problem(*where, f"{script.group(1)}: does not read {name.group(1)}"))
                break
        problems += self._check_paths(words, where)
        return problems

    def _check_premonitor(self, rest: list[str], where: tuple[str, int]) -> list[Problem]:
        words = [_strip(w) for w in rest]
        if not words or words[0].startswith("-") or _PLACEHOLDER.match(words[0]) or not words[0]:
            return []
        sub = words[0]
        parser = self.subparsers.get(sub)
        if parser is None:
            if not re.match(r"^[a-z][a-z-]*$", sub):
                return []  # not a command word (``premonitor.table``, prose)
            return [Problem(*where, f"premonitor: no subcommand {sub!r} (known: {', '.join(self.subparsers)})")]
        options = {opt: action for action in parser._actions for opt in action.option_strings}  # noqa: SLF001
        problems = []
        for k, word in enumerate(words[1:], start=1):
            name, _, inline = word.partition("=")
            if not _OPTION.match(name):
                continue
            action = options.get(name)
            if action is None:
                problems.append(Problem(*where, f"premonitor {sub}: no option {name}"))
                continue
            value = inline or (words[k + 1] if k + 1 < len(words) else "")
            if not value or value.startswith("-") or _PLACEHOLDER.match(value) or "$" in value or "<" in value \
                    or "..." in value:
                continue
            if name == "--preset" and value not in self.presets:
                problems.append(Problem(*where, f"premonitor {sub}: no preset {value!r}"))
            elif action.choices is not None and action.nargs in (None, "?") and value not in action.choices:
                if not isinstance(next(iter(action.choices), ""), str):
                    continue
                problems.append(Problem(*where, f"premonitor {sub}: {name} {value!r} not one of "
                                                f"{', '.join(map(str, action.choices))}"))
        return problems

    def _source(self, script: str) -> str | None:
        if script not in self._sources:
            path = self.root / script
            self._sources[script] = path.read_text() if path.is_file() else None
        return self._sources[script]

    def _check_script(self, script: str, rest: list[str], where: tuple[str, int]) -> list[Problem]:
        source = self._source(script)
        if source is None:
            return [Problem(*where, f"no script {script}")]
        problems = []
        for word in rest:
            name = _strip(word).partition("=")[0]
            if name.startswith("--") and _OPTION.match(name) \
                    and not re.search(re.escape(name) + r"(?![A-Za-z0-9_-])", source):
                problems.append(Problem(*where, f"{script}: no option {name}"))
        return problems

    def _check_paths(self, words: list[str], where: tuple[str, int]) -> list[Problem]:
        problems = []
        for word in words:
            for part in _strip(word).split("="):
                if _REPO_PATH.match(part) and "$" not in part and not _placeholder_path(part):
                    if not (self.root / part.rstrip("/.,:")).exists():
                        problems.append(Problem(*where, f"no file {part}"))
        return problems

    def check_file(self, path: Path) -> list[Problem]:
        """Problems of every command quoted in one file."""
        text = path.read_text()
        try:
            name = str(path.resolve().relative_to(self.root))
        except ValueError:
            name = str(path)
        return self.check_text(text, name, json_file=path.suffix == ".json")

    def check_text(self, text: str, name: str, json_file: bool = False) -> list[Problem]:
        """Problems of every command quoted in a markdown (or ``summary.json``) text."""
        snippets = json_snippets(text, name) if json_file else markdown_snippets(text, name)
        problems = []
        for snippet in snippets:
            for words in commands(snippet.text):
                problems += self.check_words(words, (snippet.path, snippet.line))
        return problems


def main(argv: list[str] | None = None) -> int:
    """Check the given files (default: every doc with commands); print problems; 1 if any."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="*", type=Path, help="markdown or summary.json files (default: the docs)")
    args = parser.parse_args(argv)
    checker = Checker()
    files = args.files or default_files()
    problems = [p for f in files for p in checker.check_file(f)]
    for problem in problems:
        print(problem)
    print(f"{len(files)} file(s), {len(problems)} problem(s)", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
