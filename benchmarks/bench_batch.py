"""Throughput of ``meshseg.batch`` on 1 and 2 workers against a plain loop.

A dataset of 200 meshes (the ``tests/data`` meshes and generated spheres,
boxes, cylinders and capsules in four formats, 80 to ~330k triangles,
mixed sizes) is segmented with the default options and outputs three ways,
in one process run:

* **loop**: a plain Python loop in this process of `read_mesh` + `segment`
  + the writers (``meshseg segment``'s own ``_segment_and_write``), after
  one file to load the kernels;
* **2 loops**: the same loop in two fresh processes at once, the files
  dealt biggest first to the less loaded one (timed once both have
  loaded the kernels): what the two cores give this work without Dask,
  the ceiling for 2 workers;
* **1 worker** and **2 workers**: ``meshseg.batch`` on a local cluster of
  that many single-threaded worker processes (started beforehand; its
  start-up time is printed apart), including the batch's warm-ups,
  hashing and ledger.

Each is run ``--rounds`` times in turn and the fastest is kept. Targets:
2 workers >= 1.7x the throughput of 1 worker; 1 worker <= 1.2x the time of
the loop.

    python benchmarks/bench_batch.py [--rounds 2] [--files 200]

``--cold`` instead checks the first run on a new machine: an empty numba
cache (a fresh ``NUMBA_CACHE_DIR``) and 2 workers; it prints each
warm-up's compiled kernels and seconds and the files' compiled kernels
(expected: the first warm-up compiles, the second loads, files compile
nothing).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import sys
import tempfile
import time

import numpy as np
import trimesh

HERE = pathlib.Path(__file__).resolve().parent
DATA = HERE.parent / "tests" / "data"


def make_dataset(root, n_files, seed=2026):
    """`n_files` meshes of mixed sizes and formats under `root`; returns their triangles."""
    from meshseg import read_mesh

    rng = np.random.default_rng(seed)
    root = pathlib.Path(root)
    (root / "data").mkdir(parents=True)
    triangles = 0
    for p in sorted(DATA.iterdir()):
        if p.suffix.lower() in (".off", ".stl", ".ply", ".obj"):
            shutil.copy(p, root / "data" / p.name)
            triangles += read_mesh(p).n_faces
    n_gen = n_files - len(list((root / "data").iterdir()))
    for i in range(n_gen):
        r = rng.random()
        if r < 0.05:  # large: 82k-328k triangles
            m = trimesh.creation.icosphere(subdivisions=int(rng.integers(6, 8)))
        elif r < 0.25:  # medium: 5k-50k
            kind = rng.integers(0, 3)
            if kind == 0:
                m = trimesh.creation.icosphere(subdivisions=int(rng.integers(4, 6)))
            elif kind == 1:
                m = trimesh.creation.box(extents=rng.uniform(0.5, 2, 3))
                for _ in range(int(rng.integers(5, 7))):
                    m = _subdivide(m)
            else:
                m = trimesh.creation.cylinder(radius=1, height=2, sections=int(rng.integers(200, 800)))
                for _ in range(2):
                    m = _subdivide(m)
        else:  # small: 80-5k
            kind = rng.integers(0, 3)
            if kind == 0:
                m = trimesh.creation.icosphere(subdivisions=int(rng.integers(1, 4)))
            elif kind == 1:
                m = trimesh.creation.capsule(height=1, radius=0.5, count=[int(rng.integers(8, 40))] * 2)
            else:
                m = trimesh.creation.box(extents=rng.uniform(0.5, 2, 3))
                for _ in range(int(rng.integers(1, 5))):
                    m = _subdivide(m)
        v = np.asarray(m.vertices) + rng.normal(scale=0.001, size=m.vertices.shape)
        mesh = trimesh.Trimesh(v, m.faces, process=False)
        folder = root / f"g{i % 7}"
        folder.mkdir(exist_ok=True)
        mesh.export(folder / f"m{i:03d}{('.stl', '.ply', '.obj', '.off')[i % 4]}")
        triangles += len(m.faces)
    return triangles


def _subdivide(m):
    return trimesh.Trimesh(*trimesh.remesh.subdivide(m.vertices, m.faces), process=False)


def plain_loop(files, outdir):
    """read_mesh + segment + writers over `files`, as ``meshseg segment`` does each."""
    import argparse as ap

    from meshseg import batching, cli, cli_commands

    options = batching.segment_options()
    for i, path in enumerate(files):
        ns = ap.Namespace(**options, input=path, outdir=os.path.join(outdir, str(i)), force=True, quiet=True)
        cli_commands._segment_and_write(ns, cli._Status(False))


_ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def two_loops(files, outdir, sizes):
    """`plain_loop` in two fresh processes at once, the files dealt biggest first to the
    less loaded one: what two cores give this work without Dask, the ceiling of 2 workers."""
    import multiprocessing as mp

    halves, load = ([], []), [0, 0]
    for path in sorted(files, key=lambda p: -sizes[p]):
        k = 0 if load[0] <= load[1] else 1
        halves[k].append(path)
        load[k] += sizes[path]
    ctx = mp.get_context("spawn")
    ready = ctx.Barrier(3)
    procs = [ctx.Process(target=_loop_process, args=(h, os.path.join(outdir, str(i)), ready))
             for i, h in enumerate(halves)]
    # one BLAS/OpenMP thread each, as Dask gives its worker processes (two
    # processes with a thread per core each would fight over the two cores)
    saved = {k: os.environ.get(k) for k in _ONE_THREAD}
    os.environ.update(_ONE_THREAD)
    try:
        for p in procs:
            p.start()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    ready.wait()  # both have imported meshseg and loaded the kernels
    t0 = time.perf_counter()
    for p in procs:
        p.join()
    if any(p.exitcode for p in procs):
        raise RuntimeError("a loop process failed")
    return time.perf_counter() - t0


def _loop_process(files, outdir, ready):
    plain_loop(files[-1:], outdir + "-warm")  # load the kernels before the clock starts
    ready.wait()
    plain_loop(files, outdir)


def files_of(root):
    return sorted(str(p) for p in pathlib.Path(root).rglob("*") if p.is_file())


def cluster(n):
    from distributed import Client

    from meshseg.batching import local_cluster

    t0 = time.perf_counter()
    c = local_cluster(n)  # the cluster `meshseg batch -j N` starts
    client = Client(c)
    client.wait_for_workers(n)
    return c, client, time.perf_counter() - t0


def cold(args):
    import meshseg

    tmp = tempfile.mkdtemp(prefix="bench-batch-cold-")
    try:
        os.environ["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba-cache")  # the workers inherit it
        make_dataset(os.path.join(tmp, "in"), 16)
        c, client, start = cluster(2)
        try:
            t0 = time.perf_counter()
            s = meshseg.batch(os.path.join(tmp, "in"), os.path.join(tmp, "out"), client=client)
            wall = time.perf_counter() - t0
        finally:
            client.close()
            c.close()
        from meshseg.ledger import read_ledger

        recs = read_ledger(s["ledger"])
        print(f"empty numba cache, 2 workers, {s['files']} files: batch {wall:.1f} s")
        for u in s["warm_ups"]:
            print(f"  warm-up on {u['worker']}: {u['compiled']} kernels compiled, {u['seconds']:.1f} s")
        print(f"  files: {sum(r['compiled'] or 0 for r in recs)} kernels compiled in all "
              f"({s['ok']} ok of {s['files']})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--files", type=int, default=200)
    ap.add_argument("--cold", action="store_true", help="the first run with an empty numba cache")
    args = ap.parse_args(argv)
    if args.cold:
        return cold(args)
    import meshseg

    tmp = tempfile.mkdtemp(prefix="bench-batch-")
    try:
        src = os.path.join(tmp, "in")
        triangles = make_dataset(src, args.files)
        files = files_of(src)
        size_of = {f: meshseg.read_mesh(f).n_faces for f in files}
        sizes = sorted(size_of.values())
        print(f"{len(files)} files, {triangles:,} triangles (median {sizes[len(sizes) // 2]:,}, "
              f"largest {sizes[-1]:,}); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        plain_loop(files[:1], os.path.join(tmp, "warm"))  # this process's kernels
        clusters = {n: cluster(n) for n in (1, 2)}
        for n, (_, _, start) in clusters.items():
            print(f"local cluster of {n} worker(s) started in {start:.1f} s (not counted below)")
        best = {}
        for r in range(args.rounds):
            for name in ("loop", "2 loops", "1 worker", "2 workers"):
                out = os.path.join(tmp, f"out-{r}-{name.replace(' ', '')}")
                t0 = time.perf_counter()
                if name == "2 loops":
                    sec = two_loops(files, out, size_of)  # timed from both loops' start
                else:
                    if name == "loop":
                        plain_loop(files, out)
                    else:
                        s = meshseg.batch(src, out, client=clusters[int(name[0])][1])
                        assert s["ok"] == len(files), s["failed"][:3]
                    sec = time.perf_counter() - t0
                best[name] = min(best.get(name, sec), sec)
                print(f"round {r + 1}: {name:<9} {sec:7.2f} s  {triangles / sec:10,.0f} triangles/s")
                shutil.rmtree(out, ignore_errors=True)
        for c, client, _ in clusters.values():
            client.close()
            c.close()
        print()
        print(f"fastest: loop {best['loop']:.2f} s, 2 loops {best['2 loops']:.2f} s, "
              f"1 worker {best['1 worker']:.2f} s, 2 workers {best['2 workers']:.2f} s")
        print(f"2 loops / loop throughput:       {best['loop'] / best['2 loops']:.2f}x "
              "(what two cores give this work without Dask)")
        print(f"2 workers / 1 worker throughput: {best['1 worker'] / best['2 workers']:.2f}x (target >= 1.7)")
        print(f"1 worker / loop time:            {best['1 worker'] / best['loop']:.2f}x (target <= 1.2)")
        print(f"load average after: {os.getloadavg()[0]:.1f}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
