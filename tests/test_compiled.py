"""Cached compiled functions that have another module's compiled code linked in carry that module's source
fingerprint in numba's cache key (premonitor.compiled): else an edit of the callee's module alone leaves the
old callee running inside the caller's cached machine code."""

from __future__ import annotations

import ast
import importlib
import pathlib

import premonitor
from premonitor.compiled import sources_fingerprint

_ROOT = pathlib.Path(premonitor.__file__).parent


def _compiled_functions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    """Every function of a module decorated with numba's ``njit``/``jit`` (nested in factories too)."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and any("jit" in ast.unparse(d) for d in node.decorator_list):
            out[node.name] = node
    return out


def _modules():
    for path in sorted(_ROOT.rglob("*.py")):
        name = ".".join(path.relative_to(_ROOT.parent).with_suffix("").parts)
        yield name, ast.parse(path.read_text())


def _cross_module_callers():
    """``(module, function, {callee modules})`` for each cached compiled function calling a compiled function
    imported from another premonitor module, directly or through a compiled function of its own module."""
    compiled = {name: _compiled_functions(tree) for name, tree in _modules()}
    found = []
    for name, tree in _modules():
        imported = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("premonitor"):
                for alias in node.names:
                    if alias.name in compiled.get(node.module, {}):
                        imported[alias.asname or alias.name] = node.module
        calls = {fn: {ast.unparse(c.func) for c in ast.walk(node) if isinstance(c, ast.Call)}
                 for fn, node in compiled[name].items()}
        for fn, node in compiled[name].items():
            if not any("cache=True" in ast.unparse(d) for d in node.decorator_list):
                continue
            seen, todo, callees = {fn}, [fn], set()
            while todo:                                   # through this module's own compiled functions
                for c in calls[todo.pop()]:
                    if c in imported:
                        callees.add(imported[c])
                    elif c in calls and c not in seen:
                        seen.add(c)
                        todo.append(c)
            if callees:
                found.append((name, fn, callees))
    return found


def test_every_cached_caller_of_another_modules_compiled_code_is_keyed_by_its_sources():
    found = _cross_module_callers()
    names = {(m, f) for m, f, _ in found}
    assert ("premonitor.table.predictor", "_lookup_rows") in names          # the finder finds what it must
    assert ("premonitor.monitor.tick", "reach_tick") in names
    for module_name, fn, callees in found:
        dispatcher = getattr(importlib.import_module(module_name), fn)
        closure = dispatcher.py_func.__closure__ or ()
        want = sources_fingerprint(*(importlib.import_module(c) for c in sorted(callees)))
        cells = [c.cell_contents for c in closure if isinstance(c.cell_contents, int)]
        assert cells, f"{module_name}.{fn} calls compiled code of {sorted(callees)} with no sources in its cache key"
        if module_name != "premonitor.monitor.tick":        # reach_tick's fingerprint covers more modules
            assert want in cells, (module_name, fn)


def test_fingerprint_follows_the_source(tmp_path, monkeypatch):
    import premonitor.table.kernels as kernels
    before = sources_fingerprint(kernels)
    edited = tmp_path / "kernels.py"
    edited.write_bytes(pathlib.Path(kernels.__file__).read_bytes() + b"\n# edited\n")
    monkeypatch.setattr(kernels, "__file__", str(edited))
    assert sources_fingerprint(kernels) != before
    monkeypatch.setattr(kernels, "__file__", str(tmp_path / "missing.py"))
    assert sources_fingerprint(kernels) == sources_fingerprint(kernels) != before
