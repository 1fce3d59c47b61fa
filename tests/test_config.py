"""One configuration model: every table typed and checked when the scene is loaded.

A misspelt key or a bad value in any table of a scene fails when the scene is read, before
the simulation starts, naming the file, the table and the key; and every default of the
method is typed in exactly one place, which every function and verb takes it from.
"""
from __future__ import annotations

import ast
import importlib
import inspect
import re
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


# ---------------------------------------------------------------------------- one pass
def test_live_builds_from_the_config_not_from_the_tables(tmp_path):
    """grandata.live.live_config reads the typed Config: the discount-path models, the
    measures (v_x added for the slips), [events] m / burn_in / v_l and [live]."""
    from grandata.live import live_config
    from grandata.models import preset

    path = tmp_path / "s.toml"
    path.write_text('[measures]\nnames = ["f_plr", "w2b0"]\n'
                    '[models.f_plr]\npreset = "f_plr"\npaths = ["uc"]\n'
                    '[models.w2b0]\npreset = "w2b0"\ndelta = 0.7\n'
                    '[events]\nm = 30\nburn_in = 7\nv_l = 3e-3\nv_s = 1e-4\n'
                    '[live]\nT_e = { w2b0 = 0.5 }\ncalibration = 40\necho = false\n')
    config = load_config(path)
    live = live_config(config)
    assert live.models == {"w2b0": preset("w2b0").replace(delta=0.7)}  # f_plr runs uc only
    assert live.measures == ["v_x", "f_plr", "w2b0"]
    assert (live.m, live.burn_in, live.v_l) == (30, 7, 3e-3)
    assert (live.thresholds, live.calibration, live.echo) == ({"w2b0": 0.5}, 40, False)
    assert live_config(path).models == live.models  # a file is read through load_config
    # a threshold for a measure that runs no discount filter: named with file and table
    path.write_text(path.read_text().replace("{ w2b0 = 0.5 }", "{ f_plr = 0.5 }"))
    with pytest.raises(SceneError) as err:
        load_config(path)
    for word in (str(path), "[live] T_e", "'f_plr'", "not a modelled measure"):
        assert word in str(err.value), (word, str(err.value))


@pytest.mark.parametrize("text, words", [
    ("[live]\nT_e = 3\n", ["[live] T_e", "a table of thresholds"]),
    ("[live]\nT_e = { v_x = -1 }\n[models.v_x]\n", ["[live] T_e.v_x", "> 0"]),
    ("[live]\ncalibration = 0\n", ["[live] calibration", ">= 1"]),
    ("[live]\necho = 1\n", ["[live] echo", "true or false"]),
    ("[live]\ncalibraton = 10\n", ["[live]", "unknown key(s) ['calibraton']",
                                   "allowed: ['T_e', 'calibration', 'echo', 'fused_model', "
                                   "'fused_threshold']"]),
    ("[live]\nfused_model = 3\n", ["[live] fused_model", "the path of a model file"]),
    ("[live]\nfused_threshold = 1\n", ["[live] fused_threshold", "a probability in (0, 1)"]),
    ("[live]\nfused_threshold = true\n", ["[live] fused_threshold", "a probability in (0, 1)"]),
    ("[models.f_plr]\n[live]\n", ["[models.f_plr]", "does not list (['v_x'])"]),
])
def test_bad_live_tables_name_file_table_and_key(tmp_path, text, words):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(SceneError) as err:
        load_config(path)
    for w in [str(path), *words]:
        assert w in str(err.value), (w, str(err.value))


def test_one_table_helper():
    """Every typed table is built by grandata.table.from_table: the same message for an
    unknown key in a simulation table, a pipeline table and a model table."""
    from grandata import table

    for text, where in (("[protocol]\nsteps = 1\n", "[protocol]"),
                        ("[events]\nsteps = 1\n", "[events]"),
                        ("[report]\nsteps = 1\n", "[report]"),
                        ("[measures]\nsteps = 1\n", "[measures]"),
                        ("[live]\nsteps = 1\n", "[live]")):
        with pytest.raises(SceneError, match=rf"{re.escape(where)}: unknown key\(s\) \['steps'\]; allowed: "):
            load_config(text)
    for mod in ("grandata.events.params", "grandata.report.options", "grandata.sim.tables",
                "grandata.config"):
        src = inspect.getsource(importlib.import_module(mod))
        assert "from_table" in src and "set(table) -" not in src, mod
    assert table.__all__ == ["check_keys", "from_table"]


# ---------------------------------------------------------------------------- one home
def _method_defaults() -> set[float]:
    """Every number that is a default of the method: the fields of the events parameters,
    the model spec, the store and [live], the calibration window, the paper's thresholds."""
    import dataclasses

    from grandata.config import LiveTable
    from grandata.events.params import PAPER_TE_C, EventParams
    from grandata.models.frequency import calibration_length
    from grandata.models.spec import ModelSpec
    from grandata.sim.store import Store

    out: set[float] = set()

    def add(v) -> None:
        if isinstance(v, (tuple, list)):
            for x in v:
                add(x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.add(v)

    for cls in (EventParams, ModelSpec, Store, LiveTable):
        for f in dataclasses.fields(cls):
            add(f.default)
    for p in inspect.signature(calibration_length).parameters.values():
        add(p.default)
    add(list(PAPER_TE_C.values()))
    return out


#: numbers grandata/live/ may write although a default of the method has the same value:
#: each is arithmetic, not a parameter of the method
_NOT_METHOD = {
    0: "indices, counts and empty positions",
    1: "the next frame / sample, a minimum of one",
    2: "a pair's length, a file header's first two bytes (live/state.py)",
}


def _numbers(source: str) -> list[tuple[float, int]]:
    """The numeric literals of a module's code (not of its docstrings), with their lines."""
    tree = ast.parse(source)
    docs = {id(n.body[0].value) for n in ast.walk(tree)
            if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and n.body and isinstance(n.body[0], ast.Expr)
            and isinstance(n.body[0].value, ast.Constant)}
    return [(n.value, n.lineno) for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and id(n) not in docs
            and isinstance(n.value, (int, float)) and not isinstance(n.value, bool)]


def _retyped(source: str, defaults: set[float]) -> list[tuple[float, int]]:
    return [(v, line) for v, line in _numbers(source) if v in defaults and v not in _NOT_METHOD]


def test_live_types_no_default_of_the_method_again():
    """grandata/live/ takes m, burn_in, v_l, the calibration window, thresholds, chunk sizes
    from their homes: no number of its code equals a default of the method (but the
    arithmetic of _NOT_METHOD)."""
    defaults = _method_defaults()
    assert {25, 100, 2e-3, 2.5e-4, 50, 0.1, 64, 0.4}.issubset(defaults)  # the scan sees them
    # the scan finds what it is meant to find
    assert _retyped("def f(m=25, burn_in=100, v_l=2e-3):\n    return m * 0.1 + 7\n",
                    defaults) == [(25, 1), (100, 1), (2e-3, 1), (0.1, 2)]
    live = Path(__file__).resolve().parents[1] / "grandata" / "live"
    found = {f"{p.name}:{line}: {v!r}": v for p in sorted(live.glob("*.py"))
             for v, line in _retyped(p.read_text(), defaults)}
    assert not found, f"method defaults typed again in grandata/live/: {sorted(found)}"


def test_live_defaults_are_the_events_stage_defaults():
    import dataclasses

    from grandata.events.params import DEFAULT_BURN_IN, DEFAULT_M, EventParams
    from grandata.live import LiveAnalysis, LiveConfig
    from grandata.models.frequency import calibration_length as window
    from grandata.live.analysis import calibration_length
    from grandata.sim.store import Store

    f = {x.name: x.default for x in dataclasses.fields(LiveConfig)}
    e = EventParams()
    assert (f["m"], f["burn_in"], f["v_l"]) == (e.m, e.burn_in, e.v_l) == (DEFAULT_M, DEFAULT_BURN_IN, 2e-3)
    assert f["events_window"] == e.window and f["fused_threshold"] is None  # None: the default's home
    from grandata.config import DEFAULT_FUSED_THRESHOLD, LiveTable

    assert LiveTable().fused_threshold == DEFAULT_FUSED_THRESHOLD
    sig = inspect.signature(LiveAnalysis).parameters
    assert (sig["m"].default, sig["burn_in"].default) == (DEFAULT_M, DEFAULT_BURN_IN)
    assert [calibration_length(n) for n in (1, 64, 640, 10_000)] == [1, 64, 64, 1000]
    assert all(calibration_length(n) == window(n) for n in range(1, 2000, 37))
    assert Store.chunk_frames == Store().chunk_frames == 100


# ---------------------------------------------------------------------------- light
_REPORT_MODULES = ("import sys\n"
                   "heavy = [m for m in ('numba', 'xarray', 'scipy', 'dask', 'pandas', "
                   "'netCDF4', 'statsmodels', 'lammps') if m in sys.modules]\n"
                   "print('HEAVY', heavy)\n")


def _run_child(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600)


@pytest.mark.parametrize("scene", ["paper", "demo"])
def test_checking_a_scene_imports_neither_numba_nor_xarray_nor_scipy(scene):
    proc = _run_child("import sys\nfrom grandata.cli import main\n"
                      f"rc = main(['validate', '--scene', {scene!r}])\n"
                      + _REPORT_MODULES + "sys.exit(rc)\n")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("valid: scene ") and f"{scene}.toml" in proc.stdout
    assert proc.stdout.strip().splitlines()[-1] == "HEAVY []", proc.stdout


def test_validate_scene_refuses_a_bad_scene_in_one_line(tmp_path):
    scene = _demo_with(tmp_path, "delta = 0.6\n", "dleta = 0.6\n")
    proc = subprocess.run([sys.executable, "-m", "grandata", "validate", "--scene", str(scene)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1 and proc.stdout == ""
    line, = proc.stderr.strip().splitlines()
    for word in ("grandata validate: error:", str(scene), "[models.v_x]", "dleta"):
        assert word in line, (word, line)
    both = subprocess.run([sys.executable, "-m", "grandata", "validate", "x.nc", "--scene",
                           "demo"], capture_output=True, text=True, timeout=600)
    assert both.returncode == 1 and "one of them" in both.stderr


def test_reading_the_config_is_light_and_the_stages_still_load():
    """load_config imports no numerical stack beyond numpy; the stages' names still resolve
    (lazily) and are the very objects of their modules."""
    proc = _run_child("from grandata.config import load_config\nload_config('paper')\n"
                      + _REPORT_MODULES
                      + "import grandata.events as ev, grandata.events.online as on\n"
                      "import grandata.models as mo, grandata.models.diagnostics\n"
                      "dg = sys.modules['grandata.models.diagnostics']\n"
                      "assert ev.online_events is on.online_events\n"
                      "assert mo.diagnostics is dg.diagnostics  # the function, not the module\n"
                      "from grandata.measures import REGISTRY, compute\n"
                      "assert callable(compute) and REGISTRY['v_x'].kernel.function.__name__ "
                      "== 'v_x_frames'\n"
                      "print('OK')\n")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split("\n")[:2] == ["HEAVY []", "OK"], proc.stdout


def test_import_grandata_gives_every_subpackage():
    proc = _run_child("import grandata\n"
                      "mods = [grandata.live, grandata.regime, grandata.config, grandata.sim, "
                      "grandata.events, grandata.models, grandata.measures, grandata.report]\n"
                      "print(sorted(m.__name__ for m in mods))\n"
                      "print(all(n in dir(grandata) for n in grandata.SUBMODULES))\n"
                      "try:\n    grandata.nope\nexcept AttributeError as e:\n    print(e)\n")
    assert proc.returncode == 0, proc.stderr
    names, listed, err = proc.stdout.strip().splitlines()
    assert names == str(sorted(f"grandata.{m}" for m in (
        "live", "regime", "config", "sim", "events", "models", "measures", "report")))
    assert listed == "True" and "has no attribute 'nope'" in err


def test_brentq_without_scipy_optimize_gives_scipy_bits():
    """The scene's default k_n needs a root of the restitution: the kernel loaded alone
    gives scipy.optimize.brentq's root to the last bit (the runs' k_n is unchanged)."""
    import numpy as np
    from scipy.optimize import brentq as scipy_brentq

    from grandata.sim import contact

    for e_n in np.linspace(0.1354, 0.9999, 301):
        f = lambda z, e=float(e_n): contact.collision(z).restitution - e  # noqa: E731
        ours = contact.brentq(f, 0.0, 1 - 1e-9, xtol=1e-15, rtol=1e-15)
        theirs = scipy_brentq(f, 0.0, 1 - 1e-9, xtol=1e-15, rtol=1e-15)
        assert ours.hex() == float(theirs).hex(), e_n
    assert contact.damping_ratio(1.0) == 0.0
