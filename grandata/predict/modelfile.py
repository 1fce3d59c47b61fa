"""The model file of the fused warning: plain JSON data, never code (issue 24).

A model file holds what scoring needs and nothing that runs when it is loaded::

    {"format": "grandata-predict-model", "version": 1, "kind": "logistic",
     "horizon": H, "features": {... FeatureSpec ...}, "gaps": [training gaps ...],
     "model": {"features": [...], "median": [...], "mean": [...], "scale": [...],
               "coef": [...], "intercept": b},
     "train": {"runs": [...], "n_rows": ..., "seed": ...}}

Only the logistic model is stored (its parameters are the model: scoring it from the file
is exact); gradient boosting is compared in the evaluation but not exported. A file that is
not such a model is refused with :class:`ModelFileError`, one line naming the file and the
fault.

:func:`train` fits it on run folders, :func:`score_run` scores a run folder with it,
:func:`score_dataset` returns the CF-annotated ``fused_score`` series.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Sequence

import numpy as np
import xarray as xr

from .features import FeatureSpec, hazard_table, load_run
from .fused import LogisticModel, design, fit_logistic, training_gaps

__all__ = ["FORMAT", "ModelFileError", "FusedModel", "train", "load_model", "save_model",
           "score_run", "score_dataset"]

FORMAT = "grandata-predict-model"
VERSION = 1


class ModelFileError(ValueError):
    """A model file that is not a valid fused-warning model."""


@dataclass
class FusedModel:
    """A trained fused warning: horizon, feature windows, the training gaps (the renewal
    hazard table is rebuilt from them, exactly), the logistic model."""

    horizon: int
    spec: FeatureSpec
    gaps: np.ndarray
    model: LogisticModel
    train_info: dict[str, Any]

    @property
    def hazard(self) -> np.ndarray:
        """The renewal hazard table of the training gaps at this horizon."""
        if getattr(self, "_hazard", None) is None:
            self._hazard = hazard_table(self.gaps, self.horizon)
        return self._hazard

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "kind": "logistic", "horizon": int(self.horizon),
                "features": self.spec.to_dict(),
                "gaps": [int(g) for g in self.gaps],
                "model": self.model.to_dict(), "train": self.train_info}

    def score_frame(self, X) -> np.ndarray:
        return self.model.score(X)


def train(run_dirs: Sequence[str | os.PathLike], horizon: int, *, features: Sequence[str] | None = None,
          spec: FeatureSpec = FeatureSpec(), seed: int = 0) -> FusedModel:
    """Fit the fused logistic warning on run folders (their ``events.nc``).

    ``features`` None: every feature of :func:`grandata.predict.features.feature_frame` and
    the renewal ``hazard``. ``seed`` is recorded (lbfgs from zero is deterministic)."""
    if int(horizon) < 1:
        raise ValueError(f"horizon: expected >= 1 outputs, got {horizon!r}")
    runs = [load_run(p) for p in run_dirs]
    gaps = training_gaps(runs)
    d = design(runs, horizon, hazard_table(gaps, horizon), spec)
    lm = fit_logistic(d.X, d.y, features)
    info = {"runs": [str(Path(p)) for p in run_dirs], "n_rows": int(len(d.y)),
            "n_positive": int(d.y.sum()), "seed": int(seed)}
    return FusedModel(int(horizon), spec, gaps, lm, info)


def save_model(model: FusedModel, path: str | os.PathLike) -> Path:
    """Write the model as JSON, atomically."""
    from grandata.io.atomic import atomic_replace, temp_path

    p = Path(path)
    tmp = temp_path(p)
    tmp.write_text(json.dumps(model.to_dict(), indent=1, allow_nan=False))
    atomic_replace(tmp, p)
    return p


def load_model(path: str | os.PathLike) -> FusedModel:
    """Read and check a model file; :class:`ModelFileError` (one line) if it is not one."""
    p = Path(path)
    try:
        d = json.loads(p.read_text())
    except FileNotFoundError:
        raise ModelFileError(f"{p}: no such model file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{p}: not a JSON model file ({str(exc).splitlines()[0]})") from None
    except OSError as exc:
        raise ModelFileError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise ValueError(f"format: expected {FORMAT!r}, got {d.get('format') if isinstance(d, dict) else type(d).__name__!r}")
        if d.get("version") != VERSION:
            raise ValueError(f"version: expected {VERSION}, got {d.get('version')!r}")
        if d.get("kind") != "logistic":
            raise ValueError(f"kind: only 'logistic' models are stored, got {d.get('kind')!r}")
        H = d.get("horizon")
        if not isinstance(H, int) or H < 1:
            raise ValueError(f"horizon: expected a whole number >= 1, got {H!r}")
        spec = FeatureSpec.from_dict(d["features"])
        if spec.max_window < 1 or spec.stat_window < 3:
            raise ValueError("features: windows must be >= 1 (max) and >= 3 (statistics)")
        gaps = np.asarray(d["gaps"])
        if gaps.ndim != 1 or gaps.size == 0 or gaps.dtype.kind not in "iu" or np.any(gaps < 1):
            raise ValueError("gaps: expected a list of whole numbers of outputs >= 1")
        lm = LogisticModel.from_dict(d["model"])
        info = d.get("train", {})
    except KeyError as exc:
        raise ModelFileError(f"{p}: key {exc.args[0]!r} missing") from None
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"{p}: {exc}") from None
    return FusedModel(H, spec, gaps.astype(np.int64), lm, info if isinstance(info, dict) else {})


def score_dataset(model: FusedModel, run_dir: str | os.PathLike | xr.DataTree) -> xr.Dataset:
    """The fused score of every output of a run folder, as a CF-annotated dataset.

    ``run_dir`` is a pipeline folder or its ``events.nc``, or an events tree already in
    memory (:func:`grandata.predict.features.run_data`)."""
    from .features import feature_frame, hazard_at, run_data

    if isinstance(run_dir, (xr.DataTree, xr.Dataset)):
        run = run_data(run_dir, run_dir.encoding.get("source", "events"))
    else:
        run = load_run(run_dir)
    X = feature_frame(run, model.spec)
    X["hazard"] = hazard_at(model.hazard, X["age"].to_numpy())
    s = model.score_frame(X)
    ds = xr.Dataset(
        {"fused_score": ("time", s, {"units": "1", "long_name":
                                     f"fused warning: P(a slip starts within {model.horizon} outputs)"})},
        coords={"time": ("time", run.time, {"units": "tau_c", "long_name": "time"})},
    )
    ds.attrs.update({"Conventions": "CF-1.11", "grandata_predict_horizon": int(model.horizon),
                     "grandata_predict_features": " ".join(model.model.features),
                     "source": str(run.path)})
    return ds


def score_run(model: FusedModel, run_dir: str | os.PathLike, out: str | os.PathLike, *,
              overwrite: bool = False) -> xr.Dataset:
    """Score a run folder and write ``SCORE.nc`` atomically (never over an existing file
    unless ``overwrite``)."""
    from grandata.io import write_dataset

    dst = Path(out)
    if dst.exists() and not overwrite:
        raise ValueError(f"{dst}: exists (use --force to replace it)")
    ds = score_dataset(model, run_dir)
    write_dataset(ds, dst, overwrite=overwrite)
    return ds
