"""The heavy stages on every scheduler: a LocalCluster of 2 worker processes, a process pool,
threads, an address given on the command line -- the same numbers as the synchronous
scheduler, bit for bit, and the memory settings in force in every worker."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from grandata.io import load_dataset, open_run
from grandata.measures import evaluate
from grandata.models import model_file
from grandata.scheduler import WorkerSettings, chunk_cache_bytes, use_scheduler

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes (one thread each), as on a small HPC node."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=40) as lc, \
            distributed.Client(lc, set_as_default=False) as client:
        yield client


def _same(a, b) -> None:
    if isinstance(a, xr.DataTree):  # NME trees (schema 2.0): every group the same
        assert [n.path for n in a.subtree] == [n.path for n in b.subtree]
        for na, nb in zip(a.subtree, b.subtree):
            _same(na.to_dataset(inherit=False), nb.to_dataset(inherit=False))
        return
    assert list(a.data_vars) == list(b.data_vars)
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)  # NaN == NaN
        assert a[v].identical(b[v]), v  # attributes too


def test_measures_on_a_local_cluster_equal_the_synchronous_scheduler(short_demo, cluster):
    run = open_run(short_demo / "run.nc")
    # small chunks and windows: many windows, each spread over both workers
    ref = evaluate(run, chunks=250, window_chunks=3, scheduler="synchronous")
    got = evaluate(run, chunks=250, window_chunks=3, scheduler=cluster)
    _same(ref, got)
    assert set(ref.data_vars) >= {"v_x", "f_plr", "w2b0", "f_bc"}
    assert np.isfinite(ref["w2b0"].values[:-1]).all()
    # the workers really computed it, both of them: one chunk_measures task per chunk
    logs = cluster.run(lambda dask_worker: [str(t[0]) for t in dask_worker.state.log])
    per_worker = [sum("chunk_measures" in k for k in set(log)) for log in logs.values()]
    assert len(per_worker) == 2 and min(per_worker) >= 1, per_worker


def test_models_on_a_local_cluster_equal_the_synchronous_scheduler(short_demo, cluster, tmp_path):
    src = short_demo / "measures.nc"
    ref, added_ref = model_file(src, tmp_path / "sync.nc", scheduler="synchronous")
    got, added = model_file(src, tmp_path / "cluster.nc", scheduler=cluster)
    assert added == added_ref and {"dlm/v_x/nme", "uc/v_x/nme", "dlm/w2b0/nme", "uc/f_plr/nme"} <= set(added)
    _same(ref, got)
    assert ref.attrs["history"] == got.attrs["history"]
    _same(load_dataset(tmp_path / "sync.nc"), load_dataset(tmp_path / "cluster.nc"))


def test_memory_settings_travel_to_every_worker(cluster):
    with use_scheduler(cluster, settings=WorkerSettings(chunk_cache_mb=3.0)) as sch:
        assert sch.kind == "distributed" and sch.workers == 2
        caches = sch.run_on_workers(chunk_cache_bytes)
    assert caches == [3 * 2**20] * 2
    # a worker that joins later gets them too (the plugin stays registered)
    with use_scheduler(cluster, settings=WorkerSettings(chunk_cache_mb=5.0)):
        pass
    assert list(cluster.run(chunk_cache_bytes).values()) == [5 * 2**20] * 2


def test_a_process_pool_gets_the_settings_and_the_same_measures(short_demo):
    run = open_run(short_demo / "run.nc").isel(time=slice(0, 1200))
    ref = evaluate(run, ["v_x", "w2b0", "f_bc"], chunks=200, scheduler="synchronous")
    with use_scheduler("processes", 2, settings=WorkerSettings(chunk_cache_mb=2.0)) as sch:
        assert sch.run_on_workers(chunk_cache_bytes) == [2 * 2**20] * 2
        got = evaluate(run, ["v_x", "w2b0", "f_bc"], chunks=200, scheduler=sch)
    _same(ref, got)
    thr = evaluate(run, ["v_x", "w2b0", "f_bc"], chunks=200, scheduler="threads", workers=2)
    _same(ref, thr)


def test_the_cli_takes_a_scheduler_address(short_demo, cluster, tmp_path, capsys):
    from grandata.cli import main

    address = cluster.scheduler.address
    assert address.startswith("tcp://")
    out = tmp_path / "m.nc"
    code = main(["measures", str(short_demo / "run.nc"), "-o", str(out), "--only", "v_x,f_bc",
                 "--scheduler", address, "--chunk-cache-mb", "4", "-q"])
    assert code == 0, capsys.readouterr().err
    ref = evaluate(open_run(short_demo / "run.nc"), ["v_x", "f_bc"], scheduler="synchronous")
    np.testing.assert_array_equal(load_dataset(out)["f_bc"].values, ref["f_bc"].values)
    assert list(cluster.run(chunk_cache_bytes).values()) == [4 * 2**20] * 2
    nme = tmp_path / "nme.nc"
    code = main(["models", str(out), "-o", str(nme), "--only", "v_x", "--paths", "dlm",
                 "--scheduler", address, "-q"])
    assert code == 0, capsys.readouterr().err
    assert "nme" in load_dataset(nme)["dlm/v_x"].ds  # schema 2.0: one group per model output


@pytest.mark.parametrize("bad, message", [
    ("thread", "is not one of threads, synchronous, processes, local"),
    ("tcp://127.0.0.1:9", "no dask scheduler answered"),
])
def test_a_bad_scheduler_is_a_clear_error(short_demo, tmp_path, capsys, bad, message):
    from grandata.cli import main

    code = main(["measures", str(short_demo / "run.nc"), "-o", str(tmp_path / "m.nc"),
                 "--only", "v_x", "--scheduler", bad, "-q"])
    err = capsys.readouterr().err
    assert code == 1 and message in err and err.startswith("grandata measures: error:"), err
    assert not (tmp_path / "m.nc").exists()


def test_bad_workers_are_refused():
    for bad in (0, -2, 1.5, True):
        with pytest.raises(ValueError, match="workers: must be a whole number >= 1"):
            with use_scheduler("threads", bad):
                pass


def test_the_default_scheduler_is_the_threaded_one(short_demo, tmp_path):
    """``grandata measures`` without --scheduler computes on dask's threads, as before."""
    import dask

    from grandata.measures.stage import measure_file

    seen = []

    class Spy(dask.callbacks.Callback):
        def _start(self, dsk):
            seen.append(dask.config.get("scheduler"))

    with Spy():
        measure_file(short_demo / "run.nc", tmp_path / "m.nc", ["v_x"])
    assert seen and set(seen) == {"threads"}
    assert Path(tmp_path / "m.nc").exists()
