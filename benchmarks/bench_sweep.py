"""A 3 x 3 sweep of the demo scene over (p, v_spring) on a LocalCluster of 2 workers,
killed with SIGKILL part-way and resumed: the stick-slip map the paper's "by experimenting"
leaves out.

    python benchmarks/bench_sweep.py [--frames 15000] [--kill-after 3] [--out DIR]

Runs ``grandata sweep demo --vary loading.pressure=... --vary loading.v_spring=... -o DIR
--workers 2 --frames N`` as a subprocess, SIGKILLs it once ``--kill-after`` points are done,
checks that its worker processes died with it, runs the same command again, and checks that
the points done before the kill were not redone (their ``summary.json`` untouched, reported
reused). Copies the Dataset and the figure to ``benchmarks/results/sweep.{nc,png}`` and
writes ``benchmarks/results/sweep.{json,md}``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _scratch import scratch  # noqa: E402

PRESSURES = "0.01,0.02,0.04"
V_SPRINGS = "7.5e-4,1.5e-3,3e-3"


def _family(pid: int) -> set[int]:
    import psutil

    try:
        return {c.pid for c in psutil.Process(pid).children(recursive=True)}
    except psutil.NoSuchProcess:
        return set()


def _alive(pids: set[int]) -> list[int]:
    import psutil

    out = []
    for p in pids:
        try:
            if psutil.Process(p).status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def main(argv: list[str] | None = None) -> int:  # noqa: PLR0915 -- run, kill, resume, check: one protocol
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=15000)
    p.add_argument("--kill-after", type=int, default=3)
    p.add_argument("--out", type=Path, default=scratch("sweep_demo"))
    p.add_argument("--no-save", action="store_true")
    a = p.parse_args(argv)
    if a.out.exists():
        shutil.rmtree(a.out)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "grandata.cli", "sweep", "demo",
           "--vary", f"loading.pressure={PRESSURES}", "--vary", f"loading.v_spring={V_SPRINGS}",
           "-o", str(a.out), "--workers", "2", "--frames", str(a.frames), "-q"]
    print("$ grandata " + " ".join(cmd[3:]), flush=True)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=ROOT, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    family: set[int] = set()
    while proc.poll() is None:
        family |= _family(proc.pid)
        if len(list((a.out / "points").glob("*/summary.json"))) >= a.kill_after:
            break
        time.sleep(0.1)
    if proc.poll() is not None:
        raise SystemExit(f"the sweep ended before the kill: {proc.communicate()}")
    family |= _family(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    t_kill = time.perf_counter() - t0
    done = {q.parent.name: (q.stat().st_mtime_ns, q.read_text())
            for q in (a.out / "points").glob("*/summary.json")}
    # the points under way at the kill, and how far each had come (the outputs it had)
    stages = ("run.nc", "measures.nc", "nme.nc", "events.nc")
    partial = {}
    for q in sorted((a.out / "points").iterdir()):
        if (q / "summary.json").exists():
            continue
        have = [f for f in stages if (q / f).exists()]
        if (q / "run.nc.parts").exists() and "run.nc" not in have:
            have = ["run.nc (part-way)"]
        partial[q.name] = have
    deadline = time.monotonic() + 30
    while _alive(family) and time.monotonic() < deadline:
        time.sleep(0.2)
    orphans = _alive(family)
    print(f"killed after {t_kill:.0f} s with {len(done)} points done ({sorted(done)}), "
          f"{len(partial)} under way ({partial}); {len(family)} processes of the "
          f"sweep, {len(orphans)} left alive after the kill", flush=True)
    t1 = time.perf_counter()
    res = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    t_resume = time.perf_counter() - t1
    if res.returncode != 0:
        raise SystemExit(f"the resumed sweep failed:\n{res.stderr[-4000:]}")
    print(res.stdout.strip(), flush=True)
    untouched = all((a.out / "points" / n / "summary.json").stat().st_mtime_ns == m
                    and (a.out / "points" / n / "summary.json").read_text() == t
                    for n, (m, t) in done.items())
    manifest = json.loads((a.out / "sweep.json").read_text())
    reused = sorted(q["point"] for q in manifest["points"] if q["reused"])
    continued = {q["point"]: [st["name"] for st in q["stages"] if st["reused"]]
                 for q in manifest["points"] if q["point"] in partial}
    ok = untouched and reused == sorted(done) and not orphans
    import xarray as xr

    ds = xr.open_dataset(a.out / "sweep.nc").load()
    regimes = ds["regime"].attrs["flag_meanings"].split()
    rows = ["| p | v_spring | regime | slips | slips / 1000 tau_c | slip size (d) | "
            "slip duration (tau_c) | stick share | v_x stick omega | T_e^c v_x (dlm) | "
            "<t_a> v_x (dlm, tau_c) |", "| " + " | ".join(["---:"] * 11) + " |"]
    for pv in ds["pressure"].values:
        for vv in ds["v_spring"].values:
            c = ds.sel(pressure=pv, v_spring=vv)
            om = float(c["stick_omega"].sel(measure="v_x")) if "stick_omega" in c else float("nan")
            te = float(c["Te_c"].sel(nme_measure="v_x", path="dlm"))
            ta = float(c["ta_median"].sel(nme_measure="v_x", path="dlm"))
            rows.append(f"| {pv:g} | {vv:g} | {regimes[int(c['regime'])]} | {int(c['n_slips'])} | "
                        f"{1e3 * float(c['slip_rate']):.2f} | {float(c['slip_size_mean']):.2f} "
                        f"± {float(c['slip_size_std']):.2f} | "
                        f"{float(c['slip_duration_mean']):.0f} ± {float(c['slip_duration_std']):.0f} | "
                        f"{float(c['stick_fraction']):.2f} | {om:.3f} | {te:.3g} | {ta:.0f} |")
    load1 = os.getloadavg()
    text = "\n".join([
        f"`grandata sweep demo --vary loading.pressure={PRESSURES} --vary "
        f"loading.v_spring={V_SPRINGS} -o DIR --workers 2 --frames {a.frames}` "
        f"(9 points, {a.frames} frames = {a.frames * 0.2:.0f} tau_c each, on a LocalCluster of "
        f"2 worker processes).", "",
        f"* SIGKILLed after {t_kill:.0f} s, with {len(done)} points done and "
        f"{sum(bool(v) for v in partial.values())} under way with some outputs ("
        + "; ".join(f"{k}: {', '.join(v)}" for k, v in partial.items() if v)
        + f"); {len(family)} processes belonged to the sweep (workers, writer processes), "
        f"{len(orphans)} were still alive 30 s after the kill.",
        f"* The same command resumed it in {t_resume:.0f} s: {len(reused)} points reused "
        f"({', '.join(reused)}), their summary.json untouched: "
        f"{'yes' if untouched else 'NO'}; {9 - len(reused)} computed, the ones under way "
        f"reusing the stages they had finished ("
        + "; ".join(f"{k}: {', '.join(v) or 'none'}" for k, v in continued.items())
        + ").",
        f"* Check: {'passed' if ok else 'FAILED'}.", "",
        *rows, "",
        "Slip size = top-wall displacement during a slip, mean ± standard deviation over the "
        "complete offline slips; stick share = fraction of the run inside stick windows; "
        "regime: no_slip (no slip), sliding (stick share < 0.5), stick_slip. T_e^c and the "
        "median advance notice <t_a> of the other measures and of the statsmodels path are "
        "in sweep.nc.", "",
        f"Load average of the machine (2 cores, shared): {load0[0]:.1f} before, "
        f"{load1[0]:.1f} after (1 min)."])
    print(text)
    if not a.no_save:
        RESULTS.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(a.out / "sweep.nc", RESULTS / "sweep.nc")
        shutil.copyfile(a.out / "sweep.png", RESULTS / "sweep.png")
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                             capture_output=True, text=True).stdout.strip()
        (RESULTS / "sweep.json").write_text(json.dumps({
            "benchmark": "sweep", "revision": rev, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
            "frames": a.frames, "killed_after_s": t_kill, "done_before_kill": sorted(done),
            "under_way_at_kill": partial, "stages_reused_on_resume": continued,
            "processes": len(family), "orphans": len(orphans),
            "resume_s": t_resume, "reused": reused, "untouched": untouched, "ok": ok,
            "load_average": [load0, load1], "manifest": manifest}, indent=1))
        (RESULTS / "sweep.md").write_text(
            "# A sweep over (p, v_spring): killed and resumed\n\n"
            f"`python benchmarks/bench_sweep.py`, revision {rev}.\n\n" + text
            + "\n\n![the stick-slip map](sweep.png)\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
