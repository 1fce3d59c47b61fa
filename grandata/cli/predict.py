"""``grandata predict train RUN_DIRS... -o MODEL`` and ``grandata predict score MODEL RUN_DIR
-o SCORE.nc``: the fused warning of issue 24 (:mod:`grandata.predict`).

``train`` fits the logistic fused warning ("a slip starts within H outputs") on the causal
features of run folders (their ``events.nc``) and writes the model as JSON data
(:mod:`grandata.predict.modelfile`); ``score`` writes its score of every output of another
run folder. A model file that is not valid is refused in one line (rc 1).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare ``grandata predict train`` and ``grandata predict score``."""
    from grandata.cli.common import add_common

    sub = parser.add_subparsers(dest="action", required=True, metavar="{train,score}")
    t = sub.add_parser("train", help="fit the fused warning on run folders; write MODEL (JSON)")
    t.add_argument("runs", nargs="+", metavar="RUN_DIR", help="pipeline folders (events.nc) to train on")
    add_common(t, output="MODEL")
    t.add_argument("--horizon", type=int, default=50, help="H: a slip starts within H outputs (default 50)")
    t.add_argument("--seed", type=int, default=0, help="seed recorded in the model (the fit is deterministic)")
    s = sub.add_parser("score", help="score a run folder with MODEL; write SCORE.nc")
    s.add_argument("model", metavar="MODEL", help="model file (grandata predict train)")
    s.add_argument("run", metavar="RUN_DIR", help="pipeline folder (events.nc) to score")
    add_common(s, output="SCORE.nc")


@user_errors("predict")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata predict``; 0 on success, 1 on bad input."""
    from grandata.cli.common import done
    from grandata.predict.modelfile import load_model, save_model, score_run, train

    out = Path(args.output)
    if args.action == "train":
        if out.exists() and not args.force:
            raise ValueError(f"{out}: exists (use --force to replace it)")
        m = train(args.runs, args.horizon, seed=args.seed)
        save_model(m, out)
        return done(args, out, f"logistic on {len(m.model.features)} features, H = {m.horizon}, "
                               f"{m.train_info['n_rows']} outputs of {len(args.runs)} runs")
    m = load_model(args.model)
    ds = score_run(m, args.run, out, overwrite=args.force)
    return done(args, out, f"fused_score of {ds.sizes['time']} outputs (H = {m.horizon})")
