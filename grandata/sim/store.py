"""``[store]``: what each frame of a run keeps, and which frames (a table of the scene file)."""
from __future__ import annotations

from dataclasses import dataclass, field

from grandata.sim.tables import check, field_doc as _meta

__all__ = ["STORE_FRAMES", "STORE_SPANS", "Store"]

#: accepted values of ``[store] frames`` (see :class:`Store`)
STORE_FRAMES = ("all", "every", "events")
#: accepted values of ``[store] span``
STORE_SPANS = ("event", "onset")


@dataclass(frozen=True)
class Store:
    """What each frame stores beyond positions, wall and normal contact forces."""

    velocities: bool = field(default=True, **_meta("store vx, vy of every particle"))
    rotations: bool = field(default=False, **_meta("store omega (angular velocity) of every particle"))
    tangential_forces: bool = field(default=True, **_meta("store ft, the tangential force magnitude"))
    chunk_frames: int = field(default=100, **_meta(
        "frames per time chunk of the netCDF file (and per checkpoint of --resume)"))
    frames: str = field(default="all", **_meta(
        'which frames keep positions and contacts: "all", "every" (frame 0 and every '
        '`every`-th), or "events" (frame 0 and windows of `before` / `after` frames around '
        "each event the live detectors find); anything but \"all\" runs the live analysis "
        "(grandata.live), which computes the measures, NME and events of every frame"))
    every: int = field(default=100, **_meta('frames between kept frames, for frames = "every"'))
    before: int = field(default=200, **_meta(
        'frames kept before each event start, for frames = "events"'))
    after: int = field(default=200, **_meta(
        'frames kept after each event (while it runs and after), for frames = "events"'))
    trigger: str = field(default="slips", **_meta(
        'what opens a window, for frames = "events": "slips" (|v_x| above the offline '
        "threshold v_l of [events], i.e. the wall slipping) or a modelled measure's name "
        "(its live detector's events)"))
    span: str = field(default="event", **_meta(
        'what a window covers, for frames = "events": "event" (from `before` frames before '
        "its start to `after` frames after its end: whole slips) or \"onset\" (`before` "
        "frames before its start to `after` frames after its start: the onsets only, the "
        "smallest store that still shows how each event began)"))

    def __post_init__(self) -> None:
        check(self.chunk_frames >= 1, "store", "chunk_frames", f"must be >= 1, got {self.chunk_frames}")
        check(self.frames in STORE_FRAMES, "store", "frames",
               f"must be one of {STORE_FRAMES}, got {self.frames!r}")
        check(self.every >= 1, "store", "every", f"must be >= 1, got {self.every}")
        check(self.before >= 0, "store", "before", f"must be >= 0, got {self.before}")
        check(self.after >= 0, "store", "after", f"must be >= 0, got {self.after}")
        check(self.span in STORE_SPANS, "store", "span",
               f"must be one of {STORE_SPANS}, got {self.span!r}")

    @property
    def optional(self) -> tuple[str, ...]:
        """Optional raw-schema variables this run stores (``RunWriter(optional=...)``)."""
        out: list[str] = []
        if self.velocities:
            out += ["vx", "vy"]
        if self.rotations:
            out.append("omega")
        if self.tangential_forces:
            out.append("ft")
        return tuple(out)
