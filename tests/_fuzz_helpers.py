"""Mutations of grandata files and the verbs that read them, for tests/test_hardening_fuzz.py.

A case takes a valid file of one stage (a raw run, a measures, NME or events file), applies
one random mutation (:data:`MUTATIONS`: a dtype, the dims, an attribute, NaN / inf values,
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
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path
from typing import Callable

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
    with xr.open_dataset(src, decode_cf=False) as f:
        ds = f.load()
    try:
        what = MUTATIONS[kind](ds, rng)
        ds.to_netcdf(dst)
    except Exception:  # noqa: BLE001 - a mutation xarray cannot write: not a case
        return None
    return what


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
