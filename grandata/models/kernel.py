"""The compiled recursion of the discount filter and of its extended Kalman filter.

:func:`run_kernel` is the one loop that :func:`grandata.models.discount_filter`,
:func:`grandata.models.kalman_filter` and :class:`grandata.models.StreamingFilter` run
(see :mod:`grandata.models.discount` for the recursion it implements); the index
constants below lay out its parameter and state arrays.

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
   (``experiments/results/models_long.md``);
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
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .components import KIND_EXPONENTIAL

__all__ = ["run_kernel", "REINIT_CAUSES", "EXP_FORMS", "EXP_PAPER", "EXP_POSITIVE"]

# integer parameters (ip)
IP_N, IP_KIND, IP_IMU, IP_ILVL, IP_DENSE, IP_FIXEDW, IP_UNKNOWN, IP_NF, IP_EXPFORM = range(9)
# float parameters (fp)
FP_DELTA, FP_V, FP_FLOOR, FP_MUCAP, FP_LFLOOR, FP_VDISC, FP_ANCHOR = range(7)
# scalar state (st)
ST_ALPHA, ST_BETA, ST_STARTED, ST_LASTY, ST_REF, ST_NREINIT, ST_NOBS, ST_LASTPOS = range(8)
N_ST = 8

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
def _assign(m, C, src_m, src_C, n):
    """m, C = src_m, src_C (the restart from the prior, or the prior kept at a gap)."""
    for i in range(n):
        m[i] = src_m[i]
        for j in range(n):
            C[i, j] = src_C[i, j]


@numba.njit(cache=True)
def _predict_dense(m, C, Gd, a, T, R, n):
    """a = G m, upper triangle of R = G C G' (eqs. 3, 5) for a dense G."""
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


@numba.njit(cache=True)
def _predict_sparse(m, C, gc, gv, a, T, R, n, exp_kind, i_mu, i_lv):
    """a = g(m), upper triangle of R = G C G' (eqs. 3, 5) for a G of at most two non-zeros
    a row (columns gc[i, :], values gv[i, :]); the exponential level's Jacobian (eq. 10b)
    is written into gv first."""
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


@numba.njit(cache=True)
def _discount(R, W, n, fixed_w, inv_delta, positive, i_mu, mu_cap):
    """R = G C G' / delta (or + W), made symmetric; the log-rate's variance ceiling."""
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


@numba.njit(cache=True)
def _prior(m, C, Gd, gc, gv, W, a, T, R, n, dense, exp_kind, i_mu, i_lv, fixed_w, inv_delta,
           positive, mu_cap):
    """The prior (a, R) of the next sample from the posterior (m, C)."""
    if dense:
        _predict_dense(m, C, Gd, a, T, R, n)
    else:
        _predict_sparse(m, C, gc, gv, a, T, R, n, exp_kind, i_mu, i_lv)
    _discount(R, W, n, fixed_w, inv_delta, positive, i_mu, mu_cap)


@numba.njit(cache=True)
def _start(t, yt, m, C, m0, C0, n, i_lv, positive, f, q, e, dof):
    """The outputs of a sample before the filter has started (NaN); True when ``yt`` starts
    it: (m, C) the prior with the level at ``yt``."""
    nan = np.nan
    f[t], q[t], e[t], dof[t] = nan, nan, nan, nan
    # (the positive exponential level needs a positive start)
    if math.isfinite(yt) and (yt > 0.0 or not positive):
        _assign(m, C, m0, C0, n)
        m[i_lv] = yt
        return True
    return False


@numba.njit(cache=True)
def _cholesky_ok(R, T, n):
    """Cholesky of R into the workspace T; False at a non-positive pivot (not PD)."""
    for j in range(n):
        d = R[j, j]
        for k in range(j):
            d -= T[j, k] * T[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        T[j, j] = d
        for i in range(j + 1, n):
            acc = R[i, j]
            for k in range(j):
                acc -= T[i, k] * T[j, k]
            T[i, j] = acc / d
    return True


@numba.njit(cache=True)
def _guard(a, R, T, capv, n, exp_kind, positive, i_lv, lfloor, last_pos, floor, ref):
    """The divergence guard: the cause of the first failing test (CAUSE_NONE: none)."""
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
        # EKF only (the linear models are PD by construction, tested at 5e6 samples)
        if cause == CAUSE_NONE and not _cholesky_ok(R, T, n):
            cause = CAUSE_NOT_PD
    return cause


@numba.njit(cache=True)
def _forecast(a, R, A, fidx, fval, nf, n, v_obs):
    """One-step forecast (eq. 4): its mean f = F'a and scaled variance F'RF + V; A = RF."""
    ft = 0.0
    for lf in range(nf):
        ft += fval[lf] * a[fidx[lf]]
    for i in range(n):
        acc = 0.0
        for lf in range(nf):
            acc += R[i, fidx[lf]] * fval[lf]
        A[i] = acc
    qs = v_obs
    for lf in range(nf):
        qs += fval[lf] * A[fidx[lf]]
    return ft, qs


@numba.njit(cache=True)
def _update(m, C, a, A, R, err, inv_qs, n):
    """The Kalman update of (m, C) by the forecast error ``err``."""
    g = err * inv_qs
    for i in range(n):
        m[i] = a[i] + A[i] * g
    for j in range(n):
        Aj = A[j] * inv_qs
        for i in range(j + 1):
            c = R[i, j] - A[i] * Aj
            C[i, j] = c
            C[j, i] = c


@numba.njit(cache=True)
def _positive_level(m, C, a, A, yt, i_lv, anchor, n):
    """The positive form's two steps after the update: the level kept positive, then
    anchored to the sample (module docstring, 1 and 2)."""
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


@numba.njit(cache=True)
def _variance_step(alpha, beta, err, inv_qs, vdisc, discount_var):
    """The posterior (alpha, beta) of the unknown observation variance."""
    if discount_var:
        # variance discount (West & Harrison 10.8; pybats' delVar)
        return vdisc * (alpha + 0.5), vdisc * (beta + 0.5 * err * err * inv_qs)
    return alpha + 0.5, beta + 0.5 * err * err * inv_qs


@numba.njit(cache=True)
def run_kernel(y, m, C, m0, C0, capv, Gd, gc, gv, W, fidx, fval, ip, fp, st, f, q, e, s, dof, flag):
    """The filter over y[0..N-1], from the state (m, C, st), which is updated in place.

    One loop over the samples (its steps are the compiled helpers above): the streaming
    filter calls this same function on one-sample arrays, so batch and streaming share
    their arithmetic.
    """
    n, i_mu, i_lv, nf = ip[IP_N], ip[IP_IMU], ip[IP_ILVL], ip[IP_NF]
    exp_kind = ip[IP_KIND] == KIND_EXPONENTIAL
    dense, fixed_w, unknown = ip[IP_DENSE] == 1, ip[IP_FIXEDW] == 1, ip[IP_UNKNOWN] == 1
    positive = exp_kind and ip[IP_EXPFORM] == EXP_POSITIVE
    inv_delta, v_obs, floor, mu_cap = 1.0 / fp[FP_DELTA], fp[FP_V], fp[FP_FLOOR], fp[FP_MUCAP]
    lfloor, vdisc, anchor = fp[FP_LFLOOR], fp[FP_VDISC], fp[FP_ANCHOR]
    discount_var = vdisc != 1.0
    alpha, beta, started = st[ST_ALPHA], st[ST_BETA], st[ST_STARTED] != 0.0
    last_y, ref, n_reinit = st[ST_LASTY], st[ST_REF], st[ST_NREINIT]
    n_obs, last_pos = st[ST_NOBS], st[ST_LASTPOS]
    a, A, R, T = np.empty(n), np.empty(n), np.empty((n, n)), np.empty((n, n))
    for t in range(y.size):
        yt = y[t]
        flag[t] = 0
        if not started:
            # the first finite sample only sets the prior mean of the level
            s[t] = beta / alpha if unknown else v_obs
            if _start(t, yt, m, C, m0, C0, n, i_lv, positive, f, q, e, dof):
                ref, last_y, last_pos, started = abs(yt), yt, yt, True
            continue
        for attempt in range(2):
            # ---- prediction: a = g(m) (eq. 3), R = G C G' / delta (eq. 5) ----
            _prior(m, C, Gd, gc, gv, W, a, T, R, n, dense, exp_kind, i_mu, i_lv, fixed_w,
                   inv_delta, positive, mu_cap)
            if fixed_w or attempt == 1:
                break
            cause = _guard(a, R, T, capv, n, exp_kind, positive, i_lv, lfloor, last_pos,
                           floor, ref)
            if cause == CAUSE_NONE:
                break
            # re-initialize from the prior, level at the last finite (positive form: the
            # last positive) sample
            _assign(m, C, m0, C0, n)
            m[i_lv] = last_pos if positive else last_y
            ref = abs(m[i_lv])
            n_reinit += 1.0
            flag[t] = cause
        ft, qs = _forecast(a, R, A, fidx, fval, nf, n, v_obs)
        S = beta / alpha if unknown else 1.0
        qt = S * qs
        f[t], q[t] = ft, qt
        dof[t] = 2.0 * alpha if unknown else np.inf
        if not math.isfinite(yt):
            _assign(m, C, a, R, n)  # missing: posterior = prior
            e[t] = np.nan
            s[t] = S if unknown else v_obs
            continue
        # ---- NME (eq. 6) and update ----
        err = yt - ft
        e[t] = err / math.sqrt(qt)
        inv_qs = 1.0 / qs
        _update(m, C, a, A, R, err, inv_qs, n)
        if positive:
            _positive_level(m, C, a, A, yt, i_lv, anchor, n)
        if unknown:
            alpha, beta = _variance_step(alpha, beta, err, inv_qs, vdisc, discount_var)
            s[t] = beta / alpha
        else:
            s[t] = v_obs
        last_y = yt
        if yt > 0.0:
            last_pos = yt
        n_obs += 1.0
    st[ST_ALPHA], st[ST_BETA], st[ST_STARTED] = alpha, beta, 1.0 if started else 0.0
    st[ST_LASTY], st[ST_REF], st[ST_NREINIT] = last_y, ref, n_reinit
    st[ST_NOBS], st[ST_LASTPOS] = n_obs, last_pos
