"""Beyond the paper (issue 24): a fused warning, a time-to-failure baseline, and which local
changes become slips, scored with :mod:`grandata.skill` on held-out runs.

* :mod:`~grandata.predict.features` -- causal features per output (past only: they run live);
* :mod:`~grandata.predict.fused` -- the fused warning (logistic regression; gradient boosting
  for comparison);
* :mod:`~grandata.predict.ttf` -- the time-to-failure regression and the renewal null's own
  prediction;
* :mod:`~grandata.predict.evaluate` -- Molchan / area skill pooled over held-out runs, with
  block-bootstrap CIs over slip cycles;
* :mod:`~grandata.predict.openq` -- which local changes (W2B0 events without an f_plr event)
  become slips;
* :mod:`~grandata.predict.geometry` -- the size and place of a change of the force network
  between two consecutive raw frames (the geometry of a local change at its detection);
* :mod:`~grandata.predict.modelfile` -- the model file (JSON data), train and score.
"""
from __future__ import annotations

from .features import FeatureSpec, RunData, feature_frame, hazard_at, hazard_table, known_age, labels, load_run, time_to_next
from .fused import Design, LogisticModel, design, fit_boosting, fit_logistic, training_gaps
from .modelfile import FusedModel, ModelFileError, load_model, save_model, score_dataset, score_run, train

__all__ = ["Design", "FeatureSpec", "FusedModel", "LogisticModel", "ModelFileError", "RunData", "design",
           "feature_frame", "fit_boosting", "fit_logistic", "hazard_at", "hazard_table", "known_age", "labels",
           "load_model", "load_run", "save_model", "score_dataset", "score_run", "time_to_next", "train",
           "training_gaps"]
