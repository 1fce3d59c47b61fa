"""Candidate filters for the exponential level of W2B0 (paper eqs. 10a-b), for the comparison.

One function, :func:`candidate_filter`, written with numpy array operations only, so that
the *same equations* run

* compiled by numba in float64 (:data:`candidate_filter_jit`, for the cost and the runs),
* in plain Python on ``np.longdouble`` arrays (80-bit arithmetic, for the round-off check).

The forms (``FORMS``), all with additive harmonics ``y = theta1 + theta3 + level + v`` and
the whole-matrix discount, the paper's IG prior and the same re-initialization guard (a
non-finite mean, a prior covariance that is not positive definite or whose diagonal exceeds
``cov_cap`` times its initial value, and the form's level rule):

``paper``            the paper's EKF on (mu, theta6) (level rule: ``|theta6| < ekf_floor``
                     times its value at the last start) - the package's ``exponential="paper"``;
``paper_bounded``    the same with the log-rate's prior variance capped at ``mu_var_max``
                     times its initial value;
``positive_unanchored`` ``paper_bounded`` plus the positivity-preserving level step (lowered
                     multiplicatively, the other states moved by their regression on the
                     level) and the level-loss rule (forecast level below ``level_floor``
                     times the last positive sample);
``positive``         ``positive_unanchored`` plus the level's anchor (after each update, the
                     pseudo-observation "level = y_t" of scaled variance ``level_anchor``) -
                     the package's default;
``log_ekf``          log-amplitude state ``ell = log theta6``: linear evolution
                     ``ell_t = ell_{t-1} + mu_{t-1}``, observation ``exp(ell)`` linearized at the
                     forecast; bounded log-rate variance; level-loss rule on ``exp(ell)``;
``log_ukf``          the same state with an unscented update (2n + 1 sigma points of the
                     actual covariance ``S_{t-1} R_t``, kappa = 3 - n);
``truncated``        ``paper_bounded`` with the posterior of theta6 truncated to ``theta6 > 0``
                     (moments of the truncated normal, the other states moved by regression;
                     Simon & Simon 2010), the spread taken as ``S_{t-1} C``.

They are *inputs to a measurement* (``models_long.py``), not package code; the
package's two forms are checked against the package kernel before they are reported.
"""
from __future__ import annotations

import numba
import numpy as np

FORMS = {"paper": 0, "paper_bounded": 1, "positive": 2, "log_ekf": 3, "log_ukf": 4, "truncated": 5,
         "positive_unanchored": 6}


def candidate_filter(y, C0, f, q, e, cause, form, omega, h, delta, alpha0, beta0, mu_var_max, level_floor,  # noqa: C901, PLR0912, PLR0915 -- every form in one function so numba and np.longdouble run the same equations
                     cov_cap, ekf_floor, level_anchor):
    """Run one candidate over ``y`` into ``f, q, e, cause`` (preallocated, the dtype of ``y``).

    ``C0`` is the identity in the working dtype (it carries the dtype into the loop, so the
    same source compiles with numba and runs in 80-bit arithmetic in Python). The first
    positive sample sets the level (f, q, e NaN there and before).
    """
    n = 2 * h + 2
    imu = 2 * h
    il = 2 * h + 1
    one = C0[0, 0]
    zero = one - one
    half = one / 2
    G = C0.copy()
    for i in range(h):
        w = one * (i + 1) * omega
        c = np.cos(w)
        s = np.sin(w)
        G[2 * i, 2 * i] = c
        G[2 * i, 2 * i + 1] = s
        G[2 * i + 1, 2 * i] = -s
        G[2 * i + 1, 2 * i + 1] = c
    Fl = C0[0].copy()
    Fl[:] = zero
    for i in range(h):
        Fl[2 * i] = one
    logf = form == 3 or form == 4
    bounded = form != 0
    N = y.size
    alpha = one * alpha0
    beta = one * beta0
    inv = one / delta
    m = Fl.copy()
    C = C0.copy()
    L = C0.copy()
    Xs = np.zeros_like(np.concatenate((C0, C0, C0[:1])))
    Ys = Xs[:, 0].copy()
    started = False
    ref = zero
    last_pos = zero
    mu_cap = mu_var_max * C0[imu, imu]
    J = G.copy()
    a = m.copy()
    R = C.copy()
    for t in range(N):
        yt = y[t]
        cause[t] = 0
        f[t] = np.nan
        q[t] = np.nan
        e[t] = np.nan
        if not started:
            if np.isfinite(yt) and yt > zero:
                m[:] = zero
                C[:, :] = C0
                if logf:
                    m[il] = np.log(yt)
                    C[il, il] = one / (yt * yt)
                else:
                    m[il] = yt
                ref = yt
                last_pos = yt
                started = True
            continue
        for attempt in range(2):
            J[:, :] = G
            if logf:
                J[il, imu] = one
                a = J @ m
            else:
                ex = np.exp(m[imu])
                J[il, imu] = m[il] * ex
                J[il, il] = ex
                a = G @ m
                a[il] = m[il] * ex
            R = (J @ C @ J.T) * inv
            R = half * (R + R.T)
            if bounded and R[imu, imu] > mu_cap:
                sc = np.sqrt(mu_cap / R[imu, imu])
                R[imu, :] *= sc
                R[:, imu] *= sc
            if attempt == 1:
                break
            c = 0
            for i in range(n):
                if c == 0 and not R[i, i] > zero:
                    c = 3
                elif c == 0 and R[i, i] > cov_cap * C0[i, i]:
                    c = 2
            if not np.all(np.isfinite(a)):
                c = 1
            if c == 0:
                lv = np.exp(a[il]) if logf else a[il]
                if form == 0 or form == 1 or form == 5:
                    if not np.abs(lv) >= ekf_floor * ref:
                        c = 4
                elif not (lv > zero and lv >= level_floor * last_pos):
                    c = 4
            if c == 0:
                # Cholesky: a non-positive pivot = not positive definite
                for j in range(n):
                    d = R[j, j]
                    for k in range(j):
                        d -= L[j, k] * L[j, k]
                    if not d > zero:
                        c = 3
                        break
                    d = np.sqrt(d)
                    L[j, j] = d
                    for i in range(j + 1, n):
                        acc = R[i, j]
                        for k in range(j):
                            acc -= L[i, k] * L[j, k]
                        L[i, j] = acc / d
            if c == 0:
                break
            cause[t] = c
            m[:] = zero
            C[:, :] = C0
            if logf:
                m[il] = np.log(last_pos)
                C[il, il] = one / (last_pos * last_pos)
            else:
                m[il] = last_pos
            ref = last_pos
        S = beta / alpha
        if form == 4:
            # unscented transform of the observation with the actual covariance S R
            P = S * R
            L[:, :] = zero
            for j in range(n):
                d = P[j, j]
                for k in range(j):
                    d -= L[j, k] * L[j, k]
                d = np.sqrt(d) if d > zero else zero
                L[j, j] = d
                for i in range(j + 1, n):
                    acc = P[i, j]
                    for k in range(j):
                        acc -= L[i, k] * L[j, k]
                    L[i, j] = acc / d if d > zero else zero
            kap = one * (3 - n)
            scl = np.sqrt(n + kap)
            w0 = kap / (n + kap)
            wi = one / (2 * (n + kap))
            Xs[0] = a
            for i in range(n):
                Xs[1 + i] = a + scl * L[:, i]
                Xs[1 + n + i] = a - scl * L[:, i]
            for k in range(2 * n + 1):
                Ys[k] = Fl @ Xs[k] + np.exp(Xs[k, il])
            ft = w0 * Ys[0]
            for k in range(1, 2 * n + 1):
                ft += wi * Ys[k]
            pyy = w0 * (Ys[0] - ft) ** 2
            pxy = w0 * (Ys[0] - ft) * (Xs[0] - a)
            for k in range(1, 2 * n + 1):
                pyy += wi * (Ys[k] - ft) ** 2
                pxy = pxy + wi * (Ys[k] - ft) * (Xs[k] - a)
            qs = pyy / S + one
            Pxy = pxy / S
        else:
            H = Fl.copy()
            if logf:
                lev = np.exp(a[il])
                H[il] = lev
                ft = Fl @ a + lev
            else:
                H[il] = one
                ft = H @ a
            Pxy = R @ H
            qs = H @ Pxy + one
        f[t] = ft
        q[t] = S * qs
        if not np.isfinite(yt):
            m = a.copy()
            C = R.copy()
            continue
        err = yt - ft
        e[t] = err / np.sqrt(S * qs)
        A = Pxy / qs
        mn = a + A * err
        C = R - np.outer(A, A) * qs
        C = half * (C + C.T)
        if form == 2 or form == 6:
            d = mn[il] - a[il]
            if d < zero:
                new = a[il] * np.exp(d / a[il])
                if C[il, il] > zero:
                    mn = mn + C[:, il] / C[il, il] * (new - mn[il])
                mn[il] = new
            if form == 2:
                K = C[:, il] / (C[il, il] + level_anchor)
                mn = mn + K * (yt - mn[il])
                C = C - np.outer(K, C[il, :])
                C = half * (C + C.T)
        if form == 5 and C[il, il] > zero:
            sd = np.sqrt(S * C[il, il])
            z = mn[il] / sd
            # truncated normal on (0, inf): lambda = phi(z) / Phi(z)
            phi = np.exp(-half * z * z) / np.sqrt(2 * np.pi * one)
            Phi = half * (one + _erf(z / np.sqrt(2 * one)))
            if Phi > 1e-300:
                lam = phi / Phi
                mt = mn[il] + sd * lam
                vr = one - lam * (lam + z)
                g = C[:, il] / C[il, il]
                mn = mn + g * (mt - mn[il])
                C = C - np.outer(C[:, il], C[:, il]) / C[il, il] * (one - vr)
                C = half * (C + C.T)
        m = mn
        alpha = alpha + half
        beta = beta + half * err * err / qs
        if yt > zero:
            last_pos = yt


def _erf(x):
    """erf(x) with numpy operations only (series for |x| < 2, continued fraction above)."""
    ax = np.abs(x)
    one = ax / ax if ax > 0 else ax + 1.0
    if ax < 2.0:
        term = ax
        total = ax
        x2 = ax * ax
        for k in range(1, 120):
            term = term * (-x2) / k
            add = term / (2 * k + 1)
            total += add
            if np.abs(add) < 1e-21 * np.abs(total):
                break
        r = 2.0 / np.sqrt(np.pi * one) * total
    else:
        cf = ax
        for k in range(60, 0, -1):
            cf = ax + (k / 2.0) / cf
        r = one - np.exp(-ax * ax) / np.sqrt(np.pi * one) / cf
    return r if x >= 0.0 else -r


_erf_jit = numba.njit(cache=False)(_erf)


def _jit():
    import types

    g = dict(candidate_filter.__globals__)
    g["_erf"] = _erf_jit
    fn = types.FunctionType(candidate_filter.__code__, g, "candidate_filter_jit")
    return numba.njit(cache=False)(fn)


candidate_filter_jit = _jit()


def run_candidate(y, form: str, omega: float, *, harmonics: int = 2, delta: float = 0.67, prior=(2.0, 1e-3),
                  mu_var_max: float = 10.0, level_floor: float = 1e-6, cov_cap: float = 1e10,
                  ekf_floor: float = 1e-12, level_anchor: float = 100.0, dtype=np.float64):
    """Run a candidate; float64 through numba, any other dtype in plain Python.

    Returns ``f, q, e, cause`` (arrays of ``dtype``; cause int8, 0 where none).
    """
    x = np.ascontiguousarray(y, dtype=dtype)
    n = 2 * harmonics + 2
    C0 = np.eye(n, dtype=dtype)
    N = x.size
    f, q, e = np.empty(N, dtype), np.empty(N, dtype), np.empty(N, dtype)
    cause = np.zeros(N, np.int8)
    args = (FORMS[form], float(omega), int(harmonics), float(delta), float(prior[0]), float(prior[1]),
            float(mu_var_max), float(level_floor), float(cov_cap), float(ekf_floor), float(level_anchor))
    fn = candidate_filter_jit if dtype is np.float64 else candidate_filter
    fn(x, C0, f, q, e, cause, *args)
    return f, q, e, cause
