"""The parameters of the events stage: one :class:`EventParams`, the ``[events]`` table of a scene.

Every default of the method lives in exactly one place and is imported from there:

* the offline rule's ``v_l``, ``v_s``, ``window`` -- :mod:`grandata.regime.defaults`;
* the online rule's ``m`` and ``burn_in`` (:data:`DEFAULT_M`, :data:`DEFAULT_BURN_IN`) and
  the paper's thresholds :data:`PAPER_TE_C` -- here (:mod:`grandata.events.online` and the
  live analysis import them).

This module imports numpy only (no numba, no xarray), so that reading a scene is light.

:class:`EventParams` validates itself when built (``EventParams.from_mapping`` names the
file, the table and the key at fault), so a scene holding ``burn_inn = 100`` fails when it is
loaded, before anything runs.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from grandata.naming import split_key
from grandata.regime.defaults import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW
from grandata.table import from_table

__all__ = ["EventParams", "PAPER_TE_C", "PERIOD", "PERIODS", "DEFAULT_M", "DEFAULT_BURN_IN",
           "check_grid", "grid_for"]

#: Default burn-in of the online rule, in samples (:mod:`grandata.events.online`).
DEFAULT_BURN_IN: int = 100
#: Paper's end-rule length m (sec. III.A): about one period of the dominant oscillation.
DEFAULT_M: int = 25

#: ``m = PERIOD``: one period of the stick oscillation (see :meth:`EventParams.resolve`)
PERIOD = "period"
#: ``window = PERIODS``: two periods of the stick oscillation
PERIODS = "periods"

#: The paper's peak thresholds (sec. III.A), valid for its discount-filter path only.
PAPER_TE_C: dict[str, float] = {"v_x": 0.1, "f_plr": 0.1, "w2b0": 0.4}


def check_grid(T_e: Any) -> np.ndarray:
    """An explicit grid of thresholds, checked: non-empty, finite, > 0, strictly increasing."""
    th = np.atleast_1d(np.asarray(T_e, dtype=np.float64))
    if th.ndim != 1 or th.size == 0:
        raise ValueError("T_e: expected a non-empty 1-D grid of thresholds")
    if not np.isfinite(th).all() or (th <= 0).any():
        raise ValueError("T_e: thresholds must be finite and > 0")
    if th.size > 1 and not (np.diff(th) > 0).all():
        raise ValueError("T_e: thresholds must be strictly increasing")
    return np.ascontiguousarray(th)


def grid_for(T_e: Any, key: str) -> np.ndarray | None:
    """Resolve a ``T_e`` setting for one NME key (None: the key's automatic grid).

    ``T_e`` is None or ``"auto"``; an increasing array; a table ``{start, stop, num[,
    spacing="geom"|"linear"]}``; or a mapping from a key (``"uc_v_x"``) or a path
    (``"dlm"``, ``"uc"``) to any of these (keys not listed get the automatic grid).
    """
    if T_e is None or (isinstance(T_e, str) and T_e == "auto"):
        return None
    if isinstance(T_e, str):
        raise ValueError(f"T_e: expected 'auto', a grid, a {{start, stop, num}} table or a mapping, got {T_e!r}")
    if isinstance(T_e, Mapping):
        if {"start", "stop", "num"} <= set(T_e):
            start, stop, num = float(T_e["start"]), float(T_e["stop"]), int(T_e["num"])
            spacing = T_e.get("spacing", "geom")
            if spacing not in ("geom", "linear"):
                raise ValueError(f"T_e: spacing must be 'geom' or 'linear', got {spacing!r}")
            return np.geomspace(start, stop, num) if spacing == "geom" else np.linspace(start, stop, num)
        _, path = split_key(key)
        if key in T_e:
            return grid_for(T_e[key], key)
        if path in T_e:
            return grid_for(T_e[path], key)
        return None
    return check_grid(T_e)


def _check_T_e(T_e: Any) -> None:
    """Check every grid a ``T_e`` setting can produce (for its keys and paths)."""
    if isinstance(T_e, Mapping) and not ({"start", "stop", "num"} <= set(T_e)):
        for k, v in T_e.items():
            grid_for(v, str(k))
    else:
        grid_for(T_e, "v_x")


def _check_Te_c(Te_c: Any) -> None:
    if isinstance(Te_c, str):
        if Te_c not in ("scan", "paper"):
            raise ValueError(f"Te_c: expected 'scan', 'paper' or a table key -> threshold, got {Te_c!r}")
        return
    if not isinstance(Te_c, Mapping):
        raise ValueError(f"Te_c: expected 'scan', 'paper' or a table key -> threshold, got {Te_c!r}")
    for k, v in Te_c.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise ValueError(f"Te_c.{k}: must be a number > 0, got {v!r}")


@dataclass(frozen=True)
class EventParams:
    """Parameters of the event analysis (paper secs. II.C.1 and III); a scene's ``[events]``.

    Attributes
    ----------
    v_l, v_s, window
        Offline rule (:func:`grandata.regime.offline_slips`); ``0 < v_s <= v_l``.
    m, burn_in
        Online rule (:func:`grandata.events.online_events`).
    m, window
        Also ``m = "period"`` and ``window = "periods"``: one and two periods of the
        stick-regime oscillation, the paper's own reading of its m = 25 ("roughly one
        period") and of its 50-output end window ("roughly two periods"), for a scene whose
        oscillation is not ~25 outputs. The period is ``2 pi / omega`` with ``omega`` the
        dominant frequency of the first 10 % of ``v_x`` (the v_x model's ``omega="auto"``,
        :func:`grandata.models.dominant_frequency`); :meth:`resolve` turns them into numbers
        once ``v_x`` is known (the pipeline does, after the measures), and the analysis
        records the numbers used.
    T_e
        Threshold grid of the scans (see :func:`grid_for`); ``"auto"``: per NME, 200
        geometric values over its own scale.
    Te_c
        Baseline threshold: ``"scan"`` (each key's peak), ``"paper"`` (:data:`PAPER_TE_C`,
        discount path only) or a mapping key -> value.
    keys
        NMEs to analyse, by label (``"v_x"``, ``"uc_w2b0"``; None: every model output).
    """

    v_l: float = DEFAULT_V_L
    v_s: float = DEFAULT_V_S
    window: int = DEFAULT_WINDOW
    m: int = DEFAULT_M
    burn_in: int = DEFAULT_BURN_IN
    T_e: Any = "auto"
    Te_c: Any = "scan"
    keys: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("v_l", "v_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a number > 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.v_s > self.v_l:
            raise ValueError(f"v_s: must be <= v_l (got v_s={self.v_s}, v_l={self.v_l})")
        for name in ("window", "m", "burn_in"):
            v = getattr(self, name)
            if (name, v) in (("m", PERIOD), ("window", PERIODS)):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                more = {"m": f' or "{PERIOD}"', "window": f' or "{PERIODS}"'}.get(name, "")
                raise ValueError(f"{name}: must be an integer >= 0{more}, got {v!r}")
            object.__setattr__(self, name, int(v))
        _check_T_e(self.T_e)
        _check_Te_c(self.Te_c)
        if self.keys is not None:
            keys = (self.keys,) if isinstance(self.keys, str) else tuple(self.keys)
            if not keys or not all(isinstance(k, str) and k for k in keys):
                raise ValueError(f"keys: must be a non-empty list of NME keys, got {self.keys!r}")
            object.__setattr__(self, "keys", keys)

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str = "[events]") -> EventParams:
        """Build from a scene's ``[events]`` table; errors name ``where`` and the key."""
        return from_table(cls, table, where)

    def replace(self, **changes: Any) -> EventParams:
        """A copy with some parameters changed (None values are ignored), validated."""
        data = asdict(self)
        data.update({k: v for k, v in changes.items() if v is not None})
        return type(self)(**data)

    @property
    def needs_period(self) -> bool:
        """True if ``m`` or ``window`` is given in periods of the stick oscillation."""
        return self.m == PERIOD or self.window == PERIODS

    def resolve(self, v_x: Any, omega: float | None = None) -> EventParams:
        """``m = "period"`` and ``window = "periods"`` as numbers of outputs.

        Parameters
        ----------
        v_x
            The top-wall velocity series (its first 10 % gives the frequency).
        omega
            The stick-regime angular frequency (rad/output), if known; default the
            dominant frequency of the first 10 % of ``v_x``.

        Returns
        -------
        EventParams
            ``self`` if nothing is in periods; else a copy with ``m = round(P)`` and
            ``window = round(2 P)``, ``P = 2 pi / omega`` (each at least 1).
        """
        if not self.needs_period:
            return self
        if omega is None:
            from grandata.models.frequency import dominant_frequency

            omega = float(dominant_frequency(np.asarray(v_x, dtype=float)).omega)
        if not (math.isfinite(omega) and omega > 0):
            raise ValueError(f"m / window in periods: the stick-regime frequency must be > 0, "
                             f"got {omega!r}")
        period = 2 * math.pi / omega
        return self.replace(m=max(1, round(period)) if self.m == PERIOD else None,
                            window=max(1, round(2 * period)) if self.window == PERIODS else None)

    @property
    def offline_rule(self) -> dict[str, Any]:
        """``{"v_l", "v_s", "window"}``: the arguments of :func:`grandata.regime.offline_slips`."""
        return {"v_l": self.v_l, "v_s": self.v_s, "window": self.window}

    def to_dict(self) -> dict[str, Any]:
        """Plain values (JSON-ready)."""
        out = asdict(self)
        out["keys"] = list(self.keys) if self.keys is not None else None
        return out


