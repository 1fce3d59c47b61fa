"""The measures and models stages on each scheduler: wall time and peak memory per worker.

For two lengths of a real demo run (LAMMPS, 220 atoms; default 10,000 and 50,000 frames) it
runs :func:`grandata.measures.stage.measure_file` -- what ``grandata measures`` does -- on

* ``threads`` (the default: dask's threaded scheduler, 2 threads),
* ``local`` (a dask.distributed LocalCluster of 2 worker processes, one thread each),
* ``processes`` (a pool of 2 processes),

each case in a fresh Python process, and reports the wall time and the peak RSS
(``ru_maxrss``) of the main process and of the largest worker. The window of
:func:`grandata.measures.evaluate` bounds what a worker holds, so the peak per worker must
not grow with the run's length. For contrast, ``--whole-graph`` also computes the lazy
measures as one dask graph (``compute(run).load()``) on the same cluster.

The models stage (``model_file``, three measures x two paths = six fits) is timed on the
synchronous scheduler (the default) and on the LocalCluster.

    python benchmarks/bench_scheduler.py [--lengths 10000,50000] [--runs DIR] [--whole-graph]

Writes ``benchmarks/results/scheduler.{json,md}``. The machine is a shared 2-core box: the
load average during the run is recorded beside the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _scratch import scratch  # noqa: E402

DEFAULT_RUNS = Path(os.environ.get("GRANDATA_BENCH_RUNS") or scratch("scheduler_runs"))
CASES = ("threads", "local", "processes")


def _rss_mb(kb: int) -> float:
    return kb / 1024.0


def _worker_peak_kb() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def case(kind: str, run: str, out: str, whole_graph: bool) -> dict:
    """One case, in this (fresh) process: run it and measure it."""
    sys.path.insert(0, str(ROOT))
    import distributed

    from grandata.measures.stage import measure_file

    t0 = time.perf_counter()
    workers_kb: list[int] = []
    if kind == "local" or kind == "whole-graph":
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None, silence_logs=40) as lc, \
                distributed.Client(lc, set_as_default=False) as client:
            client.run(lambda: None)
            t0 = time.perf_counter()
            if kind == "whole-graph":
                import dask

                from grandata.io import open_run
                from grandata.measures import compute
                from grandata.scheduler import WorkerSettings, use_scheduler

                with use_scheduler(client, settings=WorkerSettings()):
                    lazy = compute(open_run(run), chunks=None)
                    dask.compute(*[lazy[v].data for v in lazy.data_vars])
            else:
                measure_file(run, out, scheduler=client, overwrite=True)
            seconds = time.perf_counter() - t0
            workers_kb = list(client.run(_worker_peak_kb).values())
    else:
        measure_file(run, out, scheduler=kind, workers=2, overwrite=True)
        seconds = time.perf_counter() - t0
        if kind == "processes":
            workers_kb = [resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss]
    return {"case": kind, "seconds": seconds,
            "main_peak_mb": _rss_mb(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss),
            "worker_peak_mb": [_rss_mb(k) for k in workers_kb]}


def models_case(kind: str, measures: str, out: str) -> dict:
    sys.path.insert(0, str(ROOT))
    import warnings

    import distributed

    from grandata.models import model_file

    warnings.simplefilter("ignore")
    if kind == "local":
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None, silence_logs=40) as lc, \
                distributed.Client(lc, set_as_default=False) as client:
            client.run(lambda: None)
            t0 = time.perf_counter()
            model_file(measures, out, scheduler=client, overwrite=True)
            return {"case": kind, "seconds": time.perf_counter() - t0}
    t0 = time.perf_counter()
    model_file(measures, out, scheduler=kind, overwrite=True)
    return {"case": kind, "seconds": time.perf_counter() - t0}


def _fresh(args: list[str]) -> dict:
    res = subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    if res.returncode != 0:
        raise RuntimeError(f"case {args} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def ensure_run(runs: Path, frames: int) -> Path:
    """A demo run of ``frames`` frames under ``runs`` (simulated once, then reused)."""
    path = runs / f"demo_{frames}.nc"
    if not path.exists():
        runs.mkdir(parents=True, exist_ok=True)
        print(f"simulating {path} ...", flush=True)
        subprocess.run([sys.executable, "-m", "grandata.cli", "simulate", "demo", "-o", str(path),
                        "--frames", str(frames), "-q"], check=True, cwd=ROOT,
                       env={**os.environ, "PYTHONPATH": str(ROOT)})
    return path


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"{one:.1f} (1 min) / {five:.1f} (5 min)"


def table(rows: list[dict], models: list[dict]) -> str:
    lines = ["| frames | scheduler | wall s | frames/s | main peak MB | largest worker peak MB |",
             "| ---: | --- | ---: | ---: | ---: | ---: |"]
    for r in rows:
        w = max(r["worker_peak_mb"]) if r["worker_peak_mb"] else float("nan")
        lines.append(f"| {r['frames']} | {r['case']} | {r['seconds']:.1f} | "
                     f"{r['frames'] / r['seconds']:.0f} | {r['main_peak_mb']:.0f} | "
                     + ("-" if not r["worker_peak_mb"] else f"{w:.0f}") + " |")
    lines.append("")
    by = {}
    for r in rows:
        by.setdefault(r["case"], []).append(r)
    for kind, rs in by.items():
        if len(rs) >= 2:
            rs = sorted(rs, key=lambda r: r["frames"])
            a, b = rs[0], rs[-1]
            key = "worker_peak_mb" if a["worker_peak_mb"] else None
            pa = max(a[key]) if key else a["main_peak_mb"]
            pb = max(b[key]) if key else b["main_peak_mb"]
            lines.append(f"* {kind}: peak {'per worker' if key else 'of the process'} "
                         f"{pa:.0f} MB at {a['frames']} frames, {pb:.0f} MB at {b['frames']} "
                         f"frames (x{pb / pa:.2f} for x{b['frames'] / a['frames']:.0f} frames)")
    if models:
        lines += ["", "Models stage (`model_file`: v_x, f_plr, w2b0 on both paths, six fits) on "
                      f"the {models[0]['frames']}-frame measures:", "",
                  "| scheduler | wall s | ratio to synchronous |", "| --- | ---: | ---: |"]
        base = next(m["seconds"] for m in models if m["case"] == "synchronous")
        for m in models:
            lines.append(f"| {m['case']} | {m['seconds']:.1f} | {m['seconds'] / base:.2f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lengths", default="10000,50000")
    p.add_argument("--runs", type=Path, default=DEFAULT_RUNS, help="folder of the demo runs")
    p.add_argument("--cases", default=",".join(CASES))
    p.add_argument("--whole-graph", action="store_true",
                   help="also one dask graph over the whole run, on the LocalCluster")
    p.add_argument("--no-models", action="store_true")
    p.add_argument("--no-save", action="store_true")
    p.add_argument("--case", help=argparse.SUPPRESS)
    p.add_argument("--models-case", help=argparse.SUPPRESS)
    p.add_argument("--run", help=argparse.SUPPRESS)
    p.add_argument("--out", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.case:
        print(json.dumps(case(a.case, a.run, a.out, a.whole_graph)))
        return 0
    if a.models_case:
        print(json.dumps(models_case(a.models_case, a.run, a.out)))
        return 0
    lengths = [int(s) for s in a.lengths.split(",") if s.strip()]
    cases = [c for c in a.cases.split(",") if c] + (["whole-graph"] if a.whole_graph else [])
    loads = [_load()]
    rows = []
    out_dir = a.runs / "out"
    out_dir.mkdir(parents=True, exist_ok=True)
    for frames in lengths:
        run = ensure_run(a.runs, frames)
        for kind in cases:
            r = _fresh(["--case", kind, "--run", str(run), "--out",
                        str(out_dir / f"m_{kind}_{frames}.nc")])
            r["frames"] = frames
            rows.append(r)
            print(f"  {frames:>6} frames, {kind:<11} {r['seconds']:6.1f} s, main "
                  f"{r['main_peak_mb']:.0f} MB, workers {[round(w) for w in r['worker_peak_mb']]} MB",
                  flush=True)
        loads.append(_load())
    models = []
    if not a.no_models:
        frames = lengths[-1]
        meas = out_dir / f"m_threads_{frames}.nc"
        if not meas.exists():
            meas = out_dir / f"m_{cases[0]}_{frames}.nc"
        for kind in ("synchronous", "local"):
            r = _fresh(["--models-case", kind, "--run", str(meas), "--out",
                        str(out_dir / f"nme_{kind}.nc")])
            r["frames"] = frames
            models.append(r)
            print(f"  models on {kind}: {r['seconds']:.1f} s", flush=True)
        loads.append(_load())
    text = table(rows, models)
    text += ("\n\nLoad average of the machine (2 cores, shared with other agents and a LAMMPS "
             "calibration run) before and after each length: " + "; ".join(loads) + ".")
    print(text)
    if not a.no_save:
        RESULTS.mkdir(parents=True, exist_ok=True)
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                             capture_output=True, text=True).stdout.strip()
        doc = {"benchmark": "scheduler", "revision": rev, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
               "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
               "load_average": loads, "measures": rows, "models": models}
        (RESULTS / "scheduler.json").write_text(json.dumps(doc, indent=1))
        (RESULTS / "scheduler.md").write_text(
            "# Measures and models on each scheduler\n\n"
            "`python benchmarks/bench_scheduler.py` — real demo runs (220 atoms), each case in "
            f"a fresh process, revision {rev}. Peak = `ru_maxrss` (main process; each worker "
            "process, read by the worker itself).\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
