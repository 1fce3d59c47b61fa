"""``grandata simulate SCENE.toml -o RUN.nc [--resume] [--frames N]``."""
from __future__ import annotations

import argparse
import sys

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata simulate``."""
    parser.description = (
        "Run a scene on LAMMPS and stream its frames into a raw netCDF run. The prepared "
        "(compressed, relaxed, pre-sheared) state is cached by scene hash in "
        "$GRANDATA_CACHE or ~/.cache/grandata/states and reused; checkpoints for --resume "
        "are kept beside the output in RUN.nc.lammps/ until the run is complete.")
    from grandata.cli.common import add_common

    parser.add_argument("scene", help="scene file (TOML), or a shipped scene: demo, paper")
    add_common(parser, output="RUN.nc")
    parser.add_argument("--resume", action="store_true",
                        help="continue the interrupted run of RUN.nc from its last checkpoint")
    parser.add_argument("--frames", type=int, default=None,
                        help="number of frames to record (default: the scene's [protocol] frames)")
    parser.add_argument("--cache-dir", default=None,
                        help="prepared-state cache root (default $GRANDATA_CACHE or "
                             "~/.cache/grandata)")
    parser.add_argument("--no-cache", action="store_true",
                        help="prepare the state from scratch (and refresh the cached one)")
    parser.add_argument("--log", default=None, help="LAMMPS log file of the recording")
    parser.add_argument("--recorder", choices=("process", "thread"), default="process",
                        help="assemble and write frames in a writer process fed through shared "
                             "memory (default, fastest) or in a thread of this process")
    parser.add_argument("--ranks", type=int, default=None, metavar="N",
                        help="run LAMMPS on N MPI ranks (its own domain decomposition; frames "
                             "gathered to rank 0, which records them): re-runs this command "
                             "under the mpiexec of the lammps[mpi] install. Under an MPI "
                             "launcher already (mpiexec -n N grandata simulate ..., srun), the "
                             "ranks are the launcher's")
    parser.add_argument("--live", action="store_true",
                        help="analyse every frame while it is simulated (measures, NME, "
                             "warnings as events start; grandata.live): warnings go to the "
                             "terminal and to RUN.warnings.jsonl, the measures, NME and events "
                             "to RUN.measures.nc, RUN.nme.nc, RUN.events.nc; implied by a "
                             "scene whose [store] frames is not \"all\"")


def _relaunch_argv(args: argparse.Namespace) -> list[str]:
    """The command line of this run without ``--ranks`` (for mpiexec)."""
    argv = ["simulate", args.scene, "-o", args.output]
    for flag, on in (("--resume", args.resume), ("--no-cache", args.no_cache),
                     ("--live", args.live), ("--force", args.force), ("-q", args.quiet)):
        if on:
            argv.append(flag)
    for flag, val in (("--frames", args.frames), ("--cache-dir", args.cache_dir),
                      ("--log", args.log), ("--recorder", args.recorder)):
        if val is not None:
            argv += [flag, str(val)]
    return argv


@user_errors("simulate")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata simulate``; 0 on success, 1 on a bad scene or a failed run (the
    message is printed by the CLI's error handler, :mod:`grandata.cli.errors`)."""
    from grandata.sim.parallel import launch, world_size_from_env

    if args.ranks is not None and args.ranks < 1:
        raise ValueError(f"--ranks: must be >= 1, got {args.ranks}")
    under_mpi = world_size_from_env()
    if args.ranks is not None and args.ranks > 1 and under_mpi == 1:
        return launch(args.ranks, _relaunch_argv(args))  # FileNotFoundError: said in a line
    if args.ranks is not None and under_mpi > 1 and args.ranks != under_mpi:
        raise ValueError(f"--ranks {args.ranks}, but the MPI launcher started {under_mpi} ranks")
    if under_mpi > 1:
        return _run_on_ranks(args)
    return _run(args)


def _run_on_ranks(args: argparse.Namespace) -> int:
    """One rank of ``grandata simulate`` under MPI: rank 0 speaks, the others are quiet."""
    import contextlib
    import io

    from grandata.sim.parallel import world

    ranks = world()
    if ranks.root:
        return _run(args)
    quiet = argparse.Namespace(**{**vars(args), "quiet": True})
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            return _run(quiet)
        except Exception:  # rank 0 says it (an error of every rank is raised
            return 1       # on rank 0 too; one of this rank only aborts all, naming the rank)


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from grandata.cli.common import done, note
    from grandata.config import load_config

    config = load_config(args.scene)  # every table checked before anything runs
    scene = config.scene
    out_path = Path(args.output)
    from grandata.schema import parts_dir
    from grandata.sim.driver import checkpoint_dir, simulate
    from grandata.sim.estimate import estimate_output

    if args.frames is not None and args.frames < 1:
        raise ValueError(f"--frames: must be >= 1, got {args.frames}")
    live = None
    if config.live is not None or args.live:  # [live], [store] frames, or --live
        from grandata.live import live_config

        live = live_config(config)
    n_frames = args.frames if args.frames is not None else scene.protocol.frames
    note(args, estimate_output(scene, n_frames, live=live).line())
    # --force: the new run is built beside the old one and replaces it only when complete
    replacing = args.force and not args.resume and any(
        p.exists() for p in (out_path, parts_dir(out_path), checkpoint_dir(out_path)))
    try:
        out = simulate(scene, args.output, frames=args.frames, resume=args.resume,
                       cache_dir=args.cache_dir, use_cache=not args.no_cache,
                       progress=not args.quiet, log=args.log, recorder=args.recorder,
                       live=live, overwrite=args.force)
    except KeyboardInterrupt:
        if replacing:
            print(f"grandata simulate: interrupted; {args.output} is as it was (the new run "
                  f"was discarded)", file=sys.stderr)
        else:
            print(f"grandata simulate: interrupted; the frames written so far are kept; "
                  f"continue with: grandata simulate {args.scene} -o {args.output} --resume",
                  file=sys.stderr)
        return 130
    import netCDF4

    detail = ""
    if Path(out).exists():
        with netCDF4.Dataset(out) as nc:
            detail = (f"{len(nc.dimensions['time'])} frames stored, "
                      f"{len(nc.dimensions['particle'])} particles")
    written = [out]
    if live is not None:
        from grandata.live import live_paths

        p = live_paths(out)
        n = sum(1 for _ in open(p["warnings"], encoding="utf-8")) if p["warnings"].exists() else 0
        detail += f"; live: {n} warnings"
        written += [p["warnings"], p["measures"], p["nme"], p["events"], p["fused"]]
        written = [w for w in written if Path(w).exists()]
    return done(args, written, detail)
