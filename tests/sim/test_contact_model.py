"""The contact model: closed forms vs a numerical ODE, and binary collisions through LAMMPS.

The "Done when" item of issue 3: a two-disk collision through grandata's LAMMPS set-up
lasts 1.00 +- 0.02 tau_c with restitution 0.50 +- 0.02 (small-small).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from grandata.sim import contact
from _sim_helpers import collide


def _ode_collision(zeta: float) -> tuple[float, float]:
    """Independent reference: integrate m x'' = -max(0, k x + eta x') with scipy (m = k = 1)."""

    def rhs(t, s):
        x, v = s
        return [v, -max(0.0, x + 2 * zeta * v)]

    def leave(t, s):
        return s[0] if t > 1e-9 else 1.0

    leave.terminal, leave.direction = True, -1
    sol = solve_ivp(rhs, (0, 20), [0.0, 1.0], events=leave, rtol=1e-12, atol=1e-14,
                    max_step=1e-3)
    t_end = sol.t_events[0][0]
    v_end = sol.y_events[0][0][1]
    return t_end, -v_end


@pytest.mark.parametrize("zeta", [0.0, 0.1, 0.2552756, 0.5, 0.9])
def test_closed_form_collision_matches_ode(zeta):
    c = contact.collision(zeta)
    t_ref, e_ref = _ode_collision(zeta)
    assert c.duration == pytest.approx(t_ref, rel=1e-6)
    assert c.restitution == pytest.approx(e_ref, rel=1e-6)


def test_calibration_for_the_paper():
    zeta = contact.damping_ratio(0.5)
    assert contact.collision(zeta).restitution == pytest.approx(0.5, abs=1e-12)
    # LAMMPS' coeff_restitution formula, inverted by hand: zeta = 1/sqrt(1 + (pi/ln e)^2)
    e = contact.lammps_restitution(zeta)
    assert 1 / math.sqrt(1 + (math.pi / math.log(e)) ** 2) == pytest.approx(zeta, rel=1e-12)
    k_n = contact.collision_stiffness(0.5)
    # duration in tau_c: T(zeta) sqrt(m_eff / k_n) with m_eff = 1/2
    t_ref, _ = _ode_collision(zeta)
    assert t_ref * math.sqrt(0.5 / k_n) == pytest.approx(1.0, rel=1e-6)
    assert 5.1 < k_n < 5.3  # vs the paper's undamped pi^2/2 = 4.93
    with pytest.raises(ValueError, match="critical damping"):
        contact.damping_ratio(0.1)


@pytest.mark.parametrize("dt", [0.001, 0.02])
def test_two_small_disks_through_lammps(dt):
    r = collide(0.5, 0.5, dt=dt)
    assert r["duration"] == pytest.approx(1.00, abs=0.02)
    assert r["restitution"] == pytest.approx(0.50, abs=0.02)
    assert r["min_fn"] >= 0.0  # the force never pulls (limit_damping)


def test_small_large_and_wall_collisions_have_the_same_restitution():
    # small-large: m_eff = 1 * 1.5625 / 2.5625; duration scales with sqrt(m_eff / (1/2))
    r = collide(0.5, 0.625, dt=0.001)
    m_eff = 1.5625 / 2.5625
    assert r["duration"] == pytest.approx(math.sqrt(m_eff / 0.5), abs=0.02)
    assert r["restitution"] == pytest.approx(0.5, abs=0.02)
    # disk on a frozen wall particle: infinite wall mass, m_eff = 1
    w = collide(0.5, 0.5, dt=0.001, wall=True)
    assert w["duration"] == pytest.approx(math.sqrt(2.0), abs=0.02)
    assert w["restitution"] == pytest.approx(0.5, abs=0.02)


def test_literal_paper_stiffness_is_outside_the_tolerance():
    """Why the default k_n is not pi^2/2: that collision lasts 1.027 tau_c (measured)."""
    r = collide(0.5, 0.5, dt=0.001, k_n=math.pi ** 2 / 2)
    assert r["duration"] > 1.02
    assert r["restitution"] == pytest.approx(0.5, abs=0.01)
    assert np.isfinite(r["max_fn"])
