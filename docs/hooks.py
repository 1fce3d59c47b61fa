"""mkdocs hook: the pages that are generated, so that they cannot drift from what they describe.

* ``reference/files.md`` -- the file reference, from every schema in ``data_schema/``
  (``*.json``: dims, variables, global attributes; ``*.md``: the notes beside them), the
  folder the code reads (``grandata/data_schema`` is a link to it).
* ``benchmarks/tables.md`` -- one section per ``benchmarks/results/*.json`` and
  ``experiments/results/*.json``, its numbers as tables, with the figures (``*.png``) of
  both folders.
* ``guide/verbs.md`` -- each CLI verb's ``--help``, from the parser the CLI itself uses.

Registered in ``mkdocs.yml`` (``hooks: [docs/hooks.py]``); nothing is written into ``docs/``.
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

REPO = Path(__file__).resolve().parents[1]
SCHEMAS = REPO / "data_schema"
RESULTS = (REPO / "benchmarks" / "results", REPO / "experiments" / "results")
MAX_LIST = 12        # numbers shown of a list of numbers before "... (N values)"
MAX_ROWS = 60        # rows shown of a list of records


def _cell(v: Any) -> str:
    """One table cell: numbers to 4 significant digits, text with its pipes escaped."""
    if isinstance(v, bool) or v is None:
        s = str(v)
    elif isinstance(v, float):
        s = "NaN" if math.isnan(v) else f"{v:.4g}"
    elif isinstance(v, int):
        s = f"{v:,}" if abs(v) >= 10_000 else str(v)
    elif isinstance(v, list) and all(not isinstance(x, (dict, list)) for x in v):
        shown = ", ".join(_cell(x) for x in v[:MAX_LIST])
        s = f"[{shown}{f', ... ({len(v)} values)' if len(v) > MAX_LIST else ''}]"
    elif isinstance(v, (dict, list)):
        s = json.dumps(v, separators=(", ", ": "))
        s = s if len(s) <= 160 else s[:157] + "..."
    else:
        s = str(v)
    return s.replace("|", "\\|").replace("\n", " ")


def _flat(d: dict, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as dotted keys (``speed.demo.ratio``); lists of records kept whole."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def _records(rows: list[dict]) -> list[str]:
    """A list of records as one table, columns in the order they first appear."""
    flat = [_flat(r) for r in rows[:MAX_ROWS]]
    cols = list(dict.fromkeys(k for r in flat for k in r))
    lines = ["| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    lines += ["| " + " | ".join(_cell(r.get(c, "")) for c in cols) + " |" for r in flat]
    if len(rows) > MAX_ROWS:
        lines.append(f"\n({len(rows) - MAX_ROWS} more rows in the JSON file)")
    return lines


def render_json(data: Any) -> list[str]:
    """Markdown for one results file: scalars as a key/value table, lists of records as tables."""
    if isinstance(data, list):
        if all(isinstance(r, dict) for r in data):
            return _records(data)
        return [_cell(data)]
    flat = _flat(data) if isinstance(data, dict) else {"value": data}
    lines: list[str] = []
    scalars = {k: v for k, v in flat.items()
               if not (isinstance(v, list) and v and all(isinstance(r, dict) for r in v))}
    if scalars:
        lines += ["| key | value |", "| --- | --- |"]
        lines += [f"| `{k}` | {_cell(v)} |" for k, v in scalars.items()]
    for k, v in flat.items():
        if k not in scalars:
            lines += ["", f"**`{k}`**", "", *_records(v)]
    return lines


def benchmark_tables() -> str:
    """The page of every ``benchmarks/results/*.json`` and ``experiments/results/*.json``."""
    out = ["# Benchmark and experiment tables", "",
           "Generated at build time from `benchmarks/results/*.json` (the benchmarks) and "
           "`experiments/results/*.json` (the long runs and studies), each written by the "
           "script named in [What is measured](index.md) or in the science notes; the `.md` "
           "beside each JSON file is the script's own commented table. Numbers to 4 "
           "significant digits.", ""]
    for folder in RESULTS:
        where = folder.relative_to(REPO).as_posix()
        out += [f"## {where.split('/')[0]}", ""]
        for p in sorted(folder.glob("*.json")):
            out += [f"### {p.stem}", "", f"`{where}/{p.name}`", ""]
            out += render_json(json.loads(p.read_text()))
            out.append("")
        pngs = sorted(folder.glob("*.png"))
        if pngs:
            out += [f"### Figures of `{where}`", ""]
            out += [f"![{p.stem}](img/{p.name})\n\n`{where}/{p.name}`\n" for p in pngs]
    return "\n".join(out) + "\n"


def _variable_rows(variables: dict) -> list[str]:
    """The table of a schema's variables (of the root, or of a group)."""
    out = ["| variable | dims | dtype | units | grandata_unit | long_name | required | notes |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    shown = {"dims", "dtype", "units", "grandata_unit", "long_name", "required"}
    for name, v in variables.items():
        notes = {k: x for k, x in v.items() if k not in shown and x not in ({}, None)}
        note = "; ".join(f"{k}: {_cell(x)}" for k, x in notes.items())
        out.append(f"| `{name}` | {', '.join(v.get('dims', [])) or 'scalar'} | "
                   f"{v.get('dtype', '')} | `{v.get('units', '')}` | "
                   f"{v.get('grandata_unit', '')} | {_cell(v.get('long_name', ''))} | "
                   f"{'yes' if v.get('required') else 'no'} | {note} |")
    return out


def _schema_section(s: dict) -> list[str]:
    out = [f"## `{s['name']}` {s['version']}", "", s.get("description", ""), ""]
    out += ["### Dimensions", "", "| dim | description |", "| --- | --- |"]
    for name, d in s.get("dims", {}).items():
        extra = " (unlimited)" if d.get("unlimited") else ""
        out.append(f"| `{name}` | {_cell(d.get('description', ''))}{extra} |")
    out += ["", "### Variables", ""] + _variable_rows(s.get("variables", {}))
    if s.get("open_variables"):
        out += ["", f"Other variables: {s['open_variables']}."]
    for where, g in s.get("groups", {}).items():
        out += ["", f"### Group `{where}`", "", _cell(g.get("description", "")), "",
                "Attributes: " + ", ".join(f"`{a}`" for a in g.get("attributes", {})) + ".", ""]
        out += _variable_rows(g.get("variables", {}))
        if g.get("open_variables"):
            out += ["", f"Other variables: {g['open_variables']}."]
    out += ["", "### Global attributes", "", "| attribute | type | description |",
            "| --- | --- | --- |"]
    for name, a in s.get("global_attributes", {}).items():
        desc = a.get("description", f"`{a['value']}`" if "value" in a else "")
        unit = f" ({a['grandata_unit']})" if a.get("grandata_unit") not in (None, "1") else ""
        opt = "" if a.get("required", True) else " Optional."
        out.append(f"| `{name}` | {a.get('type', '')} | {_cell(desc)}{unit}{opt} |")
    if s.get("encoding"):
        out += ["", "### Encoding", ""] + [f"* {k}: {v}" for k, v in s["encoding"].items()]
    return out + [""]


def file_reference() -> str:
    """The page of every schema of ``data_schema/``."""
    out = ["# File reference", "",
           "Generated at build time from the schemas the code reads "
           "(`data_schema/*.json`; `grandata/data_schema` is a link to that folder): "
           "what `grandata validate` checks and what the writers write. The CDL files "
           "beside them (`*.cdl`) read like `ncdump -h`.", ""]
    for p in sorted(SCHEMAS.glob("*.json")):
        out += _schema_section(json.loads(p.read_text()))
    for p in sorted(SCHEMAS.glob("*.md")):
        text = p.read_text().splitlines()
        title = text[0].lstrip("# ").strip() if text and text[0].startswith("#") else p.stem
        body = [("##" + ln) if ln.startswith("#") else ln for ln in text[1:]]
        out += [f"## Notes: {title}", "", f"`data_schema/{p.name}`", "", *body, ""]
    return "\n".join(out) + "\n"


def verbs_page() -> str:
    """Each verb's ``--help`` as the CLI prints it."""
    from grandata.cli import VERBS, build_parser

    out = ["# The verbs, one by one", "",
           "Generated at build time from the CLI's own parser "
           "(`grandata VERB --help` prints the same). The conventions every verb follows "
           "are in [The command line](cli.md).", ""]
    for verb in VERBS:
        text = build_parser(verb).format_help().rstrip()
        out += [f"## `grandata {verb}`", "", "```text", text, "```", ""]
    return "\n".join(out) + "\n"


def on_files(files: Files, config: Any) -> Files:
    """Add the generated pages and the results' figures to the site."""
    for uri, content in (("reference/files.md", file_reference()),
                         ("benchmarks/tables.md", benchmark_tables()),
                         ("guide/verbs.md", verbs_page())):
        files.append(File.generated(config, uri, content=content))
    for p in sorted(q for folder in RESULTS for q in folder.glob("*.png")):
        files.append(File.generated(config, f"benchmarks/img/{p.name}", abs_src_path=str(p)))
    return files
