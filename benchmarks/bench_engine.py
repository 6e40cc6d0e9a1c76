"""Speed and memory of meshseg stages 1+2 against trimesh's adjacency.

For each mesh, in one run on the same machine: the seconds of
``meshseg.segment(..., trim_angle=None)`` (stages 1 and 2 from arrays,
normals and adjacency included) beside trimesh's ``face_adjacency`` +
``face_adjacency_angles`` on a fresh ``Trimesh`` of the same arrays, their
ratio, and the peak memory ``segment`` allocates above its input arrays
(numba's allocations bypass ``tracemalloc``, so the peak is read from the
kernel: each mesh runs in a fresh process, which after building the mesh
and compiling resets its high-water mark through ``/proc/self/clear_refs``
and reports ``VmHWM - VmRSS`` around one ``segment`` call, after handing
the memory it freed earlier back to the OS).

With ``--rounds R`` the meshes' processes run R times in turn (82k, 1.31M,
82k, 1.31M, ...), so that a change in the machine's load between them
touches every mesh alike; each table row is then the mesh's fastest round
(its peak memory the largest of any round), and the growth of the time per
face from 82k to 1.31M faces is printed for every round beside the one of
the fastest times.

``--latency`` also prints this machine's random-access latency against
working-set size (a pointer chase through one int64 per 64-byte line, in
random order), which sets how the time per face grows: the arrays the
stage-1 merge loop reads in random order take about 115 bytes a face
(links, member lists, region records, normals, hull pool), 9.5 MB at 82k
faces and 150 MB at 1.31M.

Run: ``python benchmarks/bench_engine.py [--repeat 3] [--rounds 1] [--trim] [--latency]``.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np


def noisy(mesh, x, seed):
    """Isotropic Gaussian vertex noise, sigma = x/100 of the mean edge length."""
    v = np.array(mesh.vertices, dtype=np.float64)
    e = mesh.edges_unique
    mean_edge = float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())
    rng = np.random.default_rng(seed)
    return v + rng.normal(scale=x / 100.0 * mean_edge, size=v.shape), np.array(mesh.faces, dtype=np.int64)


def make(name):
    import trimesh

    if name.startswith("icosphere"):
        sub = int(name[len("icosphere") :])
        return noisy(trimesh.creation.icosphere(subdivisions=sub), 5.0, 0)
    if name == "box400k":
        return _box_about(400_000)
    raise ValueError(name)


def _box_about(target):
    """A unit box with each side an n x n grid of 2 n^2 triangles, 12 n^2 total."""
    import trimesh

    n = int(round((target / 12) ** 0.5))
    grid = np.linspace(-0.5, 0.5, n + 1)
    verts, faces = [], []
    off = 0
    for axis in range(3):
        for side in (-0.5, 0.5):
            u, w = np.meshgrid(grid, grid, indexing="ij")
            p = np.zeros((n + 1, n + 1, 3))
            others = [a for a in range(3) if a != axis]
            p[..., axis] = side
            p[..., others[0]] = u
            p[..., others[1]] = w
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + off
            a = idx[:-1, :-1].ravel()
            b = idx[1:, :-1].ravel()
            c = idx[1:, 1:].ravel()
            d = idx[:-1, 1:].ravel()
            t = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
            # Outward winding: flip where the grid's normal points inwards.
            nrm = np.cross(p.reshape(-1, 3)[t[0, 1] - off] - p.reshape(-1, 3)[t[0, 0] - off],
                           p.reshape(-1, 3)[t[0, 2] - off] - p.reshape(-1, 3)[t[0, 0] - off])
            if nrm[axis] * side < 0:
                t = t[:, ::-1]
            verts.append(p.reshape(-1, 3))
            faces.append(t)
            off += (n + 1) ** 2
    mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
    mesh.merge_vertices()
    return noisy(mesh, 5.0, 0)


def run_one(name, repeat, trim):
    import trimesh

    import meshseg

    v, f = make(name)
    kw = {} if trim else {"trim_angle": None}
    # Warm-up on a small mesh compiles (or loads) every kernel.
    t0 = time.perf_counter()
    meshseg.segment(*_small(), **kw)
    compile_s = time.perf_counter() - t0
    peak = _peak_bytes(lambda: meshseg.segment(v, f, **kw))
    ms, tm = [], []
    best_stages = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        seg = meshseg.segment(v, f, **kw)
        ms.append(time.perf_counter() - t0)
        if ms[-1] == min(ms):
            best_stages = dict(seg.stage_seconds)
        t0 = time.perf_counter()
        mesh = trimesh.Trimesh(v, f, process=False)
        mesh.face_adjacency
        mesh.face_adjacency_angles
        tm.append(time.perf_counter() - t0)
        del mesh
    return {
        "mesh": name,
        "faces": int(f.shape[0]),
        "meshseg_s": min(ms),
        "trimesh_s": min(tm),
        "ratio": min(ms) / min(tm),
        # Stage seconds of the fastest run.
        "stage_s": best_stages,
        "regions": dict(seg.stage_region_counts),
        "peak_bytes_per_face": peak / f.shape[0],
        "first_call_s": compile_s,
    }


def _status_kb(field):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def _peak_bytes(fn):
    """Peak resident memory `fn` adds above what the process holds before it.

    Memory the process freed earlier (building the mesh, the warm-up call)
    is first returned to the OS (glibc's ``malloc_trim``): otherwise `fn`
    could reuse it without the resident set growing, and the peak would
    read low by however much the allocator happened to hold.
    """
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass  # not glibc: the peak may read low
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")  # reset VmHWM to the current VmRSS
    base = _status_kb("VmRSS")
    result = fn()
    peak = _status_kb("VmHWM")
    del result
    return (peak - base) * 1024


@functools.cache
def _chase():
    """The pointer chase of `latency_ns`, compiled once per process."""
    from numba import njit

    @njit
    def chase(nxt, steps):
        x = 0
        for _ in range(steps):
            x = nxt[x]
        return x

    return chase


def latency_ns(megabytes, steps=2_000_000, seed=0):
    """Nanoseconds per dependent load of a random cyclic walk over `megabytes`."""
    chase = _chase()
    lines = max(2, int(megabytes * 2**20 // 64))
    order = np.random.default_rng(seed).permutation(lines)
    succ = np.empty(lines, dtype=np.int64)
    succ[order] = np.roll(order, -1)
    walk = np.zeros(lines * 8, dtype=np.int64)  # one used int64 per 64-byte line
    walk[::8] = succ * 8
    chase(walk, 1000)
    t0 = time.perf_counter()
    chase(walk, steps)
    return (time.perf_counter() - t0) / steps * 1e9


def _small():
    import trimesh

    return noisy(trimesh.creation.icosphere(subdivisions=2), 5.0, 1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trim", action="store_true", help="include stage 3 in the meshseg time")
    ap.add_argument("--rounds", type=int, default=1, help="run every mesh's process this many times, in turn")
    ap.add_argument("--meshes", nargs="*", default=["icosphere6", "icosphere7", "icosphere8", "box400k"])
    ap.add_argument("--latency", action="store_true", help="also print the random-access latency by working-set size")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one, args.repeat, args.trim)))
        return 0
    rows = []
    # First-call cost with an empty numba cache (compilation), in a process
    # of its own, so the timed runs below see only the cached kernels.
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cmd = [sys.executable, __file__, "--one", "icosphere2", "--repeat", "1"]
        if args.trim:
            cmd.append("--trim")
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
        compile_s = json.loads(out.strip().splitlines()[-1])["first_call_s"]
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    runs = {name: [] for name in args.meshes}
    for _ in range(args.rounds):
        for name in args.meshes:
            cmd = [sys.executable, __file__, "--one", name, "--repeat", str(args.repeat)]
            if args.trim:
                cmd.append("--trim")
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            runs[name].append(json.loads(out.strip().splitlines()[-1]))
    for name in args.meshes:
        row = dict(min(runs[name], key=lambda r: r["meshseg_s"]))
        row["peak_bytes_per_face"] = max(r["peak_bytes_per_face"] for r in runs[name])
        rows.append(row)
    print(f"# {time.strftime('%Y-%m-%d')}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}")
    what = "stages 1+2+3" if args.trim else "stages 1+2"
    print(f"meshseg = {what} from arrays (normals and adjacency included); "
          "trimesh = face_adjacency + face_adjacency_angles on a fresh Trimesh; best of "
          f"{args.repeat}" + (f" calls in each of {args.rounds} rounds" if args.rounds > 1 else ""))
    print()
    head = "| mesh | faces | stage 1 s | stage 2 s |"
    rule = "|---|---|---|---|"
    if args.trim:
        head += " stage 3 s | stage 3 / trimesh |"
        rule += "---|---|"
    print(head + " meshseg s | trimesh s | ratio | regions per stage | peak B/face | first call s |")
    print(rule + "---|---|---|---|---|---|")
    for r in rows:
        st = r["stage_s"]
        reg = r["regions"]
        line = f"| {r['mesh']} | {r['faces']:,} | {st.get('triangle_merging', 0):.3f} | {st.get('region_merging', 0):.3f} |"
        if args.trim:
            s3 = st.get("boundary_trimming", 0.0)
            line += f" {s3:.3f} | {s3 / r['trimesh_s']:.2f} |"
        counts = " / ".join(str(v) for v in reg.values())
        print(
            line + f" {r['meshseg_s']:.3f} | {r['trimesh_s']:.3f} | {r['ratio']:.2f} | "
            f"{counts} | {r['peak_bytes_per_face']:.0f} | {r['first_call_s']:.2f} |"
        )
    print(f"\nfirst call with an empty numba cache (compiling every kernel): {compile_s:.1f} s; "
          "'first call s' above is the first call of a process with the cache filled")
    per_face = {r["mesh"]: r["meshseg_s"] / r["faces"] for r in rows}
    if "icosphere6" in per_face and "icosphere8" in per_face:
        print(f"\ntime per face, 1.31M vs 82k: {per_face['icosphere8'] / per_face['icosphere6']:.2f}x")
        if args.rounds > 1:
            growth = sorted(
                (b["meshseg_s"] / b["faces"]) / (a["meshseg_s"] / a["faces"])
                for a, b in zip(runs["icosphere6"], runs["icosphere8"])
            )
            print("the same in each round, ascending: " + ", ".join(f"{g:.2f}" for g in growth)
                  + f" (median {float(np.median(growth)):.2f})")
    if args.latency:
        sizes = [1, 2, 4, 8, 16, 32, 64, 128, 256]
        print("\nrandom-access latency by working set: "
              + ", ".join(f"{mb} MB {latency_ns(mb):.0f} ns" for mb in sizes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
