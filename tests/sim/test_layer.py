"""The LAMMPS layer: contacts listed completely and in order, force balance, Coulomb limit."""
from __future__ import annotations

import numpy as np
import pytest

from grandata.sim.driver import prepare_state
from grandata.sim.layer import Layer
from _sim_helpers import layer_roles, minimum_image, resting_stack_wall_forces, tiny_scene


@pytest.fixture(scope="module")
def sheared(tmp_path_factory):
    """A tiny layer after its preparation and 200 tau_c of shearing."""
    scene = tiny_scene(protocol={"transient": 200.0})
    state = prepare_state(scene, cache_dir=tmp_path_factory.mktemp("cache"))
    layer = Layer.from_restart(scene, state.restart, anchor0=state.meta["anchor0"])
    layer.run(10, setup_=True)
    yield layer
    layer.close()


def test_contacts_are_exactly_the_touching_pairs(sheared):
    """Brute force over all pairs (minimum image in x) vs LAMMPS' contact list."""
    fr = sheared.frame()
    r = sheared.radius
    role = layer_roles(sheared)
    n = sheared.n
    i, j = np.triu_indices(n, 1)
    dx = minimum_image(fr.x[i] - fr.x[j], sheared.width)
    dist = np.hypot(dx, fr.y[i] - fr.y[j])
    touching = (dist < r[i] + r[j]) & ~((role[i] > 0) & (role[j] > 0))
    expected = set(zip(i[touching].tolist(), j[touching].tolist()))
    got = set(zip(np.minimum(fr.contact_i, fr.contact_j).tolist(),
                  np.maximum(fr.contact_i, fr.contact_j).tolist()))
    assert len(got) == len(fr.contact_i)  # each pair once
    assert got == expected
    # normal forces from the overlaps, recomputed by hand: fn = max(0, k_n delta + damping);
    # at rest the damping term is small, so fn ~ k_n delta
    lookup = {p: k for k, p in enumerate(zip(i.tolist(), j.tolist()))}
    k = np.array([lookup[(min(a, b), max(a, b))] for a, b in zip(fr.contact_i, fr.contact_j)])
    delta = (r[i] + r[j] - dist)[k]
    k_n = sheared.scene.material.k_n
    assert np.all(fr.fn >= 0)
    big = fr.fn > 1e-3
    assert np.median(np.abs(fr.fn[big] - k_n * delta[big]) / fr.fn[big]) < 0.05


def test_pair_and_property_computes_list_pairs_in_the_same_order(sheared):
    from lammps import LMP_STYLE_LOCAL, LMP_TYPE_ARRAY, LMP_TYPE_VECTOR

    lmp = sheared.lmp
    fr = sheared.frame()
    dist = lmp.numpy.extract_compute("overlaps", LMP_STYLE_LOCAL, LMP_TYPE_VECTOR)
    pairs = lmp.numpy.extract_compute("pairs", LMP_STYLE_LOCAL, LMP_TYPE_ARRAY).astype(int) - 1
    dx = minimum_image(fr.x[pairs[:, 0]] - fr.x[pairs[:, 1]], sheared.width)
    mine = np.hypot(dx, fr.y[pairs[:, 0]] - fr.y[pairs[:, 1]])
    np.testing.assert_allclose(mine, dist, rtol=0, atol=1e-12)


def test_coulomb_limit_holds_for_every_contact(sheared):
    role = layer_roles(sheared)
    sc = sheared.scene
    worst = 0.0
    n_checked = 0
    for _ in range(30):
        sheared.run(10)
        fr = sheared.frame()
        wall = (role[fr.contact_i] > 0) | (role[fr.contact_j] > 0)
        mu = np.where(wall, sc.material.mu_wall, sc.material.mu)
        assert np.all(fr.ft <= mu * fr.fn * (1 + 1e-12) + 1e-15)
        sliding = fr.fn > 0
        worst = max(worst, float(np.max(fr.ft[sliding] / (mu[sliding] * fr.fn[sliding]))))
        n_checked += fr.fn.size
    assert n_checked > 1000
    assert worst > 0.5  # friction is mobilized, so the check is not vacuous


def test_resting_stack_balances_the_pressure(tmp_path):
    """No spring: the contact force on the top wall (and through the layer on the bottom
    wall) equals p L, recomputed from LAMMPS' pair forces and positions."""
    top, bottom = resting_stack_wall_forces(n_particles=60, width=8.0)
    pl = 0.02 * 8.0  # p L, by hand
    assert top == pytest.approx(pl, rel=0.01)
    assert -bottom == pytest.approx(pl, rel=0.01)


def test_frame_arrays_are_indexed_by_particle(sheared):
    fr = sheared.frame()
    n = sheared.n
    assert fr.x.shape == (n,) and np.all((fr.x >= 0) & (fr.x < sheared.width))
    role = layer_roles(sheared)
    nw = sheared.scene.geometry.n_wall
    assert np.all(role[:40] == 0) and np.all(role[40:40 + nw] == 1) and np.all(role[40 + nw:] == 2)
    # bottom wall frozen on its rows; top-wall particles all move together
    assert np.all(fr.y[role == 1] == 0.0)
    assert np.ptp(fr.vx[role == 2]) == 0.0 and np.ptp(fr.y[role == 2]) < 1e-12
    assert fr.wall_vx == fr.vx[role == 2][0]


def test_spring_anchor_has_the_same_bits_as_lammps(sheared):
    for _ in range(3):
        sheared.run(17)
        assert sheared.anchor(sheared.step) == sheared.lmp.extract_variable("anchor")


def test_snapshot_then_assemble_equals_frame(sheared):
    sheared.run(10)
    a = sheared.frame(omega=True)
    b = sheared.assemble(sheared.snapshot(omega=True))
    for name in ("x", "y", "vx", "vy", "omega", "contact_i", "contact_j", "fn", "ft"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # and the cached numpy views follow LAMMPS' memory: compare with fresh wrapper views
    nl = sheared.nlocal
    np.testing.assert_array_equal(sheared._atom_view("x")[:nl], sheared.lmp.numpy.extract_atom("x")[:nl])
