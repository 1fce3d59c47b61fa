"""How the stages name what they write: one home for the structure of NME.nc and EVENTS.nc.

A model output is identified by its *measure* (``"v_x"``, ``"f_plr"``, ``"w2b0"``, ...) and
its *path* (``"dlm"``: the discount filter / EKF; ``"uc"``: statsmodels'
UnobservedComponents). The files spell the pair in variable names, and every stage reads
and writes those names through this module only:

============================  =============================  ==========================
what                          discount path (``dlm``)        statsmodels path (``uc``)
============================  =============================  ==========================
key                           ``v_x``                        ``uc_v_x``
NME                           ``nme_v_x``                    ``nme_uc_v_x``
forecast mean / scale         ``f_v_x``, ``q_v_x``           ``f_uc_v_x``, ``q_uc_v_x``
scan thresholds (dim)         ``Te_v_x``                     ``Te_uc_v_x``
events at T_e^c (dim)         ``event_v_x``                  ``event_uc_v_x``
all events of the scan (dim)  ``event_scan_v_x``             ``event_scan_uc_v_x``
per-key results               ``v_x_<name>``                 ``uc_v_x_<name>``
============================  =============================  ==========================

Why names and not ``measure`` / ``path`` dimensions (measured on an 8,000-frame demo run):
the outputs of different measures have different units (``f_v_x`` in d tau_c-1, ``f_f_plr``
in m d tau_c-2, ``f_uc_w2b0`` in log units; CF gives a variable one ``units``), and the event
tables of different keys have different lengths (6 keys with 42 to 90 events at T_e^c and
2,877 to 7,724 events per scan): a ``(measure, path, event)`` layout pads every key to the
longest, 1.6x the storage of the events and of the scans, with fill values every reader must
mask. Selection by label is offered on the results instead
(:meth:`grandata.events.EventAnalysis.sel`), and :class:`grandata.models.ModelResults` gives
both paths the same variable names.
"""
from __future__ import annotations

from collections.abc import Iterable

__all__ = ["PATHS", "DEFAULT_PATH", "PAPER_MEASURES", "Path", "Key", "key", "split_key", "as_key",
           "label", "group", "nme_variable",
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
