"""The offline rule's defaults (paper sec. II.C.1): their one home, light to import.

:func:`grandata.regime.offline_slips`, :class:`grandata.regime.StickWindows`,
:class:`grandata.events.EventParams` (a scene's ``[events]``), the live analysis and the
simulation's figure all take them from here; this module imports nothing, so that reading a
scene does not load the numba kernels of :mod:`grandata.regime.offline`.
"""
from __future__ import annotations

__all__ = ["DEFAULT_V_L", "DEFAULT_V_S", "DEFAULT_WINDOW"]

#: The paper's offline slip threshold v_l (sec. II.C.1), d/tau_c.
DEFAULT_V_L: float = 2e-3
#: The paper's offline start threshold v_s (sec. II.C.1), d/tau_c.
DEFAULT_V_S: float = 2.5e-4
#: The paper's end-rule window: outputs averaged after a candidate end (sec. II.C.1).
DEFAULT_WINDOW: int = 50
