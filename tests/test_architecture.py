"""The architecture contract: stages only look down, no cycle, no private name across modules;
modules and functions of a readable size, and ruff clean.

The layers are declared once, in ``pyproject.toml`` (``[tool.importlinter]``); import-linter
checks them (every import, also those inside functions, and indirect chains). The two other
rules are checked here on grimp's graph of the same imports and on the source itself. ruff's
rules (``[tool.ruff]``) and the function size (80 lines) are checked on the package.
"""
from __future__ import annotations

import ast
import shutil
import subprocess
import sys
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


#: no function of grandata is longer than this (lines from ``def`` to its last line,
#: docstring included); the W2 kernel module is the one exception (its numba kernels are
#: flat loops, see its docstring)
MAX_FUNCTION_LINES = 80
W2_KERNEL_MODULE = "grandata/measures/_w2_sparse.py"


def _long_functions(limit: int, root: Path = ROOT) -> list[str]:
    """``path:line name (N lines)`` of every function of ``root/grandata`` over ``limit``."""
    out = []
    for path in sorted((root / "grandata").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel == W2_KERNEL_MODULE:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out.append(f"{rel}:{node.lineno} {node.name} ({n} lines)")
    return out


def test_no_function_is_over_80_lines():
    long = _long_functions(MAX_FUNCTION_LINES)
    assert not long, "functions over 80 lines (split them into named steps):\n" + "\n".join(long)


def test_the_size_check_sees_a_long_function(tmp_path):
    # the walk must be able to fail: in a scratch package, a method of 81 lines is found, one
    # of 80 is not, and the W2 kernel module is passed over
    def fn(name: str, lines: int, indent: str = "") -> str:
        body = "\n".join(f"{indent}    x{k} = {k}" for k in range(lines - 1))
        return f"{indent}def {name}():\n{body}\n"

    (tmp_path / "grandata" / "measures").mkdir(parents=True)
    (tmp_path / "grandata" / "events").mkdir()
    (tmp_path / "grandata" / "a.py").write_text(
        "class C:\n" + fn("long_one", 81, "    ") + fn("ok_one", 80, "    "))
    (tmp_path / W2_KERNEL_MODULE).write_text(fn("kernel", 200))
    (tmp_path / "grandata" / "events" / "analysis.py").write_text(fn("analyze", 200))
    found = _long_functions(MAX_FUNCTION_LINES, root=tmp_path)
    assert found == ["grandata/a.py:2 long_one (81 lines)",
                     "grandata/events/analysis.py:1 analyze (200 lines)"], found


def _ruff() -> list[str]:
    exe = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    if exe is None:
        pytest.skip("ruff is not installed (pip install -e '.[test]')")
    return [exe]


def test_ruff_is_clean_on_the_package():
    cmd = _ruff() + ["check", "--no-cache", "grandata"]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_finds_a_fault(tmp_path):
    # the same configuration fails on a real fault (a loop variable bound late, B023)
    bad = tmp_path / "late.py"
    bad.write_text("fs = []\nfor i in range(3):\n    fs.append(lambda: i)\n")
    cmd = _ruff() + ["check", "--no-cache", "--config", str(ROOT / "pyproject.toml"), str(bad)]
    out = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 1 and "B023" in out.stdout, out.stdout + out.stderr
