"""A self-contained HTML report: sections of text, tables and figures saved as PNG.

The report is a folder: ``report.html`` plus ``figures/*.png``; it opens from disk in any
browser, without a server. Nothing in it is typed in by hand except the paper's own numbers,
which are labelled as such next to ours.

Every string that reaches the page comes from the data (variable names of the input file,
attributes, numbers) and passes through one helper, :func:`element`, which escapes text and
attribute values (``&``, ``<``, ``>``, ``"`` and ``'``) and double-quotes attributes; the page
is built only from its :class:`Markup`. Figure files are named by :func:`figure_file` (safe
characters only, whatever the figure's key), so a variable named ``nme_a' onerror='...``
is text on the page and never markup or script. The page and its figures are written
through :func:`grandata.io.atomic.atomic_output` (unique temporary names, then renamed):
a report on disk is complete, and a failed one (a full disk) leaves the old one. A report
removes or replaces only the files it wrote itself (its manifest, :data:`MANIFEST`), and
only with ``--force``.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import html
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Mapping, Sequence

import pandas as pd

__all__ = ["Section", "write_report", "Markup", "element", "escape", "figure_file",
           "MANIFEST", "own_files"]


class Markup(str):
    """A piece of HTML that is safe to put on the page as is (built by :func:`element`)."""


def escape(value: object) -> Markup:
    """``value`` as text for the page, in element content or in a quoted attribute value."""
    if isinstance(value, Markup):
        return value
    return Markup(html.escape(str(value), quote=True))


def element(tag: str, *children: object, **attrs: object) -> Markup:
    """``<tag attr="value">children</tag>``: every child that is not :class:`Markup`, and
    every attribute value, escaped. Attribute names are Python keywords (``class_`` gives
    ``class``); ``None`` leaves an attribute out. Void tags (``img``, ``meta``) get no
    closing tag."""
    if not re.fullmatch(r"[a-z][a-z0-9]*", tag):
        raise ValueError(f"element: bad tag name {tag!r}")
    parts = [tag]
    for name, val in attrs.items():
        name = name.rstrip("_").replace("_", "-")
        if not re.fullmatch(r"[a-z][a-z0-9-]*", name) or name.startswith("on"):
            raise ValueError(f"element: attribute {name!r} is not allowed")
        if val is not None:
            parts.append(f'{name}="{escape(val)}"')
    body = "".join(escape(c) for c in children)
    if tag in ("img", "meta", "br", "hr"):
        return Markup(f"<{' '.join(parts)}>")
    return Markup(f"<{' '.join(parts)}>{body}</{tag}>")


def figure_file(stem: str) -> str:
    """The PNG name of a figure: its key in safe characters (``[A-Za-z0-9._-]``, at most 80),
    with a short hash of the key when anything had to be replaced (names stay unique)."""
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", str(stem))[:80].lstrip(".") or "figure"
    if safe != stem:
        safe += "-" + hashlib.sha256(str(stem).encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return safe + ".png"


@dataclass
class Section:
    """One section of the report.

    Parameters
    ----------
    title
        Heading.
    text
        Paragraphs (plain text; escaped).
    figures
        ``{file stem: matplotlib Figure}``, saved as ``figures/<stem>.png``, in order.
    captions
        ``{file stem: caption}``.
    tables
        ``{caption: DataFrame}``.
    notes
        Highlighted remarks (e.g. where our numbers differ from the paper's).
    """

    title: str
    text: Sequence[str] = ()
    figures: Mapping[str, Any] = field(default_factory=dict)
    captions: Mapping[str, str] = field(default_factory=dict)
    tables: Mapping[str, pd.DataFrame] = field(default_factory=dict)
    notes: Sequence[str] = ()


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.7em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:1em 0;font-size:.92em}
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:right}th{background:#f3f3f3}
td:first-child,th:first-child{text-align:left}
figure{display:inline-block;margin:.8em;vertical-align:top;max-width:100%}
figure img{max-width:520px;width:100%;border:1px solid #eee}
figcaption{font-size:.85em;color:#555;max-width:520px}
.note{background:#fff6db;border-left:4px solid #e0a800;padding:.5em .8em;margin:.6em 0}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}
"""


#: on load, count the figures that really loaded; a missing one is shown as a warning and the
#: counts are left on <body data-images-total/-loaded> for automated checks (headless Chromium)
_IMAGE_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (im) { return im.complete && im.naturalWidth > 0; });
  document.body.dataset.imagesTotal = imgs.length;
  document.body.dataset.imagesLoaded = ok.length;
  imgs.forEach(function (im) {
    if (!(im.complete && im.naturalWidth > 0)) {
      var w = document.createElement('div'); w.className = 'note';
      w.textContent = 'figure failed to load: ' + im.getAttribute('src');
      im.parentNode.insertBefore(w, im);
    }
  });
});
</script>"""


#: column and index names of grandata's tables -> the header a reader sees
HEADERS: dict[str, str] = {
    "lb_stat": "Ljung-Box Q", "lb_df": "Ljung-Box df", "lb_pvalue": "Ljung-Box p",
    "lb_ratio": "Ljung-Box Q/df", "lb_windows": "stick windows used", "lb_n": "samples (LB)",
    "sw_stat": "Shapiro-Wilk W", "sw_pvalue": "Shapiro-Wilk p", "sw_n": "samples (SW)",
    "nme_std": "std of NME", "nme_mean": "mean of NME", "n": "samples",
    "Te_c": "T_e^c", "n_events": "events at T_e^c", "r_tp": "r_tp", "r_fp": "r_fp",
    "r_fp_adj": "adjusted r_fp", "ta_median": "median advance notice t_a (outputs)",
    "r_a": "r_a", "NME": "NME", "quantity": "quantity", "stage": "stage",
    "seconds": "seconds", "reused": "reused", "detail": "detail",
}


def human(name: object) -> str:
    """The header of a column or index name (``lb_stat`` -> ``Ljung-Box Q``)."""
    text = str(name)
    return HEADERS.get(text, text.replace("_", " "))


def _table_html(caption: str, df: pd.DataFrame) -> Markup:
    # human headers; the index name goes into the header row's first cell (pandas puts it
    # on a row of its own otherwise: the "stray index row")
    df = df.rename(columns=human)
    df.columns.name = human(df.index.name) if df.index.name is not None else None
    df.index.name = None
    df = df.rename(index=str)
    # pandas escapes every cell, index and header (escape=True); its own markup is fixed
    body = Markup(df.to_html(index=True, escape=True, na_rep="—",
                             float_format=lambda v: f"{v:.4g}", border=0))
    return element("div", element("p", element("b", caption)), body, class_="table")


#: the report's own list of the files it wrote in its folder (what ``--force`` may replace)
MANIFEST = ".grandata-report-manifest.json"


def own_files(out: Path) -> set[str]:
    """The files (relative to ``out``) an earlier report wrote there: its manifest's list, or,
    for a report of an older grandata (no manifest), ``report.html`` and the figures its page
    shows (``src="figures/NAME"``). Nothing else in ``out`` is the report's."""
    import json

    man = out / MANIFEST
    if man.is_file() and not man.is_symlink():
        try:
            files = json.loads(man.read_text(encoding="utf-8")).get("files", [])
            return {str(f) for f in files if isinstance(f, str)}
        except (ValueError, OSError, AttributeError):
            return set()
    page = out / "report.html"
    if page.is_file() and not page.is_symlink():
        text = page.read_text(encoding="utf-8", errors="replace")
        if "by grandata" in text:
            return {"report.html"} | {f"figures/{n}" for n in
                                      re.findall(r'src="figures/([A-Za-z0-9_.\-]+)"', text)}
    return set()


def write_report(out_dir: str | os.PathLike, title: str, sections: Sequence[Section], *,
                 subtitle: str = "", dpi: int = 110, progress: bool = False,
                 overwrite: bool = False, inputs: Sequence[str | os.PathLike] = ()) -> Path:
    """Write ``out_dir/report.html`` and its figures ``out_dir/figures/*.png``; return the
    HTML path.

    The figures are drawn into a unique temporary folder, then each is renamed into
    ``figures/``, and the page is written to a unique temporary name and renamed
    (:func:`grandata.io.atomic.atomic_output`), while the folder is locked (a second report
    into it is refused). The report removes or replaces only what it wrote itself: the files
    listed in its manifest (:data:`MANIFEST`, see :func:`own_files`), and only with
    ``overwrite`` (``--force``). Any other file in the folder or in ``figures/`` is kept; one
    that a figure of the new report would replace is refused before anything is moved. An
    existing report is replaced only with ``overwrite``. ``inputs`` (the files the report
    reads) are never written. Figures are closed after saving.
    """
    from contextlib import ExitStack

    import matplotlib.pyplot as plt
    from grandata.io.atomic import atomic_output, output_lock, remove_leftovers, remove_path, temp_path, write_errors
    from grandata.progress import tqdm

    out = Path(out_dir)
    path = out / "report.html"
    figs = out / "figures"
    _refuse_targets(out, inputs, overwrite)
    created = not out.exists()
    with write_errors(out):
        out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=sum(len(s.figures) for s in sections), desc="report", unit="figure",
               disable=not progress)
    made_figs = False
    try:
        with ExitStack() as stack:
            stack.enter_context(output_lock(out, folder=True))  # covers every file below
            remove_leftovers(figs)
            old = own_files(out)
            with write_errors(figs):
                stage = temp_path(figs, folder=True)
            stack.callback(remove_path, stage)
            tmp = stack.enter_context(atomic_output(path, overwrite=overwrite, lock=False,
                                                    clean=True))
            page = _page(title, subtitle, sections, stage, dpi, bar, plt)
            names = sorted(q.name for q in stage.iterdir())
            _refuse_foreign(figs, names, old, inputs)
            with write_errors(figs):
                made_figs = not figs.exists()
                figs.mkdir(exist_ok=True)
                for n in names:
                    os.replace(stage / n, figs / n)
            tmp.write_text(page, encoding="utf-8")
        _write_manifest(out, old, names)
    except BaseException:
        if created:
            import shutil

            shutil.rmtree(out, ignore_errors=True)
        elif made_figs and figs.is_dir() and not any(figs.iterdir()):
            figs.rmdir()
        raise
    finally:
        bar.close()
    return path


def _refuse_targets(out: Path, inputs: Sequence[str | os.PathLike], overwrite: bool) -> None:
    """Before any work: the report never writes an input, an existing report only with
    ``overwrite``, and never through a ``figures`` link or file."""
    from grandata.io.atomic import refuse_inputs

    path, figs = out / "report.html", out / "figures"
    refuse_inputs([path, out / MANIFEST], inputs)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists (use --force to replace it)")
    if figs.is_symlink() or (figs.exists() and not figs.is_dir()):
        raise FileExistsError(f"{figs}: is not a folder of its own (a link, or a file); the "
                              f"report does not write through it: write elsewhere (-o)")


def _refuse_foreign(figs: Path, names: Sequence[str], old: set[str],
                    inputs: Sequence[str | os.PathLike]) -> None:
    """Nothing of the user's is replaced by a figure: checked before any move."""
    from grandata.io.atomic import refuse_inputs

    refuse_inputs([figs / n for n in names], inputs)
    for n in names:
        dest = figs / n
        if (dest.exists() or dest.is_symlink()) and f"figures/{n}" not in old:
            raise FileExistsError(
                f"{dest}: exists and was not written by grandata report (its "
                f"manifest does not list it): it is kept; move it, or write the "
                f"report elsewhere (-o)")


def _write_manifest(out: Path, old: set[str], names: Sequence[str]) -> None:
    """The manifest of the new report's files, then the old report's own files it has not."""
    import json

    from grandata.io.atomic import atomic_output

    new = {"report.html"} | {f"figures/{n}" for n in names}
    with atomic_output(out / MANIFEST, overwrite=True, lock=False) as mtmp:
        mtmp.write_text(json.dumps({"written_by": "grandata report",
                                    "files": sorted(new)}, indent=1), encoding="utf-8")
    for rel in sorted(old - new):
        q = out / rel
        if rel.startswith("figures/") and q.is_file() and not q.is_symlink():
            q.unlink()


def _page(title: str, subtitle: str, sections: Sequence[Section], figdir: Path, dpi: int,
          bar: Any, plt: Any) -> str:
    """The HTML of the page; saves each figure into ``figdir`` on the way."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    head = element("head", element("meta", charset="utf-8"), element("title", title),
                   element("style", Markup(_CSS)))
    body: list[Markup] = [element("h1", title),
                          element("p", f"{subtitle} ", element("i", f"Generated {stamp} by grandata.")),
                          element("ul", *(element("li", element("a", s.title, href=f"#s{k}"))
                                          for k, s in enumerate(sections)))]
    used: set[str] = set()
    for k, sec in enumerate(sections):
        body.append(element("h2", sec.title, id=f"s{k}"))
        body += [element("p", t) for t in sec.text]
        body += [element("div", n, class_="note") for n in sec.notes]
        body += [_table_html(cap, df) for cap, df in sec.tables.items()]
        for stem, fig in sec.figures.items():
            name = figure_file(stem)
            while name in used:  # two keys that differ only in unsafe characters
                name = name[:-4] + "_.png"
            used.add(name)
            fig.savefig(figdir / name, dpi=dpi, bbox_inches="tight")
            plt.close(fig)
            bar.update()
            body.append(element("figure", element("img", src=f"figures/{name}", alt=stem),
                                element("figcaption", sec.captions.get(stem, stem))))
    body.append(Markup(_IMAGE_CHECK))
    return "<!DOCTYPE html>\n" + element("html", head, element("body", *body), lang="en")
