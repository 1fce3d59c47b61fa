"""The contact model: a non-attractive linear spring-dashpot, calibrated by a binary collision.

The paper (sec. II.A) fixes the model by its unit of time: the binary collision time
``tau_c`` of two small disks (mass m, reduced mass m/2), restitution ``e_n = 0.5``, and
writes ``k_n = m pi^2 / (2 tau_c^2)``. That formula is the *undamped* half-period; with the
damping needed for ``e_n = 0.5`` the collision lasts longer. grandata keeps the definition
(the unit of time is the collision time) and makes it exact:

* the normal force is ``F_n = max(0, k_n delta + eta_n d(delta)/dt)`` (LAMMPS ``pair_style
  granular`` with ``hooke``, ``damping coeff_restitution`` and ``limit_damping``): a contact
  never pulls, so the stored ``fn`` is a non-negative magnitude by construction;
* the damping ratio ``zeta`` is chosen so that the restitution of a binary collision *with
  that clipping* is ``e_n`` (:func:`damping_ratio`), and LAMMPS is given the coefficient
  ``e_lammps`` that produces this ``zeta`` (:func:`lammps_restitution`);
* ``k_n`` (unless the scene gives a number) is chosen so that the small-small collision
  lasts exactly ``tau_c`` (:func:`collision_stiffness`).

For the paper's values this gives ``k_n = 5.2030 m/tau_c^2`` instead of ``pi^2/2 = 4.9348``.
Measured through LAMMPS (tests/sim/test_contact_model.py): with the literal ``pi^2/2`` and
LAMMPS' coefficient 0.5, the collision lasts 1.019 tau_c with restitution 0.551 (clipped)
or 1.023 tau_c with restitution 0.500 but an attractive force of -30 % of the peak at the
end of the contact (unclipped); the calibrated model gives 1.000 and 0.500.

All functions are closed-form solutions of the collision ODE
``m_eff delta'' = -max(0, k_n delta + eta_n delta')`` with ``zeta = eta_n / (2 sqrt(k_n m_eff))``.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


__all__ = ["Collision", "collision", "damping_ratio", "lammps_restitution",
           "collision_stiffness", "max_angular_frequency", "stable_dt", "STABILITY_OMEGA_DT"]

#: stability limit: grandata refuses ``omega_max * dt > STABILITY_OMEGA_DT``. Velocity-Verlet
#: is unstable at ``omega dt >= 2`` for an undamped spring; half of that keeps a margin for
#: the velocity-dependent damping and the first-order tangential history.
STABILITY_OMEGA_DT = 1.0


@dataclass(frozen=True)
class Collision:
    """Outcome of a head-on binary collision in the clipped spring-dashpot model.

    Attributes
    ----------
    restitution
        Ratio of the separation speed to the approach speed.
    duration
        Time during which the disks overlap, in units of ``sqrt(m_eff / k_n)``.
    force_zero_time
        Time at which the (unclipped) force reaches zero; afterwards the disks separate
        freely until the overlap closes, in units of ``sqrt(m_eff / k_n)``.
    """

    restitution: float
    duration: float
    force_zero_time: float


def collision(zeta: float) -> Collision:
    """Solve a head-on collision of the non-attractive linear spring-dashpot.

    Parameters
    ----------
    zeta
        Damping ratio ``eta_n / (2 sqrt(k_n m_eff))``, in ``[0, 1)``.

    Returns
    -------
    Collision
        Restitution and duration (in units of ``sqrt(m_eff/k_n)``).

    Notes
    -----
    With ``w = sqrt(1 - zeta^2)`` and unit approach speed, the overlap is
    ``delta(t) = exp(-zeta t) sin(w t) / w`` while the force is repulsive. The force
    ``delta + 2 zeta delta'`` vanishes at ``w t1 = pi - atan2(2 zeta w, 1 - 2 zeta^2)``; from
    then on the clipped force is zero and the disks fly apart at ``-delta'(t1)``, so
    ``e = -delta'(t1)`` and the contact ends at ``t1 + delta(t1) / e``.
    """
    if not 0.0 <= zeta < 1.0:
        raise ValueError(f"zeta: damping ratio must be in [0, 1), got {zeta}")
    w = math.sqrt(1.0 - zeta * zeta)
    phase = math.pi - math.atan2(2.0 * zeta * w, 1.0 - 2.0 * zeta * zeta)
    t1 = phase / w
    decay = math.exp(-zeta * t1)
    delta = decay * math.sin(phase) / w
    speed = -decay * (math.cos(phase) - zeta / w * math.sin(phase))
    return Collision(restitution=speed, duration=t1 + delta / speed, force_zero_time=t1)


def damping_ratio(e_n: float) -> float:
    """Damping ratio whose clipped binary collision has restitution ``e_n``.

    Parameters
    ----------
    e_n
        Target restitution coefficient, in ``(e_min, 1]`` with ``e_min = exp(-2) = 0.1353`` (the
        restitution at critical damping of the clipped model).

    Returns
    -------
    float
        ``zeta`` such that ``collision(zeta).restitution == e_n`` (to 1e-14).
    """
    if not 0.0 < e_n <= 1.0:
        raise ValueError(f"e_n: restitution must be in (0, 1], got {e_n}")
    if e_n == 1.0:
        return 0.0
    hi = 1.0 - 1e-9
    e_min = collision(hi).restitution
    if e_n <= e_min:
        raise ValueError(f"e_n = {e_n} is below the smallest restitution of a non-attractive "
                         f"spring-dashpot ({e_min:.4f}, critical damping)")
    return float(brentq(lambda z: collision(z).restitution - e_n, 0.0, hi, xtol=1e-15,
                        rtol=1e-15))


def brentq(f: Callable[[float], float], a: float, b: float, *, xtol: float,
           rtol: float, maxiter: int = 100) -> float:
    """:func:`scipy.optimize.brentq` (the same compiled kernel, hence the same root to the
    last bit), without importing the ``scipy.optimize`` package.

    Every scene resolves its default ``k_n`` through :func:`damping_ratio`; importing
    ``scipy.optimize`` loads some 500 modules (1.5 s on a loaded machine), which would make
    reading a scene slow (issue 25, item 3). The kernel, ``scipy.optimize._zeros``, is one
    extension module that needs nothing else: it is loaded alone from scipy's install (and
    not registered in :data:`sys.modules`). Should a scipy release move it, the public
    function is used. ``tests/test_config.py`` checks that both give the same bits.
    """
    kernel = _zeros_kernel()
    if kernel is None:
        from scipy.optimize import brentq as scipy_brentq

        return scipy_brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=maxiter)
    return kernel._brentq(f, a, b, xtol, rtol, maxiter, (), False, True)


@functools.cache
def _zeros_kernel() -> Any:
    """scipy's compiled ``_zeros`` module, loaded alone (None if it cannot be)."""
    import importlib.machinery
    import importlib.util
    import sys

    name = "scipy.optimize._zeros"
    if name in sys.modules:
        return sys.modules[name]
    try:
        root = importlib.util.find_spec("scipy")
        folder = Path(root.origin).parent / "optimize"
        files = sorted(p for p in folder.glob("_zeros.*")
                       if p.name.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES)))
        loader = importlib.machinery.ExtensionFileLoader(name, str(files[0]))
        module = importlib.util.module_from_spec(importlib.util.spec_from_loader(name, loader))
        loader.exec_module(module)
        sys.modules.pop(name, None)  # scipy.optimize, if imported later, loads its own
        return module if callable(getattr(module, "_brentq", None)) else None
    except Exception:  # any failure: the public function (the same result)
        return None


def lammps_restitution(zeta: float) -> float:
    """The ``e`` to give LAMMPS' ``damping coeff_restitution`` for damping ratio ``zeta``.

    LAMMPS sets ``eta_n = sqrt(4 m_eff k_n / (1 + (pi / ln e)^2))``, i.e.
    ``zeta = 1 / sqrt(1 + (pi / ln e)^2)``; inverted: ``e = exp(-pi zeta / sqrt(1 - zeta^2))``.
    It scales with the pair's reduced mass, so every pair type gets the same restitution.
    """
    if not 0.0 <= zeta < 1.0:
        raise ValueError(f"zeta: damping ratio must be in [0, 1), got {zeta}")
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))


def collision_stiffness(e_n: float, tau_c: float = 1.0, m_eff: float = 0.5) -> float:
    """Normal stiffness for which a collision of reduced mass ``m_eff`` lasts ``tau_c``.

    ``k_n = m_eff (T(zeta) / tau_c)^2`` with ``T`` the dimensionless duration of
    :func:`collision` and ``zeta = damping_ratio(e_n)``. For ``e_n = 0.5``, ``tau_c = 1``,
    ``m_eff = 1/2``: ``k_n = 5.2030``; the paper's undamped formula gives ``pi^2/2``.
    """
    if tau_c <= 0 or m_eff <= 0:
        raise ValueError(f"tau_c and m_eff must be > 0, got {tau_c}, {m_eff}")
    t = collision(damping_ratio(e_n)).duration
    return m_eff * (t / tau_c) ** 2


def max_angular_frequency(k_n: float, k_t: float, m_eff_min: float = 0.5) -> float:
    """Largest angular frequency of a contact mode, ``max(sqrt(k_n/m), sqrt(3 k_t/m))``.

    The tangential mode of two disks that may roll is stiffer than its spring alone: the
    contact point moves with ``v + omega r`` and a uniform disk (``I = m r^2 / 2``) has
    tangential effective mass ``m_eff / 3``.
    """
    return max(math.sqrt(k_n / m_eff_min), math.sqrt(3.0 * k_t / m_eff_min))


def stable_dt(k_n: float, k_t: float, m_eff_min: float = 0.5) -> float:
    """Largest time step grandata accepts: ``STABILITY_OMEGA_DT / omega_max``."""
    return STABILITY_OMEGA_DT / max_angular_frequency(k_n, k_t, m_eff_min)
