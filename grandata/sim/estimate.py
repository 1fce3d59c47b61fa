"""What a run will write and hold, estimated before it starts (shown by ``grandata
simulate`` and the pipeline; a run that cannot fit is refused before LAMMPS starts)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from grandata.schema import max_contacts
from grandata.sim.scene import Scene

__all__ = ["RAW_COMPRESSION", "LAMMPS_BYTES_PER_PARTICLE", "OutputEstimate", "estimate_output"]


#: raw runs compress about this much (zlib 4 + shuffle; measured on the demo run)
RAW_COMPRESSION = 3.3
#: bytes LAMMPS holds per particle, at least (granular atom style: ~20 per-atom doubles and
#: their ghosts, the neighbour list and the contact history of ~6 neighbours per disk)
LAMMPS_BYTES_PER_PARTICLE = 1000


@dataclass(frozen=True)
class OutputEstimate:
    """What a run will write, estimated before it starts (:func:`estimate_output`).

    Attributes
    ----------
    frames, kept
        Frames simulated and frames the raw run keeps (``[store] frames``; for
        ``"events"`` an upper bound: all of them).
    recording
        Bytes on disk while recording: the uncompressed part files, plus the finished run
        while they are merged.
    final
        Bytes of the finished run (compressed by about :data:`RAW_COMPRESSION`), the live
        analysis' files included.
    memory
        Bytes the live analysis holds in memory (its series of every frame); 0 without.
    what
        The estimate in words, e.g. "3,000 frames of 220 particles".
    """

    frames: int
    kept: int
    recording: float
    final: float
    memory: float
    what: str
    #: bytes the simulation holds: LAMMPS (:data:`LAMMPS_BYTES_PER_PARTICLE`), the writer's
    #: buffer of one chunk of frames (twice: the frames and their padded stack) and a frame
    #: in transit to the writer process
    sim_memory: float = 0.0
    #: particles simulated
    particles: int = 0

    def line(self) -> str:
        """One sentence for the terminal."""
        from grandata.io.atomic import human_bytes

        mem = f", {human_bytes(self.memory)} of memory for the live analysis" if self.memory else ""
        return (f"{self.what}: about {human_bytes(self.recording)} on disk while recording, "
                f"{human_bytes(self.final)} once finished{mem}")

    def check_memory(self) -> None:
        """Refuse a run (its simulation, its live analysis) that would not fit in the memory
        this machine has available now: before LAMMPS starts, with the estimate and the
        available memory in the message (issue 21, item 10)."""
        from grandata.limits import available_memory, human_bytes

        avail = available_memory()
        need = self.sim_memory + self.memory
        if avail is not None and need > avail:
            live = f", {human_bytes(self.memory)} for the live analysis" if self.memory else ""
            lmp = LAMMPS_BYTES_PER_PARTICLE * self.particles
            raise ValueError(f"{self.what}: the simulation needs about {human_bytes(need)} of "
                             f"memory ({human_bytes(lmp)} for LAMMPS, "
                             f"{human_bytes(self.sim_memory - lmp)} for the writer's buffer"
                             f"{live}), more than the {human_bytes(avail)} this machine "
                             f"has available now; simulate fewer particles, or lower "
                             f"[store] chunk_frames")
        if not self.memory:
            return
        try:
            total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):  # pragma: no cover
            return
        if self.memory > 0.5 * total:
            from grandata.io.atomic import human_bytes

            raise ValueError(f"{self.what}: the live analysis would hold "
                             f"{human_bytes(self.memory)} in memory, more than half of this "
                             f"machine's {human_bytes(total)}; record fewer frames "
                             f"([protocol] frames or --frames)")


def estimate_output(scene: Scene, n_frames: int, *, live: Any = None) -> OutputEstimate:
    """Estimate the disk (and, live, memory) a run of ``n_frames`` frames of ``scene`` needs.

    Per kept frame: positions (and the velocities, rotations, tangential forces the scene
    stores) of every particle, the top wall and the padded contacts
    (:func:`grandata.schema.max_contacts` slots: two int32 ids and the forces); the part
    files are uncompressed, the finished run about :data:`RAW_COMPRESSION` times smaller.
    A live run adds its measures and NME: 8 bytes per frame and series, on disk and in
    memory.
    """
    st = scene.store
    n, c = scene.n_total, max_contacts(scene.n_total)
    per_particle = 2 + sum(v in st.optional for v in ("vx", "vy", "omega"))
    per_frame = 8 * (1 + 5) + 4 + 8 * per_particle * n + c * (4 + 4 + 8 + 8 * ("ft" in st.optional))
    if st.frames == "every":
        kept = 1 + (n_frames - 1) // st.every
    else:  # "all", or "events": at most all of them
        kept = n_frames
    raw = float(per_frame) * kept
    series = 0
    if live is not None:
        series = 1 + len(getattr(live, "measures", ()) or ()) + len(getattr(live, "models", {}) or {})
    live_bytes = 8.0 * series * n_frames
    bound = "at most " if st.frames == "events" else ""
    what = (f"{n_frames:,} frames of {n:,} particles ({bound}{kept:,} kept)" if kept != n_frames
            or st.frames == "events" else f"{n_frames:,} frames of {n:,} particles")
    sim = float(LAMMPS_BYTES_PER_PARTICLE * n + (2 * min(st.chunk_frames, kept) + 2) * per_frame)
    return OutputEstimate(n_frames, kept, raw * (1 + 1 / RAW_COMPRESSION) + live_bytes,
                          raw / RAW_COMPRESSION + live_bytes, live_bytes, what, sim, n)
