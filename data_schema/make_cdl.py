"""Regenerate the human-readable CDL files from the JSON schemas.

Run ``python data_schema/make_cdl.py`` after editing a JSON schema; the test suite checks
that ``ncdump -h`` of files grandata writes matches these CDL files.
"""
from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _scale(attr: str) -> str:
    """The paper's value of a scale attribute (grandata_unit_d -> "0.0127 m")."""
    import sys

    sys.path.insert(0, str(HERE.parent))
    from grandata.units import global_attrs

    return global_attrs()[attr]
CDL_TYPES = {"float64": "double", "int32": "int", "int8": "byte"}
SIZES = {"particle": "N", "contact": "C"}


def _variable(name: str, spec: dict) -> list[str]:
    """The CDL lines of one variable: its declaration and attributes."""
    out: list[str] = []
    opt = "" if spec.get("required", True) else " // optional"
    out.append(f"\t{CDL_TYPES[spec['dtype']]} {name}({', '.join(spec['dims'])}) ;{opt}")
    if "standard_name" in spec:
        out.append(f'\t\t{name}:standard_name = "{spec["standard_name"]}" ;')
    out.append(f'\t\t{name}:units = "{spec["units"]}" ;')
    for key in ("calendar", "units_metadata"):
        if key in spec:
            out.append(f'\t\t{name}:{key} = "{spec[key]}" ;')
    if "grandata_unit" in spec:
        out.append(f'\t\t{name}:grandata_unit = "{spec["grandata_unit"]}" ;')
    out.append(f'\t\t{name}:long_name = "{spec["long_name"]}" ;')
    if "axis" in spec:
        out.append(f'\t\t{name}:axis = "{spec["axis"]}" ;')
    if "valid_min" in spec:
        out.append(f'\t\t{name}:valid_min = {spec["valid_min"]} ;')
    if "comment" in spec:
        out.append(f'\t\t{name}:comment = "{spec["comment"]}" ;')
    if name == "time":  # packing to CF seconds: the run's tau_c (grandata.units.time_attrs)
        out.append(f'\t\t{name}:scale_factor = 0.00125 ; // tau_c in s (the paper\'s); '
                   f'stored values are in tau_c')
        out.append(f'\t\t{name}:comment = "..." ; // the reading of the packed time')
    if "fill_value" in spec:
        fv = spec["fill_value"]
        fv = "NaN" if fv == "NaN" else str(fv)
        out.append(f"\t\t{name}:_FillValue = {fv} ;")
    if "flag_values" in spec:
        out.append(f"\t\t{name}:flag_values = {', '.join(f'{v}b' for v in spec['flag_values'])} ;")
        out.append(f'\t\t{name}:flag_meanings = "{spec["flag_meanings"]}" ;')
    return out


def cdl(schema: dict) -> str:
    out = [f"// {schema['name']} {schema['version']}: {schema['description']}",
           f"// Generated from {schema['name'].split('-')[1]}.json by make_cdl.py.",
           "// N, C and T stand for the sizes of a given file; 'optional' variables are",
           "// present only when the run has them (velocities and tangential forces when the",
           "// scene stores them; wall_* with a top wall, spring_x with a spring).",
           "// units = \"1\": the paper's non-dimensional units; grandata_unit names the unit in",
           "// the scales d, m, tau_c, whose SI values are the global grandata_unit_* attributes.",
           "// time is the one CF time: stored in tau_c, packed (scale_factor = tau_c in s) to",
           "// seconds since a nominal epoch, the run's t = 0 (schema 1.2; 1.1 wrote units \"1\").",
           f"netcdf {schema['name'].replace('-', '_')} {{", "dimensions:"]
    for dim, spec in schema["dims"].items():
        size = "UNLIMITED" if spec.get("unlimited") else SIZES.get(dim, "T")
        out.append(f"\t{dim} = {size} ; // {spec['description']}")
    out.append("variables:")
    for name, spec in schema["variables"].items():
        out += _variable(name, spec)
    out.append("")
    out.append("// global attributes:")
    for name, spec in schema["global_attributes"].items():
        val = f'"{spec["value"]}"' if "value" in spec else \
            ('"..."' if spec["type"] == "str" else "0")
        note = spec.get("description", "")
        unit = spec.get("grandata_unit", spec.get("units"))
        units = f" [{unit}]" if unit else ""
        if not spec.get("required", True) and name in ("k_n", "k_t", "mu", "mu_wall", "e_n",
                                                      "pressure", "v_spring", "k_spring"):
            note += " (optional: when the run has it)"
        if name.startswith("grandata_unit"):
            val = '"..."' if name == "grandata_units" else f'"{_scale(name)}"'

        out.append(f"\t\t:{name} = {val} ; // {note}{units}")
    out.append("}")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    for kind in ("raw", "measures"):
        schema = json.loads((HERE / f"{kind}.json").read_text())
        (HERE / f"{kind}.cdl").write_text(cdl(schema))
