"""The steps of :func:`grandata.io.lammps_dump.ingest_lammps`, one snapshot pair at a time.

The first snapshot fixes what holds for the whole run (:class:`DumpStatic`: atom ids, roles,
radii, masses, which optional columns, the contact columns); each snapshot pair then becomes
one frame of :meth:`grandata.io.RunWriter.append` (:func:`frame_record`). Every check raises
:class:`grandata.io.dump_checks.DumpError` naming the file and the step.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Mapping

import numpy as np

from grandata.io import dump_checks as checks
from grandata.io import lammps_input as lin_mod
from grandata.io.dump_checks import DumpError
from grandata.schema import max_contacts as schema_max_contacts

__all__ = ["DumpStatic", "first_snapshot", "check_same_atoms", "step_spacing",
           "frame_record"]


@dataclass
class DumpStatic:
    """What the first snapshot fixes for the whole run."""

    ids: np.ndarray          # LAMMPS ids, sorted (particle index = rank)
    role: np.ndarray         # int8 role of each particle
    radius: np.ndarray
    mass: np.ndarray
    optional: list[str]      # optional per-particle variables stored (vx, vy, omega, ft)
    cmap: dict[str, str]     # contact quantity -> dump-local column
    max_contacts: int
    has_wall: bool
    top: np.ndarray          # mask of the top-wall (role-2) particles

    @property
    def n(self) -> int:
        """Number of particles."""
        return int(self.ids.size)


def _roles(cols: Mapping[str, np.ndarray], ids: np.ndarray, tmap: Mapping[int, int],
           walls: tuple[str | None, str | None], lin: Any, meta: dict[str, Any],
           atoms: Any) -> np.ndarray:
    """Role of each atom from its type (``tmap``), then the wall ids given by the user."""
    atype = cols["type"].astype(np.int64)
    unknown = sorted(set(atype.tolist()) - set(tmap))
    if unknown:
        raise DumpError(f"{atoms}: atom type(s) {unknown} have no role in types={tmap}")
    role = np.array([tmap[t] for t in atype], dtype=np.int8)
    lin_mod.apply_walls(role, ids, atype, walls[0], walls[1], lin, meta, atoms)
    return role


def _radius_mass(cols: Mapping[str, np.ndarray], meta: dict[str, Any],
                 atoms: Any) -> tuple[np.ndarray, np.ndarray]:
    """Radii (``radius`` or ``diameter``) and masses (``mass``, else uniform areal density);
    the mass's source goes into ``meta``."""
    if "radius" in cols:
        radius = cols["radius"].copy()
    elif "diameter" in cols:
        radius = 0.5 * cols["diameter"]
    else:
        raise DumpError(f"{atoms}: column 'radius' (or 'diameter') missing")
    if "mass" in cols:
        mass = cols["mass"].copy()
        meta["grandata_mass_source"] = "the mass column of the atoms dump"
    else:
        mass = (radius / radius.min()) ** 2
        meta["grandata_mass_source"] = (
            "assumed (no mass column in the atoms dump): disks of uniform areal "
            "density, m = (r / r_small)^2; dump 'mass' to use LAMMPS' masses")
    return radius, mass


def first_snapshot(af: Any, cf: Any, ids: np.ndarray, width: float, meta: dict[str, Any], *,
                   width_scene: float | None, tmap: Mapping[int, int], lin: Any,
                   walls: tuple[str | None, str | None],
                   contact_columns: Mapping[str, str] | None, spring_x0: float | None,
                   max_contacts: int | None, paths: tuple[Any, Any]) -> DumpStatic:
    """Check the first snapshot pair and fix the run's static arrays; completes ``meta``
    (box, history, source, the spring anchor) in place."""
    atoms, contacts = paths
    cols = af.columns
    if width_scene is not None and not np.isclose(width, width_scene, rtol=1e-9):
        raise DumpError(f"{atoms}: box width {width} differs from the scene's "
                        f"width {width_scene}")
    meta.setdefault("box_width", width)
    meta.setdefault("periodic_x", int(af.periodic[0]))
    role = _roles(cols, ids, tmap, walls, lin, meta, atoms)
    has_wall = bool(np.any(role == 2))
    if has_wall:
        for need in ("vx", "vy"):
            if need not in cols:
                raise DumpError(f"{atoms}: column {need!r} missing: the top-wall "
                                f"velocity (role-2 particles, types={tmap}) needs "
                                f"vx and vy")
    if spring_x0 is not None and not has_wall:
        raise DumpError(f"{atoms}: a spring (spring_x0 given) pulls a top wall, but "
                        f"no particle has role 2 with types={tmap}")
    radius, mass = _radius_mass(cols, meta, atoms)
    checks.check_static(atoms, af.step, ids, radius, mass)
    optional = ["vx", "vy"] if "vx" in cols and "vy" in cols else []
    if "omegaz" in cols:
        optional.append("omega")
    cmap = checks.contact_map(cf.names, contact_columns, contacts)
    if "ft" in cmap:
        optional.append("ft")
    meta.setdefault("source", "LAMMPS text dumps ingested by grandata.io.lammps_dump")
    hist = (f"ingested from {Path(atoms).name} + {Path(contacts).name} "
            f"(grandata ingest lammps)")
    meta["history"] = (str(meta["history"]) + "\n" + hist) if meta.get("history") else hist
    meta.setdefault("output_every", 0)  # fixed once the spacing is known
    if spring_x0 is not None:
        meta["spring_x0"] = float(spring_x0)
    mc = int(max_contacts) if max_contacts else schema_max_contacts(ids.size)
    return DumpStatic(ids=ids, role=role, radius=radius, mass=mass, optional=optional,
                      cmap=cmap, max_contacts=mc, has_wall=has_wall, top=role == 2)


def check_same_atoms(static: DumpStatic, ids: np.ndarray, atoms: Any, step: int) -> None:
    """A later snapshot has the first one's atom ids."""
    if ids.size != static.n or not np.array_equal(ids, static.ids):
        raise DumpError(f"{atoms}: step {step}: the set of atom ids changed "
                        f"({ids.size} atoms, first frame had {static.n}): lost atoms?")


def step_spacing(atoms: Any, step: int, prev_step: int | None, every: int | None) -> int | None:
    """The constant step spacing (``output_every``), checked against this step."""
    if prev_step is None:
        return every
    gap = step - prev_step
    if gap <= 0:
        raise DumpError(f"{atoms}: step {step} follows step {prev_step}: steps "
                        f"must increase (duplicated snapshot?)")
    if every is None:
        return gap
    if gap != every:
        raise DumpError(f"{atoms}: step {step}: spacing {gap} differs from "
                        f"{every} (output_every must be constant)")
    return every


def wall_position(cols: Mapping[str, np.ndarray], top: np.ndarray, x: np.ndarray, lo: float,
                  width: float, prev_wall: np.ndarray | None
                  ) -> tuple[float, np.ndarray | None]:
    """Unwrapped x of the top wall (``xu``, ``ix``, else by continuity with the previous
    snapshot's wall particles) and the continuity state for the next snapshot."""
    if "xu" in cols:
        return float(np.mean(cols["xu"][top] - lo)), prev_wall
    if "ix" in cols:
        return float(np.mean(x[top] + cols["ix"][top] * width)), prev_wall
    # unwrap the wall by continuity (every wall particle, then the mean)
    xt = x[top]
    if prev_wall is not None:
        xt = xt + width * np.round((prev_wall - xt) / width)
    return float(np.mean(xt)), xt


def frame_contacts(cf: Any, static: DumpStatic, paths: tuple[Any, Any],
                   clip_attractive: bool) -> dict[str, Any]:
    """The contacts of one ``dump local`` snapshot as particle indices and forces."""
    atoms, contacts = paths
    cmap = static.cmap
    lost = [c for c in cmap.values() if c not in cf.columns]
    if lost:
        raise DumpError(f"{contacts}: step {cf.step}: column(s) {lost} missing (this "
                        f"snapshot names {cf.names})")
    ci_raw, cj_raw = checks.contact_ids(cf.columns[cmap["i"]], cf.columns[cmap["j"]],
                                        contacts, cf.step)
    ci = checks.index_of(static.ids, ci_raw, contacts, cf.step, atoms)
    cj = checks.index_of(static.ids, cj_raw, contacts, cf.step, atoms)
    checks.check_contacts(contacts, cf.step, ci_raw, cj_raw,
                          {k: cf.columns[cmap[k]] for k in ("fn", "ft") if k in cmap})
    fn = cf.columns[cmap["fn"]].copy()
    if np.any(fn < 0):
        if not clip_attractive:
            k = int(np.argmin(fn))
            raise DumpError(
                f"{contacts}: step {cf.step}: negative normal force {fn[k]:.4g} between "
                f"atoms {ci_raw[k]} and {cj_raw[k]} (an attractive damping force: the "
                f"run did not use limit_damping): rerun LAMMPS with limit_damping, or "
                f"ingest with --clip-attractive to store max(fn, 0)")
        fn = np.maximum(fn, 0.0)
    ft = cf.columns[cmap["ft"]].copy() if "ft" in cmap else None
    if ft is not None:
        ft = np.abs(ft)
    return dict(contact_i=ci, contact_j=cj, fn=fn, ft=ft)


def frame_record(af: Any, xw: np.ndarray, contacts: dict[str, Any], static: DumpStatic,
                 wall_x: float | None, dt: float,
                 spring: tuple[float, float] | None) -> dict[str, Any]:
    """The keyword arguments of :meth:`RunWriter.append` for one snapshot pair
    (``spring``: ``(spring_x0, v_spring)`` or None)."""
    cols = af.columns
    frame = dict(time=af.step * dt, x=xw, y=cols["y"].copy(), **contacts,
                 vx=cols["vx"].copy() if "vx" in cols else None,
                 vy=cols["vy"].copy() if "vy" in cols else None,
                 omega=cols["omegaz"].copy() if "omegaz" in cols else None)
    if static.has_wall:
        top = static.top
        frame.update(wall_x=wall_x, wall_y=float(np.mean(cols["y"][top])),
                     wall_vx=float(np.mean(cols["vx"][top])),
                     wall_vy=float(np.mean(cols["vy"][top])))
    if spring is not None:
        frame["spring_x"] = float(spring[0]) + spring[1] * af.step * dt
    return frame
