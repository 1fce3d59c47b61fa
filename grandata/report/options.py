"""The ``[report]`` table of a scene: :class:`ReportOptions`."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from grandata.table import from_table

__all__ = ["ReportOptions"]


@dataclass(frozen=True)
class ReportOptions:
    """What the report of a run holds.

    Attributes
    ----------
    enabled
        Write the report (the pipeline skips it when False).
    frame
        Frame of the raw run drawn in fig. 1a (the particle snapshot).
    fused_model
        A ``grandata predict train`` model file (relative to the scene file's folder; the
        :class:`grandata.config.Config` resolves it): the report gains a section with its
        score of the run and its skill beside the |NME|s (:mod:`grandata.report.fused`).
        None: no such section.
    """

    enabled: bool = True
    frame: int = 0
    fused_model: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled: must be true or false, got {self.enabled!r}")
        if isinstance(self.frame, bool) or not isinstance(self.frame, int):
            raise ValueError(f"frame: must be an integer, got {self.frame!r}")
        if self.fused_model is not None and not (isinstance(self.fused_model, str)
                                                 and self.fused_model.strip()):
            raise ValueError(f"fused_model: the path of a model file (a string), got "
                             f"{self.fused_model!r}")

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str = "[report]") -> ReportOptions:
        """Build from a scene's ``[report]`` table; errors name ``where`` and the key."""
        return from_table(cls, table, where)
