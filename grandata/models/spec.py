"""Model specifications: what a scene file (or a notebook) says about a measure's model.

A :class:`ModelSpec` names the structure of the paper's models (section II.C.3):
``harmonics`` harmonic pairs at ``i * omega`` (paper eqs. 7a-b), plus a local level
(eq. 7c), a linear trend (eqs. 9a-b, typo fixed) or an exponential level (eqs. 10a-b,
extended Kalman filter), a whole-matrix discount factor ``delta`` (eq. 5) and the
inverse-gamma prior of the unknown observation variance.

The three models of the paper are :data:`PRESETS` ``"v_x"``, ``"f_plr"`` and ``"w2b0"``;
``"w2b0_loglinear"`` is the exact linear alternative for W2B0 (log y, linear trend).

A spec is *unresolved* while ``omega == "auto"`` or ``prior == "scale-free"``: those
are computed from the calibration window of the data (the first ``calibration`` fraction
of the series) by :meth:`ModelSpec.resolve`, which returns a :class:`ResolvedSpec`
holding plain numbers that a streaming filter can use before the data exist.
"""
from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np

from grandata.checks import check_positive

from .frequency import OMEGA_ESTIMATORS
from .numerics import GUARDS, NumericalOptions
from .scales import scale_free_variance, stick_variance

__all__ = [
    "ModelSpec",
    "ResolvedSpec",
    "PRESETS",
    "preset",
    "PAPER_PRIOR",
    "scale_free_variance",
    "stick_variance",
    "STICK_SHAPE",
]

#: The paper's prior of the observation variance, sigma^2 ~ IG(shape 2, rate 1e-3).
PAPER_PRIOR: tuple[float, float] = (2.0, 1e-3)

Trend = Literal["level", "linear", "exponential"]
_TRENDS = ("level", "linear", "exponential")
_TRANSFORMS = ("none", "log")
_NAMED_PRIORS = ("scale-free", "stick")
_EXP_FORMS = ("positive", "paper")


#: the attributes a spec writes (:meth:`ModelSpec.to_attrs`), in the files' historical order
_ATTR_ORDER = ("trend", "harmonics", "omega", "delta", "prior", "transform", "c0", "mu_prior_var", "level0",
               "calibration", "max_period", "omega_search", "cov_cap", "ekf_floor", "exponential", "mu_var_max",
               "level_floor", "level_anchor", "variance_discount", "name")


@dataclass(frozen=True, init=False)
class ModelSpec:
    """Structure and settings of one measure's model (the paper's section II.C.3).

    Parameters
    ----------
    trend : {"level", "linear", "exponential"}
        The non-oscillating part of the signal: a local level (paper eq. 7c),
        a linear trend (eqs. 9a-b with the typo fixed:
        ``theta6_t = theta6_{t-1} + theta5_{t-1}``) or an exponential level
        (eqs. 10a-b, ``theta6_t = theta6_{t-1} exp(theta5_{t-1})``, filtered by an
        extended Kalman filter).
    harmonics : int
        Number of harmonic pairs, at frequencies ``i * omega``, ``i = 1..harmonics``
        (eqs. 7a-b). 0 is allowed.
    omega : float, "auto" or "stick-line"
        Fundamental angular frequency in radians per sample. ``"auto"`` takes the
        dominant FFT frequency of the first ``calibration`` fraction of the series
        (:func:`grandata.models.dominant_frequency`); ``"stick-line"`` the stick line of that
        window (:func:`grandata.models.frequency.estimate_omega`; ``stick=`` of :meth:`resolve`).
    delta : float
        Discount factor in (0, 1]; the evolution covariance is the whole-matrix
        discount ``W_t = (1 - delta)/delta G C_{t-1} G'`` (eq. 5). 1 means no
        evolution noise.
    prior : (float, float), "scale-free" or "stick"
        ``(shape, rate)`` of the inverse-gamma prior of the observation variance,
        default the paper's IG(2, 1e-3). This prior is *not* scale-free: in raw
        units the NME's spread depends on the data's units (the paper's T_e values
        assume it), and when the data's variance is far below its mean ``5e-4`` the
        estimate ``S_t`` shrinks like ``1e-3 / (2 + t/2)``, so the NME grows like
        ``sqrt(t)`` over a run (measured in ``experiments/results/models_long.md``).
        ``"scale-free"`` uses IG(2, 2 s^2) with ``s^2`` a robust variance of the
        first differences of the calibration window (:func:`scale_free_variance`),
        which makes the NME invariant under ``y -> c y``; it is soon forgotten, and
        S_t then averages every squared error so far, slips included, so the NME
        shrinks as slips accumulate. ``"stick"`` fixes S at the stick regime's own
        scale (:func:`grandata.models.dlm.stick_error_variance`: the robust mean of the scaled squared
        one-step errors over the calibration window, a prior of shape
        :data:`STICK_SHAPE`): the stick NME then has unit spread from the first
        sample to the last, in any unit.
    variance_discount : float
        Discount factor in (0, 1] of the observation-variance posterior (West &
        Harrison sec. 10.8, pybats' ``delVar``): after each update ``alpha`` and
        ``beta`` are multiplied by it, so ``S_t`` is a weighted mean of the recent
        scaled squared errors with memory ``1 / (1 - variance_discount)`` samples and
        forgets its prior. 1 (default, the paper): no discount.
    transform : {"none", "log"}
        ``"log"`` models ``log(y)`` (non-positive samples become missing). With
        ``trend="linear"`` this is the exact linear alternative to the exponential
        model.
    c0 : float
        Prior scaled covariance ``C0 = c0 * I`` (paper: ``C0 = I``), in units of the
        observation variance.
    mu_prior_var : float
        Exponential trend, scale-free prior only: prior variance of the (dimensionless)
        log-rate theta5. With a scale-free prior ``c0`` would make that variance scale
        with the data; this keeps it fixed. Default 5e-4 (= what ``c0 = 1`` gives
        under the paper's prior, whose prior mean variance estimate is 1e-3/2).
    level0 : float or None
        Prior mean of the level (theta5 of the level model, theta6 of the trend
        models). None: the first finite sample, which then only sets the prior and
        gets no forecast (f, q, nme are NaN there).
    calibration : float
        Fraction of the series (from its start) used for ``omega="auto"`` and for the
        scale-free prior. Paper: 0.1.
    max_period : float, "auto" or None
        ``omega="auto"`` only: longest period (samples) the FFT search considers, so
        that slips and trends in the calibration window do not pass for the dominant
        oscillation (see :func:`grandata.models.dominant_frequency`). ``"auto"``
        (default) derives it from the calibration window; None: no limit.
    omega_search : {"robust", "power"}
        ``omega="auto"`` only: the median-of-segments periodogram peak refined at full
        resolution (default, robust to slips in the window) or the plain largest power
        (see :func:`grandata.models.dominant_frequency`).
    exponential : {"positive", "paper"}
        Trend "exponential" only: which extended Kalman filter runs eqs. (10a-b).
        ``"positive"`` (default) is well-posed by construction
        (:mod:`grandata.models.kernel`): the level stays > 0 (its Kalman step
        lowers it multiplicatively, ``level * exp(d / level)``, equal to the additive
        step to first order, the other states taking the rest by regression), it is
        anchored to the data (``level_anchor``) so that it cannot wander off where the
        harmonics would absorb it, and the log-rate's prior variance never exceeds
        ``mu_var_max`` times its initial value. ``"paper"`` is the paper's EKF as
        written, kept for comparison: on the real W2B0 of the demo and of the paper
        scene it takes its level negative, lets the log-rate's variance grow like
        ``delta^-t`` and re-initializes where round-off decides
        (``experiments/results/models_long.md``).
    numerics : NumericalOptions or mapping, optional
        The filter's numerical guards (``cov_cap``, ``ekf_floor``, ``mu_var_max``,
        ``level_floor``, ``level_anchor``; :class:`grandata.models.NumericalOptions`),
        apart from the model. Each guard is also accepted as a keyword of its own
        (``ModelSpec(cov_cap=1e12)``, a scene's ``cov_cap = 1e12``) and read as an
        attribute (``spec.cov_cap``), as before.
    name : str
        Free label (the preset name, or "").
    """

    trend: Trend = "level"
    harmonics: int = 2
    omega: float | str = "auto"
    delta: float = 0.6
    prior: tuple[float, float] | str = PAPER_PRIOR
    transform: str = "none"
    c0: float = 1.0
    mu_prior_var: float = 5e-4
    level0: float | None = None
    calibration: float = 0.1
    max_period: float | str | None = "auto"
    omega_search: str = "robust"
    exponential: str = "positive"
    variance_discount: float = 1.0
    name: str = ""
    numerics: NumericalOptions = field(default_factory=NumericalOptions)

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        names = [f.name for f in fields(ModelSpec)]
        if len(args) > len(names) - 1:
            raise TypeError(f"ModelSpec takes at most {len(names) - 1} positional arguments, got {len(args)}")
        given = dict(zip(names, args, strict=False))
        if set(given) & set(kwargs):
            raise TypeError(f"ModelSpec: argument(s) {sorted(set(given) & set(kwargs))} given twice")
        guards = {k: kwargs.pop(k) for k in GUARDS if k in kwargs}
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            raise TypeError(f"ModelSpec: unexpected keyword argument(s) {unknown}")
        given.update(kwargs)
        for f in fields(ModelSpec):
            default = f.default_factory() if f.default is MISSING else f.default  # type: ignore[misc]
            object.__setattr__(self, f.name, given.get(f.name, default))
        object.__setattr__(self, "numerics", NumericalOptions.coerce(self.numerics).replace(**guards))
        self.__post_init__()

    def __post_init__(self) -> None:
        self._check_structure()
        self._check_prior()
        self._check_forms()
        self._check_calibration()
        if not isinstance(self.omega, str) and self.harmonics * self.omega > math.pi:
            warnings.warn(
                f"ModelSpec: harmonic {self.harmonics} at {self.harmonics * self.omega:.4g} rad/sample is above "
                "Nyquist (pi) and aliases onto a lower frequency", stacklevel=3)

    def _check_structure(self) -> None:  # trend, harmonics, omega
        if self.trend not in _TRENDS:
            raise ValueError(f"ModelSpec.trend must be one of {_TRENDS}, got {self.trend!r}")
        if isinstance(self.harmonics, bool) or not isinstance(self.harmonics, (int, np.integer)):
            raise TypeError(f"ModelSpec.harmonics must be an int, got {self.harmonics!r}")
        if self.harmonics < 0:
            raise ValueError(f"ModelSpec.harmonics must be >= 0, got {self.harmonics}")
        object.__setattr__(self, "harmonics", int(self.harmonics))
        if isinstance(self.omega, str):
            if self.omega not in OMEGA_ESTIMATORS:
                raise ValueError(f"ModelSpec.omega must be a float (rad/sample) or one of {OMEGA_ESTIMATORS}, got {self.omega!r}")
        else:
            w = check_positive(self.omega, "ModelSpec.omega")
            if w > math.pi:
                raise ValueError(f"ModelSpec.omega must be in (0, pi] rad/sample (Nyquist), got {w}")
            object.__setattr__(self, "omega", w)

    def _check_prior(self) -> None:  # delta and the variance prior
        d = check_positive(self.delta, "ModelSpec.delta")
        if d > 1.0:
            raise ValueError(f"ModelSpec.delta must be in (0, 1], got {d}")
        object.__setattr__(self, "delta", d)
        if isinstance(self.prior, str):
            if self.prior not in _NAMED_PRIORS:
                raise ValueError(f"ModelSpec.prior must be (shape, rate), 'scale-free' or 'stick', got {self.prior!r}")
        else:
            try:
                a, b = self.prior
            except (TypeError, ValueError):
                raise TypeError(f"ModelSpec.prior must be a (shape, rate) pair or 'scale-free', got {self.prior!r}") from None
            object.__setattr__(self, "prior", (check_positive(a, "ModelSpec.prior[0] (shape)"),
                                               check_positive(b, "ModelSpec.prior[1] (rate)")))

    def _check_forms(self) -> None:  # transform, c0, mu_prior_var, exponential, variance_discount
        if self.transform not in _TRANSFORMS:
            raise ValueError(f"ModelSpec.transform must be one of {_TRANSFORMS}, got {self.transform!r}")
        if self.transform == "log" and self.trend == "exponential":
            raise ValueError("ModelSpec: transform='log' with trend='exponential' models log(y) as an exponential; "
                             "use trend='linear' for the log-linear model")
        for name in ("c0", "mu_prior_var"):
            object.__setattr__(self, name, check_positive(getattr(self, name), f"ModelSpec.{name}"))
        if self.exponential not in _EXP_FORMS:
            raise ValueError(f"ModelSpec.exponential must be one of {_EXP_FORMS}, got {self.exponential!r}")
        vd = check_positive(self.variance_discount, "ModelSpec.variance_discount")
        if vd > 1.0:
            raise ValueError(f"ModelSpec.variance_discount must be in (0, 1], got {vd}")
        object.__setattr__(self, "variance_discount", vd)

    def _check_calibration(self) -> None:  # max_period, omega_search, calibration, level0
        if isinstance(self.max_period, str):
            if self.max_period != "auto":
                raise ValueError(f"ModelSpec.max_period must be a number of samples, 'auto' or None, "
                                 f"got {self.max_period!r}")
        elif self.max_period is not None:
            mp = check_positive(self.max_period, "ModelSpec.max_period")
            if mp <= 2:
                raise ValueError(f"ModelSpec.max_period must be > 2 samples or None, got {mp}")
            object.__setattr__(self, "max_period", mp)
        if self.omega_search not in ("robust", "power"):
            raise ValueError(f"ModelSpec.omega_search must be 'robust' or 'power', got {self.omega_search!r}")
        cal = check_positive(self.calibration, "ModelSpec.calibration")
        if cal > 1.0:
            raise ValueError(f"ModelSpec.calibration must be in (0, 1], got {cal}")
        object.__setattr__(self, "calibration", cal)
        if self.level0 is not None:
            lv = float(self.level0)
            if not math.isfinite(lv):
                raise ValueError(f"ModelSpec.level0 must be finite or None, got {self.level0!r}")
            object.__setattr__(self, "level0", lv)

    # ------------------------------------------------------------------ helpers
    @property
    def n_state(self) -> int:
        """Dimension of the state vector."""
        return 2 * self.harmonics + (1 if self.trend == "level" else 2)

    @property
    def is_resolved(self) -> bool:
        """True when omega and the prior are plain numbers."""
        return not isinstance(self.omega, str) and not isinstance(self.prior, str)

    def replace(self, **changes: Any) -> ModelSpec:
        """Return a copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any], *, where: str = "models") -> ModelSpec:
        """Build a spec from a scene-file table (``[models.<measure>]``).

        Keys are the fields of :class:`ModelSpec`; ``preset = "v_x"`` starts from a
        preset, and ``paths`` (read by the pipeline, not the spec) is ignored.
        Unknown keys raise a ValueError naming them and the table.
        """
        data = dict(mapping)
        data.pop("paths", None)
        base = cls()
        if "preset" in data:
            base = preset(str(data.pop("preset")))
        known = set(cls.__dataclass_fields__) | set(GUARDS)
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"[{where}]: unknown key(s) {unknown}; allowed: {sorted(known | {'preset', 'paths'})}")
        if "prior" in data and not isinstance(data["prior"], str):
            data["prior"] = tuple(data["prior"])
        return replace(base, **data)

    def to_attrs(self) -> dict[str, Any]:
        """netCDF-safe attributes (strings and numbers) describing the spec."""
        out: dict[str, Any] = {}
        flat = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "numerics"}
        flat.update(asdict(self.numerics))
        for k in _ATTR_ORDER:
            v = flat[k]
            if v is None:
                out[k] = {"level0": "first finite sample", "max_period": "none"}.get(k, "none")
            elif isinstance(v, tuple):
                out[k] = np.asarray(v, dtype=float)
            else:
                out[k] = v
        out["state_dimension"] = self.n_state
        return out

    def resolve(self, y: np.ndarray, *, stick_scale: float | None = None, stick: np.ndarray | None = None) -> ResolvedSpec:
        """Compute ``omega="auto"`` and a data-derived prior from the calibration window.

        Parameters
        ----------
        y : ndarray
            The series as the filter sees it (already log-transformed if
            ``transform="log"``); NaNs allowed.
        stick_scale : float, optional
            ``prior="stick"`` only, and required there: the value v of
            :func:`grandata.models.dlm.stick_error_variance` (a pilot run of the filter,
            which :func:`grandata.models.resolve` does).
        stick : (k, 2) int array, optional
            ``omega="stick-line"``: the run's stick windows (see ``omega``).
        """
        from .frequency import estimate_omega

        y = np.asarray(y, dtype=float)
        omega_method = "given"
        resolution = float("nan")
        peak: dict[str, Any] = {}
        if isinstance(self.omega, str):
            if self.harmonics == 0:
                omega, omega_method = 1.0, "unused (no harmonics)"
            elif np.count_nonzero(np.isfinite(y)) <= 1:
                # no forecast is ever made: any finite value will do
                omega, omega_method = 1.0, "unused (fewer than 2 finite samples)"
            else:
                est, peak = estimate_omega(y, self.omega, fraction=self.calibration,
                                           max_period=self.max_period, search=self.omega_search,
                                           stick=stick, name=self.name)
                omega, resolution = est.omega, est.resolution
                omega_method = est.method
        else:
            omega = float(self.omega)
        if isinstance(self.prior, str):
            shape = PAPER_PRIOR[0]
            if self.prior == "scale-free":
                s2 = scale_free_variance(y, fraction=self.calibration)
                prior = (shape, shape * s2)
                prior_method = (f"scale-free: IG({shape:g}, {shape:g} s^2), s^2 = {s2:.6g} (robust variance of the "
                                f"first differences of the first {self.calibration:g} of the series)")
            else:
                if stick_scale is None:
                    raise ValueError("ModelSpec.resolve: prior='stick' takes its scale from a pilot run of the "
                                     "filter; use grandata.models.resolve(y, spec) (or pass stick_scale)")
                s2 = float(stick_scale)
                prior = (STICK_SHAPE, STICK_SHAPE * s2)
                prior_method = (f"stick: S fixed at v = {s2:.6g}, the robust mean of the scaled squared one-step "
                                f"errors over the first {self.calibration:g} of the series (IG({STICK_SHAPE:g}, "
                                f"{STICK_SHAPE:g} v))")
        else:
            prior = tuple(self.prior)  # type: ignore[assignment]
            s2 = float("nan")
            prior_method = f"IG({prior[0]:g}, {prior[1]:g}) on the series' own units"
        if self.variance_discount != 1.0:
            prior_method += f"; variance discount {self.variance_discount:g}"
        return ResolvedSpec(spec=self, omega=omega, alpha0=prior[0], beta0=prior[1],
                            omega_method=omega_method, omega_resolution=resolution,
                            prior_method=prior_method, scale_variance=s2, extra=peak)


@dataclass(frozen=True)
class ResolvedSpec:
    """A :class:`ModelSpec` with every data-dependent choice turned into numbers.

    Attributes
    ----------
    spec : ModelSpec
        The spec as given.
    omega : float
        Fundamental frequency (rad/sample).
    alpha0, beta0 : float
        Inverse-gamma prior of the observation variance (shape, rate).
    omega_method, prior_method : str
        How they were obtained (written into the output attrs).
    omega_resolution : float
        FFT bin width 2 pi / L of the calibration window (NaN if omega was given).
    scale_variance : float
        ``s^2`` of the scale-free prior (NaN for a fixed prior).
    """

    spec: ModelSpec
    omega: float
    alpha0: float
    beta0: float
    omega_method: str = "given"
    omega_resolution: float = float("nan")
    prior_method: str = ""
    scale_variance: float = float("nan")
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def scale_free(self) -> bool:
        """True for a data-derived prior ("scale-free" or "stick"): it scales with the data."""
        return isinstance(self.spec.prior, str)

    def to_attrs(self) -> dict[str, Any]:
        """Spec attributes plus the resolved numbers (netCDF-safe)."""
        a = self.spec.to_attrs()
        a["omega"] = self.omega
        a["omega_method"] = self.omega_method
        a["omega_resolution"] = self.omega_resolution
        a["prior"] = np.asarray([self.alpha0, self.beta0])
        a["prior_method"] = self.prior_method
        a["prior_spec"] = self.spec.prior if isinstance(self.spec.prior, str) else "shape, rate"
        for k, v in self.extra.items():
            a[k] = v
        return a


#: shape of the ``prior="stick"`` inverse gamma: so many pseudo-observations that S_t stays
#: at its prior mean over any run
STICK_SHAPE = 1e12

for _g in GUARDS:  # the guards, read as before (spec.cov_cap ...), live in spec.numerics
    setattr(ModelSpec, _g, property(lambda self, g=_g: getattr(self.numerics, g), doc=f"``numerics.{_g}``"))


PRESETS: dict[str, ModelSpec] = {
    "v_x": ModelSpec(trend="level", harmonics=2, omega="auto", delta=0.6, name="v_x"),
    "f_plr": ModelSpec(trend="linear", harmonics=2, omega="auto", delta=0.93, name="f_plr"),
    "w2b0": ModelSpec(trend="exponential", harmonics=2, omega="auto", delta=0.67, name="w2b0"),
    "w2b0_loglinear": ModelSpec(trend="linear", harmonics=2, omega="auto", delta=0.67, transform="log",
                                name="w2b0_loglinear"),
}
"""The paper's models (section II.C.3) and the log-linear alternative for W2B0.

The paper's omegas (0.2476, 0.5401, 0.5387 rad/sample) were measured on its own run;
the presets use ``omega="auto"`` as the paper's method does.
"""


def preset(name: str, **changes: Any) -> ModelSpec:
    """A copy of ``PRESETS[name]`` with optional changes, e.g. ``preset("v_x", delta=0.7)``."""
    try:
        base = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown model preset {name!r}; known: {sorted(PRESETS)}") from None
    return replace(base, **changes) if changes else base
