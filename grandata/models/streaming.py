"""Streaming filter: one sample at a time, O(1) time and memory (online use while a run goes).

:class:`StreamingFilter` runs the very kernel of :func:`grandata.models.run` on
one-sample arrays, so a stream and a batch run on the same data give the same numbers
(tested to 1e-12 over 1e5 samples; in practice they agree to the bit).

A stream cannot look ahead, so ``omega="auto"`` and ``prior="scale-free"`` must be
resolved first, either from a calibration series (``calibration=y_first_part``) or by
passing a :class:`~grandata.models.ResolvedSpec` (e.g. ``grandata.models.resolve(y,
spec)``, which is what a batch run uses).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from grandata.regime.tables import as_series

from .components import build_state_space
from .discount import new_state, run_kernel
from .dlm import as_spec, filter_options, model_input, resolve_input
from .spec import ModelSpec, ResolvedSpec

__all__ = ["StreamingFilter", "Forecast"]


class Forecast(NamedTuple):
    """What one :meth:`StreamingFilter.update` returns (scalars of the sample just seen)."""

    f: float
    """one-step forecast mean (NaN for the sample that sets the prior)"""
    q: float
    """forecast scale Q_t"""
    nme: float
    """normalized model error (paper eq. 6); NaN for a missing sample"""
    s: float
    """observation-variance estimate after this sample"""
    dof: float
    """degrees of freedom of the Student-t forecast"""
    reinit: int
    """1 if the filter re-initialized before forecasting this sample"""
    reinit_cause: int = 0
    """why (0: no re-initialization; codes of :data:`grandata.models.kernel.REINIT_CAUSES`)"""


class StreamingFilter:
    """Online discount-factor DLM / EKF.

    Parameters
    ----------
    spec : ModelSpec, ResolvedSpec, str or mapping
        The model. An unresolved spec (``omega="auto"`` or a scale-free prior) needs
        ``calibration``.
    calibration : array_like, optional
        Samples used only to resolve the spec (e.g. the first 10 % of a previous run,
        or the first samples of this one, buffered by the caller).

    Examples
    --------
    >>> from grandata.models import StreamingFilter, preset
    >>> sf = StreamingFilter(preset("v_x", omega=0.25))
    >>> out = sf.update(1e-3)            # sets the prior: NaN forecast
    >>> out = sf.update(1.01e-3)
    >>> round(out.f, 6)
    0.001
    """

    def __init__(self, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any],
                 calibration: Any | None = None) -> None:
        s = as_spec(spec)
        if isinstance(s, ResolvedSpec):
            rs = s
        elif calibration is not None:
            arr = as_series(calibration, "calibration", allow_nan=True, allow_empty=True)[0]
            rs = resolve_input(model_input(arr, s)[0], s)
        elif s.is_resolved:
            rs = s.resolve(np.empty(0))
        else:
            what = [w for w, bad in (("omega='auto'", isinstance(s.omega, str)),
                                     ("prior='scale-free'", isinstance(s.prior, str))) if bad]
            raise ValueError(f"StreamingFilter: {' and '.join(what)} need calibration data "
                             "(calibration=...) or a ResolvedSpec (grandata.models.resolve(y, spec))")
        self.resolved = rs
        self.spec = rs.spec
        ss = build_state_space(rs)
        self._state = new_state(ss, started=self.spec.level0 is not None, **filter_options(rs))
        self._log = self.spec.transform == "log"
        self._y = np.empty(1)
        self._f = np.empty(1)
        self._q = np.empty(1)
        self._e = np.empty(1)
        self._s = np.empty(1)
        self._dof = np.empty(1)
        self._flag = np.empty(1, dtype=np.int8)
        self.t = 0

    def update(self, y_t: float) -> Forecast:
        """Forecast sample ``y_t`` from the past, then assimilate it (NaN = missing)."""
        try:
            v = float(y_t)
        except (TypeError, ValueError):
            raise TypeError(f"StreamingFilter.update: y_t must be a real number, got {y_t!r}") from None
        if math.isinf(v):
            raise ValueError(f"StreamingFilter.update: y_t is {v} at sample {self.t} (NaN marks a missing sample)")
        self._y[0] = v
        if self._log:  # the batch path's own transform, so that both see the same bits
            self._y[:] = model_input(self._y, self.spec)[0]
        st = self._state
        ss = st.ss
        run_kernel(self._y, st.m, st.C, ss.m0, ss.C0, st.capv, st.G, ss.gc, st.gv, st.W, ss.fidx, ss.fval,
             st.ip, st.fp, st.st, self._f, self._q, self._e, self._s, self._dof, self._flag)
        self.t += 1
        cause = int(self._flag[0])
        return Forecast(float(self._f[0]), float(self._q[0]), float(self._e[0]), float(self._s[0]),
                        float(self._dof[0]), int(cause > 0), cause)

    # -------------------------------------------------------------- state access
    @property
    def m(self) -> np.ndarray:
        """Posterior mean of the state after the last sample (copy)."""
        return self._state.m.copy()

    @property
    def C(self) -> np.ndarray:
        """Posterior covariance of the state, ``S_t`` times the scaled covariance (copy)."""
        return self._state.S * self._state.C

    @property
    def S(self) -> float:
        """Observation-variance estimate ``beta/alpha``."""
        return self._state.S

    @property
    def n_reinit(self) -> int:
        """Number of re-initializations so far."""
        return self._state.n_reinit

    def __repr__(self) -> str:
        return (f"StreamingFilter(trend={self.spec.trend!r}, harmonics={self.spec.harmonics}, "
                f"omega={self.resolved.omega:.6g}, delta={self.spec.delta:g}, t={self.t})")
