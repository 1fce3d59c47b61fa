"""Top-wall measures: v_x and wall_x (paper, section II.B).

``v_x(t)`` is the horizontal velocity of the top wall at the output times, the first
measure of section II.B (Fig. 2a). The raw run already stores it, as ``wall_vx`` (the
centre-of-mass x velocity of the top-wall particles, which translate rigidly), so the
measure is that series checked for finiteness -- it is read as is, never re-derived
from positions. ``wall_x(t)`` is the unwrapped centre-of-mass x position of the top wall,
carried along so that later stages can measure slip sizes (wall displacement per event).
"""
from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["v_x_frames", "v_y_frames", "wall_x_frames"]


def v_x_frames(wall_vx: NDArray[np.float64]) -> NDArray[np.float64]:
    """Top-wall x velocity ``v_x(t)`` (section II.B) of a block of frames.

    Parameters
    ----------
    wall_vx : numpy.ndarray, shape (nt,)
        ``wall_vx`` of the raw run (``d / tau_c``), already checked finite.

    Returns
    -------
    numpy.ndarray, shape (nt,)
        A float64 copy.
    """
    return np.array(wall_vx, dtype=np.float64, copy=True)


# duplicates: kept: v_x, wall_x and v_y are three measures of the registry, each
# with its own kernel and units (a copy of their raw variable).
def wall_x_frames(wall_x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Top-wall x position (unwrapped, ``d``) of a block of frames.

    Parameters
    ----------
    wall_x : numpy.ndarray, shape (nt,)
        ``wall_x`` of the raw run, already checked finite.

    Returns
    -------
    numpy.ndarray, shape (nt,)
        A float64 copy.
    """
    return np.array(wall_x, dtype=np.float64, copy=True)


def v_y_frames(wall_vy: NDArray[np.float64]) -> NDArray[np.float64]:
    """Top-wall y velocity ``v_y(t)`` of a block of frames (``d / tau_c``).

    Not one of the paper's measures: the vertical motion of the top wall that, in the
    paper's words, launches the elastic waves behind the stick-regime oscillations
    (sec. II.C). Offered to look at that motion beside ``v_x``.
    """
    return np.array(wall_vy, dtype=np.float64, copy=True)
