"""The paper-scale run of the paper scene, analysed end to end (issue 11).

Run: ``nice .venv/bin/python experiments/paper_run.py [--scene grandata/scenes/paper.toml]
[--frames 100000] [--work $GRANDATA_SCRATCH/paper_run]``.

The scene is run through :func:`grandata.pipeline.run` with ``[store] frames = "events"``
(positions and contacts kept only around slips; the measures of every frame computed live,
beside LAMMPS), then the models (both paths), the events analysis and the report. Written
to the repository (small): ``experiments/results/paper_run/`` (report.html, its figures,
``headline.md`` / ``headline.json``: the paper's headline numbers beside ours, the cost, and
the extrapolated cost of 5e5 outputs). The run itself stays in ``--work`` (outside the
repository); it resumes if interrupted (the pipeline reuses finished stages and the live
simulation continues from its last checkpoint).
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch
from _scratch import scratch  # noqa: E402
RESULTS = ROOT / "experiments" / "results" / "paper_run"


def _scene_file(src: Path, work: Path) -> Path:
    """The scene with events-only storage and the report enabled, as a file in ``work``."""
    text = src.read_text()
    lines = text.splitlines()
    out, in_store, done = [], False, False
    for ln in lines:
        stripped = ln.strip()
        if stripped.startswith("["):
            if in_store and not done:
                out.append('frames = "events"')
                done = True
            in_store = stripped == "[store]"
        if in_store and stripped.startswith("frames") and "=" in stripped:
            continue
        out.append(ln)
    if in_store and not done:
        out.append('frames = "events"')
    text = "\n".join(out) + "\n"
    if "[report]" not in text:
        text += "\n[report]\nenabled = true\n"
    dst = work / "scene.toml"
    dst.write_text(text)
    return dst


def _markdown(df) -> str:
    """A DataFrame as a GitHub table (index first)."""
    cols = [str(df.index.name or "")] + [str(c) for c in df.columns]
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, r in df.iterrows():
        rows.append("| " + " | ".join([str(idx)] + [str(v) for v in r.tolist()]) + " |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=str(ROOT / "grandata" / "scenes" / "paper.toml"))
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--work", default=str(scratch("paper_run")))
    ap.add_argument("--results", default=str(RESULTS),
                    help="folder of headline.md/.json, the report and skill_paper.md (default "
                         "experiments/results/paper_run; a trial run writes elsewhere)")
    a = ap.parse_args(argv)
    results = Path(a.results)
    from grandata import pipeline
    from grandata.events import EventAnalysis
    from grandata.io import load_dataset
    from grandata.report.build import differences, headline_table

    work = Path(a.work)
    work.mkdir(parents=True, exist_ok=True)
    scene = _scene_file(Path(a.scene), work)
    from grandata.live import LiveConfig

    run_nc = work / "out" / "run.nc"
    # a resumed run simulates only the outputs after its last checkpoint
    before = 0 if run_nc.exists() else LiveConfig(measures=[], models={}).frames_done(run_nc)
    t0 = time.perf_counter()
    stages = pipeline.run(scene, work / "out", frames=a.frames)
    wall = time.perf_counter() - t0
    out = work / "out"
    results.mkdir(parents=True, exist_ok=True)
    rep = out / "report"
    if rep.exists():
        dst = results / "report"
        shutil.rmtree(dst, ignore_errors=True)
        shutil.copytree(rep, dst)
        html = dst / "report.html"  # the committed copy names no folder of this machine
        if html.exists():
            html.write_text(html.read_text().replace(str(work), "WORK"))
    ds = load_dataset(out / "events.nc")
    an = EventAnalysis.from_dataset(ds)
    from grandata.skill import skill_dataset

    head = headline_table(an, ds, skill_dataset(an))
    notes = differences(an, ds)
    timing = {r.name: {"seconds": round(r.seconds, 1), "reused": r.reused, "detail": r.detail}
              for r in stages}
    sim_s = next((r.seconds for r in stages if r.name == "simulate" and not r.reused), None)
    per_output = sim_s / (a.frames - before) if sim_s and a.frames > before else None
    info = {
        "scene": str(Path(a.scene).relative_to(ROOT)) if Path(a.scene).is_relative_to(ROOT) else a.scene,
        "frames": a.frames, "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "load_average": os.getloadavg()[0], "wall_s": wall, "stages": timing,
        "simulate_s_per_output": per_output, "resumed_from_output": before,
        "extrapolated_5e5_hours": (per_output * 5e5 / 3600) if per_output else None,
        "headline": json.loads(head.to_json(orient="index")), "notes": notes,
        "run_bytes": (out / "run.nc").stat().st_size if (out / "run.nc").exists() else None,
    }
    (results / "headline.json").write_text(json.dumps(info, indent=1, default=str))
    md = ["# The paper scene at paper scale, analysed end to end", "",
          f"`experiments/paper_run.py --scene {info['scene']} --frames {a.frames}` on "
          f"{info['date'][:10]} (2 shared cores, load average {info['load_average']:.1f}). "
          f"The simulation ran live with events-only storage (`[store] frames = \"events\"`); "
          f"the models, events and report then ran as batch stages. Report: "
          f"[report/report.html](report/report.html).", "",
          _markdown(head), "", "Where ours differ from the paper:", ""]
    md += [f"* {n}" for n in notes]
    md += ["", "Cost: " + ", ".join(f"{k} {v['seconds']:.0f} s" + (" (reused)" if v["reused"] else "")
                                   for k, v in timing.items())]
    if per_output:
        resumed = f" (resumed at output {before:,}: the {a.frames - before:,} simulated here)" if before else ""
        md.append(f"; simulation {1e3 * per_output:.1f} ms per output{resumed}, so 5e5 outputs "
                  f"would take ~{info['extrapolated_5e5_hours']:.1f} h here.")
    (results / "headline.md").write_text("\n".join(md) + "\n")
    print((results / "headline.md").read_text())
    # the forecast skill of the run, the same tables as the demo's (issue 23)
    import skill_run

    skill_run.main([str(out), "--name", "skill_paper", "--title", "the paper scene at paper scale",
                    *(["--results", str(results)] if results != RESULTS else [])])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
