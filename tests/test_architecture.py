"""The architecture contract: stages only look down, no cycle, no private name across modules.

The layers are declared once, in ``pyproject.toml`` (``[tool.importlinter]``); import-linter
checks them (every import, also those inside functions, and indirect chains). The two other
rules are checked here on grimp's graph of the same imports and on the source itself.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "grandata"

importlinter = pytest.importorskip("importlinter")


def test_import_linter_contracts_are_kept(monkeypatch, capsys):
    from importlinter.cli import lint_imports

    monkeypatch.chdir(ROOT)
    monkeypatch.syspath_prepend(str(ROOT))
    code = lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True)
    out = capsys.readouterr().out
    assert code == 0, out
    assert "2 kept, 0 broken" in out, out


def test_no_import_cycle_between_modules():
    import grimp

    graph = grimp.build_graph("grandata", cache_dir=None)
    cycles = []
    for m in sorted(graph.modules):
        for dep in graph.find_modules_directly_imported_by(m):
            if m != dep and not dep.startswith(m + ".") and not m.startswith(dep + "."):
                if graph.chain_exists(importer=dep, imported=m):
                    cycles.append((m, dep))
    assert not cycles, f"import cycles between modules: {cycles[:10]}"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(node: ast.ImportFrom, module: str, is_pkg: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def test_no_private_name_is_imported_across_modules():
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = _module_name(path)
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                src = _resolve(node, module, path.name == "__init__.py")
                if not src.startswith("grandata") or src == module:
                    continue
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        bad.append(f"{module}: from {src} import {alias.name}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_modules_stay_small():
    # one job per module; the W2 solver is the one exception and its docstring says why
    sizes = {_module_name(p): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")}
    big = {m: n for m, n in sizes.items() if n > 520 and m != "grandata.measures._w2_sparse"}
    assert not big, big
    doc = ast.get_docstring(ast.parse((PACKAGE / "measures" / "_w2_sparse.py").read_text()))
    assert doc and "one module" in doc


def test_the_writer_process_starts_light():
    # the recorder's writer process imports this module first: no scipy, xarray nor LAMMPS
    # (they would add ~0.5 s to every recording; measured when sim/__init__ imported scene)
    import subprocess
    import sys

    code = ("import sys, grandata.sim.process_sink; "
            "print(sorted(m for m in ('scipy', 'xarray', 'lammps', 'dask') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""}, check=True)
    assert out.stdout.strip() == "[]", out.stdout
