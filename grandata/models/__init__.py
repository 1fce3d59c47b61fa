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

One entry point serves both: :func:`filter` ``(y, spec, path="dlm"|"uc")`` returns a
:class:`ModelResults` with the same variables (``f``, ``q``, ``nme``) on both paths,
``.to_dataset()``, ``.diagnostics(stick)`` and ``.plot_diagnostics()``; :func:`run` and
:func:`run_uc` are the two paths themselves.

Quick start::

    from grandata.models import filter, run, preset, run_dataset
    r = filter(measures.v_x, "v_x", path="uc", stick=windows)   # ModelResults
    ds = run(measures.v_x, preset("v_x"))          # f, q, nme, s, dof, reinit
    nme = run_dataset(measures, {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"})

Measured here (``benchmarks/results/models.md``; synthetic stick-slip series of
:mod:`grandata.models.synthetic`, 5e5 samples, ground-truth stick windows):

* Speed (CPU time): the discount filter runs at ~7.4e6 samples/s (v_x model), the EKF
  at ~3.4e6 (the paper's form ~4.1e6): ~70x statsmodels' UC filter (1.1e5/s) and ~135x
  pybats (5.4e4/s) on the same model; the streaming filter at ~3.4e5 updates/s (one
  Python call each).
* W2B0: the exponential trend runs a well-posed EKF by default (``exponential="positive"``:
  a positive level anchored to the data, a bounded log-rate variance; see
  :mod:`grandata.models.kernel`). On the real W2B0 of the demo (5e4 outputs) and of the
  paper scene (1e5 outputs) it never re-initializes, a 1e-12 relative perturbation of the
  input moves its NME by < 2e-7 relative per sample and an 80-bit run of the same
  equations agrees to < 6e-8; the paper's form (``exponential="paper"``, kept for
  comparison) re-initializes 60 and 21 times per 1e5 outputs where round-off decides, and
  the same perturbation moves its NME by 5e4 times itself
  (``experiments/results/models_long.md``, with the other candidates: log-amplitude EKF
  and UKF, truncated-Gaussian update, the exact log-linear model).
* The paper's prior IG(2, 1e-3) vs ``prior="scale-free"``: under the paper's prior the
  stick-regime NME of v_x grows 2.8x when the data's unit shrinks 1000x; the scale-free
  prior gives the same NME in any unit (to 1e-9 for inputs x1e-9 and x1e9, tested),
  with the same diagnostics and slip contrast. The prior sets the NME's scale, hence the
  thresholds T_e, not the fit: the paper's prior stays the default.
"""
from __future__ import annotations

from .components import build_state_space
from .dataset import model_file, run_dataset, stick_mask_from_windows
from .diagnostics import diagnostics, ljung_box, plot_diagnostics, shapiro_wilk, stick_windows
from .discount import discount_filter, kalman_filter
from .dlm import resolve, run
from .frequency import DominantFrequency, dominant_frequency
from .selection import select_model
from .spec import PAPER_PRIOR, PRESETS, ModelSpec, ResolvedSpec, preset, scale_free_variance, stick_variance
from .streaming import StreamingFilter
from .results import ModelResults, filter
from .uc import fit_uc, run_uc

__all__ = [
    "filter",
    "ModelResults",
    "model_file",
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
    "stick_variance",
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
