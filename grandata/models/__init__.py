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

The paths are objects (:class:`ModelPath`, :mod:`grandata.models.paths`): one registry
(:func:`model_paths`, :func:`get_path`, :func:`register_path` for a new one, see
``docs/howto/add-a-model-path.md``) that every stage runs by name. One entry point serves
them all: :func:`filter` ``(y, spec, path="dlm"|"uc"|...)`` returns a :class:`ModelResults`
(the one return type of a fit) with the same variables (``f``, ``q``, ``nme``) on every path,
``.summary()``, a streaming ``.append(new_y)``, ``.to_dataset()``, ``.diagnostics(stick)``
and ``.plot_diagnostics()``; :func:`run` and :func:`run_uc` are the two paths themselves.
The filter's numerical guards are a :class:`NumericalOptions` (``ModelSpec.numerics``),
apart from the paper's model.

Quick start::

    from grandata.models import filter, run, preset, run_dataset
    r = filter(measures.v_x, "v_x", path="uc", stick=windows)   # ModelResults
    ds = run(measures.v_x, preset("v_x"))          # f, q, nme, s, dof, reinit
    nme = run_dataset(measures, {"v_x": "v_x", "f_plr": "f_plr", "w2b0": "w2b0"})  # DataTree
    nme["uc/w2b0"]["nme"]                          # one output, selected by (path, measure)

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

import sys
import types
from typing import Any

from grandata.lazy import attach

#: public name -> the module that defines it (loaded on first use, PEP 562 / SPEC 1:
#: importing the package, or one light module of it, loads none of the others)
_WHERE: dict[str, str] = {
    "build_state_space": ".components",
    "model_file": ".dataset",
    "run_dataset": ".dataset",
    "stick_mask_from_windows": ".dataset",
    "diagnostics": ".diagnostics",
    "ljung_box": ".diagnostics",
    "plot_diagnostics": ".diagnostics",
    "shapiro_wilk": ".diagnostics",
    "stick_windows": ".diagnostics",
    "discount_filter": ".discount",
    "kalman_filter": ".discount",
    "resolve": ".dlm",
    "run": ".dlm",
    "DominantFrequency": ".frequency",
    "dominant_frequency": ".frequency",
    "select_model": ".selection",
    "PAPER_PRIOR": ".spec",
    "PRESETS": ".spec",
    "ModelSpec": ".spec",
    "ResolvedSpec": ".spec",
    "preset": ".spec",
    "scale_free_variance": ".spec",
    "stick_variance": ".spec",
    "StreamingFilter": ".streaming",
    "ModelResults": ".results",
    "filter": ".paths",
    "ModelPath": ".paths",
    "register_path": ".paths",
    "unregister_path": ".paths",
    "get_path": ".paths",
    "model_paths": ".paths",
    "NumericalOptions": ".numerics",
    "fit_uc": ".uc",
    "run_uc": ".uc",
}

__all__ = [
    "filter",
    "ModelResults",
    "ModelPath",
    "register_path",
    "unregister_path",
    "get_path",
    "model_paths",
    "NumericalOptions",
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


__getattr__, __dir__ = attach(__name__, _WHERE)


class _Package(types.ModuleType):
    """``grandata.models.diagnostics`` is the function (as :data:`__all__` says), also once
    the submodule of that name is imported: the import system sets the package attribute of
    a submodule after loading it, which would shadow the function."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name == "diagnostics" and isinstance(value, types.ModuleType):
            value = value.diagnostics
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
