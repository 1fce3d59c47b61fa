"""How the stages name what they write: one home for the structure of NME.nc and EVENTS.nc.

A model output is identified by its *measure* (``"v_x"``, ``"f_plr"``, ``"w2b0"``, ...) and
its *path* (``"dlm"``: the discount filter / EKF; ``"uc"``: statsmodels'
UnobservedComponents; or one registered by :func:`grandata.models.paths.register_path`):
the pair ``(measure, path)`` (:data:`Key`). Schema 2.0 gives each pair a netCDF group,
``group(measure, path) == "<path>/<measure>"`` (``"uc/w2b0"``), whose variables are named by
quantity only; every stage finds a pair's group through this module:

==============================  ==============================  ===========================
what                            schema 2.0 (group ``uc/v_x``)   schema 1.x (flat names)
==============================  ==============================  ===========================
NME                             ``nme``                         ``nme_uc_v_x``
forecast mean / variance        ``f``, ``q``                    ``f_uc_v_x``, ``q_uc_v_x``
the model's spec and fit        the group's attributes          on every variable
scan thresholds (dim)           ``Te``                          ``Te_uc_v_x``
events at T_e^c (dim)           ``event``                       ``event_uc_v_x``
all events of the scan (dim)    ``event_scan``                  ``event_scan_uc_v_x``
per-key results                 ``r_tp``, ``Te_c``, ...         ``uc_v_x_r_tp`` ...
==============================  ==============================  ===========================

Why groups (measured on an 8,000-frame demo run): the outputs of different measures have
different units (``f`` of ``dlm/v_x`` in d tau_c-1, of ``dlm/f_plr`` in m d tau_c-2, of
``uc/w2b0`` in log units; CF gives a variable one ``units``), and the event tables of
different keys have different lengths (6 keys with 42 to 90 events at T_e^c and 2,877 to
7,724 events per scan): a ``(measure, path, event)`` layout of labelled dims pads every key
to the longest, 1.6x the storage of the events and of the scans, with fill values every
reader must mask. Schema 1.x carried both in names (a variable per quantity and key);
groups carry them without padding and without a name to parse, and one group holds
everything of one ``(measure, path)``. ``sweep.nc`` and ``skill.nc``, whose tables are not
ragged, use ``measure`` / ``path`` dims.

The *label* of a pair (``key(measure, path)``: ``"v_x"``, ``"uc_v_x"``) remains what a
scene's ``[events] keys`` and ``--keys`` name, and the names of the CSV tables.
:func:`to_tree` is the 1.x reader: it turns a flat dataset (a 1.x file, or the flat form
:func:`grandata.models.dataset.run_flat` returns in memory) into the 2.0 tree; it is the one
place where names are parsed.
"""
from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["PATHS", "DEFAULT_PATH", "PAPER_MEASURES", "Path", "Key", "key", "split_key", "as_key",
           "label", "group", "outputs", "analysed", "node", "root", "is_tree", "as_tree",
           "to_tree", "VERSION", "NME_SCHEMA", "EVENTS_SCHEMA", "GROUP_DIMS", "nme_variable",
           "output_variable", "nme_keys", "nme_of_key", "te_dim", "event_dim", "scan_dim",
           "result_variable", "event_variable", "scan_variable", "paths", "add_path", "drop_path"]

#: a model path's name (``"dlm"``, ``"uc"``, or one added by
#: :func:`grandata.models.paths.register_path`)
Path = str
#: a model output's identity, ``(measure, path)``: ``("w2b0", "uc")``
Key = tuple[str, str]
#: the two model paths of the package, in the order every stage runs and reports them
PATHS: tuple[str, str] = ("dlm", "uc")
#: the path whose keys carry no prefix (the paper's discount filter)
DEFAULT_PATH = "dlm"
#: the measures the paper models (sec. II.C.3), in the paper's order
PAPER_MEASURES: tuple[str, str, str] = ("v_x", "f_plr", "w2b0")
_NME = "nme_"
_known: list[str] = list(PATHS)


def paths() -> tuple[str, ...]:
    """The path names known now (the package's two, then those registered since), in order."""
    return tuple(_known)


def add_path(name: str) -> None:
    """Make a new path's names known (called by :func:`grandata.models.paths.register_path`).

    Its key is ``"<name>_<measure>"``, as ``"uc_v_x"`` is the ``uc`` key of ``v_x``.
    """
    if not isinstance(name, str) or not name.isidentifier() or name != name.lower() or "_" in name:
        raise ValueError(f"model path name {name!r}: expected a short lower-case identifier without "
                         "'_' (it prefixes the keys, as 'uc' in 'uc_v_x')")
    if name not in _known:
        _known.append(name)


def drop_path(name: str) -> None:
    """Forget a path added by :func:`add_path` (:func:`grandata.models.paths.unregister_path`)."""
    if name in PATHS:
        raise ValueError(f"model path {name!r} is one of the package's")
    if name in _known:
        _known.remove(name)


def _check_path(path: str) -> None:
    if path not in _known:
        raise ValueError(f"unknown model path {path!r}; known: {list(_known)}")


def key(measure: str, path: str = DEFAULT_PATH) -> str:
    """The key of a measure on a path: ``"v_x"`` (dlm), ``"uc_v_x"`` (uc)."""
    _check_path(path)
    return measure if path == DEFAULT_PATH else f"{path}_{measure}"


def split_key(k: str) -> tuple[str, Path]:
    """``"v_x" -> ("v_x", "dlm")``, ``"uc_v_x" -> ("v_x", "uc")``."""
    for path in _known:
        if path != DEFAULT_PATH and k.startswith(f"{path}_"):
            return k[len(path) + 1:], path
    return k, DEFAULT_PATH


def as_key(k: str | tuple[str, str]) -> Key:
    """``(measure, path)`` of a key given as a pair or as its label (``"uc_v_x"``).

    Labels are what a scene's ``[events] keys`` and ``--keys`` name; a pair is checked
    against the known paths.
    """
    if isinstance(k, str):
        return split_key(k)
    if isinstance(k, tuple) and len(k) == 2 and all(isinstance(x, str) for x in k):
        _check_path(k[1])
        return (k[0], k[1])
    raise ValueError(f"expected a (measure, path) pair or a key such as 'uc_v_x', got {k!r}")


def label(k: Key) -> str:
    """The label of ``(measure, path)``: ``label(("v_x", "uc")) == "uc_v_x"`` (file names of
    the tables, the report's columns)."""
    return key(*k)


def group(measure: str, path: str = DEFAULT_PATH) -> str:
    """The netCDF group of a model output in NME.nc and EVENTS.nc (schema 2.0): ``"uc/w2b0"``."""
    _check_path(path)
    return f"{path}/{measure}"


def output_variable(quantity: str, measure: str, path: str = DEFAULT_PATH) -> str:
    """Variable of a model output: ``output_variable("f", "v_x", "uc") == "f_uc_v_x"``."""
    return f"{quantity}_{key(measure, path)}"


def nme_variable(measure: str, path: str = DEFAULT_PATH) -> str:
    """The NME variable of a measure on a path (``nme_v_x``, ``nme_uc_v_x``)."""
    return output_variable("nme", measure, path)


def nme_keys(names: Iterable[object]) -> list[str]:
    """Keys of the NME variables among ``names`` (e.g. a dataset's ``data_vars``), in order."""
    return [str(v)[len(_NME):] for v in names if str(v).startswith(_NME)]


def nme_of_key(k: str) -> str:
    """The NME variable of a key: ``nme_of_key("uc_v_x") == "nme_uc_v_x"``."""
    return f"{_NME}{k}"


def te_dim(k: str) -> str:
    """Dimension (and coordinate) of a key's threshold grid."""
    return f"Te_{k}"


def event_dim(k: str) -> str:
    """Dimension of a key's events at its T_e^c."""
    return f"event_{k}"


def scan_dim(k: str) -> str:
    """Dimension of all events of a key's threshold scan."""
    return f"event_scan_{k}"


def result_variable(k: str, name: str) -> str:
    """Per-key result of the events analysis, e.g. ``result_variable("uc_v_x", "r_tp")``."""
    return f"{k}_{name}"


def event_variable(k: str, column: str) -> str:
    """Per-event column of a key's events at T_e^c, e.g. ``uc_v_x_event_start``."""
    return result_variable(k, f"event_{column}")


def scan_variable(k: str, column: str) -> str:
    """Per-event column of all events of a key's scan, e.g. ``v_x_scan_Te_index``."""
    return result_variable(k, f"scan_{column}")


# ------------------------------------------------------------------ schema 2.0: groups
#: the version of the NME and events files written now (``grandata_schema`` =
#: ``"grandata-nme 2.0"`` / ``"grandata-events 2.0"``); 1.x files are read by :func:`to_tree`
VERSION = "2.0"
NME_SCHEMA = f"grandata-nme {VERSION}"
EVENTS_SCHEMA = f"grandata-events {VERSION}"
#: the dims of one key's event tables in its group (1.x: ``Te_<key>``, ``event_<key>``,
#: ``event_scan_<key>``)
GROUP_DIMS = ("Te", "event", "event_scan")
#: 1.x result names that 2.0 spells otherwise (``event_slip`` is the dim of the slips)
_RENAMED = {"event_slip": "event_slip_index"}
#: attributes that belong to one variable, never lifted to the group
_OWN_ATTRS = ("units", "long_name", "grandata_unit", "standard_name", "description",
              "flag_values", "flag_meanings", "_FillValue")
#: attributes of the 1.x event variables that the group says (measure, path) or that
#: named a variable (nme_variable)
_KEY_ATTRS = ("measure", "path", "nme_variable")


def outputs(tree: Any) -> list[Key]:
    """``(measure, path)`` of every model-output group of an NME or events tree, in the
    order the models stage wrote them: measures by first appearance, each on the paths in
    the registry's order (:func:`paths`; as 1.x files listed their keys)."""
    found: list[Key] = []
    for pnode in tree.children.values():
        for mnode in pnode.children.values():
            if "nme" in mnode.ds.data_vars:
                a = mnode.attrs
                found.append((str(a.get("measure", mnode.name)), str(a.get("path", pnode.name))))
    measures = list(dict.fromkeys(m for m, _ in found))
    order = {p: i for i, p in enumerate(dict.fromkeys([*_known, *(p for _, p in found)]))}
    return sorted(found, key=lambda k: (measures.index(k[0]), order[k[1]]))


def analysed(tree: Any) -> list[Key]:
    """The ``(measure, path)`` of the groups of an events tree that hold an analysis
    (``Te_c``), in the order of :func:`outputs`."""
    return [k for k in outputs(tree) if "Te_c" in node(tree, k).ds.variables]


def node(tree: Any, k: Key) -> Any:
    """The group of ``(measure, path)`` (KeyError naming the groups there are)."""
    g = group(*k)
    try:
        return tree[g]
    except KeyError:
        raise KeyError(f"no group {g!r} (have: {[group(*o) for o in outputs(tree)]})") from None


def root(tree: Any) -> Any:
    """The root group's own content (measures, ``time``, stick windows, slips) as a Dataset."""
    ds = tree.to_dataset(inherit=False)
    ds.encoding.update(tree.encoding)
    return ds


def is_tree(obj: Any) -> bool:
    """True for an :class:`xarray.DataTree`."""
    import xarray as xr

    return isinstance(obj, xr.DataTree)


def as_tree(obj: Any) -> Any:
    """A schema-2.0 tree: a DataTree as it is, a flat Dataset (a 1.x file, or
    :func:`grandata.models.dataset.run_flat`'s output) through :func:`to_tree`."""
    return obj if is_tree(obj) else to_tree(obj)


def to_tree(ds: Any) -> Any:
    """The 1.x reader: a flat NME or events Dataset as the schema-2.0 tree.

    The one place where names are parsed. The NME keys are the ``nme_<key>`` variables
    (:func:`split_key`); a key's outputs are the ``<q>_<key>`` series of its path (their
    ``path`` attribute), its results (``<key>_<name>``, events files) those along its own
    dims ``Te_<key>``, ``event_<key>``, ``event_scan_<key>`` (plus ``event_slip``), listed in
    ``events_keys``. Each goes to group ``<path>/<measure>`` named without the key, on dims
    :data:`GROUP_DIMS`; attributes equal on all of a key's outputs (the model spec and fit)
    become the group's, with ``measure`` and ``path``. The rest is the root, tagged
    ``grandata-nme 2.0`` or ``grandata-events 2.0``. Values are copied untouched.
    """
    import xarray as xr

    keys = [split_key(k) for k in nme_keys(ds.data_vars)]
    analysed = {split_key(a) for a in str(ds.attrs.get("events_keys", "")).split()}
    taken: set[str] = set()
    groups: dict[str, Any] = {}
    for k in keys:
        g, names = _flat_group(ds, k, k in analysed)
        taken |= set(names)
        groups[group(*k)] = g
    rest = ds.drop_vars(sorted(taken))
    rest = rest.drop_dims([d for d in rest.dims if d.startswith(("Te_", "event_")) and d != "event_slip"])
    rest.attrs = {a: v for a, v in ds.attrs.items() if a != "events_keys"}
    rest.attrs["grandata_schema"] = EVENTS_SCHEMA if "events_keys" in ds.attrs else NME_SCHEMA
    tree = xr.DataTree.from_dict({"/": rest, **groups})
    tree.encoding = dict(ds.encoding)
    return tree


def _flat_group(ds: Any, k: Key, analysed: bool) -> tuple[Any, list[str]]:
    """The 2.0 group of key ``k`` from a flat dataset, and the flat names it took."""
    import xarray as xr

    lab = key(*k)
    out: dict[str, Any] = {}
    for v in ds.data_vars:
        name = str(v)
        da = ds[v]
        q = name[: -len(lab) - 1]
        if name == nme_of_key(lab) or (name.endswith(f"_{lab}") and da.dims == ("time",) and q
                                       and da.attrs.get("path") == k[1]):
            out[q] = da.variable.copy()
    common = _common_attrs([out[q].attrs for q in out])
    for var in out.values():
        var.attrs = {a: x for a, x in var.attrs.items() if a not in common and a not in _KEY_ATTRS}
    names = [output_variable(q, *k) for q in out]
    if analysed:
        rename = {te_dim(lab): "Te", event_dim(lab): "event", scan_dim(lab): "event_scan"}
        mine = set(rename) | {"event_slip"}
        for v in ds.variables:
            name = str(v)
            if name == te_dim(lab):
                var = ds[v].variable.copy()
            elif name.startswith(f"{lab}_") and set(ds[v].dims) <= mine and (
                    ds[v].dims != () or name == result_variable(lab, "Te_c")) and (
                    set(ds[v].dims) & set(rename) or ds[v].dims in ((), ("event_slip",))):
                var = ds[v].variable.copy()
                name = name[len(lab) + 1:]
            else:
                continue
            var.dims = tuple(rename.get(d, d) for d in var.dims)
            var.attrs = {a: x for a, x in var.attrs.items() if a not in _KEY_ATTRS}
            out[_RENAMED.get(name, name)] = var
            names.append(str(v))
    coords = {"Te": out.pop(te_dim(lab))} if te_dim(lab) in out else {}
    g = xr.Dataset({n: v for n, v in out.items()}, coords=coords)
    g.attrs = {"measure": k[0], "path": k[1], **common}
    return g, names


def _common_attrs(attrs: list[dict[str, Any]]) -> dict[str, Any]:
    """The attributes with one value on every one of ``attrs`` (never a variable's own)."""
    import numpy as np

    if not attrs:
        return {}
    first = attrs[0]
    return {a: x for a, x in first.items() if a not in _OWN_ATTRS and a not in _KEY_ATTRS
            and all(a in o and np.array_equal(np.asarray(o[a]), np.asarray(x)) for o in attrs[1:])}
