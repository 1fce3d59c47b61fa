""":class:`ModelResults`: what every model path's fit returns (the one return type of a fit).

A path (:mod:`grandata.models.paths`: ``"dlm"``, ``"uc"`` or one registered since) gives
the same variables, ``f`` (one-step forecast mean), ``q`` (its scale or variance) and ``nme``
(the normalized error, paper eq. 6), so code written for one path runs on the other. The
discount path adds ``s``, ``dof``, ``reinit`` and ``reinit_cause``. As statsmodels' results
classes, a results object has a :meth:`~ModelResults.summary` and a streaming
:meth:`~ModelResults.append` (new samples, no refit).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from grandata import naming

from .diagnostics import diagnostics as _diagnostics_of
from .diagnostics import plot_diagnostics as _plot_diagnostics_of

__all__ = ["ModelResults", "UC_ATTRS", "stick_mask"]

#: fit attributes the statsmodels path writes on each of its variables
UC_ATTRS = ("uc_level", "uc_log", "uc_params", "uc_param_names", "uc_n_fit", "uc_fit_end",
            "uc_converged", "uc_burn_in")
_SPEC_ATTRS = ("trend", "harmonics", "omega", "delta", "prior", "transform", "c0", "omega_method",
               "omega_bound", "omega_at_bound", "omega_prominence", "omega_q", "omega_literal",
               "omega_literal_method", "exponential",
               "variance_discount", "turn_in_memory", "prior_method", "name")
_SUMMARY_ATTRS = ("method", "trend", "harmonics", "omega", "delta", "prior_method", "n_reinit",
                  "uc_level", "uc_params", "uc_param_names", "uc_n_fit", "uc_converged")


def stick_mask(stick: Any) -> np.ndarray | None:
    """A boolean stick mask from a :class:`grandata.regime.StickWindows`, a DataArray or an array."""
    if stick is None:
        return None
    mask = getattr(stick, "mask", stick)  # grandata.regime.StickWindows or a boolean mask
    return np.asarray(mask.values if isinstance(mask, xr.DataArray) else mask)


@dataclass(frozen=True, eq=False)
class ModelResults:
    """The output of one model path on one measure (built by the path's ``fit``).

    Attributes
    ----------
    path
        The path's name (``"dlm"``, ``"uc"``, ...; :func:`grandata.models.model_paths`).
    measure
        Name of the measure (for variable names and attributes).
    dataset
        Variables ``f``, ``q``, ``nme`` (and ``s``, ``dof``, ``reinit``, ``state_mean``,
        ``state_cov`` on the discount path) along the input's dimension; the resolved spec
        and the fit in its attributes.
    outputs
        The variables the path adds to NME.nc (named by :mod:`grandata.naming`).
    fit_attrs
        Attributes of the fit copied onto each of them (the UC path's ``uc_*``).
    label
        The path's label for reports.
    """

    path: str
    measure: str
    dataset: xr.Dataset
    outputs: tuple[str, ...] = ("nme", "f", "q")
    fit_attrs: tuple[str, ...] = ()
    label: str = ""
    continuation: Callable[[ModelResults, Any], ModelResults] | None = field(default=None, repr=False)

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
        """The results as a Dataset with the same variable names on every path."""
        return self.dataset.copy()

    def append(self, new_y: Any) -> ModelResults:
        """The results over the series followed by ``new_y``, with no refit (streaming).

        The path continues where its fit left off, with the same resolved spec and fitted
        parameters, as statsmodels' ``results.append(endog, refit=False)``: on the
        discount path the filter goes on from its last state, so the result equals one
        run over the concatenated series with this resolved spec (``self.dataset.attrs``)
        bit for bit; on the UC path the fixed-parameter filter runs over the concatenated
        series. ``new_y`` is of the kind of the original series (a DataArray along the
        same dimension when the original had coordinates). A path without a continuation
        raises NotImplementedError naming it.
        """
        if self.continuation is None:
            raise NotImplementedError(f"ModelResults.append: the {self.path!r} model path has no streaming "
                                      "continuation (its fit gave none); refit on the whole series")
        return self.continuation(self, new_y)

    def summary(self) -> str:
        """A short text table of the fit and of its NME (as statsmodels' ``summary()``)."""
        e = np.asarray(self.nme.values, dtype=float)
        ok = e[np.isfinite(e)]
        rows = [("path", f"{self.path} ({self.label})" if self.label else self.path),
                ("measure", self.measure), ("samples", str(e.size)), ("finite NME", str(ok.size))]
        for k in _SUMMARY_ATTRS:
            if k in self.dataset.attrs:
                v = self.dataset.attrs[k]
                rows.append((k, np.array2string(np.asarray(v), precision=4) if np.ndim(v) else
                             (f"{v:.6g}" if isinstance(v, float) else str(v))))
        if ok.size:
            rows += [("NME mean", f"{ok.mean():.4g}"), ("NME std", f"{ok.std():.4g}"),
                     ("NME median |e|", f"{np.median(np.abs(ok)):.4g}"),
                     ("NME max |e|", f"{np.abs(ok).max():.4g}")]
        width = max(len(k) for k, _ in rows)
        title = f"Model results: {naming.nme_variable(self.measure, self.path)}"
        rule = "=" * max(len(title), 60)
        return "\n".join([title, rule, *(f"{k:<{width}}  {v}" for k, v in rows), rule])

    def variables(self) -> dict[str, xr.DataArray]:
        """The variables this path adds to NME.nc, named by :mod:`grandata.naming`
        (``nme_v_x``, ``f_uc_v_x`` ...), each with the spec (and fit) in its attributes."""
        sa = self.dataset.attrs
        out: dict[str, xr.DataArray] = {}
        for q in self.outputs:
            da = self.dataset[q]
            attrs = dict(da.attrs)
            for k in _SPEC_ATTRS:
                if k in sa:
                    attrs[f"model_{k}" if k == "name" else k] = sa[k]
            attrs["path"] = self.path
            if "method" in sa:
                attrs.setdefault("method", sa["method"])
            attrs.update({k: sa[k] for k in self.fit_attrs})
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
        return _diagnostics_of(self.nme.values, stick_mask(stick), **kwargs)

    def plot_diagnostics(self, stick: Any = None, **kwargs: Any):
        """Q-Q plot and ACF of the stick-window NME (:func:`grandata.models.plot_diagnostics`)."""
        kwargs.setdefault("title", naming.nme_variable(self.measure, self.path))
        return _plot_diagnostics_of(self.nme.values, stick_mask(stick), **kwargs)
