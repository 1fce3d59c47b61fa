"""Classes of events (paper sec. III.A): slip, micro-slip, local change, other."""
from __future__ import annotations

import numpy as np
import pandas as pd

from .matching import overlaps

__all__ = ["CLASSES", "micro_slips", "local_changes", "classify_events"]

#: Event classes (sec. III.A): offline slip, micro-slip (v_x event matching no slip),
#: local change (w2b0 event matching no f_plr event), other (none of these).
CLASSES: tuple[str, ...] = ("slip", "micro-slip", "local change", "other")


def micro_slips(vx_events: pd.DataFrame, slips: pd.DataFrame) -> pd.DataFrame:
    r"""Micro-slips: events of the :math:`v_x` model at its :math:`T_e^c` (paper: 0.1 on the
    discount path) that match no offline slip (paper, sec. III.A)."""
    return vx_events[~overlaps(vx_events, slips)]


def local_changes(w2b0_events: pd.DataFrame, fplr_events: pd.DataFrame) -> pd.DataFrame:
    r"""Local changes: events of the W2B0 model at its :math:`T_e^c` (paper: 0.4) that match
    no event of the :math:`f_{plr}` model at its :math:`T_e^c` (paper: 0.1) (sec. III.A)."""
    return w2b0_events[~overlaps(w2b0_events, fplr_events)]


def classify_events(
    events: pd.DataFrame,
    slips: pd.DataFrame,
    micro: pd.DataFrame | None = None,
    local: pd.DataFrame | None = None,
) -> np.ndarray:
    """Class of each event: ``"slip"`` if it matches an offline slip, else ``"micro-slip"``
    if it matches a micro-slip, else ``"local change"`` if it matches a local change,
    else ``"other"`` (paper, sec. III.A; colours of figs. 10-11)."""
    out = np.full(len(events), "other", dtype=object)
    for cls, table in (("local change", local), ("micro-slip", micro), ("slip", slips)):
        if table is not None and len(events):
            out[overlaps(events, table.reset_index(drop=True))] = cls
    return out
