"""Benchmark of live runs (issue 13): their cost over a recording-only run, their latency,
their disk use per store mode.

Run: ``nice .venv/bin/python benchmarks/bench_live.py [--scenes demo,paper] [--repeats 3]``
(about 15 minutes with the paper scene). Writes ``benchmarks/results/live.md`` and
``live.json``.

For each scene, in one process and interleaved repeat by repeat (this machine is shared:
medians of ratios taken within a repeat), the same frames are recorded five ways:

* ``record``: :func:`grandata.sim.simulate` storing every frame (positions and contacts),
  no analysis -- the baseline;
* ``live all``: the same plus the live analysis of every frame (the scene's measures
  v_x, f_plr, W2B0, f_bc and its three discount-filter models, thresholds learned on the
  calibration window), every frame stored;
* ``live every``: live, keeping frame 0 and every 100th frame;
* ``live events``: live, keeping frame 0 and 200 frames before / after each slip (whole
  slips: ``span = "event"``, the defaults);
* ``live onsets``: live, keeping frame 0 and 10 frames before / after each slip's start
  (``span = "onset"``).

Reported: wall seconds of the recording (LAMMPS + extraction + writer, the final merge
excluded) and its ratio to ``record``; the whole call with the merge and the outputs; disk
bytes per output of what stays (the run, the live outputs) and the peak of the part files
while recording, against ``record``; the latency from a frame leaving LAMMPS to the warning
it triggers (median, 99th percentile; from each warning's ``latency_ms``).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import shutil
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"

from grandata.live import live_config, live_paths  # noqa: E402
from grandata.sim import load_scene, simulate  # noqa: E402
from grandata.sim.driver import prepare_state  # noqa: E402

FRAMES = {"demo": 5000, "paper": 3000}
#: the live variants' [store] tables (``record`` stores every frame, no analysis)
VARIANTS = {
    "live all": {"frames": "all"},
    "live every": {"frames": "every", "every": 100},
    "live events": {"frames": "events", "before": 200, "after": 200, "span": "event"},
    "live onsets": {"frames": "events", "before": 10, "after": 10, "span": "onset"},
}
STORE = {"velocities": False, "rotations": False, "tangential_forces": False}


def _du(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.exists() else 0


class _PeakDisk:
    """Sample the bytes of a folder every 0.2 s in a thread; keep the peak."""

    def __init__(self, folder: Path) -> None:
        self.folder, self.peak, self._stop = folder, 0, threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.peak = max(self.peak, _du(self.folder))
            except OSError:
                pass
            time.sleep(0.2)

    def stop(self) -> int:
        self._stop.set()
        self.th.join()
        self.peak = max(self.peak, _du(self.folder))
        return self.peak


def _variant(scene, kind: str, frames: int, work: Path) -> dict:
    folder = work / kind.replace(" ", "_")
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    out = folder / "run.nc"
    if kind == "record":
        sc, live = scene.replace(store={"frames": "all"}), None
    else:
        sc = scene.replace(store=VARIANTS[kind])
        live = live_config(sc, echo=False)
    timings: dict = {}
    disk = _PeakDisk(folder)
    t0 = time.perf_counter()
    simulate(sc, out, frames=frames, progress=False, timings=timings, live=live)
    total = time.perf_counter() - t0
    peak = disk.stop()
    kept = _du(out)
    res = {"record_s": timings["record"], "total_s": total, "finalize_s": timings["finalize"],
           "run_bytes": kept, "peak_bytes": peak}
    if live is not None:
        p = live_paths(out)
        res["outputs_bytes"] = sum(_du(p[k]) for k in ("measures", "nme", "events", "warnings"))
        lat = [json.loads(s).get("latency_ms") for s in p["warnings"].read_text().splitlines()]
        res["latency_ms"] = [x for x in lat if x is not None]
        res["warnings"] = len(lat)
        import xarray as xr

        with xr.open_dataset(out) as ds:
            res["frames_kept"] = int(ds.sizes["time"])
    else:
        res["outputs_bytes"] = 0
        res["frames_kept"] = frames
    shutil.rmtree(folder, ignore_errors=True)
    return res


def bench(name: str, repeats: int, work: Path) -> dict:
    base = load_scene(ROOT / "grandata" / "scenes" / f"{name}.toml")
    scene = base.replace(store=STORE)
    frames = FRAMES[name]
    prepare_state(scene)  # cached: not in the timings
    kinds = ["record", *VARIANTS]
    runs: dict[str, list] = {k: [] for k in kinds}
    for r in range(repeats):
        for k in (kinds if r % 2 == 0 else kinds[::-1]):
            runs[k].append(_variant(scene, k, frames, work))
            print(f"{name} repeat {r} {k}: record {runs[k][-1]['record_s']:.1f} s", flush=True)
    out = {"frames": frames, "atoms": scene.n_total, "runs": runs}
    rec = [x["record_s"] for x in runs["record"]]
    out["summary"] = {}
    for k in kinds:
        ratios = [x["record_s"] / b for x, b in zip(runs[k], rec)]
        tot = [x["total_s"] / b["total_s"] for x, b in zip(runs[k], runs["record"])]
        lat = [v for x in runs[k] for v in x.get("latency_ms", [])]
        bytes_out = statistics.median(x["run_bytes"] + x["outputs_bytes"] for x in runs[k])
        out["summary"][k] = {
            "record_ms_per_output": 1e3 * statistics.median(x["record_s"] for x in runs[k]) / frames,
            "ratio_record": statistics.median(ratios), "ratios": ratios,
            "ratio_total": statistics.median(tot),
            "bytes_per_output": bytes_out / frames,
            "peak_bytes_per_output": statistics.median(x["peak_bytes"] for x in runs[k]) / frames,
            "frames_kept": statistics.median(x["frames_kept"] for x in runs[k]),
            "latency_median_ms": float(np.median(lat)) if lat else None,
            "latency_p99_ms": float(np.percentile(lat, 99)) if lat else None,
            "warnings": statistics.median(x.get("warnings", 0) for x in runs[k]),
        }
    full = out["summary"]["record"]
    for k in kinds:
        s = out["summary"][k]
        s["bytes_vs_full"] = s["bytes_per_output"] / full["bytes_per_output"]
        s["peak_vs_full"] = s["peak_bytes_per_output"] / full["peak_bytes_per_output"]
    return out


def _md(res: dict, load: float) -> str:
    lines = ["# Live runs: cost, latency, disk (issue 13)", "",
             f"Produced by `benchmarks/bench_live.py` on {_dt.date.today()} (2 shared cores, "
             f"load average at start {load:.1f}); every variant of a scene interleaved repeat by "
             "repeat; ratios are medians of per-repeat ratios to `record` (the same frames "
             "stored, no analysis). Live = the scene's measures (v_x, f_plr, W2B0, f_bc) and "
             "its three discount-filter models, thresholds learned on the calibration window "
             "(the first 10 % of the run), in the recorder's writer process beside LAMMPS.", "",
             "| scene | variant | ms / output (recording) | **wall ratio to record** | ratio per repeat | whole call ratio (merge + outputs) | bytes / output kept | **vs full store** | peak bytes / output while recording | frames kept | warnings | latency median / p99 (ms) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in res.items():
        for k, s in r["summary"].items():
            lat = ("—" if s["latency_median_ms"] is None
                   else f"{s['latency_median_ms']:.1f} / {s['latency_p99_ms']:.1f}")
            lines.append(
                f"| {name} ({r['atoms']:,} atoms, {r['frames']:,} outputs) | {k} | "
                f"{s['record_ms_per_output']:.2f} | **{s['ratio_record']:.3f}** | "
                f"{' / '.join(f'{x:.3f}' for x in s['ratios'])} | {s['ratio_total']:.3f} | "
                f"{s['bytes_per_output']:,.0f} | **{s['bytes_vs_full']:.2%}** | "
                f"{s['peak_bytes_per_output']:,.0f} | {s['frames_kept']:,.0f} | "
                f"{s['warnings']:.0f} | {lat} |")
    lines += ["", "Latency: from the wall-clock time a frame is copied out of LAMMPS to the "
              "moment the warning it triggers is written (pair measures are one output "
              "later by definition: their warning comes with frame t + 1). Bytes kept: the "
              "compressed RUN.nc plus the live outputs (measures, NME, events, warnings); "
              "peak: the part files and outputs on disk during the run."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="demo,paper")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args(argv)
    load = os.getloadavg()[0]
    work = Path(os.environ.get("GRANDATA_SCRATCH", tempfile.gettempdir())) / "bench_live"
    res = {name: bench(name, a.repeats, work) for name in a.scenes.split(",")}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "live.json").write_text(json.dumps(
        {"date": str(_dt.datetime.now(_dt.UTC)), "load": load,
         "scenes": {k: {kk: vv for kk, vv in v.items() if kk != "runs"} for k, v in res.items()}},
        indent=1, default=str))
    (RESULTS / "live.md").write_text(_md(res, load))
    print((RESULTS / "live.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
