"""Checks of the recorded frames, shared by both sinks of :mod:`grandata.sim.recorder`.

Every frame is checked before it is appended: a non-finite value or a particle moving more
than :data:`MAX_STEP_DISPLACEMENT` d in one step means the integration exploded, and the run
stops with a :class:`SimulationError` at that frame (every frame before it is kept).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from grandata.sim.frames import Frame, FrameAssembler, RawFrame

__all__ = ["MAX_STEP_DISPLACEMENT", "BATCH", "SimulationError", "NoWriterProcess", "check_frame",
           "frames_ok", "append_checked", "new_or_resumed_writer", "warnings_postfix"]

#: a particle faster than this many d per time step means the integration exploded
MAX_STEP_DISPLACEMENT = 0.1
#: frames assembled and checked together by a sink (one vectorized pass)
BATCH = 16


class SimulationError(RuntimeError):
    """The simulation stopped: the message says why and at which step."""


class NoWriterProcess(RuntimeError):
    """A writer process cannot be started here (no shared memory or semaphores)."""


def check_frame(fr: Frame, dt: float, what: str) -> None:
    """Raise SimulationError if a frame has a non-finite value or a particle too fast.

    Works on the extracted arrays only (no LAMMPS call), so it runs in the sink. One fused
    sum detects any NaN/inf; only then are the arrays scanned to name the culprit.
    """
    s2 = fr.vx * fr.vx + fr.vy * fr.vy
    vmax2 = float(s2.max())
    total = (vmax2 + float(fr.x.sum()) + float(fr.y.sum()) + float(fr.fn.sum())
             + float(fr.ft.sum()) + fr.wall_x + fr.wall_y)
    if not math.isfinite(total):
        for name in ("x", "y", "vx", "vy", "fn", "ft"):
            arr = np.asarray(getattr(fr, name))
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise SimulationError(f"{what}: non-finite {name} (entry {bad}) at step "
                                      f"{fr.step} (t = {fr.step * dt:g} tau_c)")
        raise SimulationError(f"{what}: non-finite top-wall position at step {fr.step}")
    vmax = math.sqrt(vmax2)
    if vmax * dt > MAX_STEP_DISPLACEMENT:
        raise SimulationError(
            f"{what}: exploding kinetic energy at step {fr.step} (t = {fr.step * dt:g} "
            f"tau_c): a particle moves {vmax * dt:.3g} d per step (speed {vmax:.3g} d/tau_c, "
            f"limit {MAX_STEP_DISPLACEMENT} d per step); lower dt or check the scene")


def frames_ok(frames: list[Frame], blocks: dict[str, np.ndarray], dt: float) -> bool:
    """True if every frame passes :func:`check_frame` (one vectorized test for them all).

    ``frames, blocks`` as returned by :meth:`FrameAssembler.assemble_many`. False means that
    at least one frame may fail: :func:`check_frame` then decides, frame by frame. A finite
    sum of every value :func:`check_frame` checks implies that each of them is finite.
    """
    if not frames:
        return True
    vx, vy = blocks["vx"], blocks["vy"]
    vmax2 = float((vx * vx + vy * vy).max())
    total = (vmax2 + float(blocks["x"].sum()) + float(blocks["y"].sum())
             + float(blocks["wall_x"].sum()) + float(blocks["wall_y"].sum())
             + float(np.concatenate([fr.fn for fr in frames]).sum())
             + float(np.concatenate([fr.ft for fr in frames]).sum()))
    if not math.isfinite(total):
        return False
    return math.sqrt(vmax2) * dt <= MAX_STEP_DISPLACEMENT


def append_checked(assembler: FrameAssembler, writer: Any, items: list[tuple[int, RawFrame]],
                    skip_below: int, dt: float, what: str) -> int:
    """Assemble, check and append a batch of frames in order; return how many were appended.

    One vectorized check of the batch; if it flags anything, every frame is checked on its
    own, so the frames before a bad one are still appended before its error is raised.
    Frames numbered below ``skip_below`` (re-simulated after a resume: already on disk) are
    checked but not appended.
    """
    frs, blocks = assembler.assemble_many([raw for _, raw in items])
    ok = frames_ok(frs, blocks, dt)
    timed = bool(getattr(writer, "timed", False))  # a live writer measures its latency
    n = 0
    for (f, _), fr in zip(items, frs):
        if not ok:
            check_frame(fr, dt, what)
        if f < skip_below:
            continue
        writer.append(time=fr.step * dt, x=fr.x, y=fr.y, wall_x=fr.wall_x, wall_y=fr.wall_y,
                      wall_vx=fr.wall_vx, wall_vy=fr.wall_vy, spring_x=fr.spring_x,
                      contact_i=fr.contact_i, contact_j=fr.contact_j, fn=fr.fn, ft=fr.ft,
                      vx=fr.vx, vy=fr.vy, omega=fr.omega,
                      **({"extracted": fr.extracted} if timed else {}))
        n += 1
    return n


def new_or_resumed_writer(spec: dict[str, Any]) -> Any:
    from grandata.io import RunWriter

    if spec.get("live") is not None:
        # a live run: the writer analyses every frame too. The live configuration (an
        # object of a higher layer, grandata.live) opens its own writer, so this module
        # needs no import of it
        return spec["live"].open_writer(spec)
    if spec.get("resume"):
        return RunWriter.resume(spec["path"], lock=False)  # simulate holds the lock
    return RunWriter(**spec["kwargs"])


def warnings_postfix(bar: Any, n: int) -> None:
    """Show a live run's warning count on the progress bar (nothing for a plain run)."""
    if n and getattr(bar, "_grandata_warnings", 0) != n:
        bar._grandata_warnings = n
        bar.set_postfix_str(f"{n} warning{'s' if n != 1 else ''}", refresh=False)
