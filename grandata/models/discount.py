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

Numerical choices (the pitfalls measured in DESIGN.md):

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

The exponential level (eqs. 10a-b): two forms (``ModelSpec.exponential``).

* ``"paper"``: the EKF as the paper writes it. Measured on real W2B0 (demo, paper scene):
  theta6 goes negative, the log-rate becomes unobservable there and its prior variance
  grows like ``delta^-t``; the NME then depends on round-off (a 1e-12 perturbation of the
  input moves it by O(1e4) of itself) and so does when the covariance guard fires.
* ``"positive"`` (default), well-posed by construction:

  1. *positive level*: a negative Kalman step ``d`` of the level is applied as
     ``level * exp(d / level)`` (equal to ``level + d`` to first order; the map is C1), and
     what the level does not take the other states take by their posterior regression on
     it, ``m += C[:, l] / C[l, l] * (new - (level + d))`` (the estimate projection of
     constrained Kalman filtering), so the level stays > 0 and the forecast that of the
     Kalman step;
  2. *level anchor*: then the pseudo-observation "level = y_t" with scaled variance
     ``level_anchor`` (default 100: ~10 noise standard deviations) updates the state
     (rank one). Where the fundamental
     turns by less than ~0.6 rad within the filter's memory ``1 / (1 - delta)`` (the
     paper's delta 0.67 with the slow oscillations of our scenes), the harmonics and the
     level are not told apart by the data: unanchored, the level wanders to 1,000 times
     the data and back and the filter is chaotic; anchored, it stays the value the signal
     oscillates around, as the paper defines it. Where they are told apart, the anchor
     moves the median |NME| by at most 2 %;
  3. *bounded log-rate variance*: the prior variance of mu never exceeds ``mu_var_max``
     times its initial value (the row and column are scaled, a congruence that keeps R
     positive definite), so a level that carries little information about mu cannot let
     its variance grow like ``delta^-t``.

Divergence guard and re-initialization (the paper: "we re-initialize the filter upon
encountering filter divergence"): before each forecast the kernel tests, in this order of
precedence, and records the first failing test as the cause (``reinit_cause``; see
:data:`REINIT_CAUSES`):

1. the prior mean ``a_t`` is not finite (cause 1);
2. a diagonal entry of R_t is not positive (3) or above ``cov_cap`` times the same entry of
   ``C_0`` (2). In the linear models R is a function of the model alone (not of the data),
   so where it crosses the bound is decided by the model and the missing samples, never
   by round-off: in a run of missing samples R grows like ``delta^-k`` (at delta 0.67 and
   cov_cap 1e10 after about ``log(1e10) / log(1 / 0.67) = 58`` of them; tested exactly
   where an independent implementation says), and in a model whose harmonics cannot be
   told apart from the trend (e.g. 3 harmonics at a period of 250 samples at delta 0.67)
   the variance of the unidentified split settles above the bound, and the filter
   restarts periodically. In the positive form the level is anchored and the log-rate
   capped, so the only split left unidentified is between slow harmonics: measured, no
   re-initialization on the demo's and the paper scene's W2B0
   (``benchmarks/results/models_long.md``);
3. exponential trend: the level. Positive form: the forecast level is below
   ``level_floor`` times the last positive sample (4), i.e. the level follows the data
   down to zero (W2B0 = 0 when two consecutive diagrams are equal), which a positive
   exponential cannot represent; it decays geometrically there, so the crossing is
   decisive (tested: exactly where an independent implementation of the rule says).
   Paper's form: ``|level| < ekf_floor * |level at the last (re-)initialization|`` (4);
4. exponential trend: R_t is not positive definite (a Cholesky factorization fails) (3).

When one fails, the state restarts from the prior (``m_0`` with the level at the last
finite sample, for the positive form the last positive one; ``C_0``), the variance
posterior (alpha, beta) is kept, the forecast for that sample is made from the restarted
state, ``reinit`` is 1 and ``reinit_cause`` the cause there.

The same kernel runs a fixed-parameter Kalman filter (known W and V, no discount, no
variance learning): :func:`kalman_filter`, the form tested against statsmodels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .components import KIND_EXPONENTIAL, StateSpace, from_matrices

__all__ = ["FilterOutput", "discount_filter", "kalman_filter", "new_state", "REINIT_CAUSES", "EXP_FORMS"]

# integer parameters (ip)
_IP_N, _IP_KIND, _IP_IMU, _IP_ILVL, _IP_DENSE, _IP_FIXEDW, _IP_UNKNOWN, _IP_NF, _IP_EXPFORM = range(9)
# float parameters (fp)
_FP_DELTA, _FP_V, _FP_FLOOR, _FP_MUCAP, _FP_LFLOOR, _FP_VDISC, _FP_ANCHOR = range(7)
# scalar state (st)
_ST_ALPHA, _ST_BETA, _ST_STARTED, _ST_LASTY, _ST_REF, _ST_NREINIT, _ST_NOBS, _ST_LASTPOS = range(8)
_N_ST = 8

#: exponential forms (``ModelSpec.exponential``)
EXP_PAPER = 0
EXP_POSITIVE = 1
EXP_FORMS = {"paper": EXP_PAPER, "positive": EXP_POSITIVE}

#: re-initialization causes (the ``reinit_cause`` codes)
CAUSE_NONE = 0
CAUSE_NONFINITE = 1
CAUSE_COV_BOUND = 2
CAUSE_NOT_PD = 3
CAUSE_LEVEL = 4
REINIT_CAUSES = {
    CAUSE_NONE: "none",
    CAUSE_NONFINITE: "non-finite prior mean",
    CAUSE_COV_BOUND: "prior variance above cov_cap times its initial value (e.g. a long gap)",
    CAUSE_NOT_PD: "prior covariance not positive definite",
    CAUSE_LEVEL: "exponential level lost (below its floor)",
}


@numba.njit(cache=True)
def _run(y, m, C, m0, C0, capv, Gd, gc, gv, W, fidx, fval, ip, fp, st, f, q, e, s, dof, flag):
    """The filter over y[0..N-1], from the state (m, C, st), which is updated in place.

    One flat loop with every parameter in a local: the streaming filter calls this same
    function on one-sample arrays, so batch and streaming share their arithmetic.
    """
    n = ip[_IP_N]
    exp_kind = ip[_IP_KIND] == KIND_EXPONENTIAL
    i_mu = ip[_IP_IMU]
    i_lv = ip[_IP_ILVL]
    dense = ip[_IP_DENSE] == 1
    fixed_w = ip[_IP_FIXEDW] == 1
    unknown = ip[_IP_UNKNOWN] == 1
    nf = ip[_IP_NF]
    positive = exp_kind and ip[_IP_EXPFORM] == EXP_POSITIVE
    inv_delta = 1.0 / fp[_FP_DELTA]
    v_obs = fp[_FP_V]
    floor = fp[_FP_FLOOR]
    mu_cap = fp[_FP_MUCAP]
    lfloor = fp[_FP_LFLOOR]
    vdisc = fp[_FP_VDISC]
    anchor = fp[_FP_ANCHOR]
    discount_var = vdisc != 1.0
    alpha = st[_ST_ALPHA]
    beta = st[_ST_BETA]
    started = st[_ST_STARTED] != 0.0
    last_y = st[_ST_LASTY]
    ref = st[_ST_REF]
    n_reinit = st[_ST_NREINIT]
    n_obs = st[_ST_NOBS]
    last_pos = st[_ST_LASTPOS]
    nan = np.nan
    a = np.empty(n)
    A = np.empty(n)
    R = np.empty((n, n))
    T = np.empty((n, n))
    for t in range(y.size):
        yt = y[t]
        flag[t] = 0
        if not started:
            # the first finite sample only sets the prior mean of the level
            f[t] = nan
            q[t] = nan
            e[t] = nan
            dof[t] = nan
            s[t] = beta / alpha if unknown else v_obs
            # (the positive exponential level needs a positive start)
            if math.isfinite(yt) and (yt > 0.0 or not positive):
                for i in range(n):
                    m[i] = m0[i]
                    for j in range(n):
                        C[i, j] = C0[i, j]
                m[i_lv] = yt
                ref = abs(yt)
                last_y = yt
                last_pos = yt
                started = True
            continue
        for attempt in range(2):
            # ---- prediction: a = g(m) (eq. 3), R = G C G' / delta (eq. 5) ----
            if dense:
                for i in range(n):
                    acc = 0.0
                    for k in range(n):
                        acc += Gd[i, k] * m[k]
                    a[i] = acc
                    for j in range(n):
                        acc = 0.0
                        for k in range(n):
                            acc += Gd[i, k] * C[k, j]
                        T[i, j] = acc
                for j in range(n):
                    for i in range(j + 1):
                        acc = 0.0
                        for k in range(n):
                            acc += T[i, k] * Gd[j, k]
                        R[i, j] = acc
            else:
                # at most two non-zeros per row of G: columns gc[i, :], values gv[i, :]
                if exp_kind:
                    ex = math.exp(m[i_mu])
                    gv[i_lv, 0] = m[i_lv] * ex  # Jacobian of eq. (10b): d level'/d mu
                    gv[i_lv, 1] = ex  # d level'/d level
                for i in range(n):
                    c0 = gc[i, 0]
                    c1 = gc[i, 1]
                    g0 = gv[i, 0]
                    g1 = gv[i, 1]
                    a[i] = g0 * m[c0] + g1 * m[c1]
                    for j in range(n):
                        T[i, j] = g0 * C[c0, j] + g1 * C[c1, j]
                if exp_kind:
                    a[i_lv] = m[i_lv] * ex  # eq. (10b) itself
                for j in range(n):
                    c0 = gc[j, 0]
                    c1 = gc[j, 1]
                    g0 = gv[j, 0]
                    g1 = gv[j, 1]
                    for i in range(j + 1):
                        R[i, j] = T[i, c0] * g0 + T[i, c1] * g1
            for j in range(n):
                for i in range(j + 1):
                    r = R[i, j] + W[i, j] if fixed_w else R[i, j] * inv_delta
                    R[i, j] = r
                    R[j, i] = r
            if positive and R[i_mu, i_mu] > mu_cap:
                # the log-rate's variance ceiling: a congruence by a diagonal scaling of its
                # row and column (R stays symmetric positive definite)
                sc = math.sqrt(mu_cap / R[i_mu, i_mu])
                for i in range(n):
                    R[i, i_mu] *= sc
                    R[i_mu, i] *= sc
            if fixed_w or attempt == 1:
                break
            # ---- divergence guard (the first failing test names the cause) ----
            sa = 0.0
            cause = CAUSE_NONE
            for i in range(n):
                sa += a[i]
                d = R[i, i]
                if cause == CAUSE_NONE and not d > 0.0:
                    cause = CAUSE_NOT_PD
                elif cause == CAUSE_NONE and d > capv[i]:
                    cause = CAUSE_COV_BOUND
            if not math.isfinite(sa):
                cause = CAUSE_NONFINITE
            if exp_kind and cause == CAUSE_NONE:
                if positive:
                    lv = a[i_lv]
                    if not (lv > 0.0 and lv >= lfloor * last_pos):
                        cause = CAUSE_LEVEL
                elif not abs(a[i_lv]) >= floor * ref:
                    cause = CAUSE_LEVEL
                # EKF only (the linear models are PD by construction, tested at 5e6 samples):
                # Cholesky of R into the free workspace T; a non-positive pivot = not PD
                for j in range(n):
                    if cause != CAUSE_NONE:
                        break
                    d = R[j, j]
                    for k in range(j):
                        d -= T[j, k] * T[j, k]
                    if not d > 0.0:
                        cause = CAUSE_NOT_PD
                        break
                    d = math.sqrt(d)
                    T[j, j] = d
                    for i in range(j + 1, n):
                        acc = R[i, j]
                        for k in range(j):
                            acc -= T[i, k] * T[j, k]
                        T[i, j] = acc / d
            if cause == CAUSE_NONE:
                break
            # re-initialize from the prior, level at the last finite (positive form: the
            # last positive) sample
            for i in range(n):
                m[i] = m0[i]
                for j in range(n):
                    C[i, j] = C0[i, j]
            m[i_lv] = last_pos if positive else last_y
            ref = abs(m[i_lv])
            n_reinit += 1.0
            flag[t] = cause
        # ---- one-step forecast (eq. 4) ----
        ft = 0.0
        for l in range(nf):
            ft += fval[l] * a[fidx[l]]
        for i in range(n):
            acc = 0.0
            for l in range(nf):
                acc += R[i, fidx[l]] * fval[l]
            A[i] = acc
        qs = v_obs
        for l in range(nf):
            qs += fval[l] * A[fidx[l]]
        S = beta / alpha if unknown else 1.0
        qt = S * qs
        f[t] = ft
        q[t] = qt
        dof[t] = 2.0 * alpha if unknown else np.inf
        if not math.isfinite(yt):
            # missing: posterior = prior
            for i in range(n):
                m[i] = a[i]
                for j in range(n):
                    C[i, j] = R[i, j]
            e[t] = nan
            s[t] = S if unknown else v_obs
            continue
        # ---- NME (eq. 6) and update ----
        err = yt - ft
        e[t] = err / math.sqrt(qt)
        inv_qs = 1.0 / qs
        g = err * inv_qs
        for i in range(n):
            m[i] = a[i] + A[i] * g
        for j in range(n):
            Aj = A[j] * inv_qs
            for i in range(j + 1):
                c = R[i, j] - A[i] * Aj
                C[i, j] = c
                C[j, i] = c
        if positive:
            # positivity-preserving level step: the Kalman step d raises the level as it
            # is and lowers it multiplicatively, level * exp(d / level) (equal to first
            # order, C1 in d): the level stays > 0. What the level does not take, the
            # other states take through their posterior regression on it (the estimate
            # projection of constrained Kalman filtering), so the forecast stays that of
            # the Kalman step.
            d = m[i_lv] - a[i_lv]
            if d < 0.0:
                new = a[i_lv] * math.exp(d / a[i_lv])
                shift = new - m[i_lv]
                cll = C[i_lv, i_lv]
                if cll > 0.0:
                    for i in range(n):
                        m[i] += C[i, i_lv] / cll * shift
                m[i_lv] = new
            if anchor < np.inf:
                # the level is the value the signal oscillates around (sec. II.C.3): a
                # weak pseudo-observation "level = y_t" of scaled variance `anchor`
                # (a rank-one update), which ties the level to the data where the
                # harmonics alone cannot (a fundamental that turns little within the
                # filter's memory looks like a constant)
                g = 1.0 / (C[i_lv, i_lv] + anchor)
                r = yt - m[i_lv]
                for i in range(n):
                    A[i] = C[i, i_lv] * g
                for i in range(n):
                    m[i] += A[i] * r
                for j in range(n):
                    cj = C[i_lv, j]
                    for i in range(j + 1):
                        c = C[i, j] - A[i] * cj
                        C[i, j] = c
                        C[j, i] = c
        if unknown:
            if discount_var:
                # variance discount (West & Harrison 10.8; pybats' delVar)
                alpha = vdisc * (alpha + 0.5)
                beta = vdisc * (beta + 0.5 * err * err * inv_qs)
            else:
                alpha += 0.5
                beta += 0.5 * err * err * inv_qs
            s[t] = beta / alpha
        else:
            s[t] = v_obs
        last_y = yt
        if yt > 0.0:
            last_pos = yt
        n_obs += 1.0
    st[_ST_ALPHA] = alpha
    st[_ST_BETA] = beta
    st[_ST_STARTED] = 1.0 if started else 0.0
    st[_ST_LASTY] = last_y
    st[_ST_REF] = ref
    st[_ST_NREINIT] = n_reinit
    st[_ST_NOBS] = n_obs
    st[_ST_LASTPOS] = last_pos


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
        return float(self.st[_ST_ALPHA])

    @property
    def beta(self) -> float:
        return float(self.st[_ST_BETA])

    @property
    def S(self) -> float:
        """Current point estimate ``beta / alpha`` of the observation variance."""
        return float(self.st[_ST_BETA] / self.st[_ST_ALPHA])

    @property
    def n_reinit(self) -> int:
        return int(self.st[_ST_NREINIT])

    @property
    def n_obs(self) -> int:
        return int(self.st[_ST_NOBS])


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
    st = np.zeros(_N_ST)
    st[_ST_ALPHA] = alpha0
    st[_ST_BETA] = beta0
    m = ss.m0.copy()
    C = ss.C0.copy()
    if started:
        st[_ST_STARTED] = 1.0
        st[_ST_LASTY] = ss.m0[ss.i_level] if ss.i_level >= 0 else 0.0
        st[_ST_REF] = abs(st[_ST_LASTY])
        st[_ST_LASTPOS] = max(st[_ST_LASTY], 0.0)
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
    _run(y, state.m, state.C, ss.m0, ss.C0, state.capv, state.G, ss.gc, state.gv, state.W,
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


#: the compiled recursion of :func:`discount_filter`, one sample at a time for
#: :class:`grandata.models.StreamingFilter`
run_kernel = _run
