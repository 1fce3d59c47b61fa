"""grandata.models: the paper's stochastic models of the measures (section II.C).

Two independent paths give the normalized model error (NME, paper eq. 6) of a measure:

* ``path="dlm"`` — a discount-factor dynamic linear model with unknown observation
  variance (IG prior, Student-t forecasts), numba-compiled; an extended Kalman filter
  for the exponential trend of W2B0 (:func:`run`, :class:`StreamingFilter`);
* ``path="uc"`` — statsmodels' ``UnobservedComponents`` with the same structure, its
  variances fitted by maximum likelihood on stick windows and then filtered over the
  whole series with fixed parameters (:func:`run_uc`).

Never carry an NME threshold T_e from one path to the other: with the paper's prior
IG(2, 1e-3) on raw units, the DLM's stick-regime NME is far below 1 (the paper's T_e^c =
0.1-0.4 assume it), while statsmodels' standardized errors have unit variance.

Quick start::

    from grandata.models import run, preset, run_dataset
    ds = run(measures.v_x, preset("v_x"))          # f, q, nme, s, dof, reinit
    nme = run_dataset(measures, {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"})

Measured choices (see ``benchmarks/results/models.md``): the log-linear model of W2B0
(``preset("w2b0_loglinear")``: log y, linear trend; exact and linear, never diverges)
beside the paper's EKF, and the paper's prior beside ``prior="scale-free"``.
"""
from __future__ import annotations

from .components import build_state_space
from .dataset import run_dataset, stick_mask_from_windows
from .diagnostics import diagnostics, ljung_box, plot_diagnostics, shapiro_wilk, stick_windows
from .discount import discount_filter, kalman_filter
from .dlm import resolve, run
from .frequency import DominantFrequency, dominant_frequency
from .selection import select_model
from .spec import PAPER_PRIOR, PRESETS, ModelSpec, ResolvedSpec, preset, scale_free_variance
from .streaming import StreamingFilter
from .uc import fit_uc, run_uc

__all__ = [
    "ModelSpec",
    "ResolvedSpec",
    "PRESETS",
    "PAPER_PRIOR",
    "preset",
    "resolve",
    "run",
    "run_dataset",
    "run_uc",
    "fit_uc",
    "StreamingFilter",
    "dominant_frequency",
    "DominantFrequency",
    "scale_free_variance",
    "discount_filter",
    "kalman_filter",
    "build_state_space",
    "diagnostics",
    "ljung_box",
    "shapiro_wilk",
    "stick_windows",
    "stick_mask_from_windows",
    "plot_diagnostics",
    "select_model",
]
