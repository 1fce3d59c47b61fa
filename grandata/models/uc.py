"""The second, independent path: statsmodels' ``UnobservedComponents`` (structural model).

Same structure as the discount DLM: an irregular term plus

* ``trend="level"`` -> ``level="llevel"`` (local level: random-walk level);
* ``trend="linear"`` -> ``level="lltrend"`` (local linear trend: random-walk level
  and slope);
* ``trend="exponential"`` -> the log-linear counterpart: ``log(y)`` with ``"lltrend"``
  (a linear-Gaussian UC model cannot hold ``level * exp(mu)``; ``f_uc``/``q_uc`` are
  then in log units; this is said in the attrs);

plus ``freq_seasonal=[{"period": 2 pi / omega, "harmonics": h}]`` (stochastic, one
variance for all its harmonics), with omega resolved exactly as for the DLM path.

Fit: the variances are maximum-likelihood estimates on the *stick* samples only: the
series is set to NaN outside the stick mask (statsmodels' likelihood skips missing
samples and carries the state through them) and cut after ``max_fit_samples`` stick
samples, to bound the cost (each likelihood evaluation is a full Kalman filter).
The series is centred and scaled first (by its first finite value and the robust noise
scale of :func:`grandata.models.scale_free_variance`) so that the optimizer and the
approximate diffuse prior see O(1) numbers; f and q are mapped back.

Default when ``stick`` is None: the first ``max_fit_samples`` samples are all treated
as stick. That includes any slip among them and inflates the fitted variances, so pass
real stick windows (e.g. :class:`grandata.regime.StickWindows` of the offline slips of v_x,
which is what :func:`grandata.models.run_dataset` and the CLI do).

Constant variances are the real difference from the discount path: the discount adapts
W_t to each stick, the UC model keeps the variances of its fit window. On the synthetic
v_x of :mod:`grandata.models.synthetic` (oscillation amplitude reset by every slip) the
UC NME has unit variance in the fit window and ~3 in later sticks.

Filter: the whole series with the fitted parameters fixed; ``nme_uc`` is statsmodels'
``standardized_forecasts_error`` (unit variance by construction, so its threshold T_e^c
is not the DLM's). The first ``k_states`` samples are NaN (statsmodels' approximate
diffuse burn-in, the same samples its own diagnostics skip).
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from grandata import units

from grandata.regime.tables import as_series

from .dlm import as_spec, check_samples, model_input, resolve_input
from .spec import ModelSpec, ResolvedSpec, scale_free_variance

__all__ = ["UCFit", "uc_model", "fit_uc", "run_uc", "run_uc_fitted", "DEFAULT_MAX_FIT_SAMPLES"]

#: stick samples the MLE fit uses by default (each likelihood evaluation is a full filter)
DEFAULT_MAX_FIT_SAMPLES: int = 5000


@dataclass(frozen=True)
class UCFit:
    """Fitted parameters of a UC model and how to rebuild it.

    Attributes
    ----------
    params : ndarray
        statsmodels parameters (variances, in the scaled units of the fit).
    param_names : tuple of str
    kwargs : dict
        ``UnobservedComponents`` keyword arguments.
    loc, scale : float
        The fit saw ``(x - loc) / scale`` (x = y or log y).
    log : bool
        True if the model is on log(y).
    resolved : ResolvedSpec
        The spec with omega resolved.
    n_fit : int
        Number of stick samples in the fit; ``fit_end``: the fit used samples [0, fit_end).
    converged : bool
    llf : float
        Log-likelihood at the optimum.
    """

    params: np.ndarray
    param_names: tuple[str, ...]
    kwargs: dict
    loc: float
    scale: float
    log: bool
    resolved: ResolvedSpec
    n_fit: int
    fit_end: int
    converged: bool
    llf: float


def _uc_kwargs(rs: ResolvedSpec) -> tuple[dict, bool]:
    spec = rs.spec
    log = spec.transform == "log" or spec.trend == "exponential"
    level = "llevel" if spec.trend == "level" else "lltrend"
    kw: dict[str, Any] = {"level": level}
    if spec.harmonics > 0:
        from .components import check_state_size

        check_state_size(spec.name, spec.harmonics, 2 * spec.harmonics + 2)
        period = 2 * math.pi / rs.omega
        if period < 2:
            raise ValueError(f"UC path: omega = {rs.omega:.4g} rad/sample gives a period {period:.4g} < 2 samples")
        kw["freq_seasonal"] = [{"period": period, "harmonics": spec.harmonics}]
    return kw, log


def uc_model(x: np.ndarray, kwargs: Mapping[str, Any]):
    """``statsmodels.tsa.statespace.structural.UnobservedComponents(x, **kwargs)``."""
    from statsmodels.tsa.statespace.structural import UnobservedComponents

    return UnobservedComponents(np.asarray(x, dtype=float), **dict(kwargs))


def _transformed(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any]):
    s = as_spec(spec)
    arr = as_series(y, "y", allow_nan=True, allow_empty=True)[0]
    da = y if isinstance(y, xr.DataArray) else None
    base = s.spec if isinstance(s, ResolvedSpec) else s
    x_dlm, n_nonpos = model_input(arr, base)
    check_samples(x_dlm, str(da.name) if da is not None and da.name is not None else "y", n_nonpos)
    # omega as on the DLM path (resolved on the DLM's input: raw y for the exponential trend)
    rs = s if isinstance(s, ResolvedSpec) else resolve_input(x_dlm, base)
    if base.trend == "exponential":
        x = model_input(arr, base.replace(transform="log", trend="linear"))[0]
    else:
        x = x_dlm
    return arr, da, x, rs


def _check_stick(stick: Any, n: int) -> np.ndarray:
    m = np.asarray(stick.values if isinstance(stick, xr.DataArray) else stick)
    if m.dtype != bool:
        raise TypeError(f"stick must be a boolean mask (True = stick sample), got dtype {m.dtype}")
    if m.shape != (n,):
        raise ValueError(f"stick must have the series' shape ({n},), got {m.shape}")
    return m


def fit_uc(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any], stick: Any | None = None, *,
           max_fit_samples: int = DEFAULT_MAX_FIT_SAMPLES, maxiter: int = 200) -> UCFit:
    """Fit the UC variances by maximum likelihood on stick samples.

    Parameters
    ----------
    y : array_like or DataArray
        The measure.
    spec : ModelSpec, ResolvedSpec, str or mapping
        Model structure (see the module docstring for the mapping to UC).
    stick : boolean array_like, optional
        True on stick samples. Default: the first ``max_fit_samples`` samples.
    max_fit_samples : int
        Number of stick samples used (from the start of the series).
    maxiter : int
        Optimizer iterations (L-BFGS).
    """
    arr, da, x, rs = _transformed(y, spec)
    n = x.size
    if stick is None:
        mask = np.zeros(n, dtype=bool)
        mask[:max_fit_samples] = True
    else:
        mask = _check_stick(stick, n)
    usable = mask & np.isfinite(x)
    if np.count_nonzero(usable) < 20:
        raise ValueError(f"fit_uc: only {np.count_nonzero(usable)} finite stick samples; at least 20 are needed")
    cum = np.cumsum(usable)
    fit_end = int(np.searchsorted(cum, max_fit_samples) + 1) if cum[-1] > max_fit_samples else n
    fit_end = min(fit_end, n)
    first = x[np.isfinite(x)][0]
    scale = math.sqrt(scale_free_variance(x, fraction=rs.spec.calibration))
    z = (x[:fit_end] - first) / scale
    z[~usable[:fit_end]] = np.nan
    kw, log = _uc_kwargs(rs)
    mod = uc_model(z, kw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # convergence chatter; `converged` reports it
        res = mod.fit(disp=False, method="lbfgs", maxiter=maxiter)
    conv = bool(res.mle_retvals.get("converged", True)) if res.mle_retvals else True
    return UCFit(params=np.asarray(res.params, dtype=float), param_names=tuple(mod.param_names), kwargs=kw,
                 loc=float(first), scale=float(scale), log=log, resolved=rs,
                 n_fit=int(np.count_nonzero(usable[:fit_end])), fit_end=fit_end, converged=conv,
                 llf=float(res.llf))


def run_uc(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any] = "v_x", stick: Any | None = None, *,
           fit: UCFit | None = None, params: Any | None = None, max_fit_samples: int = DEFAULT_MAX_FIT_SAMPLES,
           name: str | None = None) -> xr.Dataset:
    """NME of a measure by statsmodels' UnobservedComponents (fit on stick, filter all).

    Parameters
    ----------
    y : array_like or DataArray
        The measure (NaN = missing).
    spec : ModelSpec, ResolvedSpec, str or mapping
        Model structure.
    stick : boolean array_like, optional
        Stick samples for the fit (see the module docstring for the default).
    fit : UCFit, optional
        Reuse a previous fit (skips the MLE).
    params : array_like, optional
        Fixed parameters in statsmodels' order and in the fit's scaled units (skips the
        MLE; ``spec`` must be given).
    max_fit_samples : int
        See :func:`fit_uc`.
    name : str, optional
        Name of the measure for attributes.

    Returns
    -------
    xarray.Dataset
        ``f_uc``, ``q_uc``, ``nme_uc`` along the input's dimension, fitted parameters
        and the spec in the attrs.
    """
    return run_uc_fitted(y, spec, stick, fit=fit, params=params, max_fit_samples=max_fit_samples,
                         name=name)[0]


def run_uc_fitted(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any] = "v_x",
                  stick: Any | None = None, *, fit: UCFit | None = None, params: Any | None = None,
                  max_fit_samples: int = DEFAULT_MAX_FIT_SAMPLES,
                  name: str | None = None) -> tuple[xr.Dataset, UCFit]:
    """:func:`run_uc` and the :class:`UCFit` it filtered with (for ``ModelResults.append``)."""
    arr, da, x, rs = _transformed(y, spec if fit is None else fit.resolved)
    if fit is None:
        if params is not None:
            kw, log = _uc_kwargs(rs)
            first = x[np.isfinite(x)][0]
            scale = math.sqrt(scale_free_variance(x, fraction=rs.spec.calibration))
            names = tuple(uc_model(np.zeros(8), kw).param_names)
            p = np.asarray(params, dtype=float)
            if p.shape != (len(names),):
                raise ValueError(f"params must have {len(names)} entries {names}, got shape {p.shape}")
            fit = UCFit(params=p, param_names=names, kwargs=kw, loc=float(first), scale=float(scale), log=log,
                        resolved=rs, n_fit=0, fit_end=0, converged=True, llf=float("nan"))
        else:
            fit = fit_uc(arr if da is None else da, rs, stick, max_fit_samples=max_fit_samples)
    z = (x - fit.loc) / fit.scale
    from statsmodels.tsa.statespace.kalman_filter import (
        MEMORY_NO_FILTERED,
        MEMORY_NO_GAIN,
        MEMORY_NO_LIKELIHOOD,
        MEMORY_NO_PREDICTED,
        MEMORY_NO_SMOOTHING,
    )

    mod = uc_model(z, fit.kwargs)
    mod.ssm.conserve_memory = (MEMORY_NO_FILTERED | MEMORY_NO_PREDICTED | MEMORY_NO_GAIN | MEMORY_NO_LIKELIHOOD
                               | MEMORY_NO_SMOOTHING)
    res = mod.filter(fit.params)
    fz = np.asarray(res.forecasts[0], dtype=float)
    qz = np.asarray(res.forecasts_error_cov[0, 0], dtype=float)
    ez = np.asarray(res.standardized_forecasts_error[0], dtype=float)
    burn = int(mod.k_states)
    ez = ez.copy()
    ez[:burn] = np.nan
    ez[~np.isfinite(x)] = np.nan
    f = fit.loc + fit.scale * fz
    q = fit.scale ** 2 * qz
    return _to_dataset(f, q, ez, fit, da, name=name, burn=burn), fit


def _to_dataset(f, q, e, fit: UCFit, da, *, name, burn) -> xr.Dataset:
    rs = fit.resolved
    dim = da.dims[0] if da is not None else "time"
    measure = name or (str(da.name) if da is not None and da.name is not None else "y")
    u = units.unit_of(da) if da is not None else "1"
    yu = "1" if fit.log else u
    yname = f"log({measure})" if fit.log else measure
    u2 = units.power_any(yu, 2)
    cf, cf2 = units.attrs_for(yu), units.attrs_for(u2)
    method = (f"statsmodels UnobservedComponents({fit.kwargs}) on {yname}, variances by MLE on "
              f"{fit.n_fit} stick samples, then filtered over the whole series with fixed parameters")
    coords = {}
    if da is not None:
        coords = {k: c for k, c in da.coords.items() if dim in c.dims}
    ds = xr.Dataset(
        {
            "f_uc": ((dim,), f, {**cf, "long_name": f"UC one-step forecast mean of {yname}",
                                 "description": "statsmodels forecasts"}),
            "q_uc": ((dim,), q, {**cf2, "long_name": f"UC one-step forecast variance of {yname}",
                                 "description": "statsmodels forecasts_error_cov"}),
            "nme_uc": ((dim,), e, {"units": "1", "long_name": f"UC standardized forecast error of {yname}",
                                   "description": f"statsmodels standardized_forecasts_error; NaN for the first {burn} "
                                                  "samples (approximate diffuse burn-in) and at missing samples"}),
        },
        coords=coords,
    )
    attrs = rs.to_attrs()
    attrs.update({"path": "uc", "measure": measure, "method": method,
                  "uc_level": fit.kwargs["level"], "uc_log": int(fit.log),
                  "uc_params": np.asarray(fit.params), "uc_param_names": ", ".join(fit.param_names),
                  "uc_scale": fit.scale, "uc_loc": fit.loc, "uc_n_fit": fit.n_fit, "uc_fit_end": fit.fit_end, "uc_converged": int(fit.converged),
                  "uc_burn_in": burn})
    ds.attrs = attrs
    return ds
