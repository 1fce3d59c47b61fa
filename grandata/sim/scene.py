"""Scene files: what to simulate, in TOML, read with :mod:`tomllib`.

A scene has six simulation tables and four optional tables that the pipeline reads::

    [scene]      name, description
    [geometry]   n_particles, width, large_fraction, size_ratio, wall_spacing
    [material]   k_n, e_n, k_t, gamma_t_ratio, mu, mu_wall
    [loading]    pressure, pressure_unit, k_spring, v_spring, preload
    [protocol]   dt, output_every, frames, seed, compress_drag, relax_ratio,
                 max_relax_time, transient
    [store]      velocities, rotations, tangential_forces, chunk_frames, frames, every,
                 before, after
    [measures] [models.<measure>] [events] [report] [live]   (kept as written, see Scene;
                 grandata.config.load_config types and checks them)

Units are the paper's (sec. II.A): small-particle diameter d, small-particle mass m,
binary collision time tau_c. Every key, its default and its meaning are in the field lists
of the dataclasses below (and ``grandata/scenes/paper.toml`` shows them all). An unknown
table or key, a wrong type or a value out of range raises :class:`SceneError` naming the
table, the key and the fault; so does a time step above the stability limit of the
contact stiffness (see :func:`grandata.sim.contact.stable_dt`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from collections.abc import Mapping

from grandata.sim import contact
from grandata.sim.store import STORE_FRAMES, STORE_SPANS, Store  # noqa: F401 - re-exported
from grandata.sim.tables import (SceneError, build_table, check, check_finite, field_doc,
                                  json_default, plain, read_document)

__all__ = ["SceneError", "Geometry", "Material", "Loading", "Protocol", "Store", "Scene",
           "load_scene", "PIPELINE_TABLES", "PRESSURE_UNITS"]

#: bump when the preparation protocol changes, to invalidate cached prepared states
PREPARATION_VERSION = 1
#: optional tables that belong to the pipeline (measures, models, events, report)
PIPELINE_TABLES = ("measures", "models", "events", "report", "live")
#: accepted readings of ``loading.pressure`` (see :class:`Loading`)
PRESSURE_UNITS = ("m d/tau_c^2", "k_n")


_meta = field_doc


@dataclass(frozen=True)
class Geometry:
    """Particles, box and walls.

    The layer is periodic in x with width ``width``; each wall is a row of
    ``width / wall_spacing`` small particles (diameter 1 d); the height follows from the
    compression under the pressure.
    """

    n_particles: int = field(default=400, **_meta("number of system particles (walls excluded)"))
    width: float = field(default=20.0, **_meta("box width L, periodic in x (d)"))
    large_fraction: float = field(default=0.25, **_meta("fraction of large particles"))
    size_ratio: float = field(default=1.25, **_meta("large/small diameter ratio"))
    wall_spacing: float = field(default=1.0, **_meta(
        "distance between the centres of neighbouring wall particles (d); width must be a "
        "multiple of it"))
    wall_mass: float = field(default=math.nan, **_meta(
        "mass of the top wall, which moves as one rigid row (m); default n_wall, i.e. a row "
        "of small particles of mass m each"))

    def __post_init__(self) -> None:
        check_finite(self, "geometry", nan_ok=("wall_mass",))  # nan: the default
        check(self.n_particles >= 2, "geometry", "n_particles", f"must be >= 2, got {self.n_particles}")
        check(self.width > 2.0, "geometry", "width", f"must be > 2 d, got {self.width}")
        check(0.0 <= self.large_fraction <= 1.0, "geometry", "large_fraction",
               f"must be in [0, 1], got {self.large_fraction}")
        check(1.0 <= self.size_ratio <= 3.0, "geometry", "size_ratio",
               f"must be in [1, 3], got {self.size_ratio}")
        check(0.0 < self.wall_spacing < 2.0, "geometry", "wall_spacing",
               f"must be in (0, 2) d so that no small particle passes between wall particles, "
               f"got {self.wall_spacing}")
        n = self.width / self.wall_spacing
        check(abs(n - round(n)) < 1e-9 * n, "geometry", "wall_spacing",
               f"width / wall_spacing = {n:.6g} must be an integer (periodic walls)")
        if math.isnan(self.wall_mass):
            object.__setattr__(self, "wall_mass", float(self.n_wall))
        check(self.wall_mass > 0, "geometry", "wall_mass", f"must be > 0 (m), got {self.wall_mass}")

    @property
    def n_wall(self) -> int:
        """Number of particles in each wall row."""
        return int(round(self.width / self.wall_spacing))

    @property
    def n_large(self) -> int:
        """Number of large system particles: ``round(large_fraction * n_particles)``."""
        return int(round(self.large_fraction * self.n_particles))


@dataclass(frozen=True)
class Material:
    """Contact law: non-attractive linear spring-dashpot + Cundall-Strack friction.

    ``k_n`` defaults to the stiffness for which a small-small collision lasts exactly
    1 tau_c with restitution ``e_n`` (:func:`grandata.sim.contact.collision_stiffness`;
    5.2030 for ``e_n = 0.5``; the paper's undamped formula is ``pi^2/2 = 4.9348``). In a
    TOML file, ``k_n = "collision"`` asks for that explicitly, a number sets it.
    """

    k_n: float = field(default=math.nan, **_meta(
        "normal spring constant (m/tau_c^2); default: unit collision time"))
    e_n: float = field(default=0.5, **_meta("restitution of a binary collision (exact, all pairs)"))
    k_t: float = field(default=math.nan, **_meta("tangential spring constant (default 6/7 k_n)"))
    gamma_t_ratio: float = field(default=0.5, **_meta(
        "tangential damping as a multiple of the normal damping coefficient (LAMMPS' "
        "x_gamma_t; 1/2 is the gran/hooke/history default)"))
    mu: float = field(default=0.7, **_meta("friction coefficient, particle-particle"))
    mu_wall: float = field(default=2.0, **_meta("friction coefficient, particle-wall"))

    def __post_init__(self) -> None:
        check(0.0 < self.e_n <= 1.0, "material", "e_n", f"must be in (0, 1], got {self.e_n}")
        if self.e_n < 1.0:
            check(self.e_n > contact.collision(1 - 1e-9).restitution, "material", "e_n",
                   f"{self.e_n} is below exp(-2), the restitution of a critically damped "
                   f"non-attractive spring-dashpot")
        if math.isnan(self.k_n):
            object.__setattr__(self, "k_n", contact.collision_stiffness(self.e_n))
        if math.isnan(self.k_t):
            object.__setattr__(self, "k_t", 6.0 / 7.0 * self.k_n)
        check(math.isfinite(self.k_n) and self.k_n > 0, "material", "k_n", f"must be > 0, got {self.k_n}")
        check(math.isfinite(self.k_t) and self.k_t >= 0, "material", "k_t", f"must be >= 0, got {self.k_t}")
        check(self.gamma_t_ratio >= 0, "material", "gamma_t_ratio", f"must be >= 0, got {self.gamma_t_ratio}")
        check(self.mu >= 0, "material", "mu", f"must be >= 0, got {self.mu}")
        check(self.mu_wall >= 0, "material", "mu_wall", f"must be >= 0, got {self.mu_wall}")
        check_finite(self, "material")

    @property
    def zeta(self) -> float:
        """Normal damping ratio giving restitution ``e_n`` with the non-attractive force."""
        return contact.damping_ratio(self.e_n)

    @property
    def lammps_e(self) -> float:
        """Coefficient given to LAMMPS' ``damping coeff_restitution`` (0.4363 for 0.5)."""
        return contact.lammps_restitution(self.zeta)

    @property
    def collision_time(self) -> float:
        """Duration of a small-small binary collision (tau_c; 1 for the default k_n)."""
        return contact.collision(self.zeta).duration * math.sqrt(0.5 / self.k_n)


@dataclass(frozen=True)
class Loading:
    """Pressure on the top wall and the spring pulling it.

    ``pressure_unit`` settles the paper's open question (docs/design.md, "Events"; benchmarks/results/sim.md measures both readings): ``"m d/tau_c^2"``
    reads ``p`` as a force per length in the simulation units (total force on the top wall
    ``p L``); ``"k_n"`` reads it in units of the contact stiffness (force per length
    ``p k_n``, so that ``p`` is of the order of the overlap, as the paper remarks).
    """

    pressure: float = field(default=0.02, **_meta("pressure on the top wall (see pressure_unit)"))
    pressure_unit: str = field(default="m d/tau_c^2", **_meta(
        'unit of pressure: "m d/tau_c^2" (force per length) or "k_n"'))
    k_spring: float = field(default=math.nan, **_meta(
        "spring constant pulling the top wall (m/tau_c^2; default k_n/400)"))
    v_spring: float = field(default=1.5e-3, **_meta("speed of the spring anchor in +x (d/tau_c)"))
    preload: float = field(default=0.0, **_meta(
        "spring force when the spring starts, as a fraction of the normal load p L (the "
        "anchor starts ahead of the wall by preload p L / k_spring): skips the first, "
        "slow loading of the spring"))

    def __post_init__(self) -> None:
        check(self.pressure_unit in PRESSURE_UNITS, "loading", "pressure_unit",
               f"must be one of {PRESSURE_UNITS}, got {self.pressure_unit!r}")
        check_finite(self, "loading", nan_ok=("k_spring",))  # nan: k_n / 400 (Scene)
        check(self.pressure > 0, "loading", "pressure", f"must be > 0, got {self.pressure}")
        check(not self.k_spring < 0, "loading", "k_spring", f"must be >= 0, got {self.k_spring}")
        check(self.v_spring >= 0, "loading", "v_spring", f"must be >= 0, got {self.v_spring}")
        check(self.preload >= 0, "loading", "preload", f"must be >= 0, got {self.preload}")


@dataclass(frozen=True)
class Protocol:
    """Time step, preparation (compress, relax, transient) and what to record.

    Preparation: the top wall starts above a loose lattice of the particles and is pushed
    down by the pressure. While it compresses the layer, a viscous drag ``-compress_drag v``
    acts on every moving particle, until the ratio of kinetic to elastic (normal-spring)
    energy falls below ``relax_ratio``; then the drag is removed and the layer relaxes
    freely until the ratio is below ``relax_ratio`` again (each phase ``max_relax_time``
    at most, else an error). Then the spring starts (time 0), the first ``transient``
    tau_c of shearing are simulated and dropped, and ``frames`` frames are recorded, one
    every ``output_every`` steps.
    """

    dt: float = field(default=0.02, **_meta("time step (tau_c)"))
    output_every: int = field(default=10, **_meta("steps between output frames"))
    frames: int = field(default=1000, **_meta("number of output frames to record"))
    seed: int = field(default=1, **_meta("seed of the initial placement (numpy PCG64)"))
    compress_drag: float = field(default=0.05, **_meta(
        "viscous drag during compression (m/tau_c, force = -compress_drag v)"))
    relax_ratio: float = field(default=1e-4, **_meta(
        "relaxed when kinetic / elastic energy < relax_ratio"))
    max_relax_time: float = field(default=20000.0, **_meta(
        "give up if a preparation phase has not relaxed after this long (tau_c)"))
    transient: float = field(default=0.0, **_meta(
        "shearing time dropped after the spring starts (tau_c)"))

    def __post_init__(self) -> None:
        check_finite(self, "protocol")
        check(self.dt > 0, "protocol", "dt", f"must be > 0, got {self.dt}")
        check(self.output_every >= 1, "protocol", "output_every", f"must be >= 1, got {self.output_every}")
        check(self.frames >= 1, "protocol", "frames", f"must be >= 1, got {self.frames}")
        check(self.seed >= 0, "protocol", "seed", f"must be >= 0, got {self.seed}")
        check(self.compress_drag >= 0, "protocol", "compress_drag", f"must be >= 0, got {self.compress_drag}")
        check(self.relax_ratio > 0, "protocol", "relax_ratio", f"must be > 0, got {self.relax_ratio}")
        check(self.max_relax_time >= 0, "protocol", "max_relax_time", f"must be >= 0, got {self.max_relax_time}")
        check(self.transient >= 0, "protocol", "transient", f"must be >= 0, got {self.transient}")


_SIM_TABLES: dict[str, type] = {"geometry": Geometry, "material": Material, "loading": Loading,
                                "protocol": Protocol, "store": Store}


@dataclass(frozen=True)
class Scene:
    """A validated scene: simulation parameters plus the pipeline's tables as written.

    Attributes
    ----------
    name, description
        From the ``[scene]`` table.
    geometry, material, loading, protocol, store
        The simulation tables, validated, defaults filled in (``k_n``, ``k_t`` and
        ``k_spring`` resolved to numbers).
    measures, models, events, report
        The optional pipeline tables exactly as written in the file (dicts; ``models`` maps
        a measure name to its table), or None / ``{}`` when absent: the record of what the
        file said (a run stores it in its ``scene`` attribute). grandata.sim does not
        interpret them; :func:`grandata.config.load_config` types and checks them, and every
        verb and the pipeline read them only from there.
    path
        The file the scene was read from, if any.
    written
        The simulation tables the file wrote (all for a scene built in Python); a file
        without any cannot be simulated (:func:`grandata.sim.simulate` refuses it).
    """

    name: str = "scene"
    description: str = ""
    geometry: Geometry = field(default_factory=Geometry)
    material: Material = field(default_factory=Material)
    loading: Loading = field(default_factory=Loading)
    protocol: Protocol = field(default_factory=Protocol)
    store: Store = field(default_factory=Store)
    measures: dict[str, Any] | None = None
    models: dict[str, Any] = field(default_factory=dict)
    events: dict[str, Any] | None = None
    report: dict[str, Any] | None = None
    live: dict[str, Any] | None = None
    path: str | None = None
    written: tuple[str, ...] = field(default=("geometry", "material", "loading", "protocol", "store"),
                                     compare=False, repr=False)

    def __post_init__(self) -> None:
        if math.isnan(self.loading.k_spring):
            object.__setattr__(self, "loading",
                               dataclasses.replace(self.loading, k_spring=self.material.k_n / 400.0))
        dt_max = contact.stable_dt(self.material.k_n, self.material.k_t)
        if self.protocol.dt > dt_max:
            omega = contact.max_angular_frequency(self.material.k_n, self.material.k_t)
            raise SceneError(
                f"scene {self.name!r}: [protocol] dt = {self.protocol.dt} is above the stability "
                f"limit dt_max = {dt_max:.4g} tau_c for this contact stiffness "
                f"(omega_max dt <= {contact.STABILITY_OMEGA_DT}, omega_max = {omega:.4g}/tau_c "
                f"= max(sqrt(k_n/m_eff), sqrt(3 k_t/m_eff)) with k_n = {self.material.k_n:.4g}, "
                f"k_t = {self.material.k_t:.4g}, m_eff = m/2); lower dt or the stiffness")

    # ------------------------------------------------------------------ derived values
    @property
    def force_per_length(self) -> float:
        """Pressure as a force per length (m/tau_c^2), whatever ``pressure_unit`` says."""
        p = self.loading.pressure
        return p * self.material.k_n if self.loading.pressure_unit == "k_n" else p

    @property
    def normal_load(self) -> float:
        """Total downward force on the top wall, ``force_per_length * width``."""
        return self.force_per_length * self.geometry.width

    @property
    def n_total(self) -> int:
        """Number of particles, system and both walls."""
        return self.geometry.n_particles + 2 * self.geometry.n_wall

    @property
    def extra(self) -> dict[str, Any]:
        """The pipeline tables present in the scene: ``measures``, ``models``, ``events``,
        ``report`` (raw dicts, as written)."""
        out: dict[str, Any] = {}
        for tname in PIPELINE_TABLES:
            val = getattr(self, tname)
            if val is not None and (tname != "models" or val):
                out[tname] = val
        return out

    def fingerprint_params(self) -> dict[str, dict[str, Any]]:
        """The simulation parameters (resolved), for fingerprinting a run's inputs."""
        return self.sim_dict()

    # ------------------------------------------------------------------ conversions
    def sim_dict(self) -> dict[str, dict[str, Any]]:
        """The simulation tables as plain dicts (resolved values)."""
        out: dict[str, dict[str, Any]] = {"scene": {"name": self.name, "description": self.description}}
        for tname in _SIM_TABLES:
            out[tname] = dataclasses.asdict(getattr(self, tname))
        return out

    def to_dict(self) -> dict[str, Any]:
        """Everything, pipeline tables included (for ``Scene.from_dict`` round trips)."""
        out: dict[str, Any] = self.sim_dict()
        for tname in PIPELINE_TABLES:
            val = getattr(self, tname)
            if val:
                out[tname] = val
        return out

    def attrs(self) -> dict[str, Any]:
        """Global attributes of the raw run: every scene parameter, contract names first."""
        g, m, ld, pr = self.geometry, self.material, self.loading, self.protocol
        attrs: dict[str, Any] = {
            "k_n": m.k_n, "k_t": m.k_t, "mu": m.mu, "mu_wall": m.mu_wall, "e_n": m.e_n,
            "dt": pr.dt, "output_every": pr.output_every,
            "pressure": self.force_per_length, "v_spring": ld.v_spring,
            "k_spring": ld.k_spring, "box_width": g.width, "periodic_x": 1,
        }
        attrs.update({
            "scene_name": self.name,
            "pressure_scene_value": ld.pressure, "pressure_scene_unit": ld.pressure_unit,
            "pressure_units": "m tau_c-2 (force per length)",
            "normal_load": self.normal_load,
            "n_particles_system": g.n_particles, "n_wall_particles": g.n_wall,
            "large_fraction": g.large_fraction, "size_ratio": g.size_ratio,
            "wall_spacing": g.wall_spacing,
            "gamma_t_ratio": m.gamma_t_ratio, "damping_ratio": m.zeta,
            "lammps_coeff_restitution": m.lammps_e, "collision_time": m.collision_time,
            "contact_model": ("non-attractive linear spring-dashpot (LAMMPS pair_style granular "
                              "hooke, damping coeff_restitution, limit_damping) + Cundall-Strack "
                              "linear_history tangential spring capped at mu fn"),
            "preload": ld.preload, "seed": pr.seed, "transient": pr.transient,
            "compress_drag": pr.compress_drag, "max_relax_time": pr.max_relax_time,
            "relax_ratio": pr.relax_ratio,
            "scene": json.dumps(self.to_dict(), sort_keys=True, default=json_default),
        })
        return attrs

    def preparation_key(self, engine: str = "") -> str:
        """Hash of everything the prepared (compressed, relaxed, pre-sheared) state depends on.

        Geometry, material, loading, dt, seed and the preparation protocol; not the number
        of frames, ``output_every`` nor what is stored. ``engine`` (e.g. the LAMMPS version)
        is mixed in so that a state is never reused across engine versions.
        """
        pr = self.protocol
        payload = {k: v for k, v in self.sim_dict().items() if k in ("geometry", "material", "loading")}
        payload["protocol"] = {k: getattr(pr, k) for k in (
            "dt", "seed", "compress_drag", "relax_ratio", "max_relax_time", "transient")}
        payload["engine"] = engine
        payload["preparation_version"] = PREPARATION_VERSION
        text = json.dumps(payload, sort_keys=True, default=json_default)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def replace(self, **tables: Mapping[str, Any] | Any) -> Scene:
        """A copy with some simulation keys changed, e.g. ``scene.replace(protocol={"dt": 0.01})``.

        Values are merged into the named tables and validated again; ``name``,
        ``description`` and pipeline tables may be given directly.
        """
        data = self.to_dict()
        m, ld = self.material, self.loading
        for key, val in tables.items():
            if key in _SIM_TABLES:
                val = dict(val)
                if key == "material" and "k_n" in val:
                    # derived stiffnesses follow k_n if they were at their default ratio
                    if "k_t" not in val and math.isclose(m.k_t, 6.0 / 7.0 * m.k_n, rel_tol=1e-12):
                        data["material"].pop("k_t", None)
                    if ("k_spring" not in tables.get("loading", {})
                            and math.isclose(ld.k_spring, m.k_n / 400.0, rel_tol=1e-12)):
                        data["loading"].pop("k_spring", None)
                data.setdefault(key, {}).update(val)
            elif key in ("name", "description"):
                data["scene"][key] = val
            elif key in PIPELINE_TABLES:
                data[key] = val
            else:
                raise SceneError(f"Scene.replace: unknown table {key!r}")
        return Scene.from_dict(data, path=self.path)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], path: str | None = None) -> Scene:
        """Validate a parsed TOML document (a dict of tables) into a Scene."""
        where = f"{path}: " if path else ""
        if not isinstance(data, Mapping):
            raise SceneError(f"{where}a scene must be a table of tables, got {type(data).__name__}")
        allowed = {"scene", *_SIM_TABLES, *PIPELINE_TABLES}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise SceneError(f"{where}unknown table(s) {unknown}; allowed: {sorted(allowed)}")
        head = dict(data.get("scene", {}))
        extra = sorted(set(head) - {"name", "description"})
        if extra:
            raise SceneError(f"{where}[scene]: unknown key(s) {extra}; allowed: ['description', 'name']")
        kw: dict[str, Any] = {"name": str(head.get("name", Path(path).stem if path else "scene")),
                              "description": str(head.get("description", "")), "path": path,
                              "written": tuple(t for t in _SIM_TABLES if t in data)}
        try:
            for tname, klass in _SIM_TABLES.items():
                table = data.get(tname, {})
                if not isinstance(table, Mapping):
                    raise SceneError(f"[{tname}] must be a table, got {type(table).__name__}")
                kw[tname] = build_table(klass, tname, table)
        except SceneError as exc:
            raise SceneError(f"{where}{exc}") from None
        for tname in PIPELINE_TABLES:
            if tname in data:
                val = data[tname]
                if not isinstance(val, Mapping):
                    raise SceneError(f"{where}[{tname}] must be a table, got {type(val).__name__}")
                kw[tname] = plain(val)
        if "models" in kw:
            for mname, spec in kw["models"].items():
                if not isinstance(spec, Mapping):
                    raise SceneError(f"{where}[models.{mname}] must be a table, got "
                                     f"{type(spec).__name__}")
        try:
            return cls(**kw)
        except SceneError as exc:
            raise SceneError(f"{where}{exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> Scene:
        """Read and validate a TOML scene file."""
        return load_scene(path)


def load_scene(source: str | os.PathLike | Mapping[str, Any]) -> Scene:
    """Read a scene from a TOML file (path), a TOML string, or an already parsed dict.

    Parameters
    ----------
    source
        Path of a ``.toml`` file; a string holding TOML (it must contain a newline or a
        ``[``, to be told apart from a path); or a dict of tables. The names of the scenes
        shipped with grandata (``"paper"``, ``"demo"``) are accepted too.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        On a TOML syntax error or an invalid scene (naming the table, key and fault).
    FileNotFoundError
        If a path does not exist.
    """
    data, path = read_document(source)
    return Scene.from_dict(data, path=path)
