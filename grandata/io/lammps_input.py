"""What a LAMMPS run says about itself: its units, time step and groups, for ingest.

LAMMPS' text dumps carry neither the unit system nor the time step nor the groups of an
input, so :func:`grandata.io.lammps_dump.ingest_lammps` takes them from the input script
(:func:`read_input`: the last ``units``, ``timestep`` and the ``group NAME id|type ...``
commands) or from flags, and writes into the file what it used and where it came from:

* ``grandata_unit_d``, ``grandata_unit_m``, ``grandata_unit_tau_c``: the run's length,
  mass and time units as UDUNITS strings (:data:`UNIT_SYSTEMS`: LAMMPS ``si`` gives
  ``"1 m"``, ``"1 kg"``, ``"1 s"``, ``real`` gives angstrom, g/mol and fs, ...). LAMMPS
  ``lj`` units have no SI value: they are written ``"1 1"`` (one unit of the run, no SI
  reading), :func:`grandata.units.to_si` then leaves the numbers as they are and the CF
  time is nominal (``data_schema/time.md``);
* ``grandata_lammps_units`` (the system) and ``grandata_units_source`` (the input script,
  a flag, or "assumed: LAMMPS' default lj" when nothing said);
* ``grandata_mass_source``: the dump's ``mass`` column, or the rule that was assumed.

Walls may be given by atom ids instead of types (:func:`parse_ids`): ``"1,5,8-12"``,
``"@FILE"`` (a file of ids: a LAMMPS ``write_dump GROUP custom FILE id``, or whitespace
separated integers) or ``"group:NAME"`` (a ``group NAME id ...`` or ``group NAME type ...``
command of the input script).
"""
from __future__ import annotations

import os
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Mapping
import numpy as np

__all__ = ["UNIT_SYSTEMS", "LammpsInput", "read_input", "unit_attrs", "parse_ids", "type_group",
           "resolve_units", "apply_walls"]

#: LAMMPS unit system -> (length, mass, time) as UDUNITS strings "<value> <unit>"
UNIT_SYSTEMS: dict[str, tuple[str, str, str]] = {
    "lj": ("1 1", "1 1", "1 1"),
    "si": ("1 m", "1 kg", "1 s"),
    "cgs": ("0.01 m", "0.001 kg", "1 s"),
    "micro": ("1e-06 m", "1e-15 kg", "1e-06 s"),
    "nano": ("1e-09 m", "1e-21 kg", "1e-09 s"),
    "real": ("1e-10 m", "1.66053906660e-27 kg", "1e-15 s"),
    "metal": ("1e-10 m", "1.66053906660e-27 kg", "1e-12 s"),
    "electron": ("5.29177210903e-11 m", "1.66053906660e-27 kg", "1e-15 s"),
}


@dataclass
class LammpsInput:
    """What :func:`read_input` found: ``units``, ``timestep`` and ``groups`` (name ->
    ("id" or "type", [ints]))."""

    path: str
    units: str | None = None
    timestep: float | None = None
    groups: dict[str, tuple[str, list[int]]] = field(default_factory=dict)


def _ints(tokens: list[str], where: str) -> list[int]:
    out: list[int] = []
    for tok in tokens:
        m = re.fullmatch(r"(\d+)(?:[:-](\d+))?", tok)
        if not m:
            raise ValueError(f"{where}: {tok!r} is not an id, a range A:B / A-B")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if b < a:
            raise ValueError(f"{where}: range {tok!r} is empty")
        out.extend(range(a, b + 1))
    return out


def read_input(path: str | os.PathLike) -> LammpsInput:
    """The ``units``, ``timestep`` and static ``group`` commands of a LAMMPS input script.

    The last ``units`` and ``timestep`` win (LAMMPS applies commands in order); a
    ``timestep`` given through a variable (``${dt}``) is left unknown. Groups defined by
    ``id`` or ``type`` lists (with ``A:B`` ranges) are kept; others (``region``,
    ``variable``, ...) cannot be resolved from the script and are not.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such LAMMPS input script")
    found = LammpsInput(str(p))
    text = p.read_text(errors="replace").replace("&\n", " ")
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            words = shlex.split(line)
        except ValueError:
            continue
        cmd, args = words[0], words[1:]
        if cmd == "units" and args:
            found.units = args[0]
        elif cmd == "timestep" and args:
            try:
                found.timestep = float(args[0])
            except ValueError:
                found.timestep = None
        elif cmd == "group" and len(args) >= 3 and args[1] in ("id", "type"):
            try:
                found.groups[args[0]] = (args[1], _ints(args[2:], f"{p}: group {args[0]}"))
            except ValueError:
                continue
    return found


def unit_attrs(units: str, source: str) -> dict[str, str]:
    """Global attributes stating a LAMMPS unit system (see the module docstring)."""
    if units not in UNIT_SYSTEMS:
        raise ValueError(f"--units {units!r}: not a LAMMPS unit system; choose among "
                         f"{', '.join(UNIT_SYSTEMS)}")
    d, m, t = UNIT_SYSTEMS[units]
    what = ("LAMMPS lj units: lengths, masses and times in the run's own units (sigma, "
            "the mass unit, tau), which have no SI value; grandata_unit_* = '1 1' says so"
            if units == "lj" else
            f"LAMMPS {units} units: grandata_unit_d, _m, _tau_c give the run's length, mass "
            f"and time units in SI; grandata.units.to_si converts")
    return {"grandata_unit_d": d, "grandata_unit_m": m, "grandata_unit_tau_c": t,
            "grandata_lammps_units": units, "grandata_units_source": source,
            "grandata_units": what}


def parse_ids(spec: str, lmp_input: LammpsInput | None = None) -> np.ndarray:
    """Atom ids of a wall: ``"1,5,8-12"``, ``"@FILE"`` or ``"group:NAME"`` (sorted, unique).

    ``FILE`` is a LAMMPS dump with an ``id`` column (``write_dump GROUP custom FILE id``) or
    a text file of integers; ``group:NAME`` needs the input script (``--lammps-input``) and a
    ``group NAME id ...`` there (``type`` groups are resolved by the caller).
    """
    spec = str(spec).strip()
    if spec.startswith("@"):
        p = Path(spec[1:])
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such file of atom ids")
        lines = p.read_text(errors="replace").splitlines()
        if lines and lines[0].startswith("ITEM:"):
            ids, k = [], 0
            while k < len(lines):
                if lines[k].startswith("ITEM: ATOMS"):
                    cols = lines[k].split()[2:]
                    if "id" not in cols:
                        raise ValueError(f"{p}: the dump has no 'id' column")
                    c = cols.index("id")
                    k += 1
                    while k < len(lines) and not lines[k].startswith("ITEM:"):
                        ids.append(int(float(lines[k].split()[c])))
                        k += 1
                    break
                k += 1
        else:
            try:
                ids = [int(tok) for ln in lines for tok in ln.split()]
            except ValueError:
                raise ValueError(f"{p}: expected atom ids (integers) or a LAMMPS dump with "
                                 f"an 'id' column") from None
        if not ids:
            raise ValueError(f"{p}: no atom id in the file (is the group empty?)")
        return np.unique(np.asarray(ids, dtype=np.int64))
    if spec.startswith("group:"):
        name = spec[6:]
        if lmp_input is None:
            raise ValueError(f"{spec}: a group needs the input script that defines it "
                             f"(--lammps-input)")
        if name not in lmp_input.groups or lmp_input.groups[name][0] != "id":
            raise ValueError(f"{spec}: {lmp_input.path} has no 'group {name} id ...' "
                             f"command (a dynamic group can be written with write_dump "
                             f"{name} custom FILE id, then given as @FILE)")
        return np.unique(np.asarray(lmp_input.groups[name][1], dtype=np.int64))
    return np.unique(np.asarray(_ints([t for t in re.split(r"[,\s]+", spec) if t],
                                      f"ids {spec!r}"), dtype=np.int64))


def type_group(spec: str, lmp_input: LammpsInput | None) -> list[int] | None:
    """The types of a ``group:NAME`` defined by ``group NAME type ...`` (else None)."""
    if not str(spec).startswith("group:") or lmp_input is None:
        return None
    g = lmp_input.groups.get(str(spec)[6:])
    return g[1] if g is not None and g[0] == "type" else None


def resolve_units(meta: dict[str, Any], *, units: str | None, lammps_input: Any,
                  has_scene: bool, attrs: Mapping[str, Any] | None,
                  dt: float | None) -> tuple[LammpsInput | None, float | None]:
    """Put the run's unit system (and where it came from) into ``meta``; return the input
    script read (or None) and the time step (``dt``, else ``meta["dt"]``, else the
    script's ``timestep``). Order: ``units``, the script's ``units``, a scene (the paper's
    units), the user's own ``grandata_unit_*`` attributes, else LAMMPS' default ``lj``."""
    lin = read_input(lammps_input) if lammps_input is not None else None
    if units is not None:
        meta.update(unit_attrs(units, "--units"))
    elif lin is not None and lin.units:
        meta.update(unit_attrs(lin.units, f"the units command of {lin.path}"))
    elif has_scene:
        meta.setdefault("grandata_units_source", "the scene (grandata's: the paper's units)")
    elif not any(k.startswith("grandata_unit_") for k in (attrs or {})):
        meta.update(unit_attrs("lj", "assumed: LAMMPS' default units lj (no --units, "
                                     "--lammps-input or --scene said otherwise)"))
    if dt is None:
        dt = meta.get("dt")
    if dt is None and lin is not None and lin.timestep is not None:
        dt = lin.timestep
        meta["grandata_dt_source"] = f"the timestep command of {lin.path}"
    return lin, dt


def apply_walls(role: np.ndarray, ids: np.ndarray, atype: np.ndarray, bottom: str | None,
                top: str | None, lin: LammpsInput | None, meta: dict[str, Any],
                where: Any) -> None:
    """Give role 1 (bottom) / 2 (top) to the atoms of the wall specs, in place."""
    for spec, r in ((bottom, 1), (top, 2)):
        if spec is None:
            continue
        key = f"grandata_{'bottom' if r == 1 else 'top'}_wall"
        by_type = type_group(spec, lin)
        if by_type is not None:
            role[np.isin(atype, by_type)] = r
            meta[key] = f"atoms of types {by_type} ({spec})"
            continue
        wid = parse_ids(spec, lin)
        missing = np.setdiff1d(wid, ids)
        if missing.size:
            raise ValueError(f"{where}: wall ids {spec!r}: {missing.size} atom(s) not in the "
                            f"dump (e.g. {int(missing[0])})")
        role[np.isin(ids, wid)] = r
        meta[key] = f"{wid.size} atoms given by ids ({spec})"
