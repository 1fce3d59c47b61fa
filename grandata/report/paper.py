"""The numbers the paper reports, each with where it says so, for side-by-side tables.

These are the only numbers of the paper typed in anywhere in grandata (the thresholds
T_e^c are typed in the events stage, which uses them); reports print them next to the
values computed from a run, never instead of them. Source: Bretz, Kondic & Kramar,
"Stochastic methods for slip prediction in a sheared granular system" (the tex in
``shared/paper``), discount-filter (DLM/EKF) path, IG(2, 1e-3) prior, 2,500 particles,
5e5 outputs.
"""
from __future__ import annotations

from grandata.events.params import PAPER_TE_C

#: dominant frequencies of the first 10 % of each signal, rad per output (sec. II.C.3)
OMEGA = {"v_x": 0.2476, "f_plr": 0.5401, "w2b0": 0.5387}

#: peak of the event count against T_e (sec. III.A, fig. 7a); its home is the events stage,
#: which offers it as ``Te_c="paper"``
TE_C = PAPER_TE_C

#: cross-detection at T_e^c (sec. III.B): share of the events of A also detected by B
CROSS_DETECTION = {
    ("v_x", "f_plr"): 0.93,
    ("v_x", "w2b0"): 0.97,
    ("f_plr", "w2b0"): 0.98,
}

#: share of the W2B0 events at T_e^c not detected by v_x / f_plr (sec. III.B)
W2B0_ONLY = {"v_x": 0.28, "f_plr": 0.26}

#: median advance notice at T_e = T_e^c, in outputs (sec. III.C, fig. 12a): W2B0 "over
#: ten", f_plr "around five", v_x "barely ... in advance at all" (read as ~0)
MEDIAN_ADVANCE = {"w2b0": ">10", "f_plr": "~5", "v_x": "~0"}

#: EKF re-initializations over the whole data set (sec. II.C.3)
EKF_REINITS = 1

#: number of slip events by the offline method: "hundreds" in 5e5 outputs (sec. II.A)
OFFLINE_SLIPS = "hundreds"
