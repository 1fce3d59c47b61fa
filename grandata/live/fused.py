"""The fused warning of a live run (issue 24, item 5): the score of every output as it arrives.

A scene's ``[live] fused_model = "MODEL.json"`` (a file of ``grandata predict train``) makes
the live analysis feed each output's measures and discount-filter NMEs, once all of them
are known (pair measures lag one frame; the NMEs start when the calibration window closes),
to :class:`grandata.predict.stream.StreamingScore`. The score ``fused_score`` (the model's
P(a slip starts within H outputs)) is kept per output, saved with the other streamed series
at every checkpoint, and a :class:`~grandata.live.LiveWarning` with ``measure = "fused"``
is emitted when the score starts an event of the NME detectors' onset rule
(:class:`grandata.events.StreamingDetector`: ``score >= fused_threshold`` after the
``burn_in``, one warning per event, events ``m`` apart), so a score that hovers at the
threshold does not warn at every output.

:func:`check_fused_model` is the set-up check of :func:`grandata.live.live_config`: a model
file that is not valid, or whose features need a measure or an NME the scene's live analysis
does not compute, is refused in one line naming the file and the fault.
"""
from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["LiveFused", "check_fused_model", "SPRING_ATTRS"]

#: the run attributes the ``spring_force`` feature reads (with the measure ``wall_x``)
SPRING_ATTRS = ("spring_anchor0", "v_spring", "k_spring")


def _needs(model: Any) -> tuple[list[str], list[str]]:
    """The measures and the NME keys the model's features read."""
    measures = list(model.spec.measures)
    if "f_bc" not in measures:
        measures.append("f_bc")  # a feature of its own (grandata.predict.features)
    if "spring_force" in model.model.features:
        measures.append("wall_x")
    measures = list(dict.fromkeys(["v_x", *measures]))  # v_x: the slip ends (age)
    return measures, list(model.spec.nme_keys)


def check_fused_model(path: str | Path, measures: Sequence[str], modelled: Sequence[str]) -> Any:
    """Load a model file for a live run and check the live analysis can feed it.

    Parameters
    ----------
    path
        The model file (JSON of ``grandata predict train``).
    measures, modelled
        The measures the live analysis computes and those it models (its NMEs).

    Returns
    -------
    grandata.predict.modelfile.FusedModel

    Raises
    ------
    ValueError
        One line naming the file: not a valid model file
        (:class:`~grandata.predict.modelfile.ModelFileError`), or a measure / NME its
        features need that the live analysis does not compute (named).
    """
    from grandata.predict.modelfile import load_model

    model = load_model(path)
    need_m, need_n = _needs(model)
    miss = [m for m in need_m if m not in measures]
    if miss:
        raise ValueError(f"{path}: the model's features need the measure(s) {miss}, which the "
                         f"scene's live analysis does not compute (it computes {list(measures)}: "
                         f"add them to [measures] names)")
    miss = [k for k in need_n if k not in modelled]
    if miss:
        raise ValueError(f"{path}: the model's features need the NME(s) "
                         f"{['nme_' + k for k in miss]}, which the scene's live analysis does "
                         f"not compute (it models {list(modelled)}: add [models.<measure>] with "
                         f"paths including \"dlm\")")
    return model


class LiveFused:
    """The streaming fused score of a live run (see the module docstring).

    Parameters
    ----------
    model
        The loaded model (:func:`check_fused_model`).
    threshold
        ``fused_threshold`` of the scene, in (0, 1).
    n_frames
        Frames of the run (the length of :attr:`score`).
    v_l, window
        The offline slip rule of the run (``[events]``): where the slip ends the ``age``
        feature counts from are found.
    spring
        The run attributes :data:`SPRING_ATTRS` (for the ``spring_force`` feature), or None.
    source, sha256
        The model file's name and hash, written in the outputs.
    """

    def __init__(self, model: Any, *, threshold: float, n_frames: int, v_l: float, window: int,
                 spring: Mapping[str, float] | None = None, source: str = "",
                 sha256: str = "") -> None:
        from grandata.predict.stream import StreamingScore

        self.stream = StreamingScore(model, spring, v_l=v_l, window=window)
        self.measures, self.nme_keys = _needs(model)
        self.threshold = float(threshold)
        self.horizon = int(model.horizon)
        self.source, self.sha256 = str(source), str(sha256)
        #: the score of every output (NaN: not computed yet)
        self.score = np.full(int(n_frames), np.nan)
        #: outputs scored so far (the leading ones)
        self.done = 0
        self.detector: Any = None  # made when the first output is scored (``m`` resolved)

    def ready(self, analysis: Any) -> int:
        """Leading outputs whose measures and NMEs the analysis knows."""
        n = min(analysis.known(m) for m in self.measures)
        for k in self.nme_keys:
            n = min(n, analysis.fed(k))
        return n

    def advance(self, analysis: Any, now: int) -> list[Any]:
        """Score every output that became ready; the warnings of the events that start."""
        from grandata.events import StreamingDetector
        from grandata.events.params import DEFAULT_M
        from grandata.live.analysis import LiveWarning

        if self.detector is None:
            m = analysis.m if isinstance(analysis.m, int) else DEFAULT_M
            self.detector = StreamingDetector(T_e=self.threshold, m=m, burn_in=analysis.burn_in)
        out = []
        stop = self.ready(analysis)
        vals, nme = analysis.values, analysis.nme
        while self.done < stop:
            i = self.done
            s = self.stream.update({m: vals[m][i] for m in self.measures},
                                   {k: nme[k][i] for k in self.nme_keys},
                                   time=float(analysis.times[i]),
                                   wall_x=float(vals["wall_x"][i]) if "wall_x" in vals else None)
            self.score[i] = s
            self.done = i + 1
            if self.detector.update(s) == "start":
                vx = vals["v_x"][i] if "v_x" in vals else math.nan
                out.append(LiveWarning(
                    measure="fused", path="fused", frame=i, time=float(analysis.times[i]),
                    nme=float(s), T_e=self.threshold, v_x=float(vx),
                    late=bool(now > i + 1 and i < analysis.calibration), emitted_at_frame=now,
                    wall_clock=_dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")))
        return out

    def attrs(self) -> dict[str, Any]:
        """The CF attributes of ``fused_score``."""
        return {"units": "1",
                "long_name": f"fused warning: P(a slip starts within {self.horizon} outputs)",
                "grandata_fused_model": Path(self.source).name,
                "grandata_fused_model_sha256": self.sha256,
                "grandata_fused_threshold": self.threshold,
                "grandata_predict_horizon": self.horizon}

    def summary(self) -> dict[str, Any]:
        """JSON-ready set-up and count of events, for the live summary."""
        det = self.detector
        return {"model": Path(self.source).name, "sha256": self.sha256,
                "threshold": self.threshold, "horizon": self.horizon, "scored": self.done,
                "events": 0 if det is None else int(det.n_events + det.in_event)}
