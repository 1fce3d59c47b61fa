"""Forecast skill of the warnings (issue 23): Molchan diagrams, area skill, null models,
operating curves over the whole T_e scan and matched operating points.

* :func:`molchan`, :func:`area_skill` — the Molchan diagram of a score series and its area
  skill (the definition is in :mod:`grandata.skill.molchan`);
* :func:`bootstrap_area` — a CI of the area skill by resampling slip cycles;
* :func:`renewal_score`, :func:`random_score` — the null scores;
* :func:`operating_curves`, :func:`matched_points` — r_tp, r_fp, advance notice and r_a over
  the T_e scan with the leader attribution, at matched operating points;
* :func:`skill_dataset`, :func:`skill_file` — everything for an EVENTS.nc, as SKILL.nc.
"""
from __future__ import annotations

from .bootstrap import bootstrap_area, pair_counts
from .curves import authors_end, matched_points, operating_curves
from .dataset import check_skill, skill_dataset, skill_file
from .tables import area_table, minus_null_table, points_table
from .molchan import alarm_windows, area_skill, molchan, nu_on_tau_grid, window_max
from .nulls import random_score, renewal_score, slip_gaps, slip_period

__all__ = ["alarm_windows", "area_skill", "area_table", "authors_end", "bootstrap_area",
           "check_skill", "matched_points", "minus_null_table", "molchan", "nu_on_tau_grid", "operating_curves",
           "pair_counts", "points_table", "random_score", "renewal_score", "skill_dataset", "skill_file",
           "slip_gaps", "slip_period", "window_max"]
