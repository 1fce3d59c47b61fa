"""The live checkpoint is data only (issue 21, item 7): a crafted or planted one runs no code.

Before, ``RUN.nc.live/state.pkl`` was a pickle signed with a key of the user, and under
``umask 000`` another local user could replace the key and plant a signed checkpoint that
``open_live`` then ran. Now it is ``state.npz``: arrays and JSON, read with
``allow_pickle=False``, naming only grandata's own classes and functions
(:mod:`grandata.live.state`); there is no key to steal.
"""
from __future__ import annotations

import io
import json
import os
import pickle
import stat
from pathlib import Path

import numpy as np
import pytest

from grandata.live import LiveConfig, live_paths, open_live
from grandata.live.state import STATE_FILE, dump_state, load_state


class _Marker:
    """Unpickling this creates a file: the attack a checkpoint must stop."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


def _state_dir(tmp_path: Path, name: str = STATE_FILE) -> tuple[Path, Path]:
    run = tmp_path / "out" / "run.nc"
    state = live_paths(run)["state"]
    state.mkdir(parents=True)
    return run, state / name


def _npz(tree: dict, **arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, __tree__=np.frombuffer(json.dumps(tree).encode(), dtype=np.uint8), **arrays)
    return buf.getvalue()


def test_own_state_round_trips_without_any_key(tmp_path, monkeypatch) -> None:
    """The state comes back equal (dicts, tuples, numpy arrays, scalars, NaN, grandata
    objects), and nothing is made in the user's configuration (no key any more)."""
    from grandata.models import ModelSpec

    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "conf"))
    spec = ModelSpec(trend="level", harmonics=2, omega=0.5, delta=0.6)
    obj = {"frames_done": 7, "x": [1.5, float("nan"), 2.5], "t": (1, "a"), "spec": spec,
           "arr": np.arange(6.0).reshape(2, 3), "n": np.int64(3), 4: {"same": spec}}
    path = tmp_path / "s.npz"
    path.write_bytes(dump_state(obj))
    back = load_state(path)
    assert back["frames_done"] == 7 and back["t"] == (1, "a") and back["spec"] == spec
    assert np.isnan(back["x"][1]) and back["x"][::2] == [1.5, 2.5]
    assert np.array_equal(back["arr"], obj["arr"]) and back["n"] == 3
    assert type(back["n"]) is np.int64
    assert back[4]["same"] is back["spec"]  # an object met twice is one object again
    assert not (tmp_path / "home").exists() and not (tmp_path / "conf").exists()


def _crafted(how: str, marker: Path) -> bytes:
    payload = {"frames_done": _Marker(str(marker))}
    if how == "plain pickle":
        return pickle.dumps(payload)
    if how == "pickle in an array":  # an object array is a pickle inside the .npz
        buf = io.BytesIO()
        np.savez(buf, __tree__=np.frombuffer(b'{"format": "grandata-live-state 2", "root": '
                                             b'{"$": "array", "key": "a0"}}', dtype=np.uint8),
                 a0=np.array([payload], dtype=object))
        return buf.getvalue()
    if how == "a foreign function":
        return _npz({"format": "grandata-live-state 2", "root": {
            "$": "obj", "id": 0, "class": ["pathlib", "Path"], "state": {}}})
    if how == "numpy through a grandata module":
        return _npz({"format": "grandata-live-state 2", "root": {
            "$": "ref", "ref": ["grandata.live.state", "np.load"]}})
    raise AssertionError(how)


@pytest.mark.parametrize("how", ["plain pickle", "pickle in an array", "a foreign function",
                                 "numpy through a grandata module", "legacy state.pkl"])
def test_item7_a_crafted_state_runs_no_code(tmp_path, how) -> None:
    marker = tmp_path / "pwned"
    legacy = how == "legacy state.pkl"
    run, state = _state_dir(tmp_path, "state.pkl" if legacy else STATE_FILE)
    state.write_bytes(_crafted("plain pickle" if legacy else how, marker))
    for read in (lambda: LiveConfig(measures=["v_x"], models={}).frames_done(run),
                 lambda: open_live(run)):
        with pytest.raises(ValueError) as err:
            read()
        msg = str(err.value)
        assert str(state) in msg and "not read" in msg and "\n" not in msg, msg
    assert not marker.exists()


def test_item7_a_checkpoint_planted_under_umask_000_runs_no_code(tmp_path) -> None:
    """The attack of the issue: a live run under ``umask 000`` leaves its folder and files
    writable by every local user, who replaces the checkpoint. There is no key to replace
    (nothing is signed: a checkpoint is data), and whatever the planted file holds, reading
    it runs nothing; one that is only data is read as data."""
    old = os.umask(0)
    try:
        run, state = _state_dir(tmp_path)
        state.write_bytes(dump_state({"frames_done": 5}))
        assert stat.S_IMODE(state.stat().st_mode) & 0o002  # world-writable: the set-up
        assert LiveConfig(measures=["v_x"], models={}).frames_done(run) == 5
        marker = tmp_path / "pwned"
        for how in ("plain pickle", "pickle in an array", "a foreign function"):
            state.write_bytes(_crafted(how, marker))  # "another user" plants a checkpoint
            with pytest.raises(ValueError, match="not read"):
                LiveConfig(measures=["v_x"], models={}).frames_done(run)
            with pytest.raises(ValueError, match="not read"):
                open_live(run)
        assert not marker.exists()
        assert not list(tmp_path.rglob("*.key"))
    finally:
        os.umask(old)


def test_item7_the_state_format_refuses_what_it_cannot_save_without_pickle(tmp_path) -> None:
    with pytest.raises(TypeError, match="without pickle"):
        dump_state({"f": lambda: 0})
    with pytest.raises(TypeError, match="without pickle"):
        dump_state({"p": Path("x")})
    with pytest.raises(TypeError, match="without pickle"):
        dump_state({"a": np.array([object()], dtype=object)})


def test_item7_a_replaced_key_and_a_signed_pickle_run_no_code(tmp_path, monkeypatch) -> None:
    """The attack of the issue, step by step: under ``umask 000`` the key's folder is
    writable by everyone; another user replaces the signing key with one of theirs and
    plants a checkpoint signed with it (the format grandata used to trust: magic, HMAC,
    pickle). Reading the run's live state must run none of it."""
    import hashlib
    import hmac

    key = tmp_path / "conf" / "grandata" / "live.key"
    monkeypatch.setenv("GRANDATA_KEY_FILE", str(key))
    old = os.umask(0)
    try:
        run = tmp_path / "out" / "run.nc"
        folder = live_paths(run)["state"]
        folder.mkdir(parents=True)
        key.parent.mkdir(parents=True, exist_ok=True)
        key.write_bytes(b"attacker's key, 32 bytes long..!")  # replaced by another user
        marker = tmp_path / "pwned"
        blob = pickle.dumps({"frames_done": _Marker(str(marker))})
        signed = b"grandata-live-state-1\n" + hmac.new(key.read_bytes(), blob,
                                                        hashlib.sha256).digest() + blob
        for name in ("state.pkl", "state.npz"):  # the old name and the new one
            (folder / name).write_bytes(signed)
        for read in (lambda: LiveConfig(measures=["v_x"], models={}).frames_done(run),
                     lambda: open_live(run)):
            with pytest.raises(ValueError, match="not read"):
                read()
        assert not marker.exists()
    finally:
        os.umask(old)
