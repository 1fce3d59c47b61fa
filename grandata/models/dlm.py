"""``grandata.models.run``: one measure through the discount-factor DLM (or its EKF).

The NME of the paper (eq. 6) is ``e_t = (y_t - f_t) / sqrt(Q_t)`` with ``f_t`` and ``Q_t``
the mean and scale of the one-step Student-t forecast; see :mod:`grandata.models.discount`
for the recursion and its numerical safeguards.

Edge cases (all tested):

* the first finite sample sets the prior mean of the level and gets no forecast
  (``f``, ``q``, ``nme`` NaN there) unless ``ModelSpec.level0`` is given;
* NaN samples are missing: no update, NaN NME, the forecast is still reported;
  ``inf`` is an error;
* a series of one value: everything NaN but ``s`` (the prior variance estimate);
* a constant series: ``nme == 0`` exactly after the first sample (omega falls back to
  pi/2 with a warning if it was "auto": the harmonic states stay exactly 0);
* the EKF driven to divergence re-initializes (``reinit == 1``) and goes on.
"""
from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from grandata import units
from grandata.regime.tables import as_series

from .components import StateSpace, build_state_space
from .discount import REINIT_CAUSES, FilterOutput, FilterState, discount_filter, run_state
from .spec import ModelSpec, ResolvedSpec, preset, scale_free_variance

__all__ = ["run", "run_continuable", "Continuation", "reinit_summary", "resolve", "resolve_input", "as_spec", "as_series", "model_input", "filter_options",
           "stick_error_variance"]


def as_spec(spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any]) -> ModelSpec | ResolvedSpec:
    """Accept a ModelSpec, a ResolvedSpec, a preset name or a mapping of ModelSpec keys."""
    if isinstance(spec, (ModelSpec, ResolvedSpec)):
        return spec
    if isinstance(spec, str):
        return preset(spec)
    if isinstance(spec, Mapping):
        return ModelSpec.from_mapping(spec)
    raise TypeError(f"spec must be a ModelSpec, a preset name or a mapping, got {type(spec).__name__}")


def check_samples(x: np.ndarray, name: str, n_nonpos: int = 0, *, strict: bool = True,
                  stacklevel: int = 3) -> bool:
    """Whether the series the filter sees has at least 2 finite samples; say it if not.

    A forecast needs a sample to start from and one to compare with: an empty, all-NaN or
    length-1 series gives no NME at all (only NaN). ``strict`` raises ``ValueError`` then
    (the statsmodels path, and :func:`~grandata.models.run_dataset`, which models the
    measures of a file); otherwise a ``UserWarning`` says so and the caller goes on
    (:func:`run` returns its all-NaN result, as for any missing sample).
    """
    n_ok = int(np.count_nonzero(np.isfinite(x)))
    if n_ok >= 2:
        return True
    extra = f", {n_nonpos} not positive (log transform)" if n_nonpos else ""
    msg = (f"{name}: {n_ok} finite sample(s) of {x.size}{extra}; the model needs at least 2 "
           f"(NaN marks a missing sample), so it gives no NME")
    if strict:
        raise ValueError(msg)
    import warnings

    warnings.warn(msg, UserWarning, stacklevel=stacklevel)
    return False


def model_input(y: np.ndarray, spec: ModelSpec) -> tuple[np.ndarray, int]:
    """The series the filter sees: ``log(y)`` for ``transform="log"`` (y <= 0 -> NaN).

    Returns the array and the number of non-positive samples made missing.
    """
    if spec.transform == "log":
        out = np.full_like(y, np.nan)
        pos = y > 0
        out[pos] = np.log(y[pos])
        return out, int(np.count_nonzero(np.isfinite(y) & ~pos))
    return y, 0


def stick_error_variance(y: np.ndarray, spec: ModelSpec, burn_in: int = 100) -> float:
    """The stick regime's scale of a model's one-step errors: the ``prior="stick"`` value v.

    Runs the model (``spec`` with a numeric omega; any prior: the scaled recursion does
    not depend on it) over the calibration window and returns ``median(u_t) / 0.45494``
    over its samples after ``burn_in``, with ``u_t = (y_t - f_t)^2 / Qs_t`` the scaled
    squared one-step errors: the mean of u for the Gaussian errors of the stick regime
    (0.45494 is the median of chi^2 with one degree of freedom), which slips (a minority
    of the window) do not move. Scales as ``c^2`` under ``y -> c y``. Falls back to
    :func:`scale_free_variance` when fewer than 10 errors exist.
    """
    y = np.asarray(y, dtype=float)
    n = y.size
    L = max(int(math.ceil(spec.calibration * n)), min(n, 64))
    # a data-scaled pilot prior, so that the log-rate's prior variance scales like the final run's
    s2 = scale_free_variance(y, fraction=spec.calibration)
    rs = ResolvedSpec(spec=spec.replace(prior="scale-free"), omega=float(spec.omega), alpha0=2.0, beta0=2.0 * s2)
    ss = build_state_space(rs)
    out = discount_filter(y[:L], ss, delta=spec.delta, alpha0=rs.alpha0, beta0=rs.beta0, cov_cap=spec.cov_cap,
                          ekf_floor=spec.ekf_floor, started=spec.level0 is not None, exponential=spec.exponential,
                          mu_var_max=spec.mu_var_max, level_floor=spec.level_floor,
                          variance_discount=1.0, level_anchor=spec.level_anchor)
    s_prev = np.r_[s2, out.s[:-1]]
    u = (y[:L] - out.f) ** 2 * s_prev / out.q
    u = u[burn_in:]
    u = u[np.isfinite(u)]
    if u.size < 10 or not np.median(u) > 0:
        return s2
    return float(np.median(u) / 0.454936423119572)


def resolve_input(x: np.ndarray, spec: ModelSpec, stick: np.ndarray | None = None) -> ResolvedSpec:
    """Resolve a spec on the series as the filter sees it (``x``, after the transform).

    :meth:`ModelSpec.resolve`, with the pilot run that ``prior="stick"`` needs; ``stick``
    the run's stick windows (``omega="stick-line"``).
    """
    if spec.prior == "stick":
        pilot = spec.replace(prior="scale-free").resolve(x, stick=stick)
        return spec.resolve(x, stick_scale=stick_error_variance(x, spec.replace(omega=pilot.omega)),
                            stick=stick)
    return spec.resolve(x, stick=stick)


def resolve(y: Any, spec: ModelSpec | str | Mapping[str, Any],
            stick: np.ndarray | None = None) -> ResolvedSpec:
    """Resolve ``omega="auto"`` / ``"stick-line"`` and a scale-free prior on a series (after
    its transform); ``stick``: the run's half-open stick windows, ``(k, 2)``, which
    ``omega="stick-line"`` needs for any measure but v_x.

    The result can start a :class:`~grandata.models.StreamingFilter` that reproduces
    :func:`run` on the same series.
    """
    s = as_spec(spec)
    if isinstance(s, ResolvedSpec):
        return s
    arr = as_series(y, "y", allow_nan=True, allow_empty=True)[0]
    x, _ = model_input(arr, s)
    return resolve_input(x, s, stick)


def filter_options(rs: ResolvedSpec) -> dict[str, Any]:
    """Keyword arguments of the kernel (:func:`grandata.models.discount.new_state`) for a resolved spec."""
    spec = rs.spec
    return dict(delta=spec.delta, alpha0=rs.alpha0, beta0=rs.beta0, cov_cap=spec.cov_cap, ekf_floor=spec.ekf_floor,
                exponential=spec.exponential, mu_var_max=spec.mu_var_max, level_floor=spec.level_floor,
                variance_discount=spec.variance_discount, level_anchor=spec.level_anchor)


def _filter(x: np.ndarray, rs: ResolvedSpec) -> tuple[FilterOutput, StateSpace]:
    ss = build_state_space(rs)
    out = discount_filter(x, ss, started=rs.spec.level0 is not None, **filter_options(rs))
    return out, ss


def run(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any] = "v_x", *,
        name: str | None = None) -> xr.Dataset:
    """Filter one measure with the discount-factor DLM (EKF for the exponential trend).

    Parameters
    ----------
    y : array_like or xarray.DataArray, shape (N,)
        The measure; NaN = missing sample. A DataArray keeps its dimension, coordinates
        and ``units``. Fewer than 2 finite samples (an empty, all-NaN or length-1 series)
        give an all-NaN result with a ``UserWarning`` saying so (:func:`check_samples`).
    spec : ModelSpec, ResolvedSpec, str or mapping
        The model (a preset name such as ``"v_x"``, ``"f_plr"``, ``"w2b0"``,
        ``"w2b0_loglinear"``, or a mapping of ModelSpec keys).
    name : str, optional
        Name of the measure, for attributes (default: the DataArray's name).

    Returns
    -------
    xarray.Dataset
        ``f`` (one-step forecast mean), ``q`` (forecast scale ``Q_t``), ``nme``
        (eq. 6), ``s`` (posterior estimate ``S_t`` of the observation variance),
        ``dof`` (degrees of freedom of the Student-t forecast), ``reinit`` (int8, 1
        where the filter was re-initialized before forecasting that sample), all along
        the input's dimension, plus ``state_mean`` / ``state_cov`` (posterior of theta
        after the last sample). The resolved spec (trend, harmonics, omega, delta,
        prior, ...) is in the attrs.

    Examples
    --------
    >>> import numpy as np
    >>> from grandata.models import run, preset
    >>> t = np.arange(5000)
    >>> y = 1e-3 + 2e-4 * np.sin(0.25 * t) + 3e-5 * np.random.default_rng(0).standard_normal(5000)
    >>> ds = run(y, preset("v_x"))
    >>> round(ds.attrs["omega"], 2)
    0.25
    """
    return _run(y, spec, name)[0]


def run_continuable(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any] = "v_x", *,
                    name: str | None = None) -> tuple[xr.Dataset, Continuation]:
    """:func:`run` and the :class:`Continuation` of its end (for ``ModelResults.append``)."""
    return _run(y, spec, name)


def _run(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any],
         name: str | None) -> tuple[xr.Dataset, Continuation]:
    # the checks' warnings point at the caller of run / run_continuable (4 frames up)
    s = as_spec(spec)
    arr = as_series(y, "y", allow_nan=True, allow_empty=True)[0]
    da = y if isinstance(y, xr.DataArray) else None
    rs = s if isinstance(s, ResolvedSpec) else None
    base = rs.spec if rs is not None else s
    x, n_nonpos = model_input(arr, base)
    check_samples(x, name or (str(da.name) if da is not None and da.name is not None else "y"),
                  n_nonpos, strict=False, stacklevel=4)
    if rs is None:
        rs = resolve_input(x, base)
    check_identifiable(rs, name or (str(da.name) if da is not None and da.name is not None else "y"),
                       stacklevel=4)
    out, ss = _filter(x, rs)
    ds = _to_dataset(out, ss, rs, da, arr.size, name=name, n_nonpos=n_nonpos)
    return ds, Continuation(rs, ss, out.state)


@dataclass(frozen=True)
class Continuation:
    """Where a discount run ended: its resolved spec, state space and final filter state.

    :meth:`run` filters more samples from there, so that a run on ``y1`` continued on
    ``y2`` gives the numbers of one run on ``y1`` then ``y2`` with the same resolved spec,
    to the bit (the kernel carries its whole state in ``FilterState``, as
    :class:`~grandata.models.StreamingFilter` relies on).
    """

    resolved: ResolvedSpec
    ss: StateSpace
    state: FilterState

    def run(self, new_y: Any, *, name: str | None = None) -> tuple[xr.Dataset, Continuation]:
        """The dataset of the new samples alone and the continuation after them (self is unchanged)."""
        arr = as_series(new_y, "new_y", allow_nan=True, allow_empty=True)[0]
        da = new_y if isinstance(new_y, xr.DataArray) else None
        x, n_nonpos = model_input(arr, self.resolved.spec)
        state = copy.deepcopy(self.state)
        out = run_state(x, state)
        ds = _to_dataset(out, self.ss, self.resolved, da, arr.size, name=name, n_nonpos=n_nonpos)
        return ds, Continuation(self.resolved, self.ss, state)


#: below this angle (rad) turned by the fundamental within the filter's memory
#: ``1 / (1 - delta)``, an exponential level and the harmonics cannot be told apart
MIN_TURN_IN_MEMORY = 0.6


def turn_in_memory(rs: ResolvedSpec) -> float:
    """``omega / (1 - delta)``: the angle (rad) the fundamental turns within the filter's memory."""
    spec = rs.spec
    if spec.harmonics == 0 or spec.delta >= 1.0:
        return float("inf")
    return float(rs.omega) / (1.0 - spec.delta)


def check_identifiable(rs: ResolvedSpec, measure: str = "y", *, stacklevel: int = 3) -> None:
    """Warn when an unanchored exponential level cannot be told apart from the harmonics.

    Within the filter's memory (``1 / (1 - delta)`` samples) a harmonic that turns by
    less than :data:`MIN_TURN_IN_MEMORY` rad looks like a constant, so the data do not
    decide how the signal splits between it and the level. The linear models do not mind
    (their forecast is a linear function of the data whatever the split), but an
    exponential level then wanders far from the data (1,000 times the demo's W2B0 at
    0.11 rad), crosses zero (paper's form) or is lost, and the filter turns chaotic: a
    1e-12 perturbation of the input moves the NME by O(1). The positive form's level
    anchor (``ModelSpec.level_anchor``, on by default) ties the level to the data and
    removes the problem, so this warns only for ``exponential="paper"`` or an anchor set
    to ``inf`` (measured in ``experiments/results/models_long.md``).
    """
    spec = rs.spec
    if spec.trend != "exponential" or (spec.exponential == "positive" and math.isfinite(spec.level_anchor)):
        return
    turn = turn_in_memory(rs)
    if turn < MIN_TURN_IN_MEMORY:
        import warnings

        warnings.warn(
            f"{measure}: the exponential level cannot be told apart from the harmonics: omega = {rs.omega:.4g} "
            f"rad/sample turns by {turn:.2g} rad within the filter's memory 1/(1 - delta) = "
            f"{1 / (1 - spec.delta):.3g} samples (< {MIN_TURN_IN_MEMORY} rad), and this form has no level anchor: "
            "expect a chaotic NME and re-initializations; exponential='positive' with its level anchor (the "
            "default), a larger delta or fewer harmonics give a well-posed model.", stacklevel=stacklevel)


_CAUSE_WORDS = {0: "none", 1: "nonfinite_mean", 2: "covariance_bound", 3: "covariance_not_positive_definite",
                4: "exponential_level_lost"}


def reinit_summary(cause: np.ndarray, max_listed: int = 20) -> str:
    """One line per cause: how many re-initializations, and the first sample indices."""
    c = np.asarray(cause)
    parts = []
    for k in sorted(REINIT_CAUSES):
        if k == 0:
            continue
        idx = np.flatnonzero(c == k)
        if idx.size:
            more = "" if idx.size <= max_listed else ", ..."
            parts.append(f"{REINIT_CAUSES[k]}: {idx.size} (samples {', '.join(map(str, idx[:max_listed]))}{more})")
    return "; ".join(parts) if parts else "none"


def _units(da: xr.DataArray | None) -> str:
    """The measure's unit in the paper's scales (grandata.units.unit_of), "1" without one."""
    if da is None:
        return "1"
    return units.unit_of(da)


def _to_dataset(out: FilterOutput, ss: StateSpace, rs: ResolvedSpec, da: xr.DataArray | None, N: int, *,
                name: str | None, n_nonpos: int) -> xr.Dataset:
    spec = rs.spec
    dim = da.dims[0] if da is not None else "time"
    measure = name or (str(da.name) if da is not None and da.name is not None else "y")
    u = _units(da)
    log = spec.transform == "log"
    yu = "1" if log else u
    yname = f"log({measure})" if log else measure
    u2 = units.power_any(yu, 2)
    cf, cf2 = units.attrs_for(yu), units.attrs_for(u2)
    if spec.trend == "exponential":
        kind = ("extended Kalman filter, well-posed form (positive level, bounded log-rate variance)"
                if spec.exponential == "positive" else "extended Kalman filter, the paper's form")
    else:
        kind = "discount-factor DLM"
    method = (f"{kind} ({spec.trend} + {spec.harmonics} harmonics, whole-matrix discount delta={spec.delta:g}, "
              f"unknown observation variance, {rs.prior_method}); grandata.models.run")
    data_vars = {
        "f": ((dim,), out.f, {**cf, "long_name": f"one-step forecast mean of {yname}",
                              "description": "f_t = F a_t (paper eq. 4); NaN where no forecast exists"}),
        "q": ((dim,), out.q, {**cf2, "long_name": f"one-step forecast scale of {yname}",
                              "description": "Q_t = S_{t-1} (F R_t F' + 1), scale of the Student-t forecast"}),
        "nme": ((dim,), out.nme, {"units": "1", "long_name": f"normalized model error of {yname}",
                                  "description": "e_t = (y_t - f_t)/sqrt(Q_t), paper eq. 6; NaN at missing samples "
                                                 "and at the sample that sets the prior"}),
        "s": ((dim,), out.s, {**cf2, "long_name": f"observation variance estimate of {yname}",
                              "description": "S_t = beta_t/alpha_t, posterior point estimate after sample t"}),
        "dof": ((dim,), out.dof, {"units": "1", "long_name": "degrees of freedom of the one-step forecast",
                                  "description": "2 alpha_{t-1} (Student-t)"}),
        "reinit": ((dim,), out.reinit, {"units": "1", "long_name": "filter re-initialization flag",
                                        "description": "1 where the filter restarted from the prior before "
                                                       "forecasting this sample (divergence guard)",
                                        "flag_values": np.array([0, 1], dtype=np.int8),
                                        "flag_meanings": "none reinitialized"}),
        "reinit_cause": ((dim,), out.reinit_cause, {
            "units": "1", "long_name": "cause of the filter re-initialization",
            "description": "; ".join(f"{k}: {v}" for k, v in REINIT_CAUSES.items()),
            "flag_values": np.array(sorted(REINIT_CAUSES), dtype=np.int8),
            "flag_meanings": " ".join(_CAUSE_WORDS[k] for k in sorted(REINIT_CAUSES))}),
    }
    st = out.state
    S = st.S
    data_vars["state_mean"] = (("state",), st.m.copy(), {**cf, "long_name": "posterior mean of the state "
                                                          "after the last sample"})
    data_vars["state_cov"] = (("state", "state_"), S * st.C, {**cf2, "long_name": "posterior covariance of "
                                                               "the state after the last sample (S_T C_T)"})
    coords: dict[str, Any] = {"state": list(ss.names), "state_": list(ss.names)}
    if da is not None:
        for k, c in da.coords.items():
            if dim in c.dims:
                coords[k] = c
    attrs = rs.to_attrs()
    attrs.update({"path": "dlm", "measure": measure, "method": method, "n_reinit": st.n_reinit,
                  "turn_in_memory": turn_in_memory(rs),
                  "n_observed": st.n_obs, "n_nonpositive_as_missing": n_nonpos,
                  "reinit_summary": reinit_summary(out.reinit_cause)})
    ds = xr.Dataset(data_vars, coords=coords, attrs=attrs)
    return ds
