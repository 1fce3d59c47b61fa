"""The live checkpoint is signed: a crafted or foreign state.pkl is refused unread."""
from __future__ import annotations

import os
import pickle
import stat
from pathlib import Path

import pytest

from grandata.live import LiveConfig, live_paths, open_live
from grandata.live.state import dump_state, key_file, load_state


class _Marker:
    """Unpickling this creates a file: the attack a signed state must stop."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (Path.touch, (Path(self.path),))


@pytest.fixture()
def key(tmp_path, monkeypatch) -> Path:
    path = tmp_path / "conf" / "live.key"
    monkeypatch.setenv("GRANDATA_KEY_FILE", str(path))
    return path


def _state_dir(tmp_path: Path) -> tuple[Path, Path]:
    run = tmp_path / "out" / "run.nc"
    state = live_paths(run)["state"]
    state.mkdir(parents=True)
    return run, state / "state.pkl"


def test_own_state_round_trips_and_the_key_is_private(key, tmp_path) -> None:
    blob = dump_state({"frames_done": 7, "x": [1.5, 2.5]})
    assert key.exists() and stat.S_IMODE(key.stat().st_mode) == 0o600
    path = tmp_path / "s.pkl"
    path.write_bytes(blob)
    assert load_state(path) == {"frames_done": 7, "x": [1.5, 2.5]}
    assert key_file() == key


def _signed_evil(payload: dict) -> bytes:
    import hashlib
    import hmac

    from grandata.live import state as st

    blob = pickle.dumps(payload)
    return st._MAGIC + hmac.new(st._key(create=True), blob, hashlib.sha256).digest() + blob


@pytest.mark.parametrize("how", ["plain pickle", "altered", "other key"])
def test_a_crafted_state_runs_no_code(key, tmp_path, monkeypatch, how) -> None:
    marker = tmp_path / "pwned"
    payload = {"frames_done": _Marker(str(marker))}
    run, state = _state_dir(tmp_path)
    if how == "plain pickle":
        state.write_bytes(pickle.dumps(payload))
    elif how == "altered":
        good = dump_state({"frames_done": 3})
        evil = pickle.dumps(payload)
        state.write_bytes(good[:len(good) - len(pickle.dumps({"frames_done": 3}))] + evil)
    else:
        monkeypatch.setenv("GRANDATA_KEY_FILE", str(tmp_path / "elsewhere.key"))
        state.write_bytes(_signed_evil(payload))  # signed, by another user's key
        monkeypatch.setenv("GRANDATA_KEY_FILE", str(key))
        dump_state({})  # this user's key exists, and differs
    for read in (lambda: LiveConfig(measures=["v_x"], models={}).frames_done(run), lambda: open_live(run)):
        with pytest.raises(ValueError) as err:
            read()
        msg = str(err.value)
        assert str(state) in msg and "could run code" in msg and "\n" not in msg
    assert not marker.exists()
