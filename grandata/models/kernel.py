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
def run_kernel(y, m, C, m0, C0, capv, Gd, gc, gv, W, fidx, fval, ip, fp, st, f, q, e, s, dof, flag):
    """The filter over y[0..N-1], from the state (m, C, st), which is updated in place.

    One flat loop with every parameter in a local: the streaming filter calls this same
    function on one-sample arrays, so batch and streaming share their arithmetic.
    """
    n = ip[IP_N]
    exp_kind = ip[IP_KIND] == KIND_EXPONENTIAL
    i_mu = ip[IP_IMU]
    i_lv = ip[IP_ILVL]
    dense = ip[IP_DENSE] == 1
    fixed_w = ip[IP_FIXEDW] == 1
    unknown = ip[IP_UNKNOWN] == 1
    nf = ip[IP_NF]
    positive = exp_kind and ip[IP_EXPFORM] == EXP_POSITIVE
    inv_delta = 1.0 / fp[FP_DELTA]
    v_obs = fp[FP_V]
    floor = fp[FP_FLOOR]
    mu_cap = fp[FP_MUCAP]
    lfloor = fp[FP_LFLOOR]
    vdisc = fp[FP_VDISC]
    anchor = fp[FP_ANCHOR]
    discount_var = vdisc != 1.0
    alpha = st[ST_ALPHA]
    beta = st[ST_BETA]
    started = st[ST_STARTED] != 0.0
    last_y = st[ST_LASTY]
    ref = st[ST_REF]
    n_reinit = st[ST_NREINIT]
    n_obs = st[ST_NOBS]
    last_pos = st[ST_LASTPOS]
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
    st[ST_ALPHA] = alpha
    st[ST_BETA] = beta
    st[ST_STARTED] = 1.0 if started else 0.0
    st[ST_LASTY] = last_y
    st[ST_REF] = ref
    st[ST_NREINIT] = n_reinit
    st[ST_NOBS] = n_obs
    st[ST_LASTPOS] = last_pos
