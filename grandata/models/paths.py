"""The model paths as objects: one registry of :class:`ModelPath`, each fit -> :class:`ModelResults`.

A path is what gives the NME of a measure: ``"dlm"`` (the discount-factor DLM / EKF of
the paper, :func:`grandata.models.run`) and ``"uc"`` (statsmodels' UnobservedComponents,
:func:`grandata.models.run_uc`) are registered here; :func:`register_path` adds another
(a notebook's, a test's) and every stage then runs it by name: the models stage
(``paths = ["dlm", "mine"]`` in a ``[models.<measure>]`` table, :func:`run_dataset`,
:func:`model_file`), the events analysis and the report, with the names of
:mod:`grandata.naming` (``nme_mine_v_x``, ...). A path says what it outputs, what it needs
from the run (``"stick"``: the stick windows of the offline slips) and how to fit:

``fit(y, spec, *, stick=None, name=None, **options) -> ModelResults``

with ``y`` the measure (a DataArray or an array), ``spec`` its :class:`ModelSpec`,
``stick`` a boolean stick mask (given only to a path that needs it), ``name`` the measure's
name and ``options`` those of :attr:`ModelPath.options` (the stage passes
``max_fit_samples``). Build the result with :meth:`ModelPath.results`.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from grandata import naming

from .dlm import Continuation, reinit_summary, run_continuable
from .results import UC_ATTRS, ModelResults, stick_mask
from .spec import ModelSpec, ResolvedSpec
from .uc import run_uc_fitted

__all__ = ["ModelPath", "register_path", "unregister_path", "get_path", "model_paths", "paper_path", "measure_name", "filter",
           "DLM", "UC"]


def _plain_history(name: str, attrs: Mapping[str, Any], path: str) -> str:
    return f"{name}: {path}"


@dataclass(frozen=True)
class ModelPath:
    """One model path.

    Attributes
    ----------
    name
        Short lower-case name (``"dlm"``, ``"uc"``): the prefix of its keys (``uc_v_x``).
    label
        What it is, for reports (``"discount filter / EKF"``).
    outputs
        The quantities it adds to NME.nc (``"nme"``, ``"f"``, ``"q"``, ...), each a variable
        of its results' dataset.
    fit
        ``fit(y, spec, *, stick=None, name=None, **options) -> ModelResults``.
    needs
        What it needs from the run besides the measure: ``"stick"`` (the stick mask).
    options
        The stage options its fit takes (``"max_fit_samples"`` for the UC fit).
    fit_attrs
        Attributes of its results' dataset copied onto every output variable.
    own_omega
        The path resolves omega itself on its own input (the UC path on log y), except a
        ``"stick-line"`` omega, which the stage resolves once for all paths.
    paper_thresholds
        The paper's T_e^c (``Te_c = "paper"``) and figures belong to this path (the discount
        filter; one path has it).
    long_label, about, scale_note
        For the report: a longer name (``"UnobservedComponents"``), what it is in a phrase,
        and a sentence on its NME's scale (``"statsmodels' standardized errors have unit
        variance"``).
    history
        ``history(measure, attrs, path) -> str``: its line of the file's history.
    """

    name: str
    label: str
    outputs: tuple[str, ...]
    fit: Callable[..., ModelResults]
    needs: frozenset[str] = frozenset()
    options: tuple[str, ...] = ()
    fit_attrs: tuple[str, ...] = ()
    own_omega: bool = False
    paper_thresholds: bool = False
    history: Callable[[str, Mapping[str, Any], str], str] = _plain_history
    long_label: str = ""
    about: str = ""
    scale_note: str = ""

    def results(self, measure: str, dataset: xr.Dataset,
                continuation: Callable[[ModelResults, Any], ModelResults] | None = None) -> ModelResults:
        """This path's :class:`ModelResults` of ``dataset`` (variables ``nme``, ``f``, ``q``, ...)."""
        missing = [q for q in self.outputs if q not in dataset]
        if missing:
            raise ValueError(f"model path {self.name!r}: its fit gave no variable(s) {missing}")
        return ModelResults(self.name, measure, dataset, outputs=self.outputs, fit_attrs=self.fit_attrs,
                            label=self.label, continuation=continuation)


_REGISTRY: dict[str, ModelPath] = {}


def register_path(path: ModelPath, *, replace: bool = False) -> ModelPath:
    """Add a path to the registry (every stage then knows it by name); returns it."""
    if not isinstance(path, ModelPath):
        raise TypeError(f"register_path: expected a ModelPath, got {type(path).__name__}")
    if path.name in _REGISTRY and not replace:
        raise ValueError(f"register_path: a model path {path.name!r} exists (replace=True to replace it)")
    if not path.outputs or "nme" not in path.outputs:
        raise ValueError(f"register_path: path {path.name!r} must output 'nme' (got {path.outputs})")
    if path.paper_thresholds and any(p.paper_thresholds for p in _REGISTRY.values() if p.name != path.name):
        raise ValueError(f"register_path: {path.name!r}: the paper's thresholds belong to one path "
                         f"({paper_path()!r})")
    naming.add_path(path.name)
    _REGISTRY[path.name] = path
    return path


def unregister_path(name: str) -> None:
    """Remove a path registered by :func:`register_path` (the package's two stay)."""
    if name in (DLM.name, UC.name):
        raise ValueError(f"unregister_path: {name!r} is one of the package's paths")
    get_path(name)
    del _REGISTRY[name]
    naming.drop_path(name)


def get_path(name: str) -> ModelPath:
    """The registered path of that name (ValueError naming the known ones otherwise)."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown model path {name!r}; known: {list(_REGISTRY)}") from None


def model_paths() -> tuple[str, ...]:
    """The registered paths' names, in the order every stage runs and reports them."""
    return tuple(_REGISTRY)


def paper_path() -> str:
    """The path of the paper's thresholds and figures (``"dlm"``)."""
    return next(p.name for p in _REGISTRY.values() if p.paper_thresholds)


def measure_name(y: Any, name: str | None) -> str:
    """The name of a measure: ``name``, else the DataArray's, else ``"y"``."""
    return name or (str(y.name) if isinstance(y, xr.DataArray) and y.name is not None else "y")


def _concat(old: xr.Dataset, new: xr.Dataset, dim: str) -> xr.Dataset:
    """The per-sample variables of ``old`` then ``new`` along ``dim``; the rest from ``new``."""
    along = [v for v in new.data_vars if dim in new[v].dims]
    out = xr.concat([old[along], new[along]], dim=dim, combine_attrs="override")
    for v in new.data_vars:
        if v not in along:
            out[v] = new[v]
    out.attrs = dict(new.attrs)
    return out


# ----------------------------------------------------------------------- the discount path
def _dlm_continue(cont: Continuation, name: str | None) -> Callable[[ModelResults, Any], ModelResults]:
    def more(res: ModelResults, new_y: Any) -> ModelResults:
        ds_new, after = cont.run(new_y, name=name)
        dim = res.dataset["nme"].dims[0]
        if isinstance(new_y, xr.DataArray) != (dim in res.dataset.coords):
            raise ValueError(f"ModelResults.append ({res.measure}, dlm): new_y must be "
                             f"{'a DataArray along ' + dim if dim in res.dataset.coords else 'an array'}, "
                             "as the series fitted")
        ds = _concat(res.dataset, ds_new, dim)
        ds.attrs["n_nonpositive_as_missing"] = (res.dataset.attrs["n_nonpositive_as_missing"]
                                                + ds_new.attrs["n_nonpositive_as_missing"])
        ds.attrs["reinit_summary"] = reinit_summary(ds["reinit_cause"].values)
        return DLM.results(res.measure, ds, _dlm_continue(after, name))
    return more


def _fit_dlm(y: Any, spec: Any, *, stick: Any = None, name: str | None = None,
             **options: Any) -> ModelResults:
    ds, cont = run_continuable(y, spec, name=name)
    return DLM.results(measure_name(y, name), ds, _dlm_continue(cont, name))


def _dlm_history(name: str, sa: Mapping[str, Any], path: str) -> str:
    return (f"{name}: dlm ({sa['trend']}, h={sa['harmonics']}, delta={sa['delta']:g}, "
            f"omega={sa['omega']:.5g})")


# ----------------------------------------------------------------------- the statsmodels path
def _uc_results(y: Any, ds: xr.Dataset, fit: Any, name: str | None) -> ModelResults:
    def more(res: ModelResults, new_y: Any) -> ModelResults:
        if isinstance(y, xr.DataArray):
            if not isinstance(new_y, xr.DataArray):
                raise ValueError(f"ModelResults.append ({res.measure}, uc): new_y must be a DataArray "
                                 f"along {y.dims[0]}, as the series fitted")
            both: Any = xr.concat([y, new_y], dim=y.dims[0])
        else:
            both = np.concatenate([np.asarray(y, dtype=float), np.asarray(new_y, dtype=float)])
        return _uc_results(both, run_uc_fitted(both, fit.resolved, fit=fit, name=name)[0], fit, name)
    renamed = ds.rename({"nme_uc": "nme", "f_uc": "f", "q_uc": "q"})
    return UC.results(measure_name(y, name), renamed, more)


def _fit_uc(y: Any, spec: Any, *, stick: Any = None, name: str | None = None,
            **options: Any) -> ModelResults:
    ds, fit = run_uc_fitted(y, spec, stick_mask(stick), name=name, **options)
    return _uc_results(y, ds, fit, name)


def _uc_history(name: str, sa: Mapping[str, Any], path: str) -> str:
    return f"{name}: uc ({sa['uc_level']}, n_fit={sa['uc_n_fit']})"


DLM = register_path(ModelPath(
    "dlm", "discount filter", ("nme", "f", "q", "s", "reinit", "reinit_cause"), _fit_dlm,
    paper_thresholds=True, history=_dlm_history, long_label="DLM / EKF",
    about="the paper's discount-factor dynamic linear model (EKF for the exponential trend)",
    scale_note="the IG(2, 1e-3) prior sets its NME's scale in the data's units"))
UC = register_path(ModelPath(
    "uc", "statsmodels", ("nme", "f", "q"), _fit_uc, needs=frozenset({"stick"}),
    options=("max_fit_samples", "fit", "params"), fit_attrs=UC_ATTRS, own_omega=True, history=_uc_history,
    long_label="UnobservedComponents",
    about="statsmodels' UnobservedComponents (variances fitted on stick windows, then filtered over "
          "the whole run)",
    scale_note="statsmodels' standardized errors have unit variance"))


def filter(y: Any, spec: ModelSpec | ResolvedSpec | str | Mapping[str, Any] = "v_x",
           path: str = "dlm", *, stick: Any = None, name: str | None = None,
           **options: Any) -> ModelResults:
    """Filter one measure with one model path; the same results object on every path.

    Parameters
    ----------
    y : array_like or xarray.DataArray, shape (N,)
        The measure (NaN = missing sample).
    spec : ModelSpec, ResolvedSpec, preset name or mapping
        The model structure (the same spec drives every path).
    path : str
        A registered path (:func:`model_paths`): ``"dlm"`` (discount-factor DLM / EKF),
        ``"uc"`` (statsmodels' UnobservedComponents), ...
    stick : StickWindows or boolean mask, optional
        For a path that needs it (the UC path fits its variances on these samples, see
        :func:`run_uc`); ignored by the others.
    name : str, optional
        Name of the measure (default: the DataArray's name).
    **options
        The path's own options (:attr:`ModelPath.options`; the UC path's
        ``max_fit_samples``, ``fit``, ``params`` of :func:`run_uc`).

    Returns
    -------
    ModelResults
    """
    mp = get_path(path)
    unknown = sorted(set(options) - set(mp.options))
    if unknown:
        raise TypeError(f"filter(path={path!r}): unexpected options {unknown} (this path takes "
                        f"{list(mp.options) or 'none'})")
    return mp.fit(y, spec, stick=stick if "stick" in mp.needs else None, name=name, **options)
