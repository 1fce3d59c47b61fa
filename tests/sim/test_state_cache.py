"""Issue 21, item 8: a damaged cached LAMMPS state is rebuilt, never handed to LAMMPS.

A restart file of the prepared-state cache (:mod:`grandata.sim.prepare`) with damaged bytes
made ``grandata simulate`` die of a segmentation fault (rc 139) on every later run. The
cache stores the state's SHA-256 beside it; a state that fails the check is prepared again,
with a note. The runs are real LAMMPS runs of a 40-particle scene, in subprocesses (a
segmentation fault would otherwise take pytest down with it).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ("[geometry]\nn_particles = 40\nwidth = 6.0\n[loading]\npreload = 0.2\n"
        "[protocol]\nframes = 30\ntransient = 20.0\n[store]\nchunk_frames = 10\n")


def simulate(scene: Path, out: Path, cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, GRANDATA_CACHE=str(cache),
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "grandata.cli", "simulate", str(scene), "-o",
                           str(out)], capture_output=True, text=True, env=env, timeout=900)


def sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def damage_middle(path: Path) -> None:
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4096] = b"\xff" * min(4096, len(data) - mid)
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", ["overwritten", "truncated", "no hash"])
def test_item8_damaged_cached_state_is_rebuilt_with_a_note(tmp_path, damage):
    from grandata.schema import validate

    scene, cache = tmp_path / "tiny.toml", tmp_path / "cache"
    scene.write_text(TINY)
    first = simulate(scene, tmp_path / "a.nc", cache)
    assert first.returncode == 0, first.stderr
    (restart,) = (cache / "states").glob("*.restart")
    meta_path = restart.with_suffix(".json")
    meta = json.loads(meta_path.read_text())
    if damage == "overwritten":
        damage_middle(restart)
    elif damage == "truncated":
        restart.write_bytes(restart.read_bytes()[: restart.stat().st_size // 3])
    else:  # a cache of an older grandata: no hash to check the state by
        meta.pop("restart_sha256", None)
        meta_path.write_text(json.dumps(meta))
    again = simulate(scene, tmp_path / "b.nc", cache)
    assert again.returncode == 0, (again.returncode, again.stderr[-2000:])
    notes = [ln for ln in again.stderr.splitlines() if "cached prepared state" in ln]
    assert len(notes) == 1 and notes[0].startswith("grandata simulate: note: "), again.stderr
    assert str(restart) in notes[0] and "preparing it again" in notes[0]
    assert ("no hash" in notes[0]) if damage == "no hash" else ("damaged" in notes[0])
    assert validate(tmp_path / "b.nc").sizes["time"] == 30
    # the rebuilt state is the one the cache now holds, with its hash
    assert json.loads(meta_path.read_text())["restart_sha256"] == sha256(restart)
    if damage == "overwritten":  # and it is used as it is by the next run
        third = simulate(scene, tmp_path / "c.nc", cache)
        assert third.returncode == 0 and "cached prepared state" not in third.stderr
