"""Regenerate the human-readable CDL files from the JSON schemas.

Run ``python data_schema/make_cdl.py`` after editing a JSON schema; the test suite checks
that ``ncdump -h`` of files grandata writes matches these CDL files.
"""
from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
CDL_TYPES = {"float64": "double", "int32": "int", "int8": "byte"}
SIZES = {"particle": "N", "contact": "C"}


def cdl(schema: dict) -> str:
    out = [f"// {schema['name']} {schema['version']}: {schema['description']}",
           f"// Generated from {schema['name'].split('-')[1]}.json by make_cdl.py.",
           "// N, C and T stand for the sizes of a given file; 'optional' variables are",
           "// present only when the scene stores them.",
           f"netcdf {schema['name'].replace('-', '_')} {{", "dimensions:"]
    for dim, spec in schema["dims"].items():
        size = "UNLIMITED" if spec.get("unlimited") else SIZES.get(dim, "T")
        out.append(f"\t{dim} = {size} ; // {spec['description']}")
    out.append("variables:")
    for name, spec in schema["variables"].items():
        opt = "" if spec.get("required", True) else " // optional"
        out.append(f"\t{CDL_TYPES[spec['dtype']]} {name}({', '.join(spec['dims'])}) ;{opt}")
        out.append(f'\t\t{name}:units = "{spec["units"]}" ;')
        out.append(f'\t\t{name}:long_name = "{spec["long_name"]}" ;')
        if "fill_value" in spec:
            fv = spec["fill_value"]
            fv = "NaN" if fv == "NaN" else str(fv)
            out.append(f"\t\t{name}:_FillValue = {fv} ;")
        if "flag_values" in spec:
            out.append(f"\t\t{name}:flag_values = {', '.join(f'{v}b' for v in spec['flag_values'])} ;")
            out.append(f'\t\t{name}:flag_meanings = "{spec["flag_meanings"]}" ;')
    out.append("")
    out.append("// global attributes:")
    for name, spec in schema["global_attributes"].items():
        val = f'"{spec["value"]}"' if "value" in spec else \
            ('"..."' if spec["type"] == "str" else "0")
        note = spec.get("description", "")
        units = f" [{spec['units']}]" if "units" in spec else ""
        out.append(f"\t\t:{name} = {val} ; // {note}{units}")
    out.append("}")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    for kind in ("raw", "measures"):
        schema = json.loads((HERE / f"{kind}.json").read_text())
        (HERE / f"{kind}.cdl").write_text(cdl(schema))
