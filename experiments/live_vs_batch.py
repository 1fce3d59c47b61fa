"""The whole demo, live against batch (issue 13): same measures bit for bit, NME to 1e-12,
same events.

Run: ``nice .venv/bin/python experiments/live_vs_batch.py [--frames 50000]`` (a few minutes).
Writes ``experiments/results/live_vs_batch.json`` and prints the comparison.

The demo scene is simulated once, live, keeping every frame (``[store] frames = "all"``):
its live outputs are the stream's. The batch path then reads the written run:
:func:`grandata.measures.evaluate`, :func:`grandata.models.run` (the discount path, the same
specs with ``omega = "auto"``) and :func:`grandata.events.online_events` at the live
thresholds.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "experiments" / "results"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=None, help="default: the demo's 50,000")
    a = ap.parse_args(argv)
    import xarray as xr

    import grandata
    from grandata.events import online_events
    from grandata.live import live_config, live_paths, open_live
    from grandata.measures import evaluate
    from grandata.models import run
    from grandata.sim import load_scene, simulate

    scene = load_scene("demo")
    cfg = live_config(scene, echo=False)
    frames = a.frames or scene.protocol.frames
    work = Path(os.environ.get("GRANDATA_SCRATCH", tempfile.gettempdir())) / "live_vs_batch"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    out = work / "run.nc"
    t0 = time.perf_counter()
    simulate(scene, out, frames=frames, progress=False, live=cfg)
    t_live = time.perf_counter() - t0
    streamed = open_live(out)
    info = json.loads(xr.load_dataset(live_paths(out)["measures"]).attrs["grandata_live"])
    t0 = time.perf_counter()
    batch = evaluate(grandata.open_run(out), cfg.measures)
    t_batch = time.perf_counter() - t0
    res: dict = {"frames": frames, "measures": {}, "nme": {}, "events": {},
                 "live_s": t_live, "batch_measures_s": t_batch,
                 "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")}
    for m in cfg.measures:
        a_, b_ = batch[m].values, streamed[m].values
        res["measures"][m] = {"bit_identical": bool(np.array_equal(a_, b_, equal_nan=True))}
    for m, spec in cfg.models.items():
        ref = run(batch[m].values, spec).nme.values
        got = streamed[f"nme_{m}"].values
        ok = np.isfinite(ref)
        rel = np.abs(got[ok] - ref[ok]) / np.maximum(np.abs(ref[ok]), 1e-300)
        res["nme"][m] = {"max_rel_diff": float(rel.max()) if rel.size else 0.0,
                         "same_nan": bool(np.array_equal(ok, np.isfinite(got)))}
        T = float(info["thresholds"][m])
        ev = online_events(ref, T, m=cfg.m, burn_in=cfg.burn_in)
        lines = [json.loads(s) for s in live_paths(out)["warnings"].read_text().splitlines()]
        starts = sorted(w["frame"] for w in lines if w["measure"] == m)
        res["events"][m] = {"T_e": T, "batch_events": int(len(ev)), "live_warnings": len(starts),
                            "same_starts": starts == sorted(int(s) for s in ev["start"])}
    ok = (all(v["bit_identical"] for v in res["measures"].values())
          and all(v["max_rel_diff"] <= 1e-12 and v["same_nan"] for v in res["nme"].values())
          and all(v["same_starts"] for v in res["events"].values()))
    res["all_equal"] = ok
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "live_vs_batch.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))
    shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
