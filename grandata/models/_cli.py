"""``grandata models MEASURES.nc -o NME.nc [--scene SCENE.toml] [--only ...] [--paths dlm,uc]``.

Reads a measures dataset, runs the models (:func:`grandata.models.run_dataset`) and writes
NME.nc = the measures plus ``nme_M, f_M, q_M, s_M, reinit_M`` (discount path) and
``nme_uc_M, f_uc_M, q_uc_M`` (statsmodels path), atomically.

Which models, in increasing priority: the paper's presets for the measures present
(v_x, f_plr, w2b0), the scene's ``[models.<measure>]`` tables (keys of ModelSpec, plus
``paths``), then ``--only`` / ``--paths``. Stick windows for the statsmodels fit come from
the offline slips of v_x (``grandata.events.offline_slips``); without it the fit falls
back to its default window, with a message.
"""
from __future__ import annotations

import argparse
import tomllib
import warnings
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata models``."""
    parser.description = (
        "Filter measures with the paper's discount-factor DLMs (EKF for W2B0) and with "
        "statsmodels UnobservedComponents; write the normalized model errors (NME). "
        "Default models: the paper's presets v_x (level + 2 harmonics, delta 0.6), f_plr "
        "(linear trend + 2 harmonics, delta 0.93), w2b0 (exponential + 2 harmonics, delta 0.67).")
    from grandata.cli_common import add_common

    parser.add_argument("input", metavar="MEASURES.nc", help="measures dataset")
    add_common(parser, output="NME.nc")
    parser.add_argument("--scene", metavar="SCENE.toml", help="take the models from the scene's [models.<measure>] tables")
    parser.add_argument("--only", metavar="NAMES", help="comma-separated measures to model (default: all with a model)")
    parser.add_argument("--paths", metavar="PATHS", help="comma-separated paths: dlm, uc (default: the scene's, else both)")
    parser.add_argument("--uc-fit-samples", type=int, default=5000, metavar="N",
                        help="stick samples used by the statsmodels MLE fit (default 5000)")


def scene_models(path: str | Path) -> dict[str, dict[str, Any]]:
    """The ``[models.<measure>]`` tables of a scene file (validated as ModelSpecs)."""
    from grandata.models.spec import ModelSpec

    with open(path, "rb") as fh:
        scene = tomllib.load(fh)
    table = scene.get("models", {})
    if not isinstance(table, dict):
        raise ValueError(f"{path}: [models] must be a table of [models.<measure>] tables")
    out: dict[str, dict[str, Any]] = {}
    for measure, cfg in table.items():
        if not isinstance(cfg, dict):
            raise ValueError(f"{path}: [models.{measure}] must be a table")
        ModelSpec.from_mapping(cfg, where=f"{path}: models.{measure}")  # validate now, with the file name
        out[measure] = dict(cfg)
    return out


def _paths_of(spec: Any, default: tuple[str, ...]) -> tuple[str, ...]:
    """The model paths of one spec: its own ``paths`` (scene tables), else ``default``."""
    if isinstance(spec, dict) and spec.get("paths"):
        return tuple(spec["paths"])
    return tuple(default)


def run(args: argparse.Namespace) -> int:
    """Execute ``grandata models``."""
    import xarray as xr

    from grandata.models.dataset import default_specs, run_dataset

    from grandata.cli_common import done, fail, note
    from grandata.progress import tqdm

    src, dst = Path(args.input), Path(args.output)
    if not src.exists():
        return fail("models", f"{src}: no such file")
    if dst.resolve() == src.resolve():
        return fail("models", "the output must not be the input")
    if dst.exists() and not args.force:
        return fail("models", f"{dst}: exists (use --force to replace it)")
    try:
        ds = xr.open_dataset(src).load()
        specs: dict[str, Any] = scene_models(args.scene) if args.scene else {}
        if not specs:
            specs = dict(default_specs(ds))
        if args.only:
            names = [n.strip() for n in args.only.split(",") if n.strip()]
            missing = [n for n in names if n not in specs]
            if missing:
                from grandata.models.spec import PRESETS

                for n in missing:
                    if n not in PRESETS:
                        raise ValueError(f"--only: no model for {n!r} (scene tables: {sorted(specs)}; presets: "
                                         f"{sorted(PRESETS)})")
                    specs[n] = n
            specs = {n: specs[n] for n in names}
        if not specs:
            raise ValueError(f"{src}: none of v_x, f_plr, w2b0 is present and no model was asked for")
        if args.paths:
            paths = tuple(p.strip() for p in args.paths.split(",") if p.strip())
            specs = {k: ({kk: vv for kk, vv in v.items() if kk != "paths"} if isinstance(v, dict) else v)
                     for k, v in specs.items()}
        else:
            paths = ("dlm", "uc")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            # one model (measure x path) at a time, under a bar: statsmodels' MLE fits take
            # seconds each
            jobs = [(m, p_) for m in specs for p_ in _paths_of(specs[m], paths)]
            out = ds
            for m, p_ in tqdm(jobs, desc="models", unit="model", disable=args.quiet):
                spec = ({k: v for k, v in specs[m].items() if k != "paths"}
                        if isinstance(specs[m], dict) else specs[m])
                out = run_dataset(out, {m: spec}, paths={m: (p_,)},
                                  uc_max_fit_samples=args.uc_fit_samples)
        for w in caught:
            note(args, str(w.message))
        ds.close()
        try:
            from grandata.io import write_dataset

            write_dataset(out, dst, overwrite=bool(args.force))
        except ImportError:  # pragma: no cover - the lead's io module is part of the package
            tmp = dst.with_name(dst.name + ".tmp")
            out.to_netcdf(tmp)
            tmp.replace(dst)
    except (ValueError, TypeError, KeyError, FileExistsError) as exc:
        return fail("models", exc)
    added = [v for v in out.data_vars if v not in ds.data_vars]
    return done(args, dst, f"{len(added)} variables ({', '.join(added)})")
