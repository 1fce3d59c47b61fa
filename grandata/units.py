"""The paper's units in CF files: ``units = "1"`` plus the scale, stated where tools read it.

The paper (Bretz, Kondic & Kramar, sec. II.A) works in the non-dimensional units of the
small-particle diameter ``d``, the small-particle mass ``m`` and the binary collision time
``tau_c``. None of them is a UDUNITS unit -- worse, to UDUNITS ``d`` is a day and ``m`` a
metre -- so grandata writes every quantity in these units as CF ``units = "1"``
(non-dimensional, which it is) and states its scale in an attribute that humans and
programs read:

* ``grandata_unit``: the quantity's unit in the paper's scales, one spelling per unit
  (:func:`normalize`): ``"d"``, ``"d tau_c-1"``, ``"m d tau_c-2"``, ``"m2 d2 tau_c-4"``,
  ``"rad tau_c-1"``; absent when the quantity is a pure number;
* global attributes ``grandata_unit_d = "0.0127 m"``, ``grandata_unit_m = "0.00132 kg"``,
  ``grandata_unit_tau_c = "0.00125 s"`` (the values the paper gives: d = 1.27 cm,
  m = 1.32 g, tau_c = 1.25e-3 s; each string is itself a UDUNITS unit), which
  :func:`to_si` uses to convert. A run in other units (e.g. LAMMPS ``lj`` units of another
  material) overrides them.

**Time** (schema 1.2) is the one exception: CF wants a time coordinate in a time unit since
a reference date, with ``standard_name = "time"``. Its stored values stay the run's numbers
in tau_c (every stage computes with them), and CF packing gives the physical reading:
``units = "seconds since 1970-01-01 00:00:00"``, ``scale_factor`` = the value of tau_c in
seconds (:func:`time_attrs`), so a CF tool reads stored x 1.25e-3 s as the time since the
start of the run (the epoch is nominal: 1970-01-01 00:00:00 is the run's t = 0). grandata's
own opener reads the stored numbers (tau_c). A run whose time unit has no SI value (LAMMPS
``lj``) is read as 1 unit = 1 s, and the time's ``comment`` says so.

Quantities that have a UDUNITS unit (``rad``, ``1``) keep it. This module is the one place
that spells units: the schemas in ``data_schema/*.json`` carry the ``grandata_unit`` of each
stored variable, and later stages derive theirs (a forecast variance is the square of its
measure's unit) with :func:`var_attrs`, :func:`unit_of` and :func:`power`.
"""
from __future__ import annotations

import re
from typing import Any
from collections.abc import Mapping

__all__ = ["PAPER_SCALES", "BASES", "normalize", "var_attrs", "unit_of", "power",
           "global_attrs", "si_factor", "to_si", "upgrade", "attrs_for", "power_any",
           "UnitError", "TIME_UNITS", "time_attrs", "time_scale"]

#: the paper's scales: base -> (value, SI unit, what it is)
PAPER_SCALES: dict[str, tuple[float, str, str]] = {
    "d": (1.27e-2, "m", "small-particle diameter (1.27 cm)"),
    "m": (1.32e-3, "kg", "small-particle mass (1.32 g)"),
    "tau_c": (1.25e-3, "s", "binary collision time (1.25e-3 s)"),
}
#: bases of the paper's units, in the order they are written (mass, length, time)
BASES = ("m", "d", "tau_c")
#: other bases allowed in a grandata unit (UDUNITS units, written after the paper's)
_OTHER = ("rad",)
_TOKEN = re.compile(r"^(tau_c|d|m|rad)(-?\d+)?$")


class UnitError(ValueError):
    """A unit string that is neither a paper unit nor ``"1"``."""


def _parse(unit: str) -> dict[str, int]:
    """``"m d/tau_c^2"``, ``"(d tau_c-1)^2"``, ``"d tau_c-1"`` -> exponents by base."""
    text = str(unit).strip()
    if text in ("", "1"):
        return {}
    m = re.fullmatch(r"\((.*)\)\^?(-?\d+)", text)
    if m:
        return {k: v * int(m.group(2)) for k, v in _parse(m.group(1)).items()}
    exps: dict[str, int] = {}
    num, _, den = text.partition("/")
    for part, sign in ((num, 1), (den, -1)):
        for tok in part.replace("*", " ").replace("^", "").split():
            if tok == "1":
                continue
            mt = _TOKEN.match(tok)
            if not mt:
                raise UnitError(f"unit {unit!r}: {tok!r} is not one of the paper's units "
                                f"(d, m, tau_c, with integer powers) nor rad")
            base, e = mt.group(1), int(mt.group(2) or 1)
            exps[base] = exps.get(base, 0) + sign * e
    return {k: v for k, v in exps.items() if v}


def _format(exps: Mapping[str, int]) -> str:
    parts = []
    for base in _OTHER + BASES:
        e = exps.get(base, 0)
        if e:
            parts.append(base if e == 1 else f"{base}{e}")
    return " ".join(parts) or "1"


def normalize(unit: str) -> str:
    """The one spelling of a paper unit: ``"d/tau_c"`` and ``"d tau_c-1"`` -> ``"d tau_c-1"``.

    Raises
    ------
    UnitError
        If the string is not a product of powers of ``m``, ``d``, ``tau_c`` (and ``rad``).
    """
    return _format(_parse(unit))


def power(unit: str, k: int) -> str:
    """``unit`` to the integer power ``k`` (e.g. the unit of a variance): normalized."""
    return _format({b: e * int(k) for b, e in _parse(unit).items()})


def var_attrs(unit: str) -> dict[str, str]:
    """CF attributes of a quantity in ``unit`` (a paper unit, ``"rad"`` or ``"1"``).

    ``{"units": "1", "grandata_unit": "<normalized>"}`` when the unit involves ``d``, ``m``
    or ``tau_c``; ``{"units": "<unit>"}`` when it is UDUNITS already (``"1"``, ``"rad"``).
    """
    exps = _parse(unit)
    if not any(b in exps for b in BASES):
        return {"units": _format(exps)}
    return {"units": "1", "grandata_unit": _format(exps)}


def unit_of(attrs_or_var: Any) -> str:
    """The paper unit of a variable (its ``grandata_unit``, else its ``units``), normalized.

    Files of grandata-raw/-measures 1.0 wrote the paper units into ``units`` itself
    (``"d tau_c-1"``); those are read the same way.
    """
    attrs = getattr(attrs_or_var, "attrs", attrs_or_var) or {}
    unit = attrs.get("grandata_unit", attrs.get("units", "1"))
    try:
        return normalize(str(unit))
    except UnitError:
        return str(unit)


def global_attrs(overrides: Mapping[str, Any] | None = None) -> dict[str, str]:
    """Global attributes stating the scales: ``grandata_unit_d = "0.0127 m"``, ...

    ``overrides`` (e.g. a run's own attributes) win over the paper's values.
    """
    out = {f"grandata_unit_{b}": f"{v:g} {si}" for b, (v, si, _) in PAPER_SCALES.items()}
    out["grandata_units"] = (
        "quantities are non-dimensional (units = '1') in the paper's scales d, m, tau_c; "
        "each variable's grandata_unit names its unit in those scales and the global "
        "attributes grandata_unit_d, grandata_unit_m, grandata_unit_tau_c give the scales "
        "as UDUNITS strings (the paper's d = 1.27 cm, m = 1.32 g, tau_c = 1.25e-3 s); "
        "grandata.units.to_si converts")
    if overrides:
        for k in list(out):
            if k in overrides:
                out[k] = str(overrides[k])
    return out


#: CF units of the time coordinate (schema 1.2): the values are packed, see :func:`time_attrs`
TIME_UNITS = "seconds since 1970-01-01 00:00:00"


def time_scale(scales: Mapping[str, Any] | None = None) -> tuple[float, bool]:
    """Seconds per time unit of a run, from its ``grandata_unit_tau_c``, and whether that is
    a real value (False: the unit has no SI value, e.g. LAMMPS ``lj``, read as 1 s)."""
    try:
        val, si = _scale(scales or {}, "tau_c")
    except UnitError:
        return 1.0, False
    factor = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9, "ps": 1e-12, "fs": 1e-15}.get(si)
    if factor is None or not (val > 0) or val != val or val == float("inf"):
        return 1.0, False
    return val * factor, True


def time_attrs(scales: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """CF attributes of a ``time`` coordinate whose values are in tau_c (schema 1.2).

    ``standard_name = "time"``, ``units`` = :data:`TIME_UNITS`, ``scale_factor`` = tau_c
    in seconds (from ``scales``, a file's global attributes; default the paper's 1.25e-3 s),
    ``calendar`` and ``units_metadata`` (CF-1.11), ``axis = "T"``, and ``grandata_unit =
    "tau_c"``: the stored numbers are in tau_c, a CF reader unpacks them to seconds.
    """
    import numpy as np

    sec, real = time_scale(scales)
    out: dict[str, Any] = {
        "standard_name": "time", "units": TIME_UNITS, "calendar": "standard",
        "units_metadata": "leap_seconds: none", "axis": "T", "grandata_unit": "tau_c",
        "scale_factor": np.float64(sec),
        "comment": ("stored values are the run's time in tau_c (grandata_unit); CF readers "
                    "unpack them with scale_factor to seconds since the start of the run "
                    "(the epoch 1970-01-01 00:00:00 is the run's t = 0)" if real else
                    "stored values are the run's time in its own unit, which has no SI "
                    "value: CF readers see 1 unit as 1 s (a nominal reading)"),
    }
    return out


def _scale(attrs: Mapping[str, Any], base: str) -> tuple[float, str]:
    text = str(attrs.get(f"grandata_unit_{base}", global_attrs()[f"grandata_unit_{base}"]))
    val, _, si = text.strip().partition(" ")
    try:
        return float(val), si.strip() or "1"
    except ValueError:
        raise UnitError(f"global attribute grandata_unit_{base} = {text!r}: expected "
                        f"'<number> <UDUNITS unit>', e.g. '0.0127 m'") from None


def si_factor(unit: str, scales: Mapping[str, Any] | None = None) -> tuple[float, str]:
    """Factor and UDUNITS unit that turn a value in ``unit`` into SI.

    >>> si_factor("d tau_c-1")          # doctest: +ELLIPSIS
    (10.16..., 'm s-1')
    """
    scales = scales or {}
    exps = _parse(unit)
    factor = 1.0
    parts: dict[str, int] = {}
    for base, e in exps.items():
        if base in BASES:
            val, si = _scale(scales, base)
            factor *= val ** e
            parts[si] = parts.get(si, 0) + e
        else:
            parts[base] = parts.get(base, 0) + e
    text = " ".join(u if e == 1 else f"{u}{e}" for u, e in parts.items() if e) or "1"
    return factor, text


def to_si(da: Any, scales: Mapping[str, Any] | None = None) -> Any:
    """A copy of ``da`` in SI: values times the scale, ``units`` a UDUNITS SI unit.

    Parameters
    ----------
    da : xarray.DataArray
        A variable of a grandata file (``grandata_unit`` attribute, or a 1.0 file's units).
    scales : mapping, optional
        Global attributes holding ``grandata_unit_d`` etc. (default: the paper's values).
        Pass ``ds.attrs`` to use the scales a file states.
    """
    factor, si = si_factor(unit_of(da), scales)
    out = da * factor
    # the CF packing of a time coordinate (time_attrs) does not apply to the SI values
    drop = ("grandata_unit", "scale_factor", "add_offset", "calendar", "units_metadata")
    out.attrs = {k: v for k, v in da.attrs.items() if k not in drop}
    out.attrs["units"] = si
    return out


def upgrade(ds: Any) -> Any:
    """A copy of a dataset of schema version 1.0 or 1.1 with the CF attributes of 1.2.

    Every ``units`` written the paper's way (``"d"``, ``"m d tau_c-2"``, ``"d/tau_c"``)
    becomes ``units = "1"`` plus ``grandata_unit``; the time coordinate gets the CF time
    attributes of :func:`time_attrs` (its values are not touched);
    contact ids lose their ``_FillValue`` (so that plain xarray keeps them integers) and get
    ``valid_min = 0``; the scale attributes and a ``title`` are added. Values are not
    touched. Files of version 1.2 come back unchanged (but copied).
    """
    import numpy as np

    out = ds.copy()
    for var in out.variables.values():
        unit = var.attrs.get("units")
        if unit is None or "grandata_unit" in var.attrs:
            continue
        try:
            attrs = var_attrs(str(unit))
        except UnitError:
            continue  # a UDUNITS unit (or something we do not own): keep it
        var.attrs.update(attrs)
    if "time" in out.variables and out["time"].attrs.get("units") in (None, "1", "tau_c"):
        # a time in tau_c written "1" (schema 1.1) or "tau_c" (1.0): the 1.2 CF time
        out["time"].attrs.update(time_attrs(out.attrs))
        out["time"].attrs["long_name"] = out["time"].attrs.get("long_name", "simulation time")
    for name in ("contact_i", "contact_j"):
        if name in out.variables:
            out[name].encoding.pop("_FillValue", None)
            out[name].attrs.pop("_FillValue", None)
            out[name].attrs.setdefault("valid_min", np.asarray(0, out[name].dtype))
            out[name].encoding["_FillValue"] = None
    tag = str(out.attrs.get("grandata_schema", ""))
    if tag.endswith((" 1.0", " 1.1")):
        out.attrs["grandata_schema"] = tag[:-3] + "1.2"
    for k, v in global_attrs(out.attrs).items():
        out.attrs.setdefault(k, v)
    out.attrs.setdefault("title", f"grandata file ({tag or 'no schema'})")
    return out


def attrs_for(unit: str) -> dict[str, str]:
    """Like :func:`var_attrs`, but a unit that is not the paper's (``"N"``) is kept as is."""
    try:
        return var_attrs(unit)
    except UnitError:
        return {"units": str(unit)}


def power_any(unit: str, k: int) -> str:
    """Like :func:`power`, but a UDUNITS unit that is not the paper's becomes ``(u)^k``."""
    try:
        return power(unit, k)
    except UnitError:
        return f"({unit})^{int(k)}"
