"""Independent reference implementations for the models tests (nothing here calls grandata's filters).

* :func:`numpy_dlm` — the discount-factor DLM / EKF with unknown variance written the
  textbook way (West & Harrison's *unscaled* form with n_t, S_t and numpy matrix algebra),
  where grandata's kernel uses the scaled form in a numba loop;
* :func:`pybats_filter` — pybats' normal DLM with the whole-matrix discount;
* :func:`statsmodels_fixed` — statsmodels' Kalman filter with known W and V.
"""
from __future__ import annotations

import math
import warnings

import numpy as np


def paper_matrices(trend: str, harmonics: int, omega: float):
    """G and F of the paper's models, written out by hand (state: harmonic pairs, then trend)."""
    n = 2 * harmonics + (1 if trend == "level" else 2)
    G = np.zeros((n, n))
    F = np.zeros(n)
    for i in range(harmonics):
        w = (i + 1) * omega
        G[2 * i, 2 * i] = math.cos(w)
        G[2 * i, 2 * i + 1] = math.sin(w)
        G[2 * i + 1, 2 * i] = -math.sin(w)
        G[2 * i + 1, 2 * i + 1] = math.cos(w)
        F[2 * i] = 1.0
    j = 2 * harmonics
    if trend == "level":
        G[j, j] = 1.0
        F[j] = 1.0
    else:
        G[j, j] = 1.0  # slope (or log-rate)
        G[j + 1, j + 1] = 1.0
        if trend == "linear":
            G[j + 1, j] = 1.0
        F[j + 1] = 1.0
    return G, F


def numpy_dlm(y, G, F, m0, C0_scaled, delta, alpha0, beta0, *, exponential=False, i_mu=None, i_lv=None,
              symmetrize=True):
    """Discount DLM / EKF, unknown variance, West & Harrison unscaled form; sample 0 is forecast.

    Prior: theta_0 ~ N(m0, S0 C0_scaled) with S0 = beta0/alpha0, n0 = 2 alpha0.
    Missing samples (NaN): m = a, C = R, nothing else changes.
    ``symmetrize=False`` is the bare textbook update ``C = R - A A' Q``, which loses
    symmetry by ~1/delta a step (tests/models/test_filters_against_references.py: NaN after ~1,460 steps at delta 0.6).
    Returns f, q, e (arrays).
    """
    y = np.asarray(y, float)
    n_obs = 2.0 * alpha0
    S = beta0 / alpha0
    m = np.array(m0, float)
    C = S * np.array(C0_scaled, float)
    F = np.asarray(F, float)
    N = y.size
    f = np.empty(N)
    q = np.empty(N)
    e = np.empty(N)
    for t in range(N):
        if exponential:
            J = G.copy()
            ex = np.exp(m[i_mu])
            J[i_lv, :] = 0.0
            J[i_lv, i_mu] = m[i_lv] * ex
            J[i_lv, i_lv] = ex
            a = G @ m
            a[i_lv] = m[i_lv] * ex
        else:
            J = G
            a = G @ m
        P = J @ C @ J.T
        W = (1 - delta) / delta * P
        R = P + W
        ft = F @ a
        Qt = F @ R @ F + S
        f[t], q[t] = ft, Qt
        if np.isnan(y[t]):
            e[t] = np.nan
            m, C = a, (0.5 * (R + R.T) if symmetrize else R)
            continue
        err = y[t] - ft
        e[t] = err / np.sqrt(Qt)
        A = R @ F / Qt
        S_new = S * (n_obs + err**2 / Qt) / (n_obs + 1)
        m = a + A * err
        C = (S_new / S) * (R - np.outer(A, A) * Qt)
        if symmetrize:
            C = 0.5 * (C + C.T)
        n_obs += 1
        S = S_new
    return f, q, e


def pybats_filter(y, trend: str, harmonics: int, period: int, delta: float, alpha0: float, beta0: float,
                  level0: float, *, delVar: float = 1.0, full: bool = False):
    """pybats' normal DLM (own G and F) with ``Discount = full(delta)``; sample 0 forecast.

    Our state order is (harmonics, trend); pybats' is (trend, harmonics) and its linear
    trend is (level, slope): the prior is permuted accordingly. ``delVar``: pybats' variance
    discount. Returns f, q, e (and pybats' model after the last update if ``full``).
    """
    from pybats.dglm import dlm

    h = harmonics
    n = 2 * h + (1 if trend == "level" else 2)
    omega = 2 * math.pi / period
    G_ours, _ = paper_matrices(trend, h, omega)
    m0 = np.zeros(n)
    m0[-1] = level0
    S0 = beta0 / alpha0
    C0 = S0 * np.eye(n)
    # theta_1 prior (pybats' a0, R0 are the prior of the first observation's state)
    a1 = G_ours @ m0
    R1 = G_ours @ C0 @ G_ours.T / delta
    perm = [2 * h] if trend == "level" else [2 * h + 1, 2 * h]  # pybats trend: (level[, slope])
    perm += list(range(2 * h))
    P = np.zeros((n, n))
    for i, j in enumerate(perm):
        P[i, j] = 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mod = dlm(P @ a1, P @ R1 @ P.T, ntrend=1 if trend == "level" else 2, seasPeriods=[period],
                  seasHarmComponents=[list(range(1, h + 1))], deltrend=delta, delseas=delta,
                  n0=2 * alpha0, s0=S0, delVar=delVar)
        mod.Discount = np.full((n, n), delta)
        N = len(y)
        f = np.empty(N)
        q = np.empty(N)
        for t in range(N):
            mod.update(y[t])
            f[t] = np.ravel(mod.param1)[0]
            q[t] = np.ravel(mod.param2)[0]
    # sanity: pybats built the same G up to the permutation
    assert np.allclose(P.T @ mod.G @ P, G_ours, atol=1e-12)
    e = (np.asarray(y) - f) / np.sqrt(q)
    return (f, q, e, mod) if full else (f, q, e)


def statsmodels_fixed(y, G, F, W, V, a1, P1):
    """statsmodels' Kalman filter with known matrices (``tolerance = 0``: no steady-state switch)."""
    import statsmodels.api as sm

    n = len(F)
    mod = sm.tsa.statespace.MLEModel(np.asarray(y, float), k_states=n)
    mod["design"] = np.asarray(F, float).reshape(1, n)
    mod["transition"] = G
    mod["selection"] = np.eye(n)
    mod["state_cov"] = W
    mod["obs_cov"] = np.array([[V]])
    mod.initialize_known(np.asarray(a1, float), np.asarray(P1, float))
    mod.ssm.tolerance = 0
    res = mod.ssm.filter()
    return np.asarray(res.forecasts[0]), np.asarray(res.forecasts_error_cov[0, 0])


def oscillating(n, omega=0.3, level=0.3, seed=0, noise=0.01, trend=0.0):
    """Level (+ linear trend) + two harmonics with drifting amplitudes + white noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    a1 = 0.05 * (1 + 0.3 * np.sin(2 * np.pi * t / 1500.0))
    return (level + trend * t + a1 * np.sin(omega * t) + 0.4 * a1 * np.sin(2 * omega * t + 1.0)
            + noise * rng.standard_normal(n))


def rel_err(a, b):
    """max |a - b| / max(|b|, tiny) over finite entries of b (NaN patterns must agree)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b)), "NaN patterns differ"
    ok = np.isfinite(b)
    return float(np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(b[ok]), 1e-300)))


def numpy_exponential(y, omega, harmonics, delta, alpha0, beta0, *, form="positive", dtype=np.float64,
                      mu_var_max=10.0, level_floor=1e-6, level_anchor=100.0, ekf_floor=1e-12, cov_cap=1e10,
                      c0=1.0, mu_c0=None, variance_discount=1.0):
    """The exponential-trend EKF (eqs. 10a-b) written out in numpy, in any float dtype.

    Independent of grandata's numba kernel: full-matrix numpy algebra, the Jacobian built
    as a matrix, symmetrized updates (``0.5 (C + C')``), its own guard. ``dtype=np.longdouble``
    runs the same equations in 80-bit arithmetic (the reference for round-off).

    ``form="positive"``: the level's Kalman step d is applied as ``level * exp(d / level)``
    when negative and the other states move by their regression on the level (``C[:, l] /
    C[l, l]`` times the change), then the level is conditioned on the pseudo-observation
    ``y_t`` of variance ``level_anchor`` (a second Kalman update on the level alone); the
    log-rate's prior variance is capped at ``mu_var_max * C0[mu, mu]`` (by scaling its row
    and column), and the filter restarts when the forecast level is below ``level_floor``
    times the last positive sample. ``form="paper"``: the paper's EKF
    with the covariance cap and the ``ekf_floor`` rule. Both restart when the prior
    covariance is not positive definite or a diagonal entry exceeds ``cov_cap`` times its
    initial value. The first positive sample sets the level (NaN outputs before and there).

    Returns f, q, e (arrays of ``dtype``), the re-initialization cause per sample (int8:
    1 non-finite mean, 2 covariance bound, 3 not PD, 4 level lost) and, per sample, the
    quantity the level rule tests *before* any restart there: the forecast level over the
    last positive sample (positive form) or over the level at the last start (paper's).
    """
    dt = dtype
    y = np.asarray(y, dtype=dt)
    h = harmonics
    n = 2 * h + 2
    G = np.zeros((n, n), dtype=dt)
    for i in range(h):
        w = dt(i + 1) * dt(omega)
        c, s = np.cos(w), np.sin(w)
        G[2 * i, 2 * i], G[2 * i, 2 * i + 1] = c, s
        G[2 * i + 1, 2 * i], G[2 * i + 1, 2 * i + 1] = -s, c
    imu, il = 2 * h, 2 * h + 1
    G[imu, imu] = 1
    G[il, il] = 1
    F = np.zeros(n, dtype=dt)
    F[0 : 2 * h : 2] = 1
    F[il] = 1
    C0 = np.eye(n, dtype=dt) * dt(c0)
    if mu_c0 is not None:
        C0[imu, imu] = dt(mu_c0)
    cap = np.diag(C0) * dt(cov_cap)
    N = y.size
    f = np.full(N, np.nan, dtype=dt)
    q = np.full(N, np.nan, dtype=dt)
    e = np.full(N, np.nan, dtype=dt)
    lev = np.full(N, np.nan, dtype=dt)
    cause = np.zeros(N, dtype=np.int8)
    alpha, beta = dt(alpha0), dt(beta0)
    vd = dt(variance_discount)
    inv = dt(1) / dt(delta)
    positive = form == "positive"
    started = False
    m = C = None
    ref = last_pos = last_y = dt(0)

    def predict(m, C):
        ex = np.exp(m[imu])
        J = G.copy()
        J[il, imu] = m[il] * ex
        J[il, il] = ex
        a = G @ m
        a[il] = m[il] * ex
        R = J @ C @ J.T * inv
        R = dt(0.5) * (R + R.T)
        if positive and R[imu, imu] > dt(mu_var_max) * C0[imu, imu]:
            sc = np.sqrt(dt(mu_var_max) * C0[imu, imu] / R[imu, imu])
            R[imu, :] *= sc
            R[:, imu] *= sc
        return a, R

    for t in range(N):
        yt = y[t]
        if not started:
            if np.isfinite(yt) and (yt > 0 or not positive):
                m = np.zeros(n, dtype=dt)
                m[il] = yt
                C = C0.copy()
                ref = abs(yt)
                last_pos = last_y = yt
                started = True
            continue
        a, R = predict(m, C)
        lev[t] = a[il] / (last_pos if positive else ref)
        d = np.diag(R)
        c = 0
        if not np.all(d > 0):
            c = 3
        elif np.any(d > cap):
            c = 2
        if not np.all(np.isfinite(a)):
            c = 1
        if c == 0:
            if positive:
                if not (a[il] > 0 and a[il] >= dt(level_floor) * last_pos):
                    c = 4
            elif not abs(a[il]) >= dt(ekf_floor) * ref:
                c = 4
        if c == 0:
            try:
                np.linalg.cholesky(R.astype(np.float64) if dt is not np.float64 else R)
            except np.linalg.LinAlgError:
                c = 3
        if c:
            cause[t] = c
            m = np.zeros(n, dtype=dt)
            m[il] = last_pos if positive else last_y
            C = C0.copy()
            ref = abs(m[il])
            a, R = predict(m, C)
        ft = F @ a
        RF = R @ F
        qs = F @ RF + 1
        S = beta / alpha
        f[t], q[t] = ft, S * qs
        if not np.isfinite(yt):
            m, C = a, R
            continue
        err = yt - ft
        e[t] = err / np.sqrt(S * qs)
        A = RF / qs
        m = a + A * err
        C = R - np.outer(A, A) * qs
        C = dt(0.5) * (C + C.T)
        if positive:
            if m[il] < a[il]:
                new = a[il] * np.exp((m[il] - a[il]) / a[il])
                m = m + C[:, il] / C[il, il] * (new - m[il])
                m[il] = new
            if np.isfinite(level_anchor):
                K = C[:, il] / (C[il, il] + dt(level_anchor))
                m = m + K * (yt - m[il])
                C = C - np.outer(K, C[il, :])
                C = dt(0.5) * (C + C.T)
        if vd != 1:
            alpha = vd * (alpha + dt(0.5))
            beta = vd * (beta + err * err / (2 * qs))
        else:
            alpha = alpha + dt(0.5)
            beta = beta + err * err / (2 * qs)
        last_y = yt
        if yt > 0:
            last_pos = yt
    return f, q, e, cause, lev
