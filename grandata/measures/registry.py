"""The registry of measures: what each one reads, whether it pairs frames, its metadata.

The functions that do the work live in :mod:`.wall`, :mod:`.percolation`,
:mod:`.persistence` and :mod:`.contacts`; this module only says, per measure name,

* which raw variables it reads per frame (``frame_vars``), per particle
  (``particle_vars``) and which global attributes (``params``, by keyword name of the
  kernel) -- :func:`grandata.measures.compute` reads nothing else;
* whether it is a *pair* measure (frames ``t`` and ``t + 1``; NaN at the last frame);
* ``method`` (how it was computed, including the defined value of degenerate frames) and
  the raw variable whose unit it takes (``units_from``).

Its ``long_name`` and unit have one home, the measures schema ``data_schema/measures.json``
(read by :attr:`Measure.long_name` and :attr:`Measure.unit`), which ``grandata validate``,
the CDL and the writers share.

Adding a measure = writing its ``*_frames`` kernel, one :class:`Measure` entry (a force
computed on FN(t): one ``_fn_measure`` entry, which fills in the shared fields) and its
variable in ``data_schema/measures.json``.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from grandata.schema import load_schema

__all__ = ["Measure", "REGISTRY", "DEFAULT_MEASURES", "CONTACT_VARS", "get", "resolve_names"]

class Kernel:
    """A measure's ``*_frames`` kernel, named by its module of :mod:`grandata.measures` and
    imported on the first call: the registry (what a scene's ``[measures]`` is checked
    against) loads neither numba nor the kernels' modules (issue 25, item 3)."""

    __slots__ = ("module", "name")

    def __init__(self, module: str, name: str) -> None:
        self.module, self.name = module, name

    @property
    def function(self) -> Callable[..., np.ndarray]:
        """The kernel itself (its module imported)."""
        return getattr(importlib.import_module(f"grandata.measures.{self.module}"), self.name)

    def __call__(self, **kw: object) -> np.ndarray:
        return self.function(**kw)

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return (Kernel, (self.module, self.name))

    def __repr__(self) -> str:
        return f"Kernel(grandata.measures.{self.module}.{self.name})"


#: raw variables that carry the padded contacts
CONTACT_VARS = ("contact_i", "contact_j", "fn", "n_contacts")

#: global attributes of the run a kernel may need: kernel keyword -> (attribute, type)
PARAM_ATTRS: dict[str, tuple[str, type]] = {
    "box_width": ("box_width", float),
    "periodic": ("periodic_x", bool),
}


@dataclass(frozen=True)
class Measure:
    """Metadata of one measure.

    Attributes
    ----------
    name : str
        Variable name in the measures dataset (and in ``data_schema/measures.json``, which
        gives its ``long_name`` and unit).
    method : str
        How the measure is computed (the ``method`` attribute of the output variable).
    kernel : callable
        ``*_frames`` function: keyword arrays of one time block -> float64 values.
    frame_vars : tuple of str
        Raw ``(time, ...)`` variables read.
    particle_vars : tuple of str
        Raw ``(particle,)`` variables read.
    params : tuple of str
        Kernel keywords filled from global attributes (see ``PARAM_ATTRS``).
    pair : bool
        True if the value at ``t`` needs frames ``t`` and ``t + 1`` (NaN at the last frame).
    units_from : str or None
        Raw variable whose unit the measure takes (e.g. forces: ``fn``), when the run has it;
        else the schema's unit.
    default : bool
        Computed when ``names`` is not given.
    reference : str
        Where the measure is defined.
    """

    name: str
    method: str
    kernel: Callable[..., np.ndarray]
    frame_vars: tuple[str, ...]
    particle_vars: tuple[str, ...] = ()
    params: tuple[str, ...] = ()
    pair: bool = False
    units_from: str | None = None
    default: bool = True
    reference: str = "Bretz, Kondic & Kramar, sec. II.B"

    @property
    def _schema(self) -> dict:
        try:
            return load_schema("measures")["variables"][self.name]
        except KeyError:
            raise KeyError(f"measure {self.name!r} has no variable in data_schema/measures.json "
                           f"(its long_name and unit live there)") from None

    @property
    def long_name(self) -> str:
        """CF ``long_name`` (from ``data_schema/measures.json``)."""
        return str(self._schema["long_name"])

    @property
    def unit(self) -> str:
        """Unit in the paper's scales (``grandata_unit``, else ``units``, of the schema)."""
        spec = self._schema
        return str(spec.get("grandata_unit", spec["units"]))

    @property
    def reads(self) -> tuple[str, ...]:
        """All raw variables read (frame and particle variables)."""
        return self.frame_vars + self.particle_vars

    @property
    def reads_contacts(self) -> bool:
        """True if the measure reads the padded contacts (validated frame by frame)."""
        return "contact_i" in self.frame_vars


_FN_NOTE = ("FN(t): contacts between system particles only (role 0), weight fn; contacts "
            "of each frame validated (ids in range, i < j, sorted, fn finite >= 0)")



def _fn_measure(name: str, method: str, kernel: Callable[..., np.ndarray],
                **kw) -> Measure:
    """A measure of the force networks: a force (unit of ``fn``) computed on FN(t).

    Defaults shared by the FN measures: ``units_from`` ``fn``, a pair
    measure reading the contacts and ``role``; ``method`` ends with the FN note. Any
    :class:`Measure` field can be overridden by keyword.
    """
    kw = {"units_from": "fn", "frame_vars": CONTACT_VARS,
          "particle_vars": ("role",), "pair": True} | kw
    return Measure(name=name, method=method + " " + _FN_NOTE,
                   kernel=kernel, **kw)


REGISTRY: dict[str, Measure] = {
    m.name: m
    for m in (  # duplicates: kept: a declarative table, one entry a measure
        Measure(
            name="v_x",
            units_from="wall_vx",
            method="raw wall_vx (top-wall centre-of-mass x velocity) at the output times",
            kernel=Kernel("wall", "v_x_frames"),
            frame_vars=("wall_vx",),
        ),
        Measure(
            name="v_y",
            units_from="wall_vy",
            method="raw wall_vy (top-wall centre-of-mass y velocity) at the output times",
            kernel=Kernel("wall", "v_y_frames"),
            frame_vars=("wall_vy",),
            default=False,
            reference="not a measure of the paper: the vertical wall motion of its sec. II.C",
        ),
        Measure(
            name="wall_x",
            units_from="wall_x",
            method="raw wall_x (top-wall centre-of-mass x position, unwrapped)",
            kernel=Kernel("wall", "wall_x_frames"),
            frame_vars=("wall_x",),
            reference="grandata: the top-wall displacement of slips (sec. III)",
        ),
        _fn_measure(
            name="f_plr",
            method=(
                "largest f such that the edges of DFN(t) (union of FN(t) and FN(t+1), weight "
                "|fn(t+1) - fn(t)|, missing edge = 0) with weight >= f connect a system "
                "particle with x < r to one with x > L - r (positions at t); periodic x: "
                "edges whose minimal image crosses x = 0 dropped; union-find over edges by "
                "decreasing weight; NaN where DFN(t) does not percolate and at the last "
                "frame."
            ),
            kernel=Kernel("percolation", "f_plr_frames"),
            frame_vars=CONTACT_VARS + ("x",),
            particle_vars=("radius", "role"),
            params=("box_width", "periodic"),
        ),
        _fn_measure(
            name="f_ptb",
            method=(
                "largest f such that the edges of DFN(t) with weight >= f connect a system "
                "particle touching the bottom wall to one touching the top wall (contacts "
                "at t); union-find over edges by decreasing weight; NaN where DFN(t) does "
                "not percolate and at the last frame; +inf if one particle touches both "
                "walls."
            ),
            kernel=Kernel("percolation", "f_ptb_frames"),
            default=False,
            reference="Kramar et al. 2022 (predecessor of the paper), via sec. II.B",
        ),
        _fn_measure(
            name="w2b0",
            method=(
                "W2(PD0(t), PD0(t+1)), L-infinity ground metric, points matched to the "
                "diagonal allowed, exact (grandata.measures.optimal_transport); PD0: superlevel "
                "filtration of FN(t) by edge weight, vertex enters with its largest incident "
                "edge, elder rule, essential classes die at 0, points with birth == death "
                "dropped; empty diagrams allowed (distance to the diagonal); NaN at the last "
                "frame."
            ),
            kernel=Kernel("persistence", "w2b0_frames"),
        ),
        _fn_measure(
            name="w1b0",
            method=(
                "W1(PD0(t), PD0(t+1)) by persim.wasserstein on (death, birth)-flipped "
                "diagrams (L2 ground metric, diagonal cost (b - d)/sqrt(2)); optional variant "
                "of w2b0; NaN at the last frame."
            ),
            kernel=Kernel("persistence", "w1b0_frames"),
            default=False,
            reference="variant of W2B0, sec. II.B (persim)",
        ),
        _fn_measure(
            name="bottleneck_b0",
            method=(
                "bottleneck distance (L-infinity ground metric) between PD0(t) and PD0(t+1) "
                "by persim.bottleneck on (death, birth)-flipped diagrams; optional variant of "
                "w2b0; NaN at the last frame."
            ),
            kernel=Kernel("persistence", "bottleneck_b0_frames"),
            default=False,
            reference="variant of W2B0, sec. II.B (persim)",
        ),
        _fn_measure(
            name="f_bc",
            method=(
                "sum of fn(t) over the edges of FN(t) absent from FN(t+1) (0 when none "
                "breaks, including frames without contacts); NaN at the last frame."
            ),
            kernel=Kernel("contacts", "f_bc_frames"),
            reference="grandata: the broken-contact force of the paper's f_bc, sec. II.B",
        ),
        Measure(
            name="n_contacts",
            method=(
                "number of edges of FN(t): contacts between two system particles (role 0); "
                "system-wall contacts, counted by the raw n_contacts, are excluded"
            ),
            kernel=Kernel("contacts", "n_contacts_frames"),
            frame_vars=("contact_i", "contact_j", "n_contacts"),
            particle_vars=("role",),
            reference="grandata: size of FN(t), sec. II.B",
        ),
    )
}

#: measures computed when no names are given (all but the optional f_ptb, w1b0, bottleneck_b0)
DEFAULT_MEASURES: tuple[str, ...] = tuple(n for n, m in REGISTRY.items() if m.default)


def get(name: str) -> Measure:
    """The :class:`Measure` registered under ``name``.

    Raises
    ------
    ValueError
        If no measure has that name (the message lists the known ones).
    """
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown measure {name!r}; known measures: {', '.join(REGISTRY)}"
        ) from None


def resolve_names(names: str | Iterable[str] | None) -> tuple[str, ...]:
    """Normalize a measure selection: None -> defaults; ``"a,b"`` or a list -> tuple.

    Raises
    ------
    ValueError
        On an unknown or empty selection.
    TypeError
        If ``names`` is neither a string nor an iterable of strings.
    """
    if names is None:
        return DEFAULT_MEASURES
    if isinstance(names, str):
        items = [s.strip() for s in names.split(",") if s.strip()]
    else:
        try:
            items = list(names)
        except TypeError:
            raise TypeError(f"names must be a string or a list of strings, got {names!r}") from None
        for s in items:
            if not isinstance(s, str):
                raise TypeError(f"measure names must be strings, got {s!r}")
    if not items:
        raise ValueError("no measure requested (empty names)")
    out: list[str] = []
    for s in items:
        get(s)
        if s not in out:
            out.append(s)
    return tuple(out)
