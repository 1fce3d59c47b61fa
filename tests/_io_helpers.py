"""Small raw runs built by hand, with values that can be checked by hand.

``tiny_frames()`` describes 6 particles (3 system disks, 2 bottom-wall, 1 top-wall particle)
over ``n_frames`` frames; contacts change between frames so that pair measures have
something to see. Times are ``0.2 * k`` (dt = 0.02, output_every = 10).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from grandata.io import RunWriter

ATTRS: dict[str, Any] = dict(
    k_n=np.pi**2 / 2, k_t=6 / 7 * np.pi**2 / 2, mu=0.7, mu_wall=2.0, e_n=0.5, dt=0.02,
    output_every=10, pressure=0.02, v_spring=1.5e-3, k_spring=np.pi**2 / 800, box_width=4.0,
    periodic_x=1, source="hand-made test fixture", history="",
)
RADIUS = np.array([0.5, 0.625, 0.5, 0.5, 0.5, 0.5])
MASS = np.array([1.0, 1.5625, 1.0, 1.0, 1.0, 1.0])
ROLE = np.array([0, 0, 0, 1, 1, 2], dtype=np.int8)


def tiny_frames(n_frames: int = 7) -> list[dict[str, Any]]:
    """Frames of the tiny run: contacts (i, j, fn) listed in a deliberately unsorted order."""
    frames = []
    for k in range(n_frames):
        x = np.array([0.5, 1.6, 2.7, 0.5, 2.5, 1.6]) + 0.01 * k
        y = np.array([1.0, 1.1, 1.0, 0.0, 0.0, 2.1])
        # contact (1, 0) given reversed on purpose; (2, 1) breaks on odd frames;
        # (0, 3) and (2, 4) touch the bottom wall, (1, 5) the top wall
        ci = [1, 0, 2, 5]
        cj = [0, 3, 4, 1]
        fn = [0.1 * (k + 1), 0.05, 0.02, 0.3]
        if k % 2 == 0:
            ci.append(2)
            cj.append(1)
            fn.append(0.2)
        frames.append(dict(
            time=0.2 * k, x=x % ATTRS["box_width"], y=y, wall_x=1.6 + 0.01 * k, wall_y=2.1,
            wall_vx=0.05, wall_vy=0.0, spring_x=1.6 + 0.003 * k,
            contact_i=np.array(ci), contact_j=np.array(cj), fn=np.array(fn),
            ft=0.5 * np.array(fn), vx=np.full(6, 0.05), vy=np.zeros(6), omega=np.zeros(6),
        ))
    return frames


def write_tiny_run(path: Path, n_frames: int = 7, chunk_frames: int = 3,
                   optional=("vx", "vy", "omega", "ft"), max_contacts: int = 8,
                   top_wall: bool = True) -> Path:
    """The tiny run; ``top_wall=False``: particle 5 is a free disk, no wall or spring stored."""
    role = ROLE if top_wall else np.where(ROLE == 2, 0, ROLE).astype(np.int8)
    attrs = ATTRS if top_wall else {k: v for k, v in ATTRS.items()
                                    if k not in ("pressure", "v_spring", "k_spring")}
    with RunWriter(path, radius=RADIUS, mass=MASS, role=role, attrs=attrs,
                   max_contacts=max_contacts, optional=optional,
                   chunk_frames=chunk_frames) as w:
        for f in tiny_frames(n_frames):
            if not top_wall:
                f = {k: v for k, v in f.items() if not k.startswith(("wall_", "spring_"))}
            w.append(**f)
    return path


def cli(*argv: Any) -> tuple[int, str, list[str]]:
    """``grandata ARGV`` in this process: exit code, stdout, stderr lines (the one copy the
    CLI tests share)."""
    import contextlib
    import io

    from grandata.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), [ln for ln in err.getvalue().splitlines() if ln]
