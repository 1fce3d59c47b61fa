"""One configuration model: every table typed and checked when the scene is loaded.

A misspelt key or a bad value in any table of a scene fails when the scene is read, before
the simulation starts, naming the file, the table and the key; and every default of the
method is typed in exactly one place, which every function and verb takes it from.
"""
from __future__ import annotations

import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from grandata.config import Config, ModelTable, load_config
from grandata.sim import SceneError

DEMO = Path(__file__).resolve().parents[1] / "grandata" / "scenes" / "demo.toml"


def _demo_with(tmp_path: Path, old: str, new: str) -> Path:
    text = DEMO.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, table, key", [
    ("delta = 0.6\n", "dleta = 0.6\n", "[models.v_x]", "dleta"),
    ("burn_in = 100\n", "burn_inn = 100\n", "[events]", "burn_inn"),
])
def test_demo_with_a_misspelt_key_fails_before_simulating(tmp_path, old, new, table, key):
    scene = _demo_with(tmp_path, old, new)
    out = tmp_path / "out"
    # "before simulating" is asserted on what the process did, not on seconds (issue 21: a
    # timing is a benchmark; a loaded machine is no slower at refusing): the verb runs in a
    # child that reports, at exit, whether LAMMPS was ever imported
    code = ("import atexit, sys\n"
            "atexit.register(lambda: print('LAMMPS-IMPORTED' if 'lammps' in sys.modules "
            "else 'LAMMPS-NOT-IMPORTED'))\n"
            "from grandata.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    proc = subprocess.run([sys.executable, "-c", code, "demo", "--scene", str(scene),
                           "--out", str(out), "--frames", "200", "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr
    for word in (str(scene), table, key, "unknown"):
        assert word in proc.stderr, (word, proc.stderr)
    assert proc.stdout.strip().splitlines()[-1] == "LAMMPS-NOT-IMPORTED", proc.stdout
    assert not (out / "run.nc").exists() and not (out / "run.nc.parts").exists()


@pytest.mark.parametrize("text, words", [
    ("[events]\nv_s = 1.0\n", ["[events]", "v_s", "<= v_l"]),
    ("[events]\nm = -1\n", ["[events]", "m", ">= 0"]),
    ("[events]\nTe_c = \"peak\"\n", ["[events]", "Te_c"]),
    ("[events]\nT_e = {start = 1.0, stop = 0.1, num = 5, spacing = \"log\"}\n", ["[events]", "spacing"]),
    ("[models.v_x]\ndelta = 2.0\n", ["[models.v_x]", "delta"]),
    ("[models.v_x]\npaths = [\"kalman\"]\n", ["[models.v_x]", "paths", "kalman"]),
    ("[measures]\nnames = [\"vx\"]\n", ["[measures]", "vx"]),
    ("[measures]\nnmaes = [\"v_x\"]\n", ["[measures]", "nmaes"]),
    ("[report]\nframes = 3\n", ["[report]", "frames"]),
    ("[measures]\nnames = [\"f_bc\"]\n[models.v_x]\n", ["[models.v_x]", "does not list"]),
])
def test_bad_pipeline_tables_name_file_table_and_key(tmp_path, text, words):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as err:
        from grandata import pipeline

        pipeline.plan(path)
    for w in [str(path), *words]:
        assert w in str(err.value), (w, str(err.value))


def test_tables_are_typed():
    from grandata.events import EventParams
    from grandata.models import ModelSpec, preset
    from grandata.report.options import ReportOptions

    c = load_config("demo")
    assert isinstance(c, Config) and c.scene.geometry.n_particles == 200
    assert c.measures.names == ("v_x", "f_plr", "w2b0", "f_bc")
    assert isinstance(c.models["w2b0"], ModelTable) and isinstance(c.models["w2b0"].spec, ModelSpec)
    assert c.models["w2b0"].spec.delta == 0.67 and c.models["w2b0"].paths == ("dlm", "uc")
    # the demo's tables say what the paper's presets say
    for m in ("v_x", "f_plr", "w2b0"):
        s, p = c.models[m].spec, preset(m)
        assert (s.trend, s.harmonics, s.delta, s.prior) == (p.trend, p.harmonics, p.delta, p.prior)
    assert c.events == EventParams() and c.report is None
    assert load_config("[report]\nframe = 3\n").report == ReportOptions(frame=3)


def test_every_default_of_the_method_has_one_home():
    """Each default is imported from its home and every function, type and verb that takes
    the parameter has exactly that default."""
    from grandata.cli import events as events_cli
    from grandata.events import EventParams, analyze, online_events, scan_thresholds
    from grandata.events.online import DEFAULT_BURN_IN, DEFAULT_M, StreamingDetector
    from grandata.events.params import PAPER_TE_C
    from grandata.models import fit_uc, run_dataset, run_uc
    from grandata.models.uc import DEFAULT_MAX_FIT_SAMPLES
    from grandata.naming import PAPER_MEASURES, PATHS
    from grandata.regime import StickWindows, offline_slips
    from grandata.regime.offline import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW
    from grandata.report import build, figures, paper
    from grandata.sim.figures import plot_wall_x

    assert (DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW) == (2e-3, 2.5e-4, 50)  # paper sec. II.C.1
    assert (DEFAULT_M, DEFAULT_BURN_IN) == (25, 100)
    assert PAPER_TE_C == {"v_x": 0.1, "f_plr": 0.1, "w2b0": 0.4}  # paper sec. III.A

    def default(fn, name):
        return inspect.signature(fn).parameters[name].default

    for fn in (offline_slips, StickWindows.from_v_x, plot_wall_x):
        assert (default(fn, "v_l"), default(fn, "v_s"), default(fn, "window")) == \
            (DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW), fn
    for fn in (online_events, scan_thresholds, StreamingDetector):
        assert (default(fn, "m"), default(fn, "burn_in")) == (DEFAULT_M, DEFAULT_BURN_IN), fn
    p = EventParams()
    assert (p.v_l, p.v_s, p.window, p.m, p.burn_in) == (
        DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW, DEFAULT_M, DEFAULT_BURN_IN)
    # analyze takes every parameter from EventParams (None = "from params")
    for name in ("v_l", "v_s", "window", "m", "burn_in"):
        assert default(analyze, name) is None
    assert paper.TE_C is PAPER_TE_C
    assert build.MEASURES is PAPER_MEASURES and figures.MEASURES is PAPER_MEASURES
    assert default(run_dataset, "paths") is PATHS
    for fn in (fit_uc, run_uc):
        assert default(fn, "max_fit_samples") == DEFAULT_MAX_FIT_SAMPLES
    # the verb's help quotes the defaults it takes from the same home
    import argparse

    parser = argparse.ArgumentParser()
    events_cli.add_arguments(parser)
    helps = {a.dest: a.help for a in parser._actions}
    assert f"default {DEFAULT_V_L:g}" in helps["v_l"] and f"default {DEFAULT_BURN_IN}" in helps["burn_in"]
