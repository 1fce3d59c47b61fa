"""The live analysis' checkpoint, signed so that a crafted one cannot run code.

A live run saves its whole analysis (filter states, detectors, thresholds) between chunks in
``RUN.nc.live/state.pkl`` and reads it back on ``--resume``. That object is a pickle, and
unpickling a file someone else wrote can run any code. So the checkpoint is signed:
HMAC-SHA256 of the pickle under a key of this user (``$GRANDATA_KEY_FILE``, else
``$XDG_CONFIG_HOME/grandata/live.key``, else ``~/.config/grandata/live.key``; 32 random
bytes, created on first use with mode 0600), and the signature is checked before anything
is unpickled. A state written by another user or machine, or altered, is refused with a
sentence saying why; a run of one's own resumes wherever the same key is (a shared home on
a cluster). The measures and NME series of a live run are in ``part-*.npz`` files beside
it, read with ``allow_pickle=False``.
"""
from __future__ import annotations

import hashlib
import hmac
import os
import pickle
import secrets
from pathlib import Path
from typing import Any

__all__ = ["key_file", "dump_state", "load_state"]

_MAGIC = b"grandata-live-state-1\n"
_SIG = 32  # bytes of an HMAC-SHA256


def key_file() -> Path:
    """Where this user's signing key is (see the module's docstring)."""
    env = os.environ.get("GRANDATA_KEY_FILE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CONFIG_HOME")
    base = Path(xdg) if xdg else Path.home() / ".config"
    return base / "grandata" / "live.key"


def _key(create: bool) -> bytes | None:
    path = key_file()
    try:
        key = path.read_bytes()
    except FileNotFoundError:
        if not create:
            return None
        path.parent.mkdir(parents=True, exist_ok=True)
        key = secrets.token_bytes(32)
        try:  # exclusive create: two runs starting at once agree on one key
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            return path.read_bytes()
        with os.fdopen(fd, "wb") as fh:
            fh.write(key)
    if len(key) < 16:
        raise ValueError(f"{path}: the live-state signing key is {len(key)} bytes (at least "
                         f"16 expected); remove it and a new one is made (the live states it "
                         f"signed can then not be resumed)")
    return key


def dump_state(obj: Any) -> bytes:
    """``obj`` pickled and signed with this user's key (the key is made if needed)."""
    blob = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    key = _key(create=True)
    assert key is not None
    return _MAGIC + hmac.new(key, blob, hashlib.sha256).digest() + blob


def load_state(path: str | os.PathLike) -> Any:
    """The object saved by :func:`dump_state` in ``path``, once its signature is checked.

    Raises
    ------
    ValueError
        If the file is not a signed live state, or was not signed with this user's key
        (written elsewhere, or altered): nothing of it is unpickled.
    """
    path = Path(path)
    data = path.read_bytes()
    if not data.startswith(_MAGIC) or len(data) < len(_MAGIC) + _SIG:
        raise ValueError(f"{path}: not a signed grandata live state (an older grandata, or "
                         f"not written by grandata); it is not read, since unpickling it could "
                         f"run code: remove {path.parent} to start the live analysis afresh")
    sig = data[len(_MAGIC):len(_MAGIC) + _SIG]
    blob = data[len(_MAGIC) + _SIG:]
    key = _key(create=False)
    if key is None or not hmac.compare_digest(sig, hmac.new(key, blob, hashlib.sha256).digest()):
        raise ValueError(f"{path}: the live state is not signed with this user's key "
                         f"({key_file()}): written by another user or machine, or altered; it "
                         f"is not read, since unpickling it could run code. Resume where the "
                         f"run was started (or with its GRANDATA_KEY_FILE), or remove "
                         f"{path.parent} to start the live analysis afresh")
    return pickle.loads(blob)  # noqa: S301 - signed by this user's key, checked above
