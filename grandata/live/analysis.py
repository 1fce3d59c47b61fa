"""Live analysis: measures, NME and warnings one frame at a time, while a run is simulated.

:class:`LiveAnalysis` is the paper's "online method" applied to a stream (sec. II.C): each
output frame updates the measures (:class:`grandata.measures.stream.MeasureStream`; pair
measures lag one frame), every modelled measure's discount filter
(:class:`grandata.models.StreamingFilter`, the batch kernel one sample at a time) and its
threshold detector (:class:`grandata.events.StreamingDetector`), and a
:class:`LiveWarning` is emitted the moment an event starts.

Two data-dependent choices need samples first, and the live path makes them as the batch
path does, so that both give the same numbers:

* ``omega="auto"`` and a scale-free prior are resolved on a *calibration window*: by default
  the first ``ceil(0.1 N)`` samples of a run of ``N`` frames (the paper's "first 10 % of the
  signal", exactly the window of the batch path), or ``calibration`` samples if given (for
  early warnings on long runs; the NME then follows that resolution, which is written in the
  outputs). Until the window is full, samples are buffered; then the filter runs over them.
* a threshold ``"auto"`` is learned on the calibration window's NME: its :math:`T_e^c` (the
  threshold with the most events, paper sec. III.A), stated in the outputs.

Warnings about events that started inside the calibration window are emitted when it
closes, marked ``late``. The burn-in counts from the first frame, as in the batch path.
Only the discount-filter path runs live (statsmodels' UC path fits its parameters on stick
windows of the whole run).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from grandata.events import StreamingDetector, scan_thresholds
from grandata.events.params import DEFAULT_BURN_IN, DEFAULT_M
from grandata.measures.stream import MeasureStream
from grandata.models import ModelSpec, StreamingFilter, resolve
from grandata.models.dlm import as_spec
from grandata.models.frequency import calibration_length as _calibration_length
from grandata.models.paths import DLM

__all__ = ["LiveAnalysis", "LiveWarning", "calibration_length"]


def calibration_length(n_frames: int) -> int:
    """Samples of the batch path's calibration window for a run of ``n_frames`` frames.

    :func:`grandata.models.frequency.calibration_length` with its defaults (the first 10 %,
    at least 64 samples): the window of :func:`grandata.models.frequency.dominant_frequency`.
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    return _calibration_length(n_frames)


@dataclass(frozen=True)
class LiveWarning:
    """An event start detected on the stream.

    Attributes
    ----------
    measure, path
        Which NME crossed its threshold (``path`` is ``"dlm"``: the live stream runs the
        discount filter, :data:`grandata.models.paths.DLM`, one sample at a time);
        ``"fused"``, ``"fused"`` for the fused score (:mod:`grandata.live.fused`: then ``nme`` is the score and
        ``T_e`` the scene's ``fused_threshold``).
    frame, time
        Output index and simulation time (tau_c) of the sample that crossed.
    nme, T_e
        The NME value and the threshold.
    v_x
        Top-wall velocity at that frame (d/tau_c; NaN if not measured).
    late
        True if the event started inside the calibration window and is reported when the
        window closed.
    emitted_at_frame
        The frame being processed when the warning was emitted (``frame`` itself, one more
        for pair measures, later for ``late`` warnings).
    wall_clock
        UTC time of emission (ISO 8601).
    latency_ms
        Wall-clock time from the frame ``emitted_at_frame`` leaving LAMMPS to this warning
        (ms; NaN when the frames do not carry their extraction time).
    """

    measure: str
    path: str
    frame: int
    time: float
    nme: float
    T_e: float
    v_x: float
    late: bool
    emitted_at_frame: int
    wall_clock: str
    latency_ms: float = float("nan")

    def line(self) -> str:
        """One terminal line."""
        tag = " (late: in the calibration window)" if self.late else ""
        if self.path == "fused":
            return (f"WARNING slip onset? fused score = {self.nme:.3g} >= {self.T_e:.3g} at "
                    f"frame {self.frame} (t = {self.time:.1f} tau_c, v_x = {self.v_x:.2e}){tag}")
        return (f"WARNING slip onset? {self.measure}: |NME| = {abs(self.nme):.3g} >= T_e = "
                f"{self.T_e:.3g} at frame {self.frame} (t = {self.time:.1f} tau_c, "
                f"v_x = {self.v_x:.2e}){tag}")

    def to_json(self) -> str:
        """One JSON line (NaN written as null)."""
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return json.dumps(d)


class LiveAnalysis:
    """Measures, discount-filter NME and threshold warnings of a run, frame by frame.

    Parameters
    ----------
    measures
        Measures to compute (registry names); every modelled measure must be among them.
    models
        ``{measure: spec}`` (ModelSpec, preset name or mapping of ModelSpec keys).
    radius, role, box_width, periodic
        The run's particles and box (see :class:`~grandata.measures.stream.MeasureStream`).
    n_frames
        Frames the run will have (sets the default calibration window).
    thresholds
        ``{measure: T_e}``: a number, or ``"auto"`` (learned on the calibration window).
        A measure missing gets ``"auto"``.
    m, burn_in
        Detector parameters (default the events stage's, :data:`grandata.events.params.
        DEFAULT_M` = 25 and :data:`~grandata.events.params.DEFAULT_BURN_IN`).
    calibration
        Calibration window (samples); default :func:`calibration_length` of ``n_frames``.
    on_warning
        Called with each :class:`LiveWarning` as it is emitted.
    fused
        The fused warning (:class:`grandata.live.fused.LiveFused`), or None: scored as each
        output's measures and NMEs become known, its warnings among the others.
    """

    def __init__(self, measures: Iterable[str], models: Mapping[str, Any], *, radius: Any,
                 role: Any, box_width: float, periodic: bool = True, n_frames: int,
                 thresholds: Mapping[str, float | str] | None = None, m: int = DEFAULT_M,
                 burn_in: int = DEFAULT_BURN_IN, calibration: int | None = None,
                 on_warning: Callable[[LiveWarning], None] | None = None,
                 fused: Any = None) -> None:
        self.stream = MeasureStream(measures, radius=radius, role=role, box_width=box_width,
                                    periodic=periodic)
        self.specs: dict[str, ModelSpec] = {}
        for name, spec in models.items():
            if name not in self.stream.names:
                raise ValueError(f"LiveAnalysis: model for {name!r}, which is not among the "
                                 f"measures {list(self.stream.names)}")
            # a scene's ModelTable gives its spec (its ``paths`` were read by the Config)
            self.specs[name] = as_spec(getattr(spec, "spec", spec))
        self.n_frames = int(n_frames)
        self.calibration = (calibration_length(self.n_frames) if calibration is None
                            else int(calibration))
        if not 1 <= self.calibration <= self.n_frames:
            raise ValueError(f"calibration must be in [1, n_frames={self.n_frames}], got "
                             f"{self.calibration}")
        th = dict(thresholds or {})
        unknown = sorted(set(th) - set(self.specs))
        if unknown:
            raise ValueError(f"LiveAnalysis: thresholds for unmodelled measure(s) {unknown}")
        self.thresholds_given = {k: th.get(k, "auto") for k in self.specs}
        for k, v in self.thresholds_given.items():
            if not (v == "auto" or (isinstance(v, (int, float)) and math.isfinite(v) and v > 0)):
                raise ValueError(f"LiveAnalysis: T_e for {k!r} must be > 0 or 'auto', got {v!r}")
        if m == "period" and "v_x" not in self.stream.names:
            raise ValueError('LiveAnalysis: m = "period" needs v_x among the measures')
        # m = "period": one period of v_x's stick oscillation, resolved on the calibration
        # window when the filters start (grandata.events.EventParams.resolve)
        self.m = m if m == "period" else int(m)
        self.burn_in = int(burn_in)
        self.on_warning = on_warning
        n = self.n_frames
        self.values = {name: np.full(n, np.nan) for name in self.stream.names}
        self.nme = {k: np.full(n, np.nan) for k in self.specs}
        self.filters: dict[str, StreamingFilter] = {}
        self.detectors: dict[str, StreamingDetector] = {}
        self.thresholds: dict[str, float] = {}
        self.resolved: dict[str, Any] = {}
        self._fed = {k: 0 for k in self.specs}  # samples fed to each filter
        self.warnings: list[LiveWarning] = []
        self.frames_seen = 0
        self.times = np.full(n, np.nan)
        self.fused = fused

    # ------------------------------------------------------------------ streaming
    def push(self, frame: Any) -> list[LiveWarning]:
        """Take the next output frame; return the warnings it triggers."""
        t = self.frames_seen
        if t >= self.n_frames:
            raise ValueError(f"LiveAnalysis: more than n_frames={self.n_frames} frames pushed")
        get_ = frame.get if isinstance(frame, Mapping) else (lambda k, d=None: getattr(frame, k, d))
        self.times[t] = float(get_("time", float(t)))
        new = self.stream.push(frame)
        self.frames_seen = t + 1
        if self.frames_seen == self.n_frames:
            new += self.stream.finish()
        return self._take(new, t)

    def _take(self, new: list[tuple[str, int, float]], now: int) -> list[LiveWarning]:
        out: list[LiveWarning] = []
        for name, i, v in new:
            self.values[name][i] = v
        for name in self.specs:
            out += self._advance(name, now)
        if getattr(self, "fused", None) is not None:
            out += self.fused.advance(self, now)
        for w in out:
            self.warnings.append(w)
            if self.on_warning is not None:
                self.on_warning(w)
        return out

    def known(self, name: str) -> int:
        """Number of leading samples of measure ``name`` known so far (pair measures lag)."""
        lag = 1 if name in self.stream.pair_names and self.frames_seen < self.n_frames else 0
        return max(0, self.frames_seen - lag)

    def fed(self, name: str) -> int:
        """Number of leading NME samples of ``name`` computed so far."""
        return self._fed[name]

    def _advance(self, name: str, now: int) -> list[LiveWarning]:
        known = self.known(name)
        out: list[LiveWarning] = []
        if name not in self.filters:
            if known < self.calibration:
                return out
            self._start(name)
        f, det = self.filters[name], self.detectors[name]
        y, e = self.values[name], self.nme[name]
        late = self._fed[name] < self.calibration
        while self._fed[name] < known:
            i = self._fed[name]
            e[i] = f.update(y[i]).nme
            self._fed[name] = i + 1
            if det.update(e[i]) == "start":
                vx = self.values["v_x"][i] if "v_x" in self.values else math.nan
                out.append(LiveWarning(
                    measure=name, path=DLM.name, frame=i, time=float(self.times[i]), nme=float(e[i]),
                    T_e=self.thresholds[name], v_x=float(vx), late=late and i < self.calibration,
                    emitted_at_frame=now,
                    wall_clock=_dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")))
        return out

    def _start(self, name: str) -> None:
        """Resolve the spec and the threshold on the calibration window; start the filter."""
        if self.m == "period":
            from grandata.events import EventParams

            vx = np.full(self.n_frames, np.nan)
            vx[: self.calibration] = self.values["v_x"][: self.calibration]
            self.m = EventParams(m="period").resolve(vx).m
        spec = self.specs[name]
        window = np.full(self.n_frames, np.nan)
        window[: self.calibration] = self.values[name][: self.calibration]
        rs = resolve(window, spec, stick=self._stick_windows(spec))
        self.resolved[name] = rs
        self.filters[name] = StreamingFilter(rs)
        T = self.thresholds_given[name]
        if T == "auto":
            probe = StreamingFilter(rs)
            e = np.array([probe.update(v).nme for v in self.values[name][: self.calibration]])
            T = float(scan_thresholds(e, m=self.m, burn_in=min(self.burn_in, max(0, e.size - 1))).Te_c)
        self.thresholds[name] = float(T)
        self.detectors[name] = StreamingDetector(T_e=float(T), m=self.m, burn_in=self.burn_in)

    def _stick_windows(self, spec: Any) -> np.ndarray | None:
        """Stick windows of the calibration window (between v_x's offline slips) for a spec
        with ``omega="stick-line"``; None otherwise (or without v_x)."""
        if getattr(as_spec(spec), "omega", None) != "stick-line" or "v_x" not in self.values:
            return None
        from grandata.regime import offline_slips, stick_windows

        vx = np.asarray(self.values["v_x"][: self.calibration], dtype=float)
        vx = np.where(np.isfinite(vx), vx, 0.0)
        return stick_windows(offline_slips(vx), vx.size)

    # ------------------------------------------------------------------ results
    def resolved_specs(self) -> dict[str, ModelSpec]:
        """The model specs with omega and prior as resolved (numbers), for batch re-runs."""
        return {name: dataclasses.replace(self.specs[name], omega=float(rs.omega),
                                          prior=(float(rs.alpha0), float(rs.beta0)))
                for name, rs in self.resolved.items()}

    def events(self) -> dict[str, Any]:
        """Event table of every modelled measure so far (open events included)."""
        return {k: d.finish() for k, d in self.detectors.items()}

    def summary(self) -> dict[str, Any]:
        """What the analysis found and how it was set up (JSON-ready)."""
        return {
            "frames": self.frames_seen, "n_frames": self.n_frames,
            "calibration": self.calibration, "m": self.m, "burn_in": self.burn_in,
            "thresholds": self.thresholds,
            "thresholds_given": {k: (v if isinstance(v, str) else float(v))
                                 for k, v in self.thresholds_given.items()},
            "omega": {k: float(rs.omega) for k, rs in self.resolved.items()},
            "omega_method": {k: rs.omega_method for k, rs in self.resolved.items()},
            "prior": {k: [float(rs.alpha0), float(rs.beta0)] for k, rs in self.resolved.items()},
            "events": {k: int(d.n_events + d.in_event) for k, d in self.detectors.items()},
            "warnings": len(self.warnings),
            **({"fused": self.fused.summary()} if getattr(self, "fused", None) is not None else {}),
        }

    # ------------------------------------------------------------------ resume
    def __getstate__(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["on_warning"] = None  # callbacks are not saved; set them again after loading
        return d
