"""``run_dataset``: add the models' outputs to a measures dataset (NME.nc = measures + models).

:func:`run_dataset` returns what :func:`model_file` writes: the schema-2.0 tree, the
measures at the root and one group ``<path>/<measure>`` per model output
(``nme["uc/v_x"]["nme"]``), its variables named by quantity. For each measure ``M`` with a
spec, the discount path (``"dlm"``) gives ``nme``, ``f``, ``q``, ``s``, ``reinit`` and
``reinit_cause`` in group ``dlm/M``; the statsmodels path (``"uc"``) ``nme``, ``f`` and
``q`` in ``uc/M``. Every variable carries ``units``, ``long_name`` and a ``method``; the
model spec (trend, harmonics, omega, delta, prior, path, ...) is the group's attributes.
The fits are assembled as one flat dataset first (:func:`run_flat`, the names of schema
1.x) and laid out by :func:`grandata.naming.to_tree`, the one mapping between the two, so
the tree in memory, NME.nc and a 1.x file read back cannot disagree.

Stick windows (for the UC fit) come from ``stick`` if given (a
:class:`grandata.regime.StickWindows` or a boolean mask), else from the windows stored in
the dataset, else from the offline rule with the paper's parameters on ``v_x``
(:func:`grandata.regime.offline_slips`: stick = not inside a slip), else the UC path falls
back to its documented default (first samples) with a warning. The windows used are
stored in the output (``stick_start``, ``stick_end``), so that the events and the report use
the same ones. The filters are sequential, so the measures needed are loaded into memory
(one float64 per sample each).
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import xarray as xr

from grandata.regime import StickWindows
from grandata.regime.offline import DEFAULT_V_L, DEFAULT_V_S, DEFAULT_WINDOW

from grandata import naming

from .dlm import as_spec, check_samples, resolve
from .paths import get_path, model_paths
from .spec import ModelSpec, ResolvedSpec, preset
from .uc import DEFAULT_MAX_FIT_SAMPLES

#: stick samples of the statsmodels fit in :func:`run_dataset` and ``grandata models``
DEFAULT_UC_FIT_SAMPLES = DEFAULT_MAX_FIT_SAMPLES

__all__ = ["run_dataset", "run_flat", "model_file", "fit_path", "stick_mask_from_windows", "stick_from_offline_slips",
           "default_specs", "run_stick_windows", "DEFAULT_UC_FIT_SAMPLES"]


def stick_mask_from_windows(n: int, starts: Any, ends: Any, *, inside: bool = False) -> np.ndarray:
    """Boolean mask of length n from inclusive windows ``[start, end]``.

    ``inside=False`` (default) treats the windows as *slips* and returns True outside
    them (the stick samples); ``inside=True`` returns True inside them.
    """
    s = np.asarray(starts, dtype=np.int64).ravel()
    e = np.asarray(ends, dtype=np.int64).ravel()
    if s.shape != e.shape:
        raise ValueError(f"starts and ends differ in length: {s.size} vs {e.size}")
    if np.any(e < s) or (s.size and (s.min() < 0 or e.max() >= n)):
        raise ValueError(f"windows must satisfy 0 <= start <= end < {n}")
    d = np.zeros(n + 1, dtype=np.int64)
    np.add.at(d, s, 1)
    np.add.at(d, e + 1, -1)
    inwin = np.cumsum(d[:-1]) > 0
    return inwin if inside else ~inwin


def stick_from_offline_slips(ds: xr.Dataset, **kwargs: Any) -> np.ndarray | None:
    """Stick mask = not inside an offline slip of ``ds.v_x`` (None, with a warning, if unavailable).

    ``kwargs`` are the offline rule's ``v_l``, ``v_s``, ``window``. The mask of windows
    already stored in ``ds`` (:class:`grandata.regime.StickWindows`) is preferred by
    :func:`run_dataset`; this function always applies the rule.
    """
    sw = _stick_from_v_x(ds, kwargs)
    return None if sw is None else sw.mask


def _stick_from_v_x(ds: xr.Dataset, rule: Mapping[str, Any]) -> StickWindows | None:
    if "v_x" not in ds:
        warnings.warn("run_dataset: no v_x in the dataset, so no offline slips for the UC fit; "
                      "the UC path uses its default fit window (see grandata.models.uc)", stacklevel=3)
        return None
    try:
        return StickWindows.from_v_x(ds["v_x"], **rule)
    except ValueError as exc:  # e.g. NaN in v_x: the offline rule needs a complete series
        warnings.warn(f"run_dataset: offline slips of v_x failed ({exc}); the UC path uses its default fit window",
                      stacklevel=3)
        return None


def run_stick_windows(ds: xr.Dataset, stick: Any = None,
                      rule: Mapping[str, Any] | None = None) -> StickWindows | None:
    """The stick windows of a run, from one source in one order (:func:`run_dataset` and
    :func:`model_file` both take them here): ``stick`` if given (StickWindows or a boolean
    mask), else the windows stored in ``ds`` (a file the models stage wrote) if ``rule`` is
    None or the one that found them, else the offline rule (``rule``: ``v_l``, ``v_s``,
    ``window``; default the paper's) on ``ds.v_x``, else None with a warning (the paths that
    need them then use their default)."""
    if isinstance(stick, StickWindows):
        return stick
    if stick is not None:
        m = np.asarray(stick.values if isinstance(stick, xr.DataArray) else stick)
        if m.dtype != bool:
            raise TypeError(f"stick must be a boolean mask, got dtype {m.dtype}")
        return StickWindows.from_mask(stick)
    stored = StickWindows.from_dataset(ds)
    if stored is not None and (rule is None or stored.window < 0 or stored.same_rule(
            **{"v_l": DEFAULT_V_L, "v_s": DEFAULT_V_S, "window": DEFAULT_WINDOW, **rule})):
        return stored
    return _stick_from_v_x(ds, dict(rule or {}))


def _needs_stick(per: Mapping[str, Iterable[str]], specs: Mapping[str, Any]) -> bool:
    """Whether a path to run needs the stick windows, or a spec asks for a stick-line omega."""
    return (any("stick" in get_path(p).needs for ps in per.values() for p in ps)
            or any(_wants_stick(v) for v in specs.values()))


def _wants_stick(spec: Any) -> bool:
    """Whether a spec (or its mapping) asks for ``omega="stick-line"``."""
    om = spec.get("omega") if isinstance(spec, Mapping) else getattr(spec, "omega", None)
    return isinstance(om, str) and om == "stick-line"


def stick_line_ready(da: xr.DataArray, spec: Any, stick: StickWindows | None) -> Any:
    """``spec`` resolved on ``da`` with the run's stick windows if it asks for
    ``omega="stick-line"`` (both paths then use that omega), else ``spec`` unchanged."""
    s = as_spec(spec)
    if isinstance(s, ResolvedSpec) or not _wants_stick(s):
        return s
    return resolve(np.asarray(da.values, dtype=float), s,
                   stick=None if stick is None else stick.windows)


def default_specs(ds: xr.Dataset) -> dict[str, ModelSpec]:
    """The paper's models for the measures present: v_x, f_plr, w2b0 (presets)."""
    return {m: preset(m) for m in naming.PAPER_MEASURES if m in ds}


def run_dataset(measures: xr.Dataset, specs: Mapping[str, Any] | None = None,
                paths: Iterable[str] | Mapping[str, Iterable[str]] = naming.PATHS, stick: Any = None, *,
                uc_max_fit_samples: int = DEFAULT_UC_FIT_SAMPLES) -> xr.DataTree:
    """Run the models on the measures of a dataset: the NME tree (schema 2.0), as NME.nc.

    The arguments are those of :func:`run_flat`; the result is its dataset laid out by
    :func:`grandata.naming.to_tree`: the measures (and the stick windows used) at the root,
    one group ``<path>/<measure>`` per model output, selected by label
    (``tree["uc/w2b0"]["nme"]``, :func:`grandata.naming.node`).
    """
    return naming.to_tree(run_flat(measures, specs, paths, stick,
                                   uc_max_fit_samples=uc_max_fit_samples))


def run_flat(measures: xr.Dataset, specs: Mapping[str, Any] | None = None,
             paths: Iterable[str] | Mapping[str, Iterable[str]] = naming.PATHS, stick: Any = None, *,
             uc_max_fit_samples: int = DEFAULT_UC_FIT_SAMPLES) -> xr.Dataset:
    """Run the models on the measures of a dataset and return it with the outputs added, in
    the flat names of schema 1.x (``nme_v_x``, ``f_uc_w2b0``; what :func:`run_dataset` lays
    out as groups).

    Parameters
    ----------
    measures : xarray.Dataset
        A measures dataset (dim ``time``).
    specs : mapping, optional
        ``{measure: spec}`` with spec a ModelSpec, a preset name or a mapping of ModelSpec
        keys (a scene's ``[models.<measure>]`` table; its ``paths`` key, if any,
        overrides ``paths`` for that measure). Default: the paper's models for the
        measures present (:func:`default_specs`).
    paths : iterable of {"dlm", "uc"}, or mapping measure -> iterable
        Which paths to run (for every measure, or per measure; a measure missing from
        the mapping gets both).
    stick : StickWindows or boolean array_like, optional
        Stick windows for the UC fit (default: those stored in ``measures``, else the
        offline slips of v_x; see the module docstring). Stored in the output.
    uc_max_fit_samples : int
        Stick samples used by the UC fit.

    Returns
    -------
    xarray.Dataset
        A copy of ``measures`` with the model variables added under their 1.x names
        (input untouched).
    """
    if not isinstance(measures, xr.Dataset):
        raise TypeError(f"measures must be an xarray.Dataset, got {type(measures).__name__}")
    specs = default_specs(measures) if specs is None else dict(specs)
    if not specs:
        raise ValueError("run_dataset: no measure to model (specs is empty and none of v_x, f_plr, w2b0 is present)")
    per = _paths_per_measure(specs, paths)
    known = model_paths()
    out = measures.copy()
    mask = None
    sw = None
    if stick is not None or _needs_stick(per, specs):
        sw = run_stick_windows(measures, stick)
        if sw is not None:
            mask = sw.mask
            out = sw.add_to(out)
    history = []
    for name, raw in specs.items():
        da = _checked_measure(measures, name, measures.encoding.get("source"))
        mpaths = per[name]
        spec = as_spec({k: v for k, v in raw.items() if k != "paths"} if isinstance(raw, Mapping) else raw)
        spec = stick_line_ready(da, spec, sw)
        for path in (p for p in known if p in mpaths):
            variables, done = fit_path(da, spec, path, mask, name=name,
                                       uc_max_fit_samples=uc_max_fit_samples)
            for var, value in variables.items():
                out[var] = value
            history.append(done)
    _add_history(out, history)
    return out


def _as_tuple(v: Any) -> tuple[str, ...]:
    return (v,) if isinstance(v, str) else tuple(v)


def _paths_per_measure(specs: Mapping[str, Any], paths: Iterable[str] | Mapping[str, Iterable[str]]
                       ) -> dict[str, tuple[str, ...]]:
    """The paths of each measure of :func:`run_dataset`: a spec's own ``paths``, else the
    mapping's entry, else ``paths`` (the package's two by default), each a registered path."""
    if isinstance(paths, Mapping):
        per = {k: _as_tuple(v) for k, v in paths.items()}
        unknown = sorted(set(per) - set(specs))
        if unknown:
            raise ValueError(f"run_dataset: paths given for measure(s) {unknown} without a spec")
    else:
        per = {k: _as_tuple(paths) for k in specs}
    for k, v in specs.items():
        if isinstance(v, Mapping) and "paths" in v:
            per[k] = _as_tuple(v["paths"])
        per.setdefault(k, naming.PATHS)
    known = model_paths()
    for k, ps in per.items():
        if not ps:
            raise ValueError(f"run_dataset: paths for {k!r} must be a non-empty list of {list(known)}, got {ps!r}")
        for p in ps:
            if p not in known:
                raise ValueError(f"run_dataset: unknown path {p!r} for {k!r}; known: {known}")
    return per


def _checked_measure(ds: xr.Dataset, name: str, src: Any) -> xr.DataArray:
    """Measure ``name`` of ``ds``, in memory, once it is there, 1-D and has at least two
    finite samples (:func:`~grandata.models.dlm.check_samples`); errors name ``src``."""
    if name not in ds:
        raise ValueError(f"run_dataset: measure {name!r} is not in the dataset (variables: {list(ds.data_vars)})")
    da = ds[name]
    if da.ndim != 1:
        raise ValueError(f"run_dataset: {name} must be one-dimensional (time), got dims {da.dims}")
    check_samples(np.asarray(da.values, dtype=float), f"{src}: {name}" if src else name)
    return da.load() if hasattr(da, "load") else da


def _add_history(ds: xr.Dataset, entries: list[str]) -> None:
    line = "grandata.models.run_dataset: " + "; ".join(entries)
    prev = ds.attrs.get("history", "")
    ds.attrs["history"] = f"{prev}\n{line}" if prev else line


def fit_path(da: xr.DataArray, spec: Any, path: str, mask: np.ndarray | None, *, name: str,
             uc_max_fit_samples: int = DEFAULT_UC_FIT_SAMPLES
             ) -> tuple[dict[str, tuple[Any, ...]], str]:
    """One measure on one model path: its output variables and a line of history.

    The one fit of :func:`run_dataset` and of each task of :func:`model_file` (so a fit
    gives the same numbers wherever it runs).

    Parameters
    ----------
    da
        The measure (1-D, in memory).
    spec
        Its model (a :class:`ModelSpec`, a preset name, or a resolved spec).
    path
        ``"dlm"`` (discount filter / EKF) or ``"uc"`` (statsmodels).
    mask
        Stick mask of the UC fit (None: its default window).
    name
        The measure's name (variable names).
    uc_max_fit_samples
        Stick samples of the UC fit.

    Returns
    -------
    variables, history
        ``{variable: (dims, values, attrs)}`` and ``"v_x: dlm (level, h=2, ...)"``.
    """
    mp = get_path(path)
    spec = as_spec(spec)
    if mp.own_omega and isinstance(spec, ResolvedSpec) and not _wants_stick(spec.spec):
        spec = spec.spec  # the path resolves omega on its own input (a stick-line omega excepted)
    options = {k: v for k, v in {"max_fit_samples": uc_max_fit_samples}.items() if k in mp.options}
    res = mp.fit(da, spec, stick=mask if "stick" in mp.needs else None, name=name, **options)
    variables = {var: (da.dims, values.values, values.attrs)
                 for var, values in res.variables().items()}
    return variables, mp.history(name, res.attrs, path)


def _fit_task(job: tuple[Any, ...]) -> tuple[dict[str, tuple[Any, ...]], str]:
    """A task of :func:`model_file` (module level: it is pickled to process workers)."""
    da, spec, path, mask, name, uc_max, src = job
    try:
        return fit_path(da, spec, path, mask, name=name, uc_max_fit_samples=uc_max)
    except ValueError as exc:  # say which file, measure and path could not be modelled
        if src in str(exc):
            raise
        raise ValueError(f"{src}: {name} ({path} path): {exc}") from exc


def model_file(src: Any, dst: Any, *, models: Mapping[str, Any] | None = None,
               only: Iterable[str] | None = None, paths: Iterable[str] | None = None,
               rule: Mapping[str, Any] | None = None,
               uc_max_fit_samples: int = DEFAULT_UC_FIT_SAMPLES, overwrite: bool = False,
               progress: bool = False, tag: Any = None, scheduler: Any = None,
               workers: int | None = None) -> tuple[xr.Dataset, list[str]]:
    """The models stage on files: MEASURES.nc -> NME.nc (what ``grandata models`` runs).

    Parameters
    ----------
    src, dst
        Measures file in (validated in full before anything is computed:
        :func:`grandata.io.load_dataset` with ``stage="measures"``), NME file out (never
        the input; atomic write).
    models
        ``{measure: ModelTable or spec}`` (a scene's ``[models.*]``, typed by
        :func:`grandata.config.load_config`); default the paper's presets for the measures
        present.
    only
        Measures to model; one without a model in ``models`` takes its preset.
    paths
        Paths for every measure (default: each table's own, else both).
    rule
        The offline rule (``v_l``, ``v_s``, ``window``) of the stick windows, e.g. the
        scene's ``EventParams.offline_rule``; default the paper's.
    progress
        A bar over the models (one measure on one path each: statsmodels' MLE fits take
        seconds each).
    tag
        Applied to the dataset just before writing.
    scheduler, workers
        Where the fits run, one task per measure and path
        (:func:`grandata.scheduler.use_scheduler`): ``"synchronous"`` (default: one after
        the other in this process, as before), ``"threads"``, ``"processes"``,
        ``"local"``, an address ``"tcp://HOST:PORT"`` or a
        :class:`dask.distributed.Client`. The results are the same on every scheduler
        (each fit is one call of :func:`fit_path`) and are assembled in the order of the
        models.

    Returns
    -------
    (xarray.DataTree, list of str)
        The NME tree as written (schema 2.0: the measures and stick windows at the root,
        one group ``<path>/<measure>`` per model output, as :func:`run_dataset` returns it)
        and the names of what was added
        (``stick_start``, ``dlm/v_x/nme`` ...).
    """
    from grandata.io import write_dataset
    from grandata.io.atomic import output_lock
    from grandata.progress import tqdm
    from grandata.scheduler import use_scheduler

    src, dst, ds = _open_measures(src, dst, overwrite)
    specs, per = _file_specs(ds, src, models, only, paths)
    stick = run_stick_windows(ds, rule=rule) if _needs_stick(per, specs) else None
    tasks = _fit_tasks(ds, src, specs, per, stick, uc_max_fit_samples)
    out = ds.copy()
    if stick is not None:
        out = stick.add_to(out)
    # a second models run into dst is refused (the lock) before anything is computed
    with output_lock(dst):
        with tqdm(total=len(tasks), desc="models", unit="model", disable=not progress) as bar, \
                use_scheduler(scheduler, workers, default="synchronous") as sch:
            results = sch.map(_fit_task, tasks, on_done=lambda i, r: bar.update(1))
        for variables, line in results:  # in the order of the jobs, wherever they ran
            for var, value in variables.items():
                out[var] = value
            _add_history(out, [line])  # one line per model, as run_dataset writes it
        # written here, not on the cluster (a dask-distributed client would take the write)
        tree = naming.to_tree(tag(out) if tag is not None else out)  # schema 2.0: groups
        write_dataset(tree, dst, overwrite=overwrite)
    added = [str(v) for v in naming.root(tree).data_vars if v not in ds.data_vars]
    added += [f"{naming.group(*k)}/{v}" for k in naming.outputs(tree)
              for v in naming.node(tree, k).ds.data_vars]
    return tree, added


def _open_measures(src: Any, dst: Any, overwrite: bool) -> tuple[Any, Any, xr.Dataset]:
    """``src`` and ``dst`` as paths, checked (the output is never the input), and the measures
    of ``src`` validated in full (a measures file or later)."""
    from pathlib import Path

    from grandata.io import load_dataset
    from grandata.io.atomic import same_file

    src, dst = Path(src), Path(dst)
    if not src.exists():
        raise FileNotFoundError(f"{src}: no such file")
    if same_file(dst, src):  # the same file after resolving links, or a hard link
        raise ValueError(f"{dst}: the output must not be the input")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst}: exists (use --force to replace it)")
    return src, dst, load_dataset(src, stage="measures")


def _file_specs(ds: xr.Dataset, src: Any, models: Mapping[str, Any] | None, only: Iterable[str] | None,
                paths: Iterable[str] | None) -> tuple[dict[str, Any], dict[str, tuple[str, ...]]]:
    """The specs of :func:`model_file` (the scene's tables, ``only``'s presets, else the
    paper's for the measures present) and the paths of each (each one registered)."""
    from .spec import PRESETS

    tables = dict(models or {})
    specs = {m: getattr(t, "spec", t) for m, t in tables.items()} or dict(default_specs(ds))
    per = {m: tuple(t.paths) for m, t in tables.items() if hasattr(t, "paths")}
    if only is not None:
        names = list(only)
        for n in names:
            if n not in specs:
                if n not in PRESETS:
                    raise ValueError(f"--only: no model for {n!r} (scene tables: {sorted(specs)}; presets: "
                                     f"{sorted(PRESETS)})")
                specs[n] = preset(n)
        specs = {n: specs[n] for n in names}
    if not specs:
        raise ValueError(f"{src}: none of {', '.join(naming.PAPER_MEASURES)} is present and no model was asked for")
    if paths is not None:
        per = {m: tuple(paths) for m in specs}
    per = {m: per.get(m, naming.PATHS) for m in specs}
    for p in {p for ps in per.values() for p in ps}:
        get_path(p)  # an unknown path is refused before anything is computed
    return specs, per


def _fit_tasks(ds: xr.Dataset, src: Any, specs: Mapping[str, Any], per: Mapping[str, tuple[str, ...]],
               stick: StickWindows | None, uc_max_fit_samples: int) -> list[tuple[Any, ...]]:
    """One task of :func:`_fit_task` per measure and path, in the order of the models."""
    jobs = [(m, p) for m in specs for p in model_paths() if p in per[m]]
    series = {m: _checked_measure(ds, m, src) for m in dict.fromkeys(m for m, _ in jobs)}
    mask = stick.mask if stick is not None else None
    # omega = "stick-line" resolved once per measure, with the run's stick windows
    ready = {m: stick_line_ready(series[m], specs[m], stick) for m in series}
    return [(series[m], ready[m], p, mask if "stick" in get_path(p).needs else None, m,
             uc_max_fit_samples, str(src)) for m, p in jobs]
