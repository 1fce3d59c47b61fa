"""One entry point for both model paths: :func:`filter` returns a :class:`ModelResults`.

``filter(y, spec, path="dlm")`` runs the discount-factor DLM / EKF (:func:`grandata.models.run`),
``path="uc"`` statsmodels' UnobservedComponents (:func:`grandata.models.run_uc`); both give
the same variables, ``f`` (one-step forecast mean), ``q`` (its scale or variance) and ``nme``
(the normalized error, paper eq. 6), so code written for one path runs on the other. The
discount path adds ``s``, ``dof``, ``reinit`` and ``reinit_cause``. :func:`run` and :func:`run_uc` remain the
path-specific functions (their datasets keep their historical names, ``nme`` and
``nme_uc``); ``filter`` wraps them without changing a number.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from grandata import naming

from .diagnostics import diagnostics as _diagnostics_of
from .diagnostics import plot_diagnostics as _plot_diagnostics_of
from .dlm import run
from .spec import ModelSpec, ResolvedSpec
from .uc import run_uc

__all__ = ["ModelResults", "filter", "UC_ATTRS"]

#: fit attributes the statsmodels path writes on each of its variables
UC_ATTRS = ("uc_level", "uc_log", "uc_params", "uc_param_names", "uc_n_fit", "uc_fit_end",
            "uc_converged", "uc_burn_in")
_SPEC_ATTRS = ("trend", "harmonics", "omega", "delta", "prior", "transform", "c0", "omega_method",
               "omega_bound", "omega_at_bound", "omega_prominence", "omega_q", "omega_literal",
               "omega_literal_method", "exponential",
               "variance_discount", "turn_in_memory", "prior_method", "name")
_OUTPUTS = {"dlm": ("nme", "f", "q", "s", "reinit", "reinit_cause"), "uc": ("nme", "f", "q")}


def _stick_mask(stick: Any, n: int) -> np.ndarray | None:
    if stick is None:
        return None
    mask = getattr(stick, "mask", stick)  # grandata.regime.StickWindows or a boolean mask
    return np.asarray(mask.values if isinstance(mask, xr.DataArray) else mask)


@dataclass(frozen=True, eq=False)
class ModelResults:
    """The output of one model path on one measure (see :func:`filter`).

    Attributes
    ----------
    path
        ``"dlm"`` or ``"uc"``.
    measure
        Name of the measure (for variable names and attributes).
    dataset
        Variables ``f``, ``q``, ``nme`` (and ``s``, ``dof``, ``reinit``, ``state_mean``,
        ``state_cov`` on the discount path) along the input's dimension; the resolved spec
        and the fit in its attributes.
    """

    path: naming.Path
    measure: str
    dataset: xr.Dataset

    @classmethod
    def from_path(cls, path: str, measure: str, ds: xr.Dataset) -> ModelResults:
        """Wrap the dataset of :func:`run` (``path="dlm"``) or :func:`run_uc` (``"uc"``)."""
        if path == "uc":
            ds = ds.rename({"nme_uc": "nme", "f_uc": "f", "q_uc": "q"})
        return cls(path, measure, ds)  # type: ignore[arg-type]

    @property
    def nme(self) -> xr.DataArray:
        """Normalized model error (paper eq. 6)."""
        return self.dataset["nme"]

    @property
    def f(self) -> xr.DataArray:
        """One-step forecast mean."""
        return self.dataset["f"]

    @property
    def q(self) -> xr.DataArray:
        """One-step forecast scale (DLM: Student-t scale; UC: Gaussian variance)."""
        return self.dataset["q"]

    @property
    def attrs(self) -> dict[str, Any]:
        """The resolved spec (omega, prior, ...) and, on the UC path, the fit."""
        return dict(self.dataset.attrs)

    def to_dataset(self) -> xr.Dataset:
        """The results as a Dataset with the same variable names on both paths."""
        return self.dataset.copy()

    def variables(self) -> dict[str, xr.DataArray]:
        """The variables this path adds to NME.nc, named by :mod:`grandata.naming`
        (``nme_v_x``, ``f_uc_v_x`` ...), each with the spec (and fit) in its attributes."""
        sa = self.dataset.attrs
        out: dict[str, xr.DataArray] = {}
        for q in _OUTPUTS[self.path]:
            da = self.dataset[q]
            attrs = dict(da.attrs)
            for k in _SPEC_ATTRS:
                if k in sa:
                    attrs[f"model_{k}" if k == "name" else k] = sa[k]
            attrs["path"] = self.path
            if "method" in sa:
                attrs.setdefault("method", sa["method"])
            if self.path == "uc":
                attrs.update({k: sa[k] for k in UC_ATTRS})
            if q == "reinit":
                attrs["n_reinit"] = int(sa["n_reinit"])
                attrs["reinit_summary"] = sa.get("reinit_summary", "")
            out[naming.output_variable(q, self.measure, self.path)] = xr.DataArray(
                da.values, dims=da.dims, attrs=attrs)
        return out

    def diagnostics(self, stick: Any = None, **kwargs: Any) -> dict[str, float]:
        """Ljung-Box and Shapiro-Wilk of the NME over stick windows
        (:func:`grandata.models.diagnostics`; ``stick``: a mask or
        :class:`grandata.regime.StickWindows`)."""
        return _diagnostics_of(self.nme.values, _stick_mask(stick, self.nme.size), **kwargs)

    def plot_diagnostics(self, stick: Any = None, **kwargs: Any):
        """Q-Q plot and ACF of the stick-window NME (:func:`grandata.models.plot_diagnostics`)."""
        kwargs.setdefault("title", naming.nme_variable(self.measure, self.path))
        return _plot_diagnostics_of(self.nme.values, _stick_mask(stick, self.nme.size), **kwargs)


def filter(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any] = "v_x",
           path: str = "dlm", *, stick: Any = None, name: str | None = None,
           **uc_options: Any) -> ModelResults:  # noqa: A001 - the model's filter, by design
    """Filter one measure with one model path; the same results object on both paths.

    Parameters
    ----------
    y : array_like or xarray.DataArray, shape (N,)
        The measure (NaN = missing sample).
    spec : ModelSpec, ResolvedSpec, preset name or mapping
        The model structure (the same spec drives both paths).
    path : {"dlm", "uc"}
        Discount-factor DLM / EKF, or statsmodels' UnobservedComponents.
    stick : StickWindows or boolean mask, optional
        UC path: the stick samples its variances are fitted on (see :func:`run_uc`).
    name : str, optional
        Name of the measure (default: the DataArray's name).
    **uc_options
        UC path only: ``max_fit_samples``, ``fit``, ``params`` of :func:`run_uc`.

    Returns
    -------
    ModelResults
    """
    if path not in naming.PATHS:
        raise ValueError(f"path: expected one of {list(naming.PATHS)}, got {path!r}")
    measure = name or (str(y.name) if isinstance(y, xr.DataArray) and y.name is not None else "y")
    if path == "dlm":
        if uc_options:
            raise TypeError(f"filter(path='dlm'): unexpected options {sorted(uc_options)} (UC path only)")
        return ModelResults.from_path("dlm", measure, run(y, spec, name=name))
    n = y.size if hasattr(y, "size") else len(y)
    ds = run_uc(y, spec, _stick_mask(stick, n), name=name, **uc_options)
    return ModelResults.from_path("uc", measure, ds)
