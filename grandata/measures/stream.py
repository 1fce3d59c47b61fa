"""Measures one frame at a time, for a run that is still being simulated.

:class:`MeasureStream` takes the frames of a run in order and returns each measure as soon
as it is known: single-frame measures (``v_x``, ``wall_x``, ``n_contacts``) at the frame
itself, pair measures (``f_plr``, ``w2b0``, ``f_bc``, ... which need frames ``t`` and
``t + 1``) one frame later. Every value comes from the very kernel call of the batch path
(:func:`grandata.measures.core.run_block` on a block of one or two frames), with the
contacts put in the order the raw file stores them (:func:`canonical_contacts`), so a
stream and :func:`grandata.measures.evaluate` on the written run agree bit for bit
(tested). Memory is one frame.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from grandata.measures.core import run_block
from grandata.measures.registry import get, resolve_names

__all__ = ["MeasureStream", "canonical_contacts"]


def canonical_contacts(contact_i: Any, contact_j: Any, n_particles: int,
                       *values: Any) -> tuple[np.ndarray, ...]:
    """One frame's contacts as the raw file stores them: ``i < j``, sorted by ``(i, j)``.

    The permutation is the one :class:`grandata.io.RunWriter` applies (a stable sort on
    the key ``i N + j``: repeated pairs keep their given order), so values computed from
    the result are bit-identical to values computed from the stored frame.

    Parameters
    ----------
    contact_i, contact_j
        Particle indices of each contact, in any orientation and order.
    n_particles
        Number of particles ``N``.
    *values
        Per-contact arrays (e.g. ``fn``) permuted alongside.

    Returns
    -------
    tuple of numpy.ndarray
        ``(i, j, *values)``; ``i`` and ``j`` int64.
    """
    ci = np.asarray(contact_i, dtype=np.int64).ravel()
    cj = np.asarray(contact_j, dtype=np.int64).ravel()
    lo, hi = np.minimum(ci, cj), np.maximum(ci, cj)
    order = np.argsort(lo * int(n_particles) + hi, kind="stable")
    return (lo[order], hi[order], *(np.asarray(v, dtype=np.float64).ravel()[order] for v in values))


class MeasureStream:
    """Streaming evaluation of measures, one frame at a time.

    Parameters
    ----------
    names
        Measures to compute (registry names, e.g. ``["v_x", "f_plr", "w2b0", "f_bc"]``).
    radius, role
        Per-particle radius (d) and role (0 system, 1 bottom wall, 2 top wall) of the run.
    box_width
        Periodic box width (d).
    periodic
        Whether x is periodic (grandata's layer is).

    Notes
    -----
    A frame is a mapping (or an object with attributes) holding the raw variables the
    measures read: ``wall_vx``, ``wall_x``, ``x`` (per particle) and the contacts
    ``contact_i``, ``contact_j``, ``fn`` (unpadded, any order), plus ``time``.
    """

    def __init__(self, names: str | Iterable[str], *, radius: Any, role: Any,
                 box_width: float, periodic: bool = True) -> None:
        self.names = resolve_names(names)
        self._m = [get(n) for n in self.names]
        self.radius = np.ascontiguousarray(radius, dtype=np.float64)
        self.role = np.ascontiguousarray(role, dtype=np.int64)
        self.n_particles = int(self.radius.shape[0])
        if self.role.shape != self.radius.shape:
            raise ValueError(f"role has shape {self.role.shape}, radius {self.radius.shape}")
        self.params = {"box_width": float(box_width), "periodic": bool(periodic)}
        self.t = 0
        self._prev: dict[str, Any] | None = None

    @property
    def pair_names(self) -> tuple[str, ...]:
        """Measures that lag one frame."""
        return tuple(m.name for m in self._m if m.pair)

    def _frame(self, frame: Any) -> dict[str, Any]:
        get_ = frame.get if isinstance(frame, Mapping) else (lambda k, d=None: getattr(frame, k, d))
        out: dict[str, Any] = {"time": float(get_("time", float(self.t)))}
        ci = get_("contact_i")
        if ci is not None:
            lo, hi, fn = canonical_contacts(ci, get_("contact_j"), self.n_particles, get_("fn"))
            out.update(contact_i=lo, contact_j=hi, fn=fn, n_contacts=lo.shape[0])
        for k in ("wall_vx", "wall_vy", "wall_x"):
            v = get_(k)
            if v is not None:
                out[k] = float(v)
        x = get_("x")
        if x is not None:
            out["x"] = np.asarray(x, dtype=np.float64)
        return out

    def _block(self, m: Any, frames: list[dict[str, Any]], t0: int) -> float:
        blocks: list[Any] = []
        width = max(f.get("n_contacts", 0) for f in frames)
        for v in m.frame_vars:
            if v in ("contact_i", "contact_j", "fn"):
                fill, dt = (-1, np.int64) if v != "fn" else (np.nan, np.float64)
                arr = np.full((len(frames), max(width, 1)), fill, dtype=dt)
                for r, f in enumerate(frames):
                    arr[r, : f["n_contacts"]] = f[v]
                blocks.append(arr)
            elif v == "n_contacts":
                blocks.append(np.array([f["n_contacts"] for f in frames], dtype=np.int64))
            elif v == "x":
                blocks.append(np.stack([f["x"] for f in frames]))
            else:
                blocks.append(np.array([f[v] for f in frames], dtype=np.float64))
        blocks.append(np.arange(t0, t0 + len(frames)))
        blocks.append(np.array([f["time"] for f in frames]))
        for v in m.particle_vars:
            blocks.append(self.radius if v == "radius" else self.role)
        params = {k: self.params[k] for k in m.params}
        return float(run_block(m.name, -1, self.n_particles, params, *blocks)[0])

    def push(self, frame: Any) -> list[tuple[str, int, float]]:
        """Take the next frame; return the ``(measure, frame index, value)`` now known.

        Single-frame measures come for this frame, pair measures for the previous one.
        """
        cur = self._frame(frame)
        t = self.t
        out: list[tuple[str, int, float]] = []
        for m in self._m:
            if m.pair:
                if self._prev is not None:
                    out.append((m.name, t - 1, self._block(m, [self._prev, cur], t - 1)))
            else:
                out.append((m.name, t, self._block(m, [cur], t)))
        self._prev = cur
        self.t = t + 1
        return out

    def finish(self) -> list[tuple[str, int, float]]:
        """Pair measures of the last frame: NaN, as in the batch path."""
        if self.t == 0:
            return []
        return [(n, self.t - 1, float("nan")) for n in self.pair_names]

    # ------------------------------------------------------------ resume
    def state(self) -> dict[str, Any]:
        """Everything needed to continue the stream (the previous frame and the count)."""
        return {"t": self.t, "prev": self._prev}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state`."""
        self.t = int(state["t"])
        self._prev = state["prev"]
