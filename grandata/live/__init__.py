"""Live early warning: the analysis of a run while LAMMPS computes it (see :mod:`.analysis`)."""
from __future__ import annotations

from .analysis import LiveAnalysis, LiveWarning, calibration_length

__all__ = ["LiveAnalysis", "LiveWarning", "calibration_length"]
