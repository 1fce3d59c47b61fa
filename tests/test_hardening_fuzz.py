"""Fuzz: random mutations of a small valid run, measures, NME and events file, fed to every
verb that reads them (issue 16).

Every outcome must be exit 0 with an output ``grandata validate`` accepts, or exit 1 with a
one-line message naming a file; never a traceback, a bug (exit 70), or exit 0 with an output
that ``validate`` rejects (see ``_fuzz_helpers``). The default suite runs a fixed seed and
a bounded number of cases (about a minute); ``pytest -m slow`` runs many more, the
statsmodels path and the report included.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from _fuzz_helpers import check, mutate, run_verb

#: verb -> (input stage, extra arguments, output name or None)
VERBS = {
    "measures": ("run", ["--only", "v_x,f_plr,w2b0,f_bc"], "m.nc"),
    "export": ("run", ["--to", "extxyz"], "x.xyz"),
    "validate": (None, [], None),
    "models": ("measures", ["--paths", "dlm"], "n.nc"),
    "models_uc": ("measures", ["--only", "v_x", "--paths", "uc"], "n.nc"),
    "events": ("nme", [], "e.nc"),
    "events_again": ("events", [], "e.nc"),
    "report": ("events", [], "rep"),
}


@pytest.fixture(scope="module")
def base(small_flow) -> dict[str, Path]:
    """The small valid flow of conftest (600 frames of the demo scene, real LAMMPS)."""
    return small_flow


def _plan(rng: np.random.Generator, n: int, weights: dict[str, float]) -> list[tuple[str, str]]:
    """``n`` (verb, input stage) pairs drawn with ``weights``; validate takes any stage."""
    verbs = list(weights)
    p = np.array([weights[v] for v in verbs], dtype=float)
    out = []
    for v in rng.choice(verbs, size=n, p=p / p.sum()):
        stage = VERBS[v][0] or ["run", "measures", "nme", "events"][int(rng.integers(4))]
        out.append((str(v), stage))
    return out


def _fuzz(base: dict[str, Path], tmp: Path, seed: int, n: int, weights: dict[str, float]):
    rng = np.random.default_rng(seed)
    problems, seen = [], {}
    for k, (verb, stage) in enumerate(_plan(rng, n, weights)):
        src = tmp / f"case{k:03d}_{stage}.nc"
        what = mutate(base[stage], src, rng)
        if what is None:
            continue
        name = verb.split("_")[0]
        _, extra, out_name = VERBS[verb]
        output = tmp / f"case{k:03d}_{out_name}" if out_name else None
        argv = [name, str(src)] + (["-o", str(output)] if output else []) + extra
        argv += ["-q"] if name != "validate" else []
        rc, out, err = run_verb(argv)
        case = f"{' '.join(argv)}  [{what}]"
        o = check(case, name, rc, out, err, output, [src] + ([output] if output else []))
        seen[rc] = seen.get(rc, 0) + 1
        if o.problem:
            problems.append(f"{o.case}: {o.problem}")
        for p in (src, output):
            if p is not None and p.is_dir():
                shutil.rmtree(p)
            elif p is not None and p.exists():
                p.unlink()
    return problems, seen


def test_fuzz_every_verb_answers_rc0_valid_or_rc1_one_line(base, tmp_path) -> None:
    weights = {"measures": 3, "export": 1, "validate": 3, "models": 3, "models_uc": 0.5,
               "events": 3, "events_again": 1, "report": 0.5}
    problems, seen = _fuzz(base, tmp_path, seed=16, n=60, weights=weights)
    print(f"fuzz outcomes (exit code: cases): {seen}")
    assert not problems, "\n".join(problems)
    # the mutations do reach both outcomes
    assert seen.get(0, 0) >= 5 and seen.get(1, 0) >= 20, seen


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_fuzz_long(base, tmp_path, seed) -> None:
    weights = {v: 1.0 for v in VERBS}
    problems, seen = _fuzz(base, tmp_path, seed=seed, n=150, weights=weights)
    print(f"fuzz outcomes (exit code: cases): {seen}")
    assert not problems, "\n".join(problems)
