"""The LAMMPS set-up of a scene: initial placement and input commands.

Particles (ids 1..N in LAMMPS, index = id - 1 in grandata) come in this order: the
``n_particles`` system particles, then the bottom-wall row, then the top-wall row. Atom
types: 1 small system, 2 large system, 3 bottom wall, 4 top wall (all wall particles are
small). Groups: ``system`` (1, 2), ``bottom`` (3), ``top`` (4), ``mobile`` (1, 2, 4).

Integration: system particles by ``fix nve/sphere disc`` (translation and rotation of
disks, ``I = m r^2 / 2``); the bottom wall is frozen (``fix freeze``: it never moves and
LAMMPS treats it as infinitely heavy in the contact damping); the top wall translates with
``fix nve`` (no rotation) under ``fix aveforce``, which gives every top-wall particle the
same force (the average of the contact forces on the row plus the load / n_wall), so the
row moves as one rigid body of mass ``wall_mass`` (default ``n_wall m``; each top-wall
particle weighs ``wall_mass / n_wall``). The load is ``-p L`` in y and, once the
spring has started, ``k_s (x_anchor(t) - x_cm)`` in x with ``x_anchor(t) = x_anchor0 +
v_spring t`` (``t = step dt``, the step counter is reset to 0 when the spring starts);
before that, the x load is zero (the wall is free to slide, rigidly).
Wall-wall pairs are excluded from the neighbour list.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grandata.sim.scene import Scene

__all__ = ["Packing", "initial_packing", "write_data_file", "base_commands",
           "interaction_commands", "integration_commands", "spring_commands", "roles",
           "TYPE_SMALL", "TYPE_LARGE", "TYPE_BOTTOM", "TYPE_TOP", "NEIGHBOR_SKIN"]

TYPE_SMALL, TYPE_LARGE, TYPE_BOTTOM, TYPE_TOP = 1, 2, 3, 4
#: neighbour-list skin (d); contacts are pairs closer than r_i + r_j
NEIGHBOR_SKIN = 0.3
_GAP = 0.1  # clearance between particles of the initial lattice (d)


@dataclass(frozen=True)
class Packing:
    """Initial placement of every particle (system, bottom wall, top wall).

    Attributes
    ----------
    x, y, radius, mass
        Per-particle arrays (d, d, d, m), in grandata's particle order.
    atom_type
        LAMMPS atom type of each particle (1..4, see module docstring).
    width, ylo, yhi
        Box: periodic ``[0, width)`` in x, fixed ``[ylo, yhi]`` in y.
    """

    x: np.ndarray
    y: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    atom_type: np.ndarray
    width: float
    ylo: float
    yhi: float

    @property
    def role(self) -> np.ndarray:
        """0 system, 1 bottom wall, 2 top wall (raw-schema ``role``)."""
        return roles(self.atom_type)


def roles(atom_type: np.ndarray) -> np.ndarray:
    """Raw-schema role (int8) of LAMMPS atom types 1..4."""
    t = np.asarray(atom_type)
    out = np.zeros(t.shape, dtype=np.int8)
    out[t == TYPE_BOTTOM] = 1
    out[t == TYPE_TOP] = 2
    return out


def initial_packing(scene: Scene) -> Packing:
    """Place the particles of ``scene`` on a loose lattice between the two wall rows.

    The system particles (``n_large`` of them large, at random lattice sites drawn with
    ``numpy.random.default_rng(seed)``) sit on a rectangular lattice of spacing
    ``size_ratio + 0.1`` d with a small random offset; the walls are rows of small
    particles ``wall_spacing`` apart, the bottom one centred on ``y = 0``, the top one just
    above the highest particle. The box extends 1.5 d beyond each wall in y.
    """
    g = scene.geometry
    rng = np.random.default_rng(scene.protocol.seed)
    r_s, r_l = 0.5, 0.5 * g.size_ratio
    n, n_large, nw = g.n_particles, g.n_large, g.n_wall
    big = np.zeros(n, dtype=bool)
    big[rng.permutation(n)[:n_large]] = True
    cell = 2 * r_l + _GAP
    cols = max(1, int(math.floor(g.width / cell)))
    ax = g.width / cols
    rows = int(math.ceil(n / cols))
    k = np.arange(n)
    jitter = 0.5 * (ax - 2 * r_l - 0.02)
    x_sys = (k % cols + 0.5) * ax + rng.uniform(-jitter, jitter, n)
    y0 = 0.5 + r_l + _GAP
    y_sys = y0 + (k // cols) * cell + rng.uniform(-0.02, 0.02, n)
    x_wall = (np.arange(nw) + 0.5) * g.wall_spacing
    y_top = y0 + (rows - 1) * cell + r_l + 0.5 + _GAP
    x = np.concatenate([np.mod(x_sys, g.width), x_wall, x_wall])
    y = np.concatenate([y_sys, np.zeros(nw), np.full(nw, y_top)])
    radius = np.concatenate([np.where(big, r_l, r_s), np.full(2 * nw, r_s)])
    # disks of uniform areal density: m = (r / r_small)^2
    mass = (radius / r_s) ** 2
    mass[n + nw:] = g.wall_mass / nw  # the top wall: a rigid row of mass wall_mass
    atom_type = np.concatenate([np.where(big, TYPE_LARGE, TYPE_SMALL),
                                np.full(nw, TYPE_BOTTOM), np.full(nw, TYPE_TOP)]).astype(np.int32)
    return Packing(x=x, y=y, radius=radius, mass=mass, atom_type=atom_type, width=g.width,
                   ylo=-1.5, yhi=y_top + 1.5)


def write_data_file(packing: Packing, path: str | os.PathLike) -> Path:
    """Write ``packing`` as a LAMMPS data file (``atom_style sphere``), exact floats."""
    p = Path(path)
    n = packing.x.shape[0]
    lines = ["grandata initial packing", "", f"{n} atoms", "4 atom types",
             f"0 {float(packing.width)!r} xlo xhi",
             f"{float(packing.ylo)!r} {float(packing.yhi)!r} ylo yhi",
             "-0.5 0.5 zlo zhi", "", "Atoms # sphere", ""]
    # density column is overwritten by 'set type ... mass' (LAMMPS uses r^3 even in 2d)
    for i in range(n):
        lines.append(f"{i + 1} {int(packing.atom_type[i])} {float(2 * packing.radius[i])!r} 1.0 "
                     f"{float(packing.x[i])!r} {float(packing.y[i])!r} 0.0")
    p.write_text("\n".join(lines) + "\n")
    return p


def base_commands() -> list[str]:
    """Commands that must precede ``read_data`` / ``read_restart``."""
    return ["units lj", "dimension 2", "atom_style sphere", "boundary p f p",
            "atom_modify map array", "comm_modify vel yes"]


def interaction_commands(scene: Scene) -> list[str]:
    """Contact law, neighbour list, time step and groups (valid after the atoms exist)."""
    m = scene.material
    g = scene.geometry

    def coeff(mu: float) -> str:
        return (f"hooke {m.k_n!r} {m.lammps_e!r} tangential linear_history {m.k_t!r} "
                f"{m.gamma_t_ratio!r} {mu!r} damping coeff_restitution limit_damping")

    mass_large = (g.size_ratio) ** 2
    return [
        f"set type {TYPE_SMALL} mass 1.0", f"set type {TYPE_LARGE} mass {mass_large!r}",
        f"set type {TYPE_BOTTOM} mass 1.0", f"set type {TYPE_TOP} mass {g.wall_mass / g.n_wall!r}",
        "comm_modify vel yes",
        "pair_style granular",
        f"pair_coeff * * {coeff(m.mu)}",
        f"pair_coeff {TYPE_SMALL}*{TYPE_LARGE} {TYPE_BOTTOM}*{TYPE_TOP} {coeff(m.mu_wall)}",
        f"neighbor {NEIGHBOR_SKIN!r} bin",
        "neigh_modify delay 0 every 1 check yes "
        f"exclude type {TYPE_BOTTOM} {TYPE_BOTTOM} exclude type {TYPE_BOTTOM} {TYPE_TOP} "
        f"exclude type {TYPE_TOP} {TYPE_TOP}",
        f"timestep {scene.protocol.dt!r}",
        f"group system type {TYPE_SMALL} {TYPE_LARGE}",
        f"group bottom type {TYPE_BOTTOM}",
        f"group top type {TYPE_TOP}",
        f"group mobile type {TYPE_SMALL} {TYPE_LARGE} {TYPE_TOP}",
        "thermo_style custom step",
        "thermo_modify lost error norm no",
        "thermo 0",
    ]


def integration_commands(scene: Scene) -> list[str]:
    """Integrators, the frozen bottom wall and the vertical load (x load zero)."""
    g = scene.geometry
    fy = -scene.normal_load / g.n_wall
    return [
        "fix integrate system nve/sphere disc",
        "fix integrate_top top nve",
        "fix bottom bottom freeze",
        f"variable load_y equal {fy!r}",
        "variable load_x equal 0.0",
        "fix load top aveforce v_load_x v_load_y 0.0",
        "fix twod all enforce2d",
    ]


def spring_commands(scene: Scene, anchor0: float) -> list[str]:
    """Start the spring: anchor at ``anchor0 + v_spring step dt``, x load on the top wall.

    Redefines ``load_x`` (the ``fix load`` reads it every step). The step counter must
    have been reset to 0 at the spring start (``reset_timestep 0``).
    """
    ld, g = scene.loading, scene.geometry
    return [
        f"variable anchor equal {anchor0!r}+{ld.v_spring!r}*step*dt",
        f"variable load_x equal {ld.k_spring / g.n_wall!r}*(v_anchor-xcm(top,x))",
    ]
