"""State-space components of the paper's models (section II.C.3).

State layout (as in the paper): harmonic pairs first, ``theta^{2i-1}, theta^{2i}`` for
``i = 1..h``, then the trend block:

===============  ==========================  =========================================
trend            trend states                evolution
===============  ==========================  =========================================
``level``        theta^{2h+1} = level        eq. (7c): constant (noise only)
``linear``       theta^{2h+1} = slope,       eqs. (9a-b): slope constant,
                 theta^{2h+2} = level        level_t = level_{t-1} + slope_{t-1}
``exponential``  theta^{2h+1} = mu (log      eqs. (10a-b): mu constant,
                 rate), theta^{2h+2} = level level_t = level_{t-1} exp(mu_{t-1})
===============  ==========================  =========================================

The paper's eq. (9b) reads ``theta6_t = theta6_{t-1} + theta6_{t-1}``, a typo for
``theta6_{t-1} + theta5_{t-1}`` (a level that doubles each sample would not be a trend).

The observation (eq. 8) sums the first member of every harmonic pair and the level:
``F theta = theta^1 + theta^3 + ... + level``.

Equation numbers are those of the paper's LaTeX source (eq:DLM = 1, eq:observable = 2,
eq:predicted_state = 3, eq:predicted_observation = 4, eqn:W = 5,
eq:standardized_error = 6, eq:wall_model_forecast = 7a-c, the observation function = 8,
eq:perc_model_forecast = 9a-b, eq:w2_model_forecast = 10a-b).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .spec import ResolvedSpec

__all__ = [
    "harmonic_block",
    "level_block",
    "linear_trend_block",
    "exponential_transition",
    "exponential_jacobian",
    "StateSpace",
    "build_state_space",
    "check_state_size",
    "KIND_LINEAR",
    "KIND_EXPONENTIAL",
]

KIND_LINEAR = 0
KIND_EXPONENTIAL = 1


def harmonic_block(omega_i: float) -> np.ndarray:
    """Rotation block of one harmonic pair, paper eqs. (7a-b).

    ``theta^{2i-1}_t = theta^{2i}_{t-1} sin w_i + theta^{2i-1}_{t-1} cos w_i`` and
    ``theta^{2i}_t = theta^{2i}_{t-1} cos w_i - theta^{2i-1}_{t-1} sin w_i``.

    Parameters
    ----------
    omega_i : float
        Frequency of the pair, rad/sample (``i * omega``).

    Returns
    -------
    ndarray, shape (2, 2)
    """
    c, s = math.cos(omega_i), math.sin(omega_i)
    return np.array([[c, s], [-s, c]])


def level_block() -> np.ndarray:
    """Local level, paper eq. (7c): ``theta^5_t = theta^5_{t-1}``. Shape (1, 1)."""
    return np.ones((1, 1))


def linear_trend_block() -> np.ndarray:
    """Linear trend, paper eqs. (9a-b) with the typo fixed.

    State ``(slope, level)``: ``slope_t = slope_{t-1}``,
    ``level_t = level_{t-1} + slope_{t-1}``. Shape (2, 2).
    """
    return np.array([[1.0, 0.0], [1.0, 1.0]])


@numba.njit(cache=True)
def exponential_transition(mu: float, level: float) -> tuple[float, float]:
    """Exponential level, paper eqs. (10a-b): ``(mu, level) -> (mu, level exp(mu))``."""
    return mu, level * math.exp(mu)


@numba.njit(cache=True)
def exponential_jacobian(mu: float, level: float) -> tuple[float, float, float, float]:
    """Jacobian of eqs. (10a-b) at ``(mu, level)``, used by the extended Kalman filter.

    Returns ``(d mu'/d mu, d mu'/d level, d level'/d mu, d level'/d level)``
    ``= (1, 0, level exp(mu), exp(mu))``.
    """
    e = math.exp(mu)
    return 1.0, 0.0, level * e, e


@dataclass(frozen=True)
class StateSpace:
    """Matrices of one model, with a sparse row form of G for the numba kernels.

    Attributes
    ----------
    G : ndarray (n, n)
        Evolution matrix (for the exponential model: the linear rows, with the
        trend rows filled at ``mu = 0, level = 1``; the kernel refills them from the
        Jacobian each step).
    F : ndarray (n,)
        Observation vector (eq. 8).
    m0 : ndarray (n,)
        Prior mean of theta_0 with the level entry set to ``level0`` (0 if unknown yet).
    C0 : ndarray (n, n)
        Prior scaled covariance (in units of the observation variance).
    kind : int
        KIND_LINEAR or KIND_EXPONENTIAL.
    i_level, i_mu : int
        Index of the level state and of the log-rate (-1 if none).
    names : tuple of str
        State names.
    gc, gv : ndarrays (n, 2)
        Columns and values of the (at most two) non-zeros of each row of G.
    dense : bool
        True if some row of G has more than two non-zeros (dense kernel path).
    fidx, fval : ndarrays
        Non-zeros of F.
    """

    G: np.ndarray
    F: np.ndarray
    m0: np.ndarray
    C0: np.ndarray
    kind: int
    i_level: int
    i_mu: int
    names: tuple[str, ...]
    gc: np.ndarray
    gv: np.ndarray
    dense: bool
    fidx: np.ndarray
    fval: np.ndarray

    @property
    def n(self) -> int:
        return self.F.size


def two_term_rows(G: np.ndarray, pattern: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """Columns and values of the (at most two) non-zeros of each row of G.

    Returns ``(gc, gv)`` of shapes (n, 2) (a row with one non-zero repeats its column
    with value 0), or None if a row has more than two non-zeros (the kernel then uses
    the dense product). ``pattern`` (boolean, like G) fixes which entries count.
    """
    G = np.asarray(G, dtype=float)
    n = G.shape[0]
    pat = (G != 0) if pattern is None else np.asarray(pattern, dtype=bool)
    gc = np.zeros((n, 2), dtype=np.int64)
    gv = np.zeros((n, 2))
    for i in range(n):
        z = np.flatnonzero(pat[i])
        if z.size > 2:
            return None
        if z.size == 0:
            gc[i] = (i, i)
            continue
        gc[i] = (z[0], z[-1])
        gv[i, 0] = G[i, z[0]]
        gv[i, 1] = G[i, z[1]] if z.size == 2 else 0.0
    return gc, gv


def from_matrices(G: np.ndarray, F: np.ndarray, m0: np.ndarray, C0: np.ndarray, *,
                  kind: int = KIND_LINEAR, i_level: int = -1, i_mu: int = -1,
                  names: tuple[str, ...] | None = None) -> StateSpace:
    """Wrap matrices (e.g. for a fixed-parameter Kalman filter) as a StateSpace."""
    G = np.ascontiguousarray(G, dtype=float)
    F = np.ascontiguousarray(np.ravel(F), dtype=float)
    n = F.size
    if G.shape != (n, n):
        raise ValueError(f"G must be ({n}, {n}) to match F, got {G.shape}")
    m0 = np.ascontiguousarray(np.ravel(m0), dtype=float)
    C0 = np.ascontiguousarray(C0, dtype=float)
    if m0.shape != (n,) or C0.shape != (n, n):
        raise ValueError(f"m0 must be ({n},) and C0 ({n}, {n}); got {m0.shape} and {C0.shape}")
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(F)) and np.all(np.isfinite(m0)) and np.all(np.isfinite(C0))):
        raise ValueError("G, F, m0 and C0 must be finite")
    pattern = G != 0
    if kind == KIND_EXPONENTIAL:
        pattern[i_level] = False
        pattern[i_level, i_mu] = pattern[i_level, i_level] = True
    tt = two_term_rows(G, pattern)
    if tt is None:
        if kind == KIND_EXPONENTIAL:
            raise ValueError("the exponential model needs at most two non-zeros per row of G")
        gc, gv, dense = np.zeros((n, 2), dtype=np.int64), np.zeros((n, 2)), True
    else:
        (gc, gv), dense = tt, False
        if kind == KIND_EXPONENTIAL:
            gc[i_level] = (i_mu, i_level)
    fidx = np.flatnonzero(F).astype(np.int64)
    return StateSpace(G=G, F=F, m0=m0, C0=C0, kind=kind, i_level=i_level, i_mu=i_mu,
                      names=names or tuple(f"theta{i + 1}" for i in range(n)),
                      gc=gc, gv=gv, dense=dense, fidx=fidx, fval=F[fidx].copy())


#: n x n matrices the filter holds at once (G, C, R, the gain, temporaries; measured: ~10)
_MATRICES = 16


def check_state_size(name: str | None, harmonics: int, n: int) -> None:
    """Refuse a state the filter's matrices would not fit in memory (issue 21, item 6)."""
    from grandata.limits import human_bytes, memory_budget

    need, budget = 8.0 * _MATRICES * n * n, memory_budget()
    if need > budget:
        raise ValueError(f"{f'[models.{name}] ' if name else ''}harmonics = {harmonics}: a state of {n:,} "
                         f"components needs about {human_bytes(need)} for the filter's "
                         f"matrices, more than the {human_bytes(budget)} of memory this machine can give "
                         f"now (the paper uses 2 harmonics)")


def build_state_space(rs: ResolvedSpec, level0: float | None = None) -> StateSpace:
    """Assemble G, F, m0, C0 of a resolved spec (paper eqs. 7-10).

    Parameters
    ----------
    rs : ResolvedSpec
        The resolved model specification.
    level0 : float, optional
        Prior mean of the level (``rs.spec.level0`` if None, else 0: the filter sets it
        from the first finite sample).

    Notes
    -----
    The prior is ``theta_0 | sigma^2 ~ N(m0, sigma^2 C0)`` with ``m0`` zero except the
    level and ``C0 = c0 I`` (paper: ``c0 = 1``). For the exponential trend under the
    scale-free prior, the log-rate's entry is ``mu_prior_var / S0`` (``S0 = beta0 /
    alpha0``) so that the prior variance of the dimensionless rate does not scale with
    the data.
    """
    spec = rs.spec
    h = spec.harmonics
    n = spec.n_state
    check_state_size(spec.name, h, n)
    G = np.zeros((n, n))
    names: list[str] = []
    for i in range(1, h + 1):
        G[2 * i - 2 : 2 * i, 2 * i - 2 : 2 * i] = harmonic_block(i * rs.omega)
        names += [f"harmonic{i}_cos", f"harmonic{i}_sin"]
    F = np.zeros(n)
    F[0 : 2 * h : 2] = 1.0
    j = 2 * h
    kind, i_mu = KIND_LINEAR, -1
    if spec.trend == "level":
        G[j, j] = 1.0
        i_level = j
        names.append("level")
    elif spec.trend == "linear":
        G[j : j + 2, j : j + 2] = linear_trend_block()
        i_level = j + 1
        names += ["slope", "level"]
    else:
        G[j, j] = 1.0
        G[j + 1, j] = 1.0  # Jacobian at mu = 0, level = 1 (refilled each step)
        G[j + 1, j + 1] = 1.0
        kind, i_mu, i_level = KIND_EXPONENTIAL, j, j + 1
        names += ["log_rate", "level"]
    F[i_level] = 1.0
    m0 = np.zeros(n)
    lv = spec.level0 if level0 is None else level0
    m0[i_level] = 0.0 if lv is None else float(lv)
    C0 = np.eye(n) * spec.c0
    if kind == KIND_EXPONENTIAL and rs.scale_free:
        S0 = rs.beta0 / rs.alpha0
        C0[i_mu, i_mu] = spec.mu_prior_var / S0
    return from_matrices(G, F, m0, C0, kind=kind, i_level=i_level, i_mu=i_mu, names=tuple(names))
