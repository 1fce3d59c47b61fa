"""Numerical guards of the discount filter / EKF, apart from the paper's model.

A :class:`~grandata.models.ModelSpec` says what the paper's model is (trend, harmonics,
omega, delta, prior, ...); :class:`NumericalOptions` says how the filter keeps its numbers
sane (a divergence guard, the EKF's floors, the positive form's anchor and ceiling), as
statsmodels keeps fit options apart from the model. A spec carries one
(``ModelSpec.numerics``); the old keywords and scene keys (``cov_cap = 1e12`` in a
``[models.<measure>]`` table, ``preset("w2b0", level_anchor=math.inf)``) still work and
land here, and ``spec.cov_cap`` still reads them, so every scene file gives the numbers
it gave before.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from grandata.checks import check_positive

__all__ = ["NumericalOptions", "GUARDS"]


@dataclass(frozen=True)
class NumericalOptions:
    """The filter's numerical guards (none of them is part of the paper's model).

    Parameters
    ----------
    cov_cap : float
        Divergence guard: the filter re-initializes when a diagonal entry of the scaled
        prior covariance R exceeds ``cov_cap`` times the same entry of the initial
        covariance (also when R is non-finite or not positive on its diagonal). Long NaN
        gaps trigger it: the discount inflates R by 1/delta per missing step, a
        data-independent geometric growth.
    ekf_floor : float
        ``exponential="paper"``: re-initialize when ``|theta6|`` falls below
        ``ekf_floor * |theta6|`` at the last (re-)initialization (the paper's "rounded to
        zero").
    mu_var_max : float
        ``exponential="positive"``: ceiling of the log-rate's scaled prior variance, in
        units of its initial value ``C0[mu, mu]``.
    level_floor : float
        ``exponential="positive"``: the filter re-initializes (cause "exponential level
        lost") when the forecast level falls below ``level_floor`` times the last positive
        sample (the level is following the data to zero, which a positive exponential
        cannot represent).
    level_anchor : float
        ``exponential="positive"``: variance, in units of the observation variance, of the
        pseudo-observation "level = y_t" made after each update. Default 100 (the level
        within ~10 noise standard deviations of the data); ``math.inf``: no anchor.
        Measured in ``benchmarks/results/models_long.md`` (it moves the median |NME| by at
        most 2 % where the data tell the level from the harmonics).
    """

    cov_cap: float = 1e10
    ekf_floor: float = 1e-12
    mu_var_max: float = 10.0
    level_floor: float = 1e-6
    level_anchor: float = 100.0

    def __post_init__(self) -> None:
        la = float(self.level_anchor) if isinstance(self.level_anchor, (int, float, np.floating)) else None
        if la is None or not la > 0 or math.isnan(la):
            raise ValueError(f"NumericalOptions.level_anchor must be a number > 0 (inf: no anchor), "
                             f"got {self.level_anchor!r}")
        object.__setattr__(self, "level_anchor", la)
        for name in ("cov_cap", "mu_var_max"):
            object.__setattr__(self, name, check_positive(getattr(self, name), f"NumericalOptions.{name}"))
        for name in ("ekf_floor", "level_floor"):
            object.__setattr__(self, name, check_positive(getattr(self, name), f"NumericalOptions.{name}", strict=False))

    @classmethod
    def coerce(cls, value: NumericalOptions | Mapping[str, Any] | None) -> NumericalOptions:
        """``None`` (the defaults), a mapping of these keys (a scene's table) or an instance."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - set(GUARDS))
            if unknown:
                raise ValueError(f"numerics: unknown key(s) {unknown}; allowed: {list(GUARDS)}")
            return cls(**dict(value))
        raise TypeError(f"numerics must be a NumericalOptions or a mapping, got {type(value).__name__}")

    def replace(self, **changes: Any) -> NumericalOptions:
        """A copy with some guards changed (validated again)."""
        return replace(self, **changes) if changes else self


#: the guards' names, which ModelSpec still accepts as keywords and scene keys
GUARDS: tuple[str, ...] = tuple(f.name for f in fields(NumericalOptions))
