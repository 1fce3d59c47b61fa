"""Shared pytest set-up: every test, in any folder of ``tests/``, imports the helper modules
beside this file (``_<stage>_helpers``) directly: this folder goes first on ``sys.path``."""
from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import pytest

DEMO_SCENE = Path(__file__).resolve().parents[1] / "grandata" / "scenes" / "demo.toml"


@pytest.fixture(scope="session")
def short_demo(tmp_path_factory) -> Path:
    """The whole flow on 3,000 frames of the demo scene (a real LAMMPS run, ~20 s):
    ``run.nc``, ``measures.nc``, ``nme.nc``, ``events.nc`` and ``report/`` in one folder,
    shared by the tests that read finished files (CF checks, export, the report)."""
    from grandata import pipeline

    out = tmp_path_factory.mktemp("short_demo")
    pipeline.run(DEMO_SCENE, out, quiet=True, frames=3000)
    return out


@pytest.fixture(scope="session")
def small_flow(tmp_path_factory) -> dict[str, Path]:
    """A small valid flow without the report: 600 frames of the demo scene (a real LAMMPS
    run) and its ``run``, ``measures``, ``nme`` and ``events`` files, by the pipeline; the
    hardening tests and the fuzz test mutate copies of them."""
    from grandata import pipeline

    out = tmp_path_factory.mktemp("small_flow")
    scene = out / "scene.toml"
    scene.write_text(DEMO_SCENE.read_text() + "\n[report]\nenabled = false\n")
    pipeline.run(scene, out, quiet=True, frames=600)
    files = {"run": out / "run.nc", "measures": out / "measures.nc", "nme": out / "nme.nc",
             "events": out / "events.nc", "scene": scene}
    for p in files.values():
        assert p.is_file(), p
    return files
