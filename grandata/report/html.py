"""A self-contained HTML report: sections of text, tables and figures saved as PNG.

The report is a folder: ``report.html`` plus ``figures/*.png``; it opens from disk in any
browser, without a server. Nothing in it is typed in by hand except the paper's own numbers,
which are labelled as such next to ours.
"""
from __future__ import annotations

import datetime as _dt
import html
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import pandas as pd

__all__ = ["Section", "write_report"]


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


def _table_html(caption: str, df: pd.DataFrame) -> str:
    # human headers; the index name goes into the header row's first cell (pandas puts it
    # on a row of its own otherwise: the "stray index row")
    df = df.rename(columns=human)
    df.columns.name = human(df.index.name) if df.index.name is not None else None
    df.index.name = None
    body = df.to_html(index=True, escape=True, na_rep="—", float_format=lambda v: f"{v:.4g}",
                      border=0)
    return f"<div class='table'><p><b>{html.escape(caption)}</b></p>{body}</div>"


def write_report(out_dir: str | os.PathLike, title: str, sections: Sequence[Section], *,
                 subtitle: str = "", dpi: int = 110, progress: bool = False) -> Path:
    """Write ``out_dir/report.html`` and its figures; return the HTML path.

    The HTML is written to a temporary name and renamed, so a report on disk is complete.
    Figures are closed after saving.
    """
    import matplotlib.pyplot as plt
    from grandata.progress import tqdm

    bar = tqdm(total=sum(len(s.figures) for s in sections), desc="report", unit="figure",
               disable=not progress)
    out = Path(out_dir)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts.append(f"<p>{html.escape(subtitle)} <i>Generated {stamp} by grandata.</i></p>")
    parts.append("<ul>" + "".join(f"<li><a href='#s{k}'>{html.escape(s.title)}</a></li>"
                                  for k, s in enumerate(sections)) + "</ul>")
    for k, sec in enumerate(sections):
        parts.append(f"<h2 id='s{k}'>{html.escape(sec.title)}</h2>")
        parts += [f"<p>{html.escape(t)}</p>" for t in sec.text]
        parts += [f"<div class='note'>{html.escape(n)}</div>" for n in sec.notes]
        for cap, df in sec.tables.items():
            parts.append(_table_html(cap, df))
        for stem, fig in sec.figures.items():
            png = figdir / f"{stem}.png"
            fig.savefig(png, dpi=dpi, bbox_inches="tight")
            plt.close(fig)
            bar.update()
            cap = sec.captions.get(stem, stem)
            parts.append(f"<figure><img src='figures/{png.name}' alt='{html.escape(stem)}'>"
                         f"<figcaption>{html.escape(cap)}</figcaption></figure>")
    bar.close()
    parts.append(_IMAGE_CHECK)
    parts.append("</body></html>")
    path = out / "report.html"
    tmp = out / "report.html.tmp"
    tmp.write_text("\n".join(parts), encoding="utf-8")
    os.replace(tmp, path)
    return path
