"""The scripts of ``benchmarks/`` and ``experiments/`` compile, and what they import from
beside them exists where they look for it (their own folder, ``benchmarks/`` for the shared
``_scratch``, ``tests/`` for the tests' builders of synthetic data), so a script moved
between the folders cannot lose a helper."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from _docs_helpers import REPO

SCRIPTS = sorted([*REPO.glob("benchmarks/*.py"), *REPO.glob("experiments/*.py")])
#: where a script finds its helpers: its sys.path entries (the root for grandata itself)
SEARCH = ("{here}", "benchmarks", "tests")


def test_there_are_scripts_in_both_folders() -> None:
    assert any(p.parent.name == "benchmarks" for p in SCRIPTS)
    assert any(p.parent.name == "experiments" for p in SCRIPTS)


def test_every_script_compiles() -> None:
    """One ``python -c`` compiles them all (a syntax error names its file)."""
    code = ("import sys\n"
            "for p in sys.argv[1:]:\n"
            "    compile(open(p, encoding='utf-8').read(), p, 'exec')\n")
    r = subprocess.run([sys.executable, "-c", code, *map(str, SCRIPTS)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_helpers_a_script_imports_exist(script: Path) -> None:
    tree = ast.parse(script.read_text())
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
             for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree)
              if isinstance(n, ast.ImportFrom) and n.module and not n.level}
    dirs = [script.parent if d == "{here}" else REPO / d for d in SEARCH]
    local = {p.stem for d in dirs for p in d.glob("*.py")}
    ours = {n for n in names if n.startswith("_") or n in {p.stem for p in SCRIPTS}}
    missing = sorted(n for n in ours if n not in local and n != "__future__")
    assert missing == [], f"{script.name} imports {missing}, found in none of {dirs}"
