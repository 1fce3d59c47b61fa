"""The live analysis' checkpoint: arrays and JSON, read without running any code.

A live run saves its whole analysis (filter states, detectors, thresholds) between chunks in
``RUN.nc.live/state.npz`` and reads it back on ``--resume``. Before, that object was a
pickle signed with a key of this user; unpickling runs code, so the signature (and the key:
its owner and mode, a key replaced under ``umask 000``) was all that stood between a
planted file and its code (issue 21, item 7). Now the checkpoint is data only:

* one ``.npz`` file (written atomically), read with ``numpy.load(allow_pickle=False)``: its
  numeric arrays, and the member ``__tree__``, the UTF-8 JSON of the object graph;
* in the tree, an object is ``{"$": "obj", "class": [module, name], "state": {...}}``, made
  by ``object.__new__(cls)`` and its attributes set (no ``__init__``, ``__setstate__`` nor
  ``__reduce__`` is called); a function (a measure's frame function) is a reference
  ``{"$": "ref", ...}``, looked up and never called while reading. Classes and functions
  are only grandata's own (``grandata.*`` modules, defined there); anything else in a file
  is refused with one line. Dicts, lists, tuples, sets, numpy scalars and dtypes are tagged
  the same way; objects met twice are written once (``{"$": "memo"}``).

So no key is needed: a checkpoint written by another user or machine can only hold data.
A ``state.pkl`` of an older grandata is refused unread (remove the folder to start afresh).
"""
from __future__ import annotations

import enum
import importlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["STATE_FILE", "LEGACY_STATE_FILE", "dump_state", "load_state", "state_file",
           "find_state", "check_same_live"]

#: the checkpoint's file name in ``RUN.nc.live/``
STATE_FILE = "state.npz"
#: the pickled checkpoint of grandata before issue 21 (refused unread)
LEGACY_STATE_FILE = "state.pkl"
_FORMAT = "grandata-live-state 2"


class _Encoder:
    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}
        self.memo: dict[int, int] = {}
        self.keep: list[Any] = []  # objects memoized by id stay alive while encoding

    def _memo(self, obj: Any) -> dict[str, Any] | None:
        k = self.memo.get(id(obj))
        return None if k is None else {"$": "memo", "id": k}

    def _new_id(self, obj: Any) -> int:
        k = len(self.memo)
        self.memo[id(obj)] = k
        self.keep.append(obj)
        return k

    def enc(self, obj: Any) -> Any:
        if obj is None or isinstance(obj, (bool, str)):
            return obj
        if isinstance(obj, int) and type(obj) is int:
            return obj
        if type(obj) is float:
            return obj if np.isfinite(obj) else {"$": "float", "repr": repr(obj)}
        if isinstance(obj, np.ndarray):
            if obj.dtype.hasobject:
                raise TypeError("a live state holds an object array; it cannot be saved "
                                "without pickle")
            key = f"a{len(self.arrays)}"
            self.arrays[key] = obj
            return {"$": "array", "key": key}
        if isinstance(obj, np.generic):
            key = f"a{len(self.arrays)}"
            self.arrays[key] = np.asarray(obj)
            return {"$": "scalar", "key": key}
        if isinstance(obj, np.dtype):
            return {"$": "dtype", "str": obj.str}
        seen = self._memo(obj)
        if seen is not None:
            return seen
        if isinstance(obj, enum.Enum):
            return {"$": "enum", "class": _where(type(obj)), "name": obj.name}
        if isinstance(obj, (type, _FUNCTION_TYPES)):
            return {"$": "ref", "ref": _where(obj)}
        if isinstance(obj, (list, tuple, set, frozenset)) and type(obj) in _SEQ:
            k = self._new_id(obj)
            return {"$": _SEQ[type(obj)], "id": k, "items": [self.enc(v) for v in obj]}
        if type(obj) is dict:
            k = self._new_id(obj)
            return {"$": "dict", "id": k, "items": [[self.enc(a), self.enc(b)] for a, b in obj.items()]}
        cls = type(obj)
        where = _where(cls)
        k = self._new_id(obj)
        state = dict(getattr(obj, "__dict__", {}))
        for name in getattr(cls, "__slots__", ()):
            if hasattr(obj, name):
                state[name] = getattr(obj, name)
        return {"$": "obj", "id": k, "class": where,
                "state": {str(a): self.enc(v) for a, v in state.items()}}


_FUNCTION_TYPES = (type(len), type(lambda: 0))
_SEQ = {list: "list", tuple: "tuple", set: "set", frozenset: "frozenset"}


def _where(obj: Any) -> list[str]:
    mod, name = getattr(obj, "__module__", None) or "", getattr(obj, "__qualname__", "")
    if not mod.startswith("grandata.") or "<" in name:
        raise TypeError(f"a live state holds {obj!r} (not grandata's own class or function); "
                        f"it cannot be saved without pickle")
    return [mod, name]


def _lookup(ref: Any, path: Path) -> Any:
    """A grandata class or function named in a state file (never called here)."""
    ok = isinstance(ref, list) and len(ref) == 2 and all(isinstance(r, str) for r in ref)
    if ok and (ref[0] == "grandata" or ref[0].startswith("grandata.")):
        try:
            obj: Any = importlib.import_module(ref[0])
            for part in ref[1].split("."):
                obj = getattr(obj, part)
        except (ImportError, AttributeError):
            obj = None
        if obj is not None and getattr(obj, "__module__", "") == ref[0] and \
                isinstance(obj, (type, _FUNCTION_TYPES)):
            return obj
    raise ValueError(f"{path}: the live state names {ref!r}, which is not a class or function "
                     f"of grandata; it is not read (a state holds data only): remove "
                     f"{path.parent} to start the live analysis afresh")


class _Decoder:
    def __init__(self, arrays: Any, path: Path) -> None:
        self.arrays, self.path, self.memo = arrays, path, {}

    def bad(self, what: str) -> ValueError:
        return ValueError(f"{self.path}: not a grandata live state ({what}); it is not read: "
                          f"remove {self.path.parent} to start the live analysis afresh")

    def dec(self, node: Any) -> Any:
        """The value of one node of the tree (each tag decoded by its step below)."""
        if node is None or isinstance(node, (bool, int, float, str)):
            return node
        if not isinstance(node, dict) or not isinstance(node.get("$"), str):
            raise self.bad(f"unexpected node {str(node)[:60]!r}")
        step = self._STEPS.get(node["$"])
        if step is None:
            raise self.bad(f"unknown tag {node['$']!r}")
        return step(self, node)

    def _float(self, node: dict) -> float:
        if node.get("repr") not in ("nan", "inf", "-inf"):
            raise self.bad("a float that is not nan or inf")
        return float(node["repr"])

    def _array(self, node: dict) -> Any:
        key = node.get("key")
        if not isinstance(key, str) or key not in self.arrays.files or key == "__tree__":
            raise self.bad(f"missing array {key!r}")
        arr = self.arrays[key]
        return arr if node["$"] == "array" else arr[()]

    def _dtype(self, node: dict) -> np.dtype:
        return np.dtype(str(node["str"]))

    def _memo(self, node: dict) -> Any:
        if node.get("id") not in self.memo:
            raise self.bad("a reference before its object")
        return self.memo[node["id"]]

    def _ref(self, node: dict) -> Any:
        return _lookup(node.get("ref"), self.path)

    def _enum(self, node: dict) -> enum.Enum:
        cls = _lookup(node.get("class"), self.path)
        if not (isinstance(cls, type) and issubclass(cls, enum.Enum)):
            raise self.bad("not an enum")
        return cls[str(node["name"])]

    def _sequence(self, node: dict) -> Any:
        tag = node["$"]
        if tag == "list":
            out: Any = []
            self.memo[node["id"]] = out
            out.extend(self.dec(v) for v in node["items"])
            return out
        out = {"set": set, "frozenset": frozenset, "tuple": tuple}[tag](
            self.dec(v) for v in node["items"])
        self.memo[node["id"]] = out
        return out

    def _dict(self, node: dict) -> dict:
        d: dict[Any, Any] = {}
        self.memo[node["id"]] = d
        for a, b in node["items"]:
            d[self.dec(a)] = self.dec(b)
        return d

    def _obj(self, node: dict) -> Any:
        cls = _lookup(node.get("class"), self.path)
        if not isinstance(cls, type):
            raise self.bad("an object of a function")
        obj = object.__new__(cls)
        self.memo[node["id"]] = obj
        for a, v in node["state"].items():
            object.__setattr__(obj, str(a), self.dec(v))
        return obj

    _STEPS = {"float": _float, "array": _array, "scalar": _array, "dtype": _dtype,
              "memo": _memo, "ref": _ref, "enum": _enum, "list": _sequence, "set": _sequence,
              "frozenset": _sequence, "tuple": _sequence, "dict": _dict, "obj": _obj}


def state_file(folder: str | os.PathLike) -> Path:
    """The checkpoint file in a run's ``RUN.nc.live/`` folder."""
    return Path(folder) / STATE_FILE


def find_state(folder: str | os.PathLike) -> Path | None:
    """The checkpoint of a run's ``RUN.nc.live/`` folder, if any (an older grandata's
    ``state.pkl`` is returned too, for :func:`load_state` to refuse it in one line)."""
    for name in (STATE_FILE, LEGACY_STATE_FILE):
        if (Path(folder) / name).exists():
            return Path(folder) / name
    return None


def dump_state(obj: Any) -> bytes:
    """``obj`` as the bytes of a checkpoint file (an ``.npz``; see the module's notes)."""
    enc = _Encoder()
    tree = json.dumps({"format": _FORMAT, "root": enc.enc(obj)}, allow_nan=False)
    buf = io.BytesIO()
    np.savez(buf, __tree__=np.frombuffer(tree.encode(), dtype=np.uint8), **enc.arrays)
    return buf.getvalue()


def load_state(path: str | os.PathLike) -> Any:
    """The object saved by :func:`dump_state` in ``path``; nothing in the file runs.

    Raises
    ------
    ValueError
        One line naming the file: not a checkpoint of this format (an older grandata's
        pickle is refused unread), or naming a class or function that is not grandata's.
    """
    path = Path(path)
    if path.name == LEGACY_STATE_FILE or path.read_bytes()[:2] != b"PK":
        raise ValueError(f"{path}: not a grandata live state of this version (an older "
                         f"grandata's pickle, or another file); it is not read, since "
                         f"unpickling it could run code: remove {path.parent} to start the "
                         f"live analysis afresh")
    try:
        with np.load(path, allow_pickle=False) as arrays:
            tree = json.loads(bytes(arrays["__tree__"]).decode())
            if not isinstance(tree, dict) or tree.get("format") != _FORMAT:
                raise ValueError("format")
            return _Decoder(arrays, path).dec(tree["root"])
    except ValueError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise ValueError(f"{path}: not a grandata live state (damaged, or not written by "
                         f"grandata: {' '.join(str(exc).split())[:120]}); it is not read: remove "
                         f"{path.parent} to start the live analysis afresh") from None
    except (OSError, KeyError, TypeError, IndexError, UnicodeDecodeError, RecursionError,
            EOFError) as exc:
        raise ValueError(f"{path}: not a grandata live state (damaged, or not written by "
                         f"grandata: {type(exc).__name__}); it is not read: remove "
                         f"{path.parent} to start the live analysis afresh") from None


def check_same_live(run: Path, analysis: Any, cfg: Any) -> None:
    """Refuse a resume whose ``[live]`` analysis is not the checkpoint's, in one line.

    A resumed live run continues the analysis saved at its checkpoint (its measures, its
    filters and its fused score's stream state). A scene whose ``[live]`` asks for other
    measures, other modelled measures, another fused model (compared by the file's SHA-256,
    so a model file rewritten in place is caught too) or another fused threshold would
    otherwise be ignored in silence: the run would keep the saved analysis.

    Raises
    ------
    ValueError
        Naming the run and every key that differs (saved != asked).
    """
    from grandata.io.atomic import file_sha256
    from grandata.measures.registry import resolve_names

    diff = []
    asked = list(resolve_names(cfg.measures))
    if list(analysis.stream.names) != asked:
        diff.append(f"measures: {list(analysis.stream.names)} != {asked}")
    if sorted(analysis.specs) != sorted(cfg.models):
        diff.append(f"models: {sorted(analysis.specs)} != {sorted(cfg.models)}")
    fz = getattr(analysis, "fused", None)
    if (fz is None) != (cfg.fused_model is None):
        saved = "none" if fz is None else repr(Path(fz.source).name)
        asked = "none" if cfg.fused_model is None else repr(Path(cfg.fused_model).name)
        diff.append(f"fused_model: {saved} != {asked}")
    elif fz is not None:
        sha = file_sha256(cfg.fused_model) if Path(cfg.fused_model).is_file() else "missing"
        if sha != fz.sha256:
            diff.append(f"fused_model: {Path(fz.source).name!r} (sha256 {fz.sha256[:12]}) != "
                        f"{Path(cfg.fused_model).name!r} "
                        f"({'no such file' if sha == 'missing' else 'sha256 ' + sha[:12]})")
        th = cfg.fused_threshold_used
        if th != fz.threshold:
            diff.append(f"fused_threshold: {fz.threshold!r} != {th!r}")
    if diff:
        raise ValueError(f"{run}: --resume with a [live] analysis that differs from the one the "
                         f"run was started with (saved != asked): " + "; ".join(diff)
                         + " (resume with the scene it was started with, or start afresh "
                         "with --force)")
