"""Mutations of grandata files and the verbs that read them, for tests/cli/test_fuzzed_inputs.py.

A case takes a valid file of one stage (a raw run, a measures, NME or events file), applies
to its root or to one of its groups (NME and events files of schema 2.0) one random mutation (:data:`MUTATIONS`: a dtype, the dims, an attribute, NaN / inf values,
a truncation, a variable named with quotes, angle brackets and non-ASCII characters, ...),
runs a verb on it through :func:`grandata.cli.main` (in this process: an uncaught exception
fails the test) and classifies the outcome (:func:`check`):

* exit 0: exactly one line on stdout, and an output that ``grandata validate`` (the verb)
  accepts (for
  ``report``: a page whose tags and attributes are only the report's own, no ``on*``
  attribute, no script but its own);
* exit 1: exactly one line on stderr, ``grandata VERB: error: ...``, naming a file;
* anything else (exit 70: a bug reported in one line; an exception; more lines) fails.
"""
from __future__ import annotations

import contextlib
import io
import re
import shutil
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path
from collections.abc import Callable

import numpy as np
import xarray as xr

#: names with quotes, angle brackets and non-ASCII characters, as a crafted file may hold
HOSTILE = ["nme_a' onerror='document.body.dataset.pwned=1", 'nme_"><script>document.body.'
           'dataset.pwned=1</script>', "nme_<img src=x onerror=alert(1)>", "nme_é\u00fc\u4e2d",
           "v_x'\"<>&", "nme_uc_</figure><b>"]


def _numeric(ds: xr.Dataset) -> list[str]:
    return [v for v in ds.variables if ds[v].dtype.kind in "fiu" and ds[v].size]


def _pick(rng: np.random.Generator, seq):
    seq = list(seq)
    return seq[int(rng.integers(len(seq)))] if seq else None


def m_dtype(ds, rng):
    v = _pick(rng, _numeric(ds))
    to = _pick(rng, ["float32", "int32", "int16", "int64", "float64", "uint8"])
    arr = ds[v].values
    with np.errstate(all="ignore"):
        new = np.nan_to_num(arr, nan=-1, posinf=1, neginf=-1).astype(to) if to[0] in "iu" \
            else arr.astype(to)
    ds[v] = (ds[v].dims, new, ds[v].attrs)
    return f"{v} as {to}"


def m_dims(ds, rng):
    v = _pick(rng, [n for n in ds.data_vars if ds[n].ndim >= 1])
    da = ds[v]
    if da.ndim >= 2 and rng.random() < 0.5:
        ds[v] = (tuple(reversed(da.dims)), da.values.T.copy(), da.attrs)
        return f"{v} transposed"
    dims = list(da.dims)
    dims[0] = dims[0] + "_x"
    ds[v] = (tuple(dims), da.values, da.attrs)
    return f"{v} along {dims[0]}"


def m_global_attr(ds, rng):
    key = _pick(rng, list(ds.attrs))
    op = _pick(rng, ["drop", "string", "number", "huge", "hostile"])
    if op == "drop":
        del ds.attrs[key]
    elif op == "string":
        ds.attrs[key] = "not a number <b>'\""
    elif op == "number":
        ds.attrs[key] = float(rng.choice([np.nan, np.inf, -1.0, 0.0, 1e300]))
    elif op == "huge":
        ds.attrs["comment_huge"] = "x" * 400_000
        return "a 400 kB global attribute"
    else:
        ds.attrs[key] = HOSTILE[int(rng.integers(len(HOSTILE)))]
    return f"global attribute {key!r}: {op}"


def m_var_attr(ds, rng):
    v = _pick(rng, list(ds.variables))
    key = _pick(rng, ["units", "long_name", "omega", "grandata_unit", "path"])
    if key in ds[v].attrs and rng.random() < 0.5:
        del ds[v].attrs[key]
        return f"{v}: no {key}"
    ds[v].attrs[key] = _pick(rng, [HOSTILE[0], "nan", float("nan"), -1.0, "m'<s>"])
    return f"{v}.{key} = {ds[v].attrs[key]!r}"


def m_nonfinite(ds, rng):
    v = _pick(rng, [n for n in _numeric(ds) if ds[n].dtype.kind == "f"])
    arr = ds[v].values.copy()
    flat = arr.reshape(-1)
    k = rng.integers(flat.size, size=max(1, int(rng.integers(1, 4))))
    flat[k] = _pick(rng, [np.nan, np.inf, -np.inf])
    ds[v] = (ds[v].dims, arr, ds[v].attrs)
    return f"{v}: non-finite at {k.tolist()}"


def m_rename(ds, rng):
    v = _pick(rng, [n for n in ds.data_vars])
    name = HOSTILE[int(rng.integers(len(HOSTILE)))]
    if rng.random() < 0.5:
        ds[name] = ds[v]  # a copy under a hostile name
        return f"copy of {v} named {name!r}"
    ds[name] = ds[v]
    del ds[v]
    return f"{v} renamed {name!r}"


def m_drop(ds, rng):
    v = _pick(rng, list(ds.data_vars))
    del ds[v]
    return f"{v} dropped"


def m_time(ds, rng):
    t = ds["time"].values.copy()
    k = int(rng.integers(1, t.size))
    op = _pick(rng, ["duplicate", "reverse", "nan"])
    if op == "duplicate":
        t[k] = t[k - 1]
    elif op == "reverse":
        t = t[::-1].copy()
    else:
        t = t.astype(float)
        t[k] = np.nan
    ds["time"] = ("time", t, ds["time"].attrs)
    return f"time: {op}"


def m_events_index(ds, rng):
    ints = [v for v in ds.data_vars if ds[v].dtype.kind in "iu" and ds[v].size]
    v = _pick(rng, ints)
    if v is None:
        return m_nonfinite(ds, rng)
    arr = ds[v].values.copy()
    arr.reshape(-1)[int(rng.integers(arr.size))] = _pick(rng, [-5, 10**6, 2**31 - 1])
    ds[v] = (ds[v].dims, arr, ds[v].attrs)
    return f"{v}: an index out of range"


#: dataset mutations (the file is rewritten by xarray without CF decoding)
MUTATIONS: dict[str, Callable] = {
    "dtype": m_dtype, "dims": m_dims, "global_attr": m_global_attr, "var_attr": m_var_attr,
    "nonfinite": m_nonfinite, "rename": m_rename, "drop": m_drop, "time": m_time,
    "index": m_events_index,
}
#: byte-level mutations of the file
BYTE_MUTATIONS = ("truncate", "flip")


def mutate(src: Path, dst: Path, rng: np.random.Generator) -> str | None:
    """Write a mutated copy of ``src`` to ``dst``; return what was done (None: not possible)."""
    kinds = list(MUTATIONS) + list(BYTE_MUTATIONS)
    kind = kinds[int(rng.integers(len(kinds)))]
    if kind in BYTE_MUTATIONS:
        data = bytearray(src.read_bytes())
        if kind == "truncate":
            n = int(rng.integers(0, len(data)))
            dst.write_bytes(bytes(data[:n]))
            return f"truncated to {n} of {len(data)} bytes"
        for k in rng.integers(len(data) // 4, len(data), size=8):
            data[int(k)] ^= 0xFF
        dst.write_bytes(bytes(data))
        return "8 bytes flipped"
    with xr.open_datatree(src, decode_cf=False) as f:  # NME / events 2.0: groups
        tree = f.load()
    if not tree.children:  # a file without groups (a run, a measures file): as before
        with xr.open_dataset(src, decode_cf=False) as f:
            ds = f.load()
        try:
            what = MUTATIONS[kind](ds, rng)
            ds.to_netcdf(dst)
        except Exception:
            return None
        return what
    nodes = [n for n in tree.subtree if n.has_data]
    node = nodes[int(rng.integers(len(nodes)))]  # the root, or one group <path>/<measure>
    ds = node.to_dataset(inherit=False)
    try:
        what = MUTATIONS[kind](ds, rng)
        node.dataset = ds
        tree.to_netcdf(dst)
    except Exception:
        return None
    return what if node is tree else f"group {node.path}: {what}"


@dataclass
class Outcome:
    case: str
    rc: int
    out: list[str]
    err: list[str]
    problem: str | None = None


def run_verb(argv: list[str]) -> tuple[int, list[str], list[str]]:
    """``grandata ARGV`` in this process: exit code, stdout lines, stderr lines."""
    from grandata.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue().splitlines(), [ln for ln in err.getvalue().splitlines() if ln]


class _Tags(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: set[str] = set()
        self.attrs: set[str] = set()
        self.srcs: list[str] = []
        self.scripts = 0

    def handle_starttag(self, tag, attrs):
        self.tags.add(tag)
        self.scripts += tag == "script"
        for k, v in attrs:
            self.attrs.add(k)
            if k == "src":
                self.srcs.append(v or "")


#: the tags and attributes of grandata's report (anything else came from the data)
REPORT_TAGS = {"html", "head", "meta", "title", "style", "body", "h1", "h2", "p", "i", "b", "ul",
               "li", "a", "div", "table", "thead", "tbody", "tr", "th", "td", "figure", "img",
               "figcaption", "script"}
REPORT_ATTRS = {"lang", "charset", "href", "id", "class", "src", "alt", "border", "style",
                "halign", "valign"}


def report_problem(html_path: Path) -> str | None:
    """Why a written report is unsafe or broken (None if it is fine)."""
    if not html_path.is_file():
        return "no report.html"
    p = _Tags()
    p.feed(html_path.read_text(encoding="utf-8"))
    if p.tags - REPORT_TAGS:
        return f"foreign tags {sorted(p.tags - REPORT_TAGS)}"
    if p.attrs - REPORT_ATTRS:
        return f"foreign attributes {sorted(p.attrs - REPORT_ATTRS)}"
    if p.scripts != 1:
        return f"{p.scripts} scripts"
    bad = [s for s in p.srcs if not re.fullmatch(r"figures/[A-Za-z0-9._-]+\.png", s)]
    if bad:
        return f"img src {bad}"
    missing = [s for s in p.srcs if not (html_path.parent / s).is_file()]
    return f"missing figures {missing}" if missing else None


def check(case: str, verb: str, rc: int, out: list[str], err: list[str], output: Path | None,
          files: list[Path]) -> Outcome:
    """Classify one outcome (see the module docstring)."""
    o = Outcome(case, rc, out, err)
    if rc == 0:
        first = "valid: " if verb == "validate" else f"grandata {verb}: wrote "
        if len(out) != 1 and verb != "validate" or not out or not out[0].startswith(first):
            o.problem = f"exit 0 but stdout {out!r}"
        elif output is not None and not output.exists():
            o.problem = "exit 0 but no output"
        elif output is not None and verb == "report":
            o.problem = report_problem(output / "report.html")
        elif output is not None and output.suffix == ".nc":
            vrc, _, verr = run_verb(["validate", str(output), "-q"])
            if vrc != 0:
                o.problem = f"exit 0 with an output validate rejects: {verr}"
        return o
    if rc != 1:
        o.problem = f"exit {rc}: {err[-1:]!r}"
    elif len(err) != 1 or not err[0].startswith(f"grandata {verb}: error: "):
        o.problem = f"stderr is not one error line: {err!r}"
    elif not any(f.name in err[0] for f in files):
        o.problem = f"the message names no file: {err[0]!r}"
    elif "Traceback" in err[0]:
        o.problem = "a traceback"
    return o


# ---------------------------------------------------------------- LAMMPS dumps (issue 21)
def write_dumps(run: Path, folder: Path, frames: int = 20) -> dict[str, Path]:
    """The first ``frames`` frames of a raw run as the two text dumps LAMMPS writes (an
    atoms ``dump custom`` with ``id type radius mass x y vx vy`` and a contacts ``dump
    local`` of ``c_pairs[1] c_pairs[2] c_forces[1] c_forces[2]``), at steps ``k *
    output_every``, %.17g: what ``grandata ingest lammps`` reads."""
    folder.mkdir(parents=True, exist_ok=True)
    with xr.open_dataset(run, mask_and_scale=False) as ds:
        ds = ds.isel(time=slice(0, frames)).load()
    every = int(ds.attrs["output_every"])
    width = float(ds.attrs["box_width"])
    types = np.array([1, 3, 4])[ds.role.values.astype(int)]
    ylo, yhi = float(ds.y.min()) - 1.0, float(ds.y.max()) + 1.0
    top = ds.role.values == 2
    if "vx" in ds:
        vx, vy = ds.vx.values, ds.vy.values
    else:  # not stored: the top wall (rigid) moves with its own velocity, the rest at rest
        vx = np.where(top[None, :], ds.wall_vx.values[:, None], 0.0)
        vy = np.where(top[None, :], ds.wall_vy.values[:, None], 0.0)
    ft = "ft" in ds
    atoms, contacts = [], []
    for t in range(ds.sizes["time"]):
        head = [f"{t * every}", "ITEM: BOX BOUNDS pp ff pp", f"0 {width!r}", f"{ylo!r} {yhi!r}",
                "-0.5 0.5"]
        atoms += ["ITEM: TIMESTEP", head[0], "ITEM: NUMBER OF ATOMS", str(ds.sizes["particle"]),
                  *head[1:], "ITEM: ATOMS id type radius mass x y vx vy"]
        for p in range(ds.sizes["particle"]):
            atoms.append(f"{p + 1} {types[p]} {ds.radius.values[p]:.17g} {ds.mass.values[p]:.17g} "
                         f"{ds.x.values[t, p]:.17g} {ds.y.values[t, p]:.17g} "
                         f"{vx[t, p]:.17g} {vy[t, p]:.17g}")
        n = int(ds.n_contacts.values[t])
        contacts += ["ITEM: TIMESTEP", head[0], "ITEM: NUMBER OF ENTRIES", str(n), *head[1:],
                     "ITEM: ENTRIES c_pairs[1] c_pairs[2] c_forces[1]" + (" c_forces[2]" if ft else "")]
        for s in range(n):
            contacts.append(f"{ds.contact_i.values[t, s] + 1} {ds.contact_j.values[t, s] + 1} "
                            f"{ds.fn.values[t, s]:.17g}" + (f" {ds.ft.values[t, s]:.17g}" if ft else ""))
    out = {"atoms": folder / "atoms.dump", "contacts": folder / "contacts.dump"}
    out["atoms"].write_text("\n".join(atoms) + "\n")
    out["contacts"].write_text("\n".join(contacts) + "\n")
    out["dt"] = float(ds.attrs["dt"])  # type: ignore[assignment]
    return out


#: what a number in a dump may become
_TOKENS = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e-300", "abc", "1e30", "-0.5",
           "99999999999999999999", "9007199254740993", "3.5", "", "1 2"]


def _dump_line_mutation(lines: list[str], rng: np.random.Generator) -> str:
    op = _pick(rng, ["token", "token", "token", "delete", "duplicate", "swap", "count",
                     "columns", "self", "dup_row", "garbage", "step"])
    k = int(rng.integers(len(lines)))
    if op == "token":
        rows = [i for i, ln in enumerate(lines) if ln and ln[0].isdigit() and " " in ln]
        k = _pick(rng, rows)
        parts = lines[k].split()
        c = int(rng.integers(len(parts)))
        parts[c] = _pick(rng, _TOKENS)
        lines[k] = " ".join(parts)
        return f"line {k + 1}, column {c + 1} -> {parts[c]!r}"
    if op == "delete":
        del lines[k]
        return f"line {k + 1} deleted"
    if op == "duplicate":
        lines.insert(k, lines[k])
        return f"line {k + 1} duplicated"
    if op == "swap":
        j = int(rng.integers(len(lines)))
        lines[k], lines[j] = lines[j], lines[k]
        return f"lines {k + 1} and {j + 1} swapped"
    if op == "count":
        heads = [i for i, ln in enumerate(lines) if ln.startswith("ITEM: NUMBER OF")]
        k = _pick(rng, heads) + 1
        lines[k] = _pick(rng, ["-3", "0", "1000000000000", "12abc", str(int(lines[k]) + 1),
                               str(max(int(lines[k]) - 1, 0))])
        return f"count at line {k + 1} -> {lines[k]}"
    if op == "columns":
        heads = [i for i, ln in enumerate(lines) if ln.startswith(("ITEM: ATOMS", "ITEM: ENTRIES"))]
        k = _pick(rng, heads)
        parts = lines[k].split()
        c = int(rng.integers(2, len(parts)))
        parts[c] = _pick(rng, ["q", "x", "id", "type", "radius", "c_x"])
        lines[k] = " ".join(parts)
        return f"header at line {k + 1}: column {c - 1} named {parts[c]}"
    if op in ("self", "dup_row"):
        rows = [i for i, ln in enumerate(lines) if ln and ln[0].isdigit() and len(ln.split()) in (3, 4)]
        k = _pick(rng, rows)
        if k is None:
            return "no contact row"
        if op == "dup_row":
            lines.insert(k, lines[k])
            return f"contact row {k + 1} listed twice"
        parts = lines[k].split()
        parts[1] = parts[0]
        lines[k] = " ".join(parts)
        return f"contact row {k + 1} of an atom with itself"
    if op == "step":
        steps = [i for i, ln in enumerate(lines) if ln == "ITEM: TIMESTEP"]
        k = _pick(rng, steps) + 1
        lines[k] = _pick(rng, ["0", "-10", "5", "x", str(10**30)])
        return f"step at line {k + 1} -> {lines[k]}"
    lines.insert(k, _pick(rng, ["", "garbage", "ITEM: TIMESTEP", "ITEM: ATOMS", "\x00\x01"]))
    return f"a line inserted at {k + 1}"


def mutate_dumps(src: dict[str, Path], dst: Path, rng: np.random.Generator) -> tuple[str, dict[str, Path]]:
    """Copies of the two dumps in ``dst``, one of them mutated (a number, a line, a header
    count or column name, a self-contact, a repeated contact, a step, a truncation or
    flipped bytes); returns what was done and the copies."""
    dst.mkdir(parents=True, exist_ok=True)
    out = {k: dst / src[k].name for k in ("atoms", "contacts")}
    for k in out:
        shutil.copyfile(src[k], out[k])
    which = _pick(rng, ["atoms", "contacts"])
    p = out[which]
    kind = _pick(rng, ["line", "line", "line", "line", "truncate", "flip"])
    if kind == "truncate":
        data = p.read_bytes()
        n = int(rng.integers(0, len(data)))
        p.write_bytes(data[:n])
        return f"{which} dump truncated to {n} of {len(data)} bytes", out
    if kind == "flip":
        data = bytearray(p.read_bytes())
        for k in rng.integers(0, len(data), size=4):
            data[int(k)] ^= int(rng.integers(1, 256))
        p.write_bytes(bytes(data))
        return f"{which} dump: 4 bytes changed", out
    lines = p.read_text().split("\n")
    what = _dump_line_mutation(lines, rng)
    p.write_text("\n".join(lines))
    return f"{which} dump: {what}", out
