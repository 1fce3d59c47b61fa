"""Discount-factor DLM with unknown observation variance, and its extended Kalman filter.

The recursion (West & Harrison 1997, ch. 4; Petris et al. 2009, sec. 4.3), in units scaled
by the unknown observation variance sigma^2 ~ IG(alpha, beta), theta_0 | sigma^2 ~
N(m_0, sigma^2 C_0):

==========================  ================================================================
prediction (eq. 3)          ``a_t = G m_{t-1}``                (EKF: ``a_t = g(m_{t-1})``)
discount (eq. 5)            ``R_t = G C_{t-1} G' / delta``, i.e. ``W_t = (1-delta)/delta G C G'``
                            (EKF: G is the Jacobian of g at m_{t-1})
forecast (eq. 4)            ``f_t = F a_t``, ``Qs_t = F R_t F' + 1``, ``Q_t = S_{t-1} Qs_t``;
                            ``y_t | D_{t-1} ~ Student-t(2 alpha_{t-1}, f_t, Q_t)``
NME (eq. 6)                 ``e_t = (y_t - f_t) / sqrt(Q_t)``
update                      ``A = R_t F' / Qs_t``, ``m_t = a_t + A (y_t - f_t)``,
                            ``C_t = R_t - A A' Qs_t`` (computed on the upper triangle and
                            mirrored: exactly symmetric),
                            ``alpha_t = alpha_{t-1} + 1/2``,
                            ``beta_t = beta_{t-1} + (y_t - f_t)^2 / (2 Qs_t)``,
                            ``S_t = beta_t / alpha_t``
==========================  ================================================================

``S_t`` is the variance estimate written as ``s`` (the paper's "estimated from the data
at each time t"); the paper's prior IG(2, 1e-3) gives ``S_0 = 5e-4`` and, in units where
the data's noise is small, an NME far below 1 in the stick regime (prior-dominated
``S_t ~ 2 beta_0 / t``). That is the paper's method and its T_e values assume it; the
``prior="scale-free"`` option removes the unit dependence.

Numerical choices (the pitfalls of docs/design.md, "Models", reproduced in tests/models/test_filters_against_references.py):

* the textbook update ``C = R - A A' Q`` drifts from symmetry by ~1/delta a step and hits
  NaN after ~1,460 steps at delta = 0.6 when computed on the full matrix; here C and R are
  computed on the upper triangle and mirrored, so they are symmetric to the bit, and the
  test-suite checks positive definiteness after 5e6 samples at delta in {0.5, 0.6, 0.93, 1};
* the discount is whole-matrix (``R = G C G' / delta``), as in the paper; per-block
  discounting (pybats' default) diverges for these models at delta = 0.6;
* G has at most two non-zeros per row, which the kernel exploits (``G C G'`` in 4 n^2
  flops): the filter runs at several million samples per second.

Missing samples (NaN) skip the update (``m_t = a_t``, ``C_t = R_t``, alpha and beta
unchanged): f and q are still the forecast, the NME is NaN. Because the discount inflates R
by 1/delta each missing step, a long gap (at delta = 0.6, ~45 samples: the filter's memory
``delta^k`` is then below 1e-10) triggers the divergence guard below.

Variance discount (``variance_discount`` = beta_v < 1, West & Harrison sec. 10.8, pybats'
``delVar``): after each update ``alpha_t = beta_v (alpha_{t-1} + 1/2)`` and ``beta_t =
beta_v (beta_{t-1} + (y_t - f_t)^2 / (2 Qs_t))``, so S_t is a weighted mean of the recent
scaled squared errors (memory ``1 / (1 - beta_v)``) and forgets the prior.

The exponential level's two forms (``ModelSpec.exponential``) and the divergence guard,
with its re-initialization causes, are the kernel's: :mod:`grandata.models.kernel`.

The same kernel runs a fixed-parameter Kalman filter (known W and V, no discount, no
variance learning): :func:`kalman_filter`, the form tested against statsmodels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .components import StateSpace, from_matrices
from .kernel import (EXP_FORMS, N_ST, REINIT_CAUSES, ST_ALPHA, ST_BETA, ST_LASTPOS, ST_LASTY, ST_NOBS, ST_NREINIT,
                     ST_REF, ST_STARTED, run_kernel)

__all__ = ["FilterOutput", "discount_filter", "kalman_filter", "new_state", "run_state", "run_kernel",
           "REINIT_CAUSES", "EXP_FORMS"]

@dataclass
class FilterState:
    """Mutable state of a running filter (posterior at the last processed sample).

    ``C`` is the *scaled* covariance for the unknown-variance filter (multiply by
    ``S = beta / alpha`` for the covariance of theta) and the plain covariance for the
    fixed-parameter filter.
    """

    m: np.ndarray
    C: np.ndarray
    st: np.ndarray
    ss: StateSpace
    ip: np.ndarray
    fp: np.ndarray
    capv: np.ndarray
    W: np.ndarray
    G: np.ndarray
    gv: np.ndarray

    @property
    def alpha(self) -> float:
        return float(self.st[ST_ALPHA])

    @property
    def beta(self) -> float:
        return float(self.st[ST_BETA])

    @property
    def S(self) -> float:
        """Current point estimate ``beta / alpha`` of the observation variance."""
        return float(self.st[ST_BETA] / self.st[ST_ALPHA])

    @property
    def n_reinit(self) -> int:
        return int(self.st[ST_NREINIT])

    @property
    def n_obs(self) -> int:
        return int(self.st[ST_NOBS])


def new_state(ss: StateSpace, *, delta: float = 1.0, alpha0: float = 1.0, beta0: float = 1.0,
              W: np.ndarray | None = None, V: float | None = None, cov_cap: float = 1e10,
              ekf_floor: float = 1e-12, started: bool = False, exponential: str = "positive",
              mu_var_max: float = 10.0, level_floor: float = 1e-6,
              variance_discount: float = 1.0, level_anchor: float = 100.0) -> FilterState:
    """Allocate the state of a filter on ``ss``.

    Unknown-variance discount filter when ``W`` and ``V`` are None; fixed-parameter
    Kalman filter (known evolution covariance W and observation variance V) otherwise.
    ``started=True`` uses ``ss.m0`` as it is instead of taking the level from the first
    finite sample. ``exponential`` (``"paper"`` or ``"positive"``), ``mu_var_max``,
    ``level_floor`` and ``level_anchor`` apply to the exponential trend only (see the
    module docstring);
    ``variance_discount`` in (0, 1] discounts the variance posterior (1: none).
    """
    n = ss.n
    fixed = W is not None or V is not None
    if fixed and (W is None or V is None):
        raise ValueError("a fixed-parameter filter needs both W and V")
    if not started and ss.i_level < 0:
        raise ValueError("a state space without a level state needs started=True (m0 used as given)")
    if exponential not in EXP_FORMS:
        raise ValueError(f"exponential must be one of {sorted(EXP_FORMS)}, got {exponential!r}")
    if not (0.0 < variance_discount <= 1.0):
        raise ValueError(f"variance_discount must be in (0, 1], got {variance_discount!r}")
    ip = np.array([n, ss.kind, ss.i_mu, ss.i_level, int(ss.dense), int(fixed), int(not fixed), ss.fidx.size,
                   EXP_FORMS[exponential]], dtype=np.int64)
    mu_cap = float(mu_var_max) * float(ss.C0[ss.i_mu, ss.i_mu]) if ss.i_mu >= 0 else np.inf
    if fixed:
        Vf = float(V)
        if not (math.isfinite(Vf) and Vf >= 0):
            raise ValueError(f"V must be finite and >= 0, got {V!r}")
        Wm = np.ascontiguousarray(W, dtype=float)
        if Wm.shape != (n, n):
            raise ValueError(f"W must be ({n}, {n}), got {Wm.shape}")
        fp = np.array([1.0, Vf, ekf_floor, np.inf, 0.0, 1.0, np.inf])
    else:
        Wm = np.zeros((1, 1))
        fp = np.array([float(delta), 1.0, ekf_floor, mu_cap, float(level_floor), float(variance_discount),
                       float(level_anchor)])
    st = np.zeros(N_ST)
    st[ST_ALPHA] = alpha0
    st[ST_BETA] = beta0
    m = ss.m0.copy()
    C = ss.C0.copy()
    if started:
        st[ST_STARTED] = 1.0
        st[ST_LASTY] = ss.m0[ss.i_level] if ss.i_level >= 0 else 0.0
        st[ST_REF] = abs(st[ST_LASTY])
        st[ST_LASTPOS] = max(st[ST_LASTY], 0.0)
    capv = np.diag(ss.C0) * cov_cap
    if fixed:
        capv = np.full(n, np.inf)
    return FilterState(m=m, C=C, st=st, ss=ss, ip=ip, fp=fp, capv=capv, W=Wm, G=ss.G.copy(), gv=ss.gv.copy())


@dataclass
class FilterOutput:
    """Arrays from one filter run (all of the length of y) and the final state."""

    f: np.ndarray
    q: np.ndarray
    nme: np.ndarray
    s: np.ndarray
    dof: np.ndarray
    reinit: np.ndarray
    state: FilterState
    reinit_cause: np.ndarray | None = None
    """int8 cause code of each re-initialization (0: none; :data:`REINIT_CAUSES`)"""


def run_state(y: np.ndarray, state: FilterState) -> FilterOutput:
    """Run the kernel over ``y`` from ``state`` (which is advanced in place)."""
    y = np.ascontiguousarray(y, dtype=np.float64)
    if y.ndim != 1:
        raise ValueError(f"y must be one-dimensional, got shape {y.shape}")
    N = y.size
    f = np.empty(N)
    q = np.empty(N)
    e = np.empty(N)
    s = np.empty(N)
    dof = np.empty(N)
    flag = np.empty(N, dtype=np.int8)
    ss = state.ss
    run_kernel(y, state.m, state.C, ss.m0, ss.C0, state.capv, state.G, ss.gc, state.gv, state.W,
         ss.fidx, ss.fval, state.ip, state.fp, state.st, f, q, e, s, dof, flag)
    return FilterOutput(f=f, q=q, nme=e, s=s, dof=dof, reinit=(flag > 0).astype(np.int8), state=state,
                        reinit_cause=flag)


def discount_filter(y: np.ndarray, ss: StateSpace, *, delta: float, alpha0: float, beta0: float,
                    cov_cap: float = 1e10, ekf_floor: float = 1e-12, started: bool = False,
                    exponential: str = "positive", mu_var_max: float = 10.0, level_floor: float = 1e-6,
                    variance_discount: float = 1.0, level_anchor: float = 100.0) -> FilterOutput:
    """Discount-factor filter with unknown variance on a state space (numpy in, numpy out).

    Most users want :func:`grandata.models.run`, which builds ``ss`` from a
    :class:`~grandata.models.ModelSpec` and returns an xarray Dataset.

    Parameters
    ----------
    y : ndarray (N,)
        Observations; NaN = missing.
    ss : StateSpace
        Model matrices (:func:`grandata.models.components.build_state_space`).
    delta : float
        Whole-matrix discount factor in (0, 1] (paper eq. 5).
    alpha0, beta0 : float
        Inverse-gamma prior (shape, rate) of the observation variance.
    cov_cap, ekf_floor : float
        Divergence guard (see the module docstring).
    started : bool
        If True, ``ss.m0`` is the prior as is and sample 0 gets a forecast; otherwise
        the first finite sample sets the level's prior mean and gets NaN f, q, nme.
    exponential : {"positive", "paper"}
        Exponential trend only: the well-posed EKF (default) or the paper's.
    mu_var_max, level_floor, level_anchor : float
        Exponential trend, ``"positive"`` form: the log-rate's variance ceiling (times
        its prior variance), the level's floor (times the last positive sample) and
        the scaled variance of the level's anchor (inf: none); see the module docstring.
    variance_discount : float
        Discount of the variance posterior in (0, 1] (1: none, the paper).

    Returns
    -------
    FilterOutput
    """
    if not (0.0 < delta <= 1.0):
        raise ValueError(f"delta must be in (0, 1], got {delta!r}")
    if not (alpha0 > 0 and beta0 > 0):
        raise ValueError(f"the variance prior needs shape > 0 and rate > 0, got ({alpha0!r}, {beta0!r})")
    state = new_state(ss, delta=delta, alpha0=alpha0, beta0=beta0, cov_cap=cov_cap, ekf_floor=ekf_floor,
                      started=started, exponential=exponential, mu_var_max=mu_var_max,
                      level_floor=level_floor, variance_discount=variance_discount, level_anchor=level_anchor)
    return run_state(y, state)


def kalman_filter(y: np.ndarray, G: np.ndarray, F: np.ndarray, W: np.ndarray, V: float,
                  m0: np.ndarray, C0: np.ndarray) -> FilterOutput:
    """Kalman filter with known evolution covariance W and observation variance V.

    Model: ``theta_t = G theta_{t-1} + w_t``, ``w_t ~ N(0, W)``; ``y_t = F theta_t + v_t``,
    ``v_t ~ N(0, V)``; ``theta_0 ~ N(m0, C0)`` (paper eqs. 1-2). Sample 0 is forecast from
    ``a_0 = G m0``, ``R_0 = G C0 G' + W``. This is the same numba kernel as the discount
    filter with the discount and the variance learning switched off.

    Returns
    -------
    FilterOutput
        ``f`` one-step forecasts, ``q = F R F' + V`` their variances, ``nme``
        standardized errors; ``s`` is V and ``dof`` is inf.
    """
    ss = from_matrices(G, F, m0, C0)
    state = new_state(ss, W=W, V=V, started=True)
    return run_state(y, state)

