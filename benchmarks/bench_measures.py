"""Benchmark of grandata.measures against its peers, on realistic force networks.

Run: ``.venv/bin/python benchmarks/bench_measures.py [--run RUN.nc] [--quick]``

Prints one side-by-side table and writes ``benchmarks/results/measures.json``:

* per-frame milliseconds (medians over frames) of the contact validation, PD0, f_plr,
  f_bc, n_contacts and W2B0: grandata against gudhi (PD0: ``SimplexTree.insert_batch`` +
  ``persistence``), networkx (f_plr: a union-find over the DFN edges sorted by weight, with
  ``networkx.utils.UnionFind``), numpy (f_bc: ``np.isin`` on edge keys), POT
  (``gudhi.wasserstein.wasserstein_distance`` on (death, birth)-flipped diagrams) and a
  dense ``scipy.optimize.linear_sum_assignment`` (W2);
* the maximum relative error of grandata's W2 against POT over the benchmarked pairs;
* the whole-run extrapolation to 5e5 frames on 2 cores (from the per-frame sums, and from
  the measured end-to-end ``compute(...).load()`` throughput on 2 threads);
* the peak RSS and wall time of the ``grandata measures`` verb on synthetic netCDF runs of
  two lengths (a small layer at 2,000 and 20,000 frames) and on a 2,000-frame run of the
  paper's size.

Frames: until real DEM frames exist, a synthetic, paper-sized layer (``--n-side 50``:
2,500 disks on a jittered triangular lattice, periodic in x, Delaunay contacts pruned to
1.76 per disk, i.e. ~4,400 system contacts, plus contacts with a bottom and a top wall
row), exponential normal forces of mean 1; consecutive frames multiply the forces by
``exp(N(0, 0.02))`` and break/make 3 contacts (a stick-regime step). ``--run RUN.nc``
takes the first frames of a real run instead.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import grandata.measures as M  # noqa: E402
from grandata.measures.contacts import f_bc_frames, n_contacts_frames  # noqa: E402
from grandata.measures.network import as_contact_block  # noqa: E402
from grandata.measures.percolation import f_plr_frames  # noqa: E402
from grandata.measures.persistence import pd0_frames  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
N_RUN = 500_000
CORES = 2


# --------------------------------------------------------------------------- frames


class SyntheticLayer:
    """A paper-like sheared layer: periodic-x jittered triangular lattice between walls."""

    def __init__(self, n_side: int = 50, contacts_per_disk: float = 1.76, seed: int = 0,
                 noise: float = 0.02, n_break: int = 3, n_make: int = 3) -> None:
        from scipy.spatial import Delaunay

        self.rng = np.random.default_rng(seed)
        rng = self.rng
        self.noise, self.n_break, self.n_make = noise, n_break, n_make
        n = n_side * n_side
        L = float(n_side)
        gx, gy = np.meshgrid(np.arange(n_side, dtype=float), np.arange(n_side, dtype=float))
        gx = gx + 0.5 * (np.arange(n_side)[:, None] % 2)
        pts = np.column_stack([gx.ravel(), gy.ravel() * np.sqrt(3) / 2])
        pts += rng.normal(scale=0.18, size=pts.shape)
        pts[:, 0] %= L
        row = np.repeat(np.arange(n_side), n_side)
        # periodic Delaunay: triangulate with images of the points near x = 0 and x = L
        near_l = np.flatnonzero(pts[:, 0] < 3.0)
        near_r = np.flatnonzero(pts[:, 0] > L - 3.0)
        aug = np.concatenate([pts, pts[near_l] + [L, 0.0], pts[near_r] - [L, 0.0]])
        ids = np.concatenate([np.arange(n), near_l, near_r])
        s = Delaunay(aug).simplices
        e = np.concatenate([s[:, [0, 1]], s[:, [1, 2]], s[:, [0, 2]]])
        e = ids[e]
        e = e[e[:, 0] != e[:, 1]]
        e.sort(axis=1)
        e = np.unique(e, axis=0)
        dx = np.abs(pts[e[:, 0], 0] - pts[e[:, 1], 0])
        dx = np.minimum(dx, L - dx)
        length = np.hypot(dx, pts[e[:, 0], 1] - pts[e[:, 1], 1])
        e = e[length < 2.0]
        length = length[length < 2.0]
        # walls: one row below, one above; each boundary-row disk touches one wall disk
        nw = n_side
        bottom = n + np.arange(nw)
        top = n + nw + np.arange(nw)
        wx = (np.arange(nw) + 0.25) % L
        sys_b = np.flatnonzero(row == 0)
        sys_t = np.flatnonzero(row == n_side - 1)
        wall_e = np.concatenate([
            np.column_stack([sys_b, bottom[np.round(pts[sys_b, 0] - 0.25).astype(int) % nw]]),
            np.column_stack([sys_t, top[np.round(pts[sys_t, 0] - 0.25).astype(int) % nw]]),
        ])
        self.n_system = n
        self.n = n + 2 * nw
        self.box_width = L
        self.role = np.concatenate([np.zeros(n), np.ones(nw), 2 * np.ones(nw)]).astype(np.int8)
        self.radius = np.where(rng.random(self.n) < 0.25, 0.625, 0.5) * 0.8
        self.radius[n:] = 0.4
        self.x = np.concatenate([pts[:, 0], wx, wx])
        self.y = np.concatenate([pts[:, 1], np.full(nw, -np.sqrt(3) / 2),
                                 np.full(nw, n_side * np.sqrt(3) / 2)])
        self.pool = e
        score = length * rng.uniform(0.7, 1.3, size=len(e))
        n_keep = min(len(e), int(round(contacts_per_disk * n)))
        self.active = np.zeros(len(e), bool)
        self.active[np.argsort(score)[:n_keep]] = True
        self.w = np.where(self.active, rng.exponential(1.0, size=len(e)), 0.0)
        self.wall_e = wall_e
        self.wall_w = rng.exponential(1.0, size=len(wall_e))
        self.max_contacts = n_keep + len(wall_e) + 8
        self.wall_pos = 0.0

    def step(self) -> None:
        """Advance one output frame (force noise, a few broken and new contacts)."""
        rng = self.rng
        act = np.flatnonzero(self.active)
        self.w[act] *= np.exp(rng.normal(scale=self.noise, size=act.size))
        self.wall_w *= np.exp(rng.normal(scale=self.noise, size=self.wall_w.size))
        brk = rng.choice(act, size=self.n_break, replace=False)
        self.active[brk] = False
        self.w[brk] = 0.0
        free = np.flatnonzero(~self.active)
        mk = rng.choice(free, size=self.n_make, replace=False)
        self.active[mk] = True
        self.w[mk] = rng.exponential(1.0, size=mk.size)
        jit = rng.normal(scale=1e-3, size=self.n) * (self.role == 0)
        self.x = (self.x + jit) % self.box_width
        self.wall_pos += 1.5e-3 * 0.2

    def frame(self) -> dict[str, np.ndarray]:
        """Contacts of the current frame, unpadded, sorted by (i, j)."""
        act = np.flatnonzero(self.active)
        ci = np.concatenate([self.pool[act, 0], self.wall_e[:, 0]])
        cj = np.concatenate([self.pool[act, 1], self.wall_e[:, 1]])
        fn = np.concatenate([self.w[act], self.wall_w])
        lo, hi = np.minimum(ci, cj), np.maximum(ci, cj)
        o = np.lexsort((hi, lo))
        return {"contact_i": lo[o], "contact_j": hi[o], "fn": fn[o]}

    def attrs(self) -> dict[str, float | int | str]:
        return {"k_n": np.pi**2 / 2, "k_t": 6 / 7 * np.pi**2 / 2, "mu": 0.7, "mu_wall": 2.0,
                "e_n": 0.5, "dt": 0.02, "output_every": 10, "pressure": 0.02,
                "v_spring": 1.5e-3, "k_spring": np.pi**2 / 800,
                "box_width": self.box_width, "periodic_x": 1,
                "source": "benchmarks/bench_measures.py synthetic layer"}

    def dataset(self, n_frames: int) -> xr.Dataset:
        """``n_frames`` frames as an in-memory raw run."""
        S = self.max_contacts
        ci = np.full((n_frames, S), -1, np.int32)
        cj = np.full((n_frames, S), -1, np.int32)
        fn = np.full((n_frames, S), np.nan)
        nc = np.zeros(n_frames, np.int32)
        xs = np.empty((n_frames, self.n))
        for t in range(n_frames):
            if t:
                self.step()
            f = self.frame()
            k = f["fn"].size
            ci[t, :k], cj[t, :k], fn[t, :k], nc[t] = f["contact_i"], f["contact_j"], f["fn"], k
            xs[t] = self.x
        time_ = np.arange(n_frames) * 0.2
        at = dict(units="1", long_name="-")
        return xr.Dataset(
            {"radius": ("particle", self.radius, at), "role": ("particle", self.role, at),
             "x": (("time", "particle"), xs, at),
             "wall_vx": ("time", np.full(n_frames, 1.5e-3), at),
             "wall_x": ("time", 1.5e-3 * time_, at), "n_contacts": ("time", nc, at),
             "contact_i": (("time", "contact"), ci, at),
             "contact_j": (("time", "contact"), cj, at),
             "fn": (("time", "contact"), fn, {"units": "m d tau_c-2", "long_name": "fn"})},
            coords={"time": ("time", time_, {"units": "tau_c", "long_name": "time"})},
            attrs=self.attrs(),
        )

    def write(self, path: Path, n_frames: int, chunk_frames: int = 100) -> Path:
        """Stream ``n_frames`` frames to a raw netCDF run with grandata.io.RunWriter."""
        from grandata.io import RunWriter

        with RunWriter(path, radius=self.radius, mass=np.ones(self.n), role=self.role,
                       attrs=self.attrs(), max_contacts=self.max_contacts,
                       chunk_frames=chunk_frames) as w:
            for t in range(n_frames):
                if t:
                    self.step()
                f = self.frame()
                w.append(time=t * 0.2, x=self.x, y=self.y, wall_x=self.wall_pos,
                         wall_y=self.y[-1], wall_vx=1.5e-3, wall_vy=0.0,
                         spring_x=self.wall_pos + 1.0, **f)
        return path


def load_real(path: str, n_frames: int) -> xr.Dataset:
    """The first ``n_frames`` frames of a real run, in memory."""
    from grandata.io import open_run

    ds = open_run(path)
    keep = ["radius", "role", "x", "wall_vx", "wall_x", "n_contacts", "contact_i",
            "contact_j", "fn"]
    return ds[keep].isel(time=slice(0, n_frames)).load()


# --------------------------------------------------------------------------- peers


def gudhi_pd0(i, j, w):
    import gudhi

    st = gudhi.SimplexTree()
    if len(w):
        st.insert_batch(np.vstack([i, j]), -w)  # vertices get -max incident weight
    st.compute_persistence(min_persistence=-1.0)
    iv = st.persistence_intervals_in_dimension(0)
    b = -iv[:, 0]
    d = np.where(np.isinf(iv[:, 1]), 0.0, -iv[:, 1])
    keep = b != d
    return np.column_stack([b[keep], d[keep]])


def networkx_f_plr(e0, e1, x, radius, role, L):
    """f_plr by networkx.utils.UnionFind over Python-merged DFN edges."""
    from networkx.utils import UnionFind

    dfn = {k: abs(e1.get(k, 0.0) - w) for k, w in e0.items()}
    for k, w in e1.items():
        if k not in e0:
            dfn[k] = w
    side = {}
    for p in np.flatnonzero(role == 0):
        s = (1 if x[p] < radius[p] else 0) | (2 if x[p] > L - radius[p] else 0)
        if s:
            side[int(p)] = s
    uf = UnionFind()
    flags = dict(side)
    for (a, b), w in sorted(dfn.items(), key=lambda kv: -kv[1]):
        if abs(x[a] - x[b]) > L / 2:
            continue
        ra, rb = uf[a], uf[b]
        if ra == rb:
            continue
        f = flags.get(ra, 0) | flags.get(rb, 0)
        uf.union(a, b)
        flags[uf[a]] = f
        if f == 3:
            return w
    return np.nan


def sort_dgm(d):
    d = np.asarray(d, float).reshape(-1, 2)
    return d[np.lexsort((d[:, 1], d[:, 0]))]


def numpy_f_bc(i0, j0, w0, i1, j1, n):
    k0 = i0 * n + j0
    k1 = i1 * n + j1
    return float(w0[~np.isin(k0, k1)].sum())


def scipy_w2(a, b):
    from scipy.optimize import linear_sum_assignment

    n, m = len(a), len(b)
    da = (a[:, 0] - a[:, 1]) / 2
    db = (b[:, 0] - b[:, 1]) / 2
    c = np.full((n + m, m + n), np.inf)
    c[:n, :m] = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2) ** 2
    c[np.arange(n), m + np.arange(n)] = da**2
    c[n + np.arange(m), np.arange(m)] = db**2
    c[n:, m:] = 0.0
    r, k = linear_sum_assignment(c)
    return float(np.sqrt(c[r, k].sum()))


def pot_w2(a, b):
    from gudhi.wasserstein import wasserstein_distance

    return float(wasserstein_distance(a[:, ::-1], b[:, ::-1], order=2.0, internal_p=np.inf))


# --------------------------------------------------------------------------- timing


def per_frame(fn, items) -> list[float]:
    """Wall time (ms) of ``fn(item)`` for every item."""
    out = []
    for it in items:
        t0 = time.perf_counter()
        fn(it)
        out.append((time.perf_counter() - t0) * 1e3)
    return out


def med(v) -> float:
    return float(np.median(v)) if len(v) else float("nan")


def bench_frames(ds: xr.Dataset, n_pot: int, n_scipy: int) -> dict:
    role = np.asarray(ds["role"].values, np.int64)
    radius = np.asarray(ds["radius"].values, float)
    L = float(ds.attrs["box_width"])
    nt = ds.sizes["time"]
    n = role.size
    frames = np.arange(nt)
    args = (ds["contact_i"].values, ds["contact_j"].values, ds["fn"].values,
            ds["n_contacts"].values, n, frames, ds["time"].values)
    ci, cj, fn, nc = as_contact_block(*args)  # also warms up numba
    x = ds["x"].values
    sysmask = role == 0

    def fn_edges(t):
        k = nc[t]
        a, b, w = ci[t, :k], cj[t, :k], fn[t, :k]
        m = sysmask[a] & sysmask[b]
        return a[m], b[m], w[m]

    edges = [fn_edges(t) for t in range(nt)]
    n_sys_contacts = float(np.mean([len(e[2]) for e in edges]))
    pairs = list(range(nt - 1))
    # warm-up of every kernel on the first frames
    pd0_frames(ci[:2], cj[:2], fn[:2], nc[:2], role)
    f_plr_frames(ci[:2], cj[:2], fn[:2], nc[:2], x[:2], radius, role, L, True)
    f_bc_frames(ci[:2], cj[:2], fn[:2], nc[:2], role)
    n_contacts_frames(ci[:2], cj[:2], nc[:2], role)
    r = {}
    r["validate"] = per_frame(lambda t: as_contact_block(
        args[0][t:t + 1], args[1][t:t + 1], args[2][t:t + 1], args[3][t:t + 1], n,
        frames[t:t + 1], args[6][t:t + 1]), range(nt))
    dgms = []
    r["pd0"] = per_frame(lambda t: dgms.append(pd0_frames(ci[t:t + 1], cj[t:t + 1], fn[t:t + 1],
                                                          nc[t:t + 1], role)[0]), range(nt))
    gd = []
    r["pd0_gudhi"] = per_frame(lambda t: gd.append(gudhi_pd0(*edges[t])), range(nt))
    pd_equal = all(np.array_equal(sort_dgm(a), sort_dgm(b)) for a, b in zip(dgms, gd))
    r["f_plr"] = per_frame(lambda t: f_plr_frames(ci[t:t + 2], cj[t:t + 2], fn[t:t + 2], nc[t:t + 2],
                                                  x[t:t + 2], radius, role, L, True), pairs)
    dicts = [{(int(a), int(b)): float(w) for a, b, w in zip(*e)} for e in edges]
    ours_plr = f_plr_frames(ci, cj, fn, nc, x, radius, role, L, True)
    nx_plr = []
    r["f_plr_networkx"] = per_frame(
        lambda t: nx_plr.append(networkx_f_plr(dicts[t], dicts[t + 1], x[t], radius, role, L)),
        pairs[: min(len(pairs), 20)])
    plr_equal = bool(np.array_equal(ours_plr[: len(nx_plr)], np.asarray(nx_plr), equal_nan=True))
    r["f_bc"] = per_frame(lambda t: f_bc_frames(ci[t:t + 2], cj[t:t + 2], fn[t:t + 2],
                                                nc[t:t + 2], role), pairs)
    r["f_bc_numpy"] = per_frame(lambda t: numpy_f_bc(edges[t][0], edges[t][1], edges[t][2],
                                                     edges[t + 1][0], edges[t + 1][1], n), pairs)
    r["n_contacts"] = per_frame(lambda t: n_contacts_frames(ci[t:t + 1], cj[t:t + 1],
                                                            nc[t:t + 1], role), range(nt))
    # W2: ours over the whole sequence (it may warm-start), POT and scipy per pair
    M.wasserstein(dgms[0], dgms[1])
    t0 = time.perf_counter()
    w_ours = M.wasserstein_consecutive(dgms)
    w_ours_ms = (time.perf_counter() - t0) * 1e3 / max(len(pairs), 1)
    r["w2_ours_cold"] = per_frame(lambda t: M.wasserstein(dgms[t], dgms[t + 1]),
                                  pairs[: min(len(pairs), 20)])
    w_pot = []
    r["w2_pot"] = per_frame(lambda t: w_pot.append(pot_w2(dgms[t], dgms[t + 1])), pairs[:n_pot])
    w_sp = []
    r["w2_scipy"] = per_frame(lambda t: w_sp.append(scipy_w2(dgms[t], dgms[t + 1])),
                              pairs[:n_scipy])
    rel = np.abs(w_ours[: len(w_pot)] - np.asarray(w_pot)) / np.maximum(np.asarray(w_pot), 1e-300)
    rel_sp = np.abs(w_ours[: len(w_sp)] - np.asarray(w_sp)) / np.asarray(w_sp)
    return {
        "frames": nt,
        "particles": n,
        "system_contacts_mean": n_sys_contacts,
        "pd0_points_mean": float(np.mean([len(d) for d in dgms])),
        "ms": {k: med(v) for k, v in r.items()} | {"w2_ours": w_ours_ms},
        "samples": {k: len(v) for k, v in r.items()} | {"w2_ours": len(pairs)},
        "pd0_equal_gudhi": bool(pd_equal),
        "f_plr_equal_networkx": plr_equal,
        "w2_max_rel_err_vs_pot": float(rel.max()) if rel.size else None,
        "w2_max_rel_err_vs_scipy": float(rel_sp.max()) if rel_sp.size else None,
    }


def bench_compute(ds: xr.Dataset) -> dict:
    """End-to-end ``compute(ds).load()`` (threads, 2 workers), in memory: frames/s."""
    import dask

    M.compute(ds.isel(time=slice(0, 4))).load()
    nt = ds.sizes["time"]
    chunk = max(2, nt // 4)
    with dask.config.set(scheduler="threads", num_workers=CORES):
        t0 = time.perf_counter()
        M.compute(ds, chunks=chunk).load()
        dt = time.perf_counter() - t0
    return {"frames": nt, "chunk_frames": chunk, "seconds": dt, "frames_per_s": nt / dt}


def peak_rss_of_verb(run: Path, out: Path, extra: list[str] = ()) -> dict:
    """Peak RSS (MB) and wall time of ``grandata measures`` in a fresh process."""
    code = (
        "import resource, subprocess, sys, time\n"
        "t0 = time.perf_counter()\n"
        "rc = subprocess.call(sys.argv[1:], stdout=subprocess.DEVNULL)\n"
        "dt = time.perf_counter() - t0\n"
        "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, dt)\n"
    )
    cmd = [sys.executable, "-c", code, sys.executable, "-m", "grandata.cli", "measures",
           str(run), "-o", str(out), "--no-progress", "--force", *extra]
    res = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=ROOT)
    rc, kb, dt = res.stdout.split()
    if int(rc) != 0:
        raise RuntimeError(f"grandata measures failed on {run}: {res.stderr}")
    return {"peak_rss_mb": int(kb) / 1024, "seconds": float(dt)}


def bench_memory(tmp: Path, lengths: list[int], n_side_small: int, n_side_big: int,
                 big_frames: int) -> list[dict]:
    out = []
    for n_side, frames in [(n_side_small, f) for f in lengths] + ([(n_side_big, big_frames)]
                                                                  if big_frames else []):
        layer = SyntheticLayer(n_side=n_side, seed=3)
        path = tmp / f"run_{n_side}_{frames}.nc"
        t0 = time.perf_counter()
        layer.write(path, frames)
        wt = time.perf_counter() - t0
        res = peak_rss_of_verb(path, tmp / f"m_{n_side}_{frames}.nc")
        res.update(frames=frames, particles=layer.n, contact_slots=layer.max_contacts,
                   run_file_mb=path.stat().st_size / 2**20, write_seconds=wt,
                   frames_per_s=frames / res["seconds"])
        print(f"  memory: {frames:>6} frames x {layer.n} particles: peak RSS "
              f"{res['peak_rss_mb']:.0f} MB, {res['seconds']:.1f} s", flush=True)
        out.append(res)
        path.unlink()
    return out


# --------------------------------------------------------------------------- report


def table(fr: dict, comp: dict, mem: list[dict]) -> str:
    ms = fr["ms"]
    rows = [
        ("contact validation", ms["validate"], None, None),
        ("PD0", ms["pd0"], ms["pd0_gudhi"], "gudhi SimplexTree"),
        ("f_plr", ms["f_plr"], ms["f_plr_networkx"], "networkx UnionFind"),
        ("f_bc", ms["f_bc"], ms["f_bc_numpy"], "numpy isin"),
        ("n_contacts", ms["n_contacts"], None, None),
        ("W2B0, consecutive pairs (ours: mean of the sequence)", ms["w2_ours"], ms["w2_pot"],
         "POT (gudhi.wasserstein)"),
        ("W2B0, single pair (ours: wasserstein())", ms["w2_ours_cold"], ms["w2_scipy"],
         "scipy linear_sum_assignment"),
    ]
    lines = [
        f"frames: {fr['frames']} x {fr['particles']} particles, "
        f"{fr['system_contacts_mean']:.0f} system contacts, "
        f"{fr['pd0_points_mean']:.0f} PD0 points per frame",
        "",
        "| measure | grandata ms/frame | peer ms/frame | peer/grandata | peer |",
        "|---|---:|---:|---:|---|",
    ]
    for name, ours, peer, pname in rows:
        ratio = f"{peer / ours:.1f}x" if peer is not None and ours > 0 else ""
        peer_s = f"{peer:.3f}" if peer is not None else ""
        lines.append(f"| {name} | {ours:.3f} | {peer_s} | {ratio} | {pname or ''} |")
    total = ms["validate"] * 4 + ms["pd0"] + ms["f_plr"] + ms["f_bc"] + ms["n_contacts"] + ms["w2_ours"]
    total_pot = total - ms["w2_ours"] + ms["w2_pot"]
    lines += [
        "",
        f"checks: PD0 == gudhi on every frame: {fr['pd0_equal_gudhi']}; f_plr == networkx: "
        f"{fr['f_plr_equal_networkx']}; W2 max rel. error vs POT: {fr['w2_max_rel_err_vs_pot']:.2e} "
        f"({fr['samples']['w2_pot']} pairs), vs scipy: {fr['w2_max_rel_err_vs_scipy']:.2e}",
        "",
        f"whole run, {N_RUN:.0e} frames on {CORES} cores (compute only, from the per-frame "
        f"medians; validation counted once per measure reading contacts):",
        f"- grandata, all default measures: {total:.2f} ms/frame -> "
        f"{total * N_RUN / CORES / 3.6e6:.2f} h",
        f"- same with POT for W2B0: {total_pot:.2f} ms/frame -> "
        f"{total_pot * N_RUN / CORES / 3.6e6:.2f} h",
        f"- measured end-to-end compute(...).load() on {CORES} threads (in memory, "
        f"{comp['frames']} frames): {comp['frames_per_s']:.0f} frames/s -> "
        f"{N_RUN / comp['frames_per_s'] / 3600:.2f} h",
    ]
    if mem:
        lines += ["", "`grandata measures` verb, default options (all default measures; file "
                  "chunks of 100 frames, merged up to ~8 MiB in flight, evaluated 6 chunks "
                  "at a time on 2 threads); peak RSS of the whole process (ru_maxrss):",
                  "", "| frames | particles | run file MB | peak RSS MB | wall s | frames/s |",
                  "|---:|---:|---:|---:|---:|---:|"]
        for m in mem:
            lines.append(f"| {m['frames']} | {m['particles']} | {m['run_file_mb']:.0f} | "
                         f"{m['peak_rss_mb']:.0f} | {m['seconds']:.1f} | {m['frames_per_s']:.0f} |")
        big = max(mem, key=lambda m: (m["particles"], m["frames"]))
        lines += ["", f"- verb end to end (read, validate, compute, write) at {big['particles']} "
                      f"particles: {big['frames_per_s']:.0f} frames/s -> {N_RUN:.0e} frames in "
                      f"{N_RUN / big['frames_per_s'] / 3600:.2f} h on {CORES} cores"]
    return "\n".join(lines)


def _revision() -> str:
    """Commit of the checkout, with '+dirty' if grandata/ has uncommitted changes."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "grandata"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", help="take the benchmark frames from this raw run")
    p.add_argument("--frames", type=int, default=60, help="frames for the per-frame timings")
    p.add_argument("--n-side", type=int, default=50, help="synthetic layer: disks per side")
    p.add_argument("--pot-pairs", type=int, default=30)
    p.add_argument("--scipy-pairs", type=int, default=8)
    p.add_argument("--memory-lengths", default="2000,20000",
                   help="frames of the small synthetic runs for the memory check ('' to skip)")
    p.add_argument("--memory-n-side", type=int, default=20)
    p.add_argument("--memory-big-frames", type=int, default=2000,
                   help="frames of the paper-size run for the memory check (0 to skip)")
    p.add_argument("--quick", action="store_true", help="few frames, no memory check")
    p.add_argument("--no-save", action="store_true")
    a = p.parse_args(argv)
    if a.quick:
        a.frames, a.pot_pairs, a.scipy_pairs, a.memory_lengths, a.memory_big_frames = 12, 5, 2, "", 0
    if a.run:
        ds = load_real(a.run, a.frames)
        source = f"real run {a.run}"
    else:
        ds = SyntheticLayer(n_side=a.n_side, seed=0).dataset(a.frames)
        source = f"synthetic layer n_side={a.n_side}"
    print(f"frames from {source}", flush=True)
    fr = bench_frames(ds, a.pot_pairs, a.scipy_pairs)
    comp = bench_compute(ds)
    lengths = [int(s) for s in a.memory_lengths.split(",") if s.strip()]
    mem = []
    if lengths or a.memory_big_frames:
        with tempfile.TemporaryDirectory(dir=os.environ.get("TMPDIR")) as tmp:
            mem = bench_memory(Path(tmp), lengths, a.memory_n_side, a.n_side, a.memory_big_frames)
    text = table(fr, comp, mem)
    print(text)
    if not a.no_save:
        RESULTS.mkdir(parents=True, exist_ok=True)
        doc = {"benchmark": "measures", "source": source, "revision": _revision(),
               "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "platform": platform.platform()},
               "date": time.strftime("%Y-%m-%d %H:%M:%S"),
               "frames": fr, "compute": comp, "memory": mem,
               "extrapolation_hours_5e5_frames_2_cores": {
                   "from_medians": (fr["ms"]["validate"] * 4 + fr["ms"]["pd0"] + fr["ms"]["f_plr"]
                                    + fr["ms"]["f_bc"] + fr["ms"]["n_contacts"]
                                    + fr["ms"]["w2_ours"]) * N_RUN / CORES / 3.6e6,
                   "from_end_to_end": N_RUN / comp["frames_per_s"] / 3600}}
        (RESULTS / "measures.json").write_text(json.dumps(doc, indent=1))
        (RESULTS / "measures.md").write_text(
            "# grandata.measures benchmark\n\n"
            f"`{Path(sys.executable).name} benchmarks/bench_measures.py` — {source}, "
            f"{os.cpu_count()} cores, medians, revision {doc['revision']}.\n\n" + text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
