"""Helpers for the grandata.sim tests: tiny scenes, two-disk collisions, independent checks.

Everything here is deliberately small (tens of particles, a few thousand steps) so that the
default suite of grandata.sim stays within its budget.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from grandata.sim import Scene
from grandata.sim.layer import Layer
from grandata.sim.setup import Packing, TYPE_BOTTOM, TYPE_LARGE, TYPE_SMALL, TYPE_TOP


def tiny_scene(**tables) -> Scene:
    """A 40-particle layer, 6 d wide, quick to prepare (under a second).

    Keyword arguments are merged into the tables (``protocol={"frames": 50}``).
    """
    base = Scene(name="tiny").replace(
        geometry={"n_particles": 40, "width": 6.0},
        protocol={"frames": 60, "transient": 20.0},
        loading={"preload": 0.2},
        store={"velocities": True, "tangential_forces": True, "rotations": True,
               "chunk_frames": 20},
    )
    return base.replace(**tables) if tables else base


def two_disk_packing(r1: float, r2: float, gap: float = 0.05, *, wall: bool = False) -> Packing:
    """Two disks on the x axis, ``gap`` apart, in a wide box, far from both wall rows.

    The walls required by the scene geometry are rows at the bottom and top of a tall box,
    out of reach. With ``wall=True`` the second disk is a bottom-wall particle (frozen).
    """
    width = 40.0
    nw = 40
    xw = np.arange(nw) + 0.5
    x0 = 10.0
    xs = np.array([x0, x0 + r1 + r2 + gap])
    ys = np.array([20.0, 20.0])
    x = np.concatenate([xs, xw, xw])
    y = np.concatenate([ys, np.zeros(nw), np.full(nw, 40.0)])
    radius = np.concatenate([[r1, r2], np.full(2 * nw, 0.5)])
    types = [TYPE_LARGE if r1 > 0.5 else TYPE_SMALL, TYPE_LARGE if r2 > 0.5 else TYPE_SMALL]
    atype = np.concatenate([types, np.full(nw, TYPE_BOTTOM), np.full(nw, TYPE_TOP)]).astype(np.int32)
    if wall:
        # move a bottom-wall particle next to disk 1 and take disk 2 out of the way
        atype[1] = TYPE_SMALL
        x[2 + 5], y[2 + 5] = xs[1], 20.0
        y[1] = 30.0
    return Packing(x=x, y=y, radius=radius, mass=(radius / 0.5) ** 2, atom_type=atype,
                   width=width, ylo=-1.5, yhi=41.5)


def collision_scene(dt: float = 0.001, **material) -> Scene:
    """Scene whose geometry matches :func:`two_disk_packing` (2 disks, walls of 40)."""
    return Scene(name="collision").replace(
        geometry={"n_particles": 2, "width": 40.0, "large_fraction": 0.0},
        protocol={"dt": dt}, material=material or {})


def collide(r1: float = 0.5, r2: float = 0.5, *, dt: float = 0.001, wall: bool = False,
            speed: float = 0.2, **material) -> dict[str, float]:
    """Head-on collision through grandata's LAMMPS set-up; contact time and restitution.

    Disk 0 moves towards disk 1 (or a frozen wall particle) at ``speed``; the contact
    lasts while LAMMPS lists the pair in ``compute pair/local ... cutoff radius``. Returns
    ``{"duration", "restitution", "min_fn", "max_fn"}`` (duration in tau_c).
    """
    scene = collision_scene(dt, **material)
    pk = two_disk_packing(r1, r2, wall=wall)
    layer = Layer.from_packing(scene, pk)
    try:
        lmp = layer.lmp
        lmp.command("velocity all set 0 0 0")
        if wall:
            lmp.command(f"set atom 1 vx {speed!r}")
            partner = 2 + 5 + 1  # LAMMPS id of the wall particle next to disk 1
        else:
            lmp.commands_list([f"set atom 1 vx {speed / 2!r}", f"set atom 2 vx {-speed / 2!r}"])
            partner = 2
        layer.run(0, setup_=True)
        steps_in = 0
        started = False
        fn_min, fn_max = math.inf, 0.0
        for _ in range(int(20.0 / dt)):
            layer.run(1)
            i, j, fn, _ft = layer.contacts()
            touching = bool(np.any(((i == 0) & (j == partner - 1)) | ((j == 0) & (i == partner - 1))))
            if touching:
                started = True
                steps_in += 1
                fn_min, fn_max = min(fn_min, float(fn.min())), max(fn_max, float(fn.max()))
            elif started:
                break
        fr = layer.frame()
        if wall:
            v_rel_after = -fr.vx[0]
        else:
            v_rel_after = fr.vx[1] - fr.vx[0]
        return {"duration": steps_in * dt, "restitution": v_rel_after / speed,
                "min_fn": fn_min, "max_fn": fn_max}
    finally:
        layer.close()


def minimum_image(dx: np.ndarray, width: float) -> np.ndarray:
    """Minimum-image convention along a periodic axis."""
    return dx - width * np.round(dx / width)


def wall_forces(layer: Layer) -> tuple[float, float]:
    """Vertical contact force on the top and on the bottom wall, from LAMMPS' pair forces.

    Recomputed from the positions (normal direction) and ``compute pair/local`` (normal
    force ``force`` and tangential components ``p1 p2``, acting on the first atom of the
    pair), independently of grandata's frame extraction.
    """
    from lammps import LMP_STYLE_LOCAL, LMP_TYPE_ARRAY

    lmp = layer.lmp
    if not getattr(layer, "_test_forces", False):
        lmp.command("compute testforces all pair/local force p1 p2 cutoff radius")
        layer._test_forces = True
    layer.run(0, setup_=True)
    a = lmp.numpy.extract_compute("testforces", LMP_STYLE_LOCAL, LMP_TYPE_ARRAY)
    pp = lmp.numpy.extract_compute("pairs", LMP_STYLE_LOCAL, LMP_TYPE_ARRAY).astype(int) - 1
    fr = layer.frame()
    dx = minimum_image(fr.x[pp[:, 0]] - fr.x[pp[:, 1]], layer.width)
    dy = fr.y[pp[:, 0]] - fr.y[pp[:, 1]]
    r = np.hypot(dx, dy)
    fy_on_first = a[:, 0] * dy / r + a[:, 2]
    f = np.zeros(layer.n)
    np.add.at(f, pp[:, 0], fy_on_first)
    np.add.at(f, pp[:, 1], -fy_on_first)
    role = layer_roles(layer)
    return float(f[role == 2].sum()), float(f[role == 1].sum())


def layer_roles(layer: Layer) -> np.ndarray:
    """Roles (0 system, 1 bottom, 2 top) of a layer's particles."""
    from grandata.sim.setup import roles

    return roles(layer.atom_type)


def rm_run(path: Path) -> None:
    """Remove a run and its side folders (parts, checkpoints)."""
    import shutil

    for p in (path, path.with_name(path.name + ".parts"), path.with_name(path.name + ".lammps"),
              path.with_name(path.name + ".tmp")):
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def resting_stack_wall_forces(n_particles: int = 60, width: float = 8.0,
                              samples: int = 20) -> tuple[float, float]:
    """Mean vertical contact force on the top and on the bottom wall of a resting stack.

    No spring: the layer is compressed (with drag) and relaxed under the pressure, then
    :func:`wall_forces` is sampled every 50 steps. Used by the test and by the benchmark.
    """
    from grandata.sim.prepare import relax_layer as _relax
    from grandata.sim.setup import initial_packing

    scene = tiny_scene(loading={"k_spring": 0.0, "v_spring": 0.0, "preload": 0.0},
                       geometry={"n_particles": n_particles, "width": width},
                       protocol={"relax_ratio": 1e-6})
    with Layer.from_packing(scene, initial_packing(scene)) as layer:
        layer.set_drag(0.05)
        _relax(layer, 1e-6, 5000.0, "compression", lambda s: None)
        layer.set_drag(0.0)
        _relax(layer, 1e-6, 5000.0, "relaxation", lambda s: None)
        tops, bottoms = [], []
        for _ in range(samples):
            layer.run(50)
            top, bottom = wall_forces(layer)
            tops.append(top)
            bottoms.append(bottom)
    return float(np.mean(tops)), float(np.mean(bottoms))
