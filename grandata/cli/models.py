"""``grandata models MEASURES.nc -o NME.nc [--scene SCENE.toml] [--only ...] [--paths dlm,uc]``.

A thin front of :func:`grandata.models.model_file`: NME.nc (schema 2.0) = the measures and
the stick windows the statsmodels fit used at the root, and a group ``<path>/<measure>`` per
model output: ``dlm/M`` with ``nme, f, q, s, reinit, reinit_cause`` (discount path),
``uc/M`` with ``nme, f, q`` (statsmodels path).

Which models, in increasing priority: the paper's presets for the measures present
(v_x, f_plr, w2b0), the scene's ``[models.<measure>]`` tables, then ``--only`` /
``--paths``. The stick windows come from the offline slips of v_x with the scene's
``[events]`` rule (the paper's without a scene), so that the events and the report of the
run use the same ones.
"""
from __future__ import annotations

import argparse
import warnings

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata models``."""
    from grandata.models.dataset import DEFAULT_UC_FIT_SAMPLES

    parser.description = (
        "Filter measures with the paper's discount-factor DLMs (EKF for W2B0) and with "
        "statsmodels UnobservedComponents; write the normalized model errors (NME). "
        "Default models: the paper's presets v_x (level + 2 harmonics, delta 0.6), f_plr "
        "(linear trend + 2 harmonics, delta 0.93), w2b0 (exponential + 2 harmonics, delta 0.67).")
    from grandata.cli.common import add_common, add_scheduler

    parser.add_argument("input", metavar="MEASURES.nc", help="measures dataset")
    add_common(parser, output="NME.nc")
    parser.add_argument("--scene", metavar="SCENE.toml",
                        help="take the models from the scene's [models.<measure>] tables (and the "
                             "offline rule of the stick windows from its [events])")
    parser.add_argument("--only", metavar="NAMES", help="comma-separated measures to model (default: all with a model)")
    parser.add_argument("--paths", metavar="PATHS", help="comma-separated paths: dlm, uc (default: the scene's, else both)")
    add_scheduler(parser, default="synchronous",
                  what="the fits (one task per measure and path)")
    parser.add_argument("--uc-fit-samples", type=int, default=DEFAULT_UC_FIT_SAMPLES, metavar="N",
                        help=f"stick samples used by the statsmodels MLE fit (default {DEFAULT_UC_FIT_SAMPLES})")


@user_errors("models")
def run(args: argparse.Namespace) -> int:
    """Execute ``grandata models``."""
    from grandata.cli.common import done, note
    from grandata.config import load_config
    from grandata.models.dataset import model_file

    config = load_config(args.scene) if args.scene else None
    only = [n.strip() for n in args.only.split(",") if n.strip()] if args.only else None
    paths = tuple(p.strip() for p in args.paths.split(",") if p.strip()) if args.paths else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out, added = model_file(args.input, args.output,
                                models=config.models if config is not None else None,
                                only=only, paths=paths,
                                rule=config.event_params.offline_rule if config is not None else None,
                                uc_max_fit_samples=args.uc_fit_samples, overwrite=args.force,
                                progress=not args.quiet, scheduler=args.scheduler,
                                workers=args.workers)
    for w in caught:
        note(args, str(w.message))
    return done(args, args.output, f"{len(added)} variables ({', '.join(added)})")
