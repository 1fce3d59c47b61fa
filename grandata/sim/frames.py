"""Frames out of LAMMPS: the copies of its local arrays, and the frames built from them.

:class:`RawFrame` is what the recording thread copies out of LAMMPS (local atom order);
:class:`FrameAssembler` turns it into a :class:`Frame` indexed by particle. This module
needs numpy only (no LAMMPS, no scipy), so that the recorder's writer process
(:mod:`grandata.sim.recorder`) starts quickly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["RawFrame", "Frame", "FrameAssembler", "SlotLayout", "Slot"]


@dataclass
class RawFrame:
    """A state copied out of LAMMPS in its local atom order (see :meth:`Layer.snapshot`)."""

    step: int
    ids: np.ndarray
    xy: np.ndarray
    v: np.ndarray
    image: np.ndarray
    omega: np.ndarray | None
    contact_i: np.ndarray
    contact_j: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    spring_x: float
    extracted: float = float("nan")
    """wall-clock time (``time.time()``) at which the state was copied out of LAMMPS"""


@dataclass
class Frame:
    """One output frame, every array indexed by particle (or by contact).

    ``x`` is wrapped into ``[0, width)``; ``wall_x`` and ``spring_x`` are unwrapped.
    Optional arrays are None when not extracted.
    """

    step: int
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    omega: np.ndarray | None
    wall_x: float
    wall_y: float
    wall_vx: float
    wall_vy: float
    spring_x: float
    contact_i: np.ndarray
    contact_j: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    extracted: float = float("nan")
    """wall-clock time (``time.time()``) at which the state was copied out of LAMMPS"""


@dataclass(frozen=True)
class FrameAssembler:
    """Turns copies of LAMMPS' local arrays (:class:`RawFrame`) into :class:`Frame` s.

    It needs no LAMMPS instance (only the sizes and LAMMPS' image-flag encoding), so it
    runs in the recorder's writer thread or process (:mod:`grandata.sim.recorder`) while
    LAMMPS runs the next steps.

    Attributes
    ----------
    n
        Number of particles (system + walls).
    width
        Box width (d); x is wrapped into ``[0, width)``.
    top_start, top_stop
        Particle indices of the top wall (a slice).
    imgmask, imgmax
        LAMMPS' ``IMGMASK`` and ``IMGMAX`` (x image flag = ``(image & IMGMASK) - IMGMAX``).
    """

    n: int
    width: float
    top_start: int
    top_stop: int
    imgmask: int
    imgmax: int

    @property
    def top(self) -> slice:
        return slice(self.top_start, self.top_stop)

    def assemble(self, raw: RawFrame) -> Frame:
        """Turn a :class:`RawFrame` into a :class:`Frame` indexed by particle."""
        n = self.n
        idx = raw.ids - 1
        xy = np.empty((n, 2))
        xy[idx] = raw.xy
        v = np.empty((n, 2))
        v[idx] = raw.v
        ix = np.empty(n, dtype=np.int64)
        ix[idx] = (raw.image.astype(np.int64) & self.imgmask) - self.imgmax
        x, y, vx, vy = xy[:, 0], xy[:, 1], v[:, 0], v[:, 1]
        top = self.top
        nt = top.stop - top.start
        wall_x = float((x[top] + ix[top] * self.width).sum() / nt)
        xw = np.mod(x, self.width)
        xw[xw >= self.width] = 0.0  # np.mod(-1e-17, L) == L
        om = None
        if raw.omega is not None:
            om = np.empty(n)
            om[idx] = raw.omega
        return Frame(step=raw.step, x=xw, y=y.copy(), vx=vx.copy(), vy=vy.copy(), omega=om,
                     wall_x=wall_x, wall_y=float(y[top].sum() / nt),
                     wall_vx=float(vx[top].sum() / nt), wall_vy=float(vy[top].sum() / nt),
                     spring_x=raw.spring_x, contact_i=raw.contact_i, contact_j=raw.contact_j,
                     fn=raw.fn, ft=raw.ft, extracted=raw.extracted)

    def assemble_many(self, raws: list[RawFrame]) -> tuple[list[Frame], dict[str, np.ndarray]]:
        """:meth:`assemble` of several frames at once, vectorized (same values, bit for bit).

        Returns the frames and the (frames, particle) blocks ``x, y, vx, vy`` (and the
        per-frame ``wall_x, wall_y``) whose rows the frames' arrays are.
        """
        b, n = len(raws), self.n
        if b == 0:
            return [], {}
        flat = (np.stack([r.ids for r in raws]) - 1 + n * np.arange(b)[:, None]).ravel()
        xy = np.empty((b * n, 2))
        xy[flat] = np.concatenate([r.xy for r in raws])
        v = np.empty((b * n, 2))
        v[flat] = np.concatenate([r.v for r in raws])
        ix = np.empty(b * n, dtype=np.int64)
        ix[flat] = (np.concatenate([r.image for r in raws]).astype(np.int64)
                    & self.imgmask) - self.imgmax
        xy, v, ix = xy.reshape(b, n, 2), v.reshape(b, n, 2), ix.reshape(b, n)
        x = np.ascontiguousarray(xy[:, :, 0])
        y = np.ascontiguousarray(xy[:, :, 1])
        vx = np.ascontiguousarray(v[:, :, 0])
        vy = np.ascontiguousarray(v[:, :, 1])
        top = self.top
        nt = top.stop - top.start
        # per-row sums of contiguous rows: numpy's pairwise sum, as in assemble
        wall_x = (x[:, top] + ix[:, top] * self.width).sum(axis=1) / nt
        wall_y = np.ascontiguousarray(y[:, top]).sum(axis=1) / nt
        wall_vx = np.ascontiguousarray(vx[:, top]).sum(axis=1) / nt
        wall_vy = np.ascontiguousarray(vy[:, top]).sum(axis=1) / nt
        xw = np.mod(x, self.width)
        xw[xw >= self.width] = 0.0  # np.mod(-1e-17, L) == L
        om = None
        if raws[0].omega is not None:
            om = np.empty(b * n)
            om[flat] = np.concatenate([r.omega for r in raws])
            om = om.reshape(b, n)
        blocks = {"x": xw, "y": y, "vx": vx, "vy": vy, "wall_x": wall_x, "wall_y": wall_y}
        return [Frame(step=r.step, x=xw[k], y=y[k], vx=vx[k], vy=vy[k],
                      omega=None if om is None else om[k], wall_x=float(wall_x[k]),
                      wall_y=float(wall_y[k]), wall_vx=float(wall_vx[k]),
                      wall_vy=float(wall_vy[k]), spring_x=r.spring_x, contact_i=r.contact_i,
                      contact_j=r.contact_j, fn=r.fn, ft=r.ft, extracted=r.extracted)
                for k, r in enumerate(raws)], blocks


class SlotLayout:
    """Byte layout of one frame copied out of LAMMPS (:meth:`Layer.snapshot_into`).

    The recorder's shared-memory ring is a sequence of such slots
    (:class:`grandata.sim.recorder.ProcessSink`); :meth:`new_slot` makes a standalone one.

    A slot holds, in order: ``header`` (float64[4]: step, number of contacts, spring
    anchor, wall-clock time of the copy), ``ids`` and ``image`` (LAMMPS' ``tagint`` / ``imageint``), ``xy`` and ``v``
    (float64 (n, 2)), ``omega`` (float64 (n,), only if stored), ``pairs`` (float64
    (max_contacts, 2): the particle ids of ``compute property/local``) and ``forces``
    (float64 (max_contacts, 2): ``fn``, ``ft`` of ``compute pair/local``). Every field is
    8-byte aligned.

    Parameters
    ----------
    n, max_contacts
        Particles and contact slots per frame.
    id_dtype, image_dtype
        numpy dtypes of LAMMPS' per-atom ``id`` and ``image`` arrays.
    omega
        Whether the slot holds the angular velocities.
    """

    def __init__(self, n: int, max_contacts: int, id_dtype: Any, image_dtype: Any,
                 omega: bool) -> None:
        self.n, self.max_contacts, self.omega = int(n), int(max_contacts), bool(omega)
        self.id_dtype, self.image_dtype = np.dtype(id_dtype), np.dtype(image_dtype)
        fields = [("header", np.float64, (4,)), ("ids", self.id_dtype, (n,)),
                  ("image", self.image_dtype, (n,)), ("xy", np.float64, (n, 2)),
                  ("v", np.float64, (n, 2))]
        if omega:
            fields.append(("omega", np.float64, (n,)))
        fields += [("pairs", np.float64, (max_contacts, 2)),
                   ("forces", np.float64, (max_contacts, 2))]
        # (name, dtype, shape, byte offset, number of items)
        self.fields: list[tuple[str, np.dtype, tuple[int, ...], int, int]] = []
        off = 0
        for name, dtype, shape in fields:
            dtype = np.dtype(dtype)
            count = math.prod(shape)
            self.fields.append((name, dtype, shape, off, count))
            off += -(-count * dtype.itemsize // 8) * 8
        self.nbytes = off

    def __getstate__(self) -> dict[str, Any]:
        return {"n": self.n, "max_contacts": self.max_contacts, "id_dtype": self.id_dtype.str,
                "image_dtype": self.image_dtype.str, "omega": self.omega}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state)  # type: ignore[misc]

    def new_slot(self) -> Slot:
        """A slot in memory of its own."""
        return self.views(np.empty(self.nbytes, dtype=np.uint8), 0)

    def views(self, buf: np.ndarray, k: int) -> Slot:
        """numpy views of slot ``k`` of the ring ``buf`` (a uint8 array)."""
        base = k * self.nbytes
        arrays = {}
        for name, dtype, shape, off, count in self.fields:
            arrays[name] = np.frombuffer(buf, dtype=dtype, count=count,
                                         offset=base + off).reshape(shape)
        return Slot(omega=arrays.pop("omega", None), **arrays)


@dataclass
class Slot:
    """numpy views of one slot (fields as in :class:`SlotLayout`)."""

    header: np.ndarray
    ids: np.ndarray
    image: np.ndarray
    xy: np.ndarray
    v: np.ndarray
    pairs: np.ndarray
    forces: np.ndarray
    omega: np.ndarray | None = None

    def raw(self) -> RawFrame:
        """The slot as a :class:`RawFrame` (views: valid until the slot is reused)."""
        nc = int(self.header[1])
        ij = self.pairs[:nc].astype(np.int64) - 1
        return RawFrame(step=int(self.header[0]), ids=self.ids, xy=self.xy, v=self.v,
                        image=self.image, omega=self.omega, contact_i=ij[:, 0],
                        contact_j=ij[:, 1], fn=self.forces[:nc, 0].copy(),
                        ft=self.forces[:nc, 1].copy(), spring_x=float(self.header[2]),
                        extracted=float(self.header[3]))
