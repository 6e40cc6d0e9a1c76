"""Planar simplification beside mesh decimators, at meshseg's triangle count.

For every mesh: meshseg ``segment`` (default parameters) then ``simplify``
gives T triangles; each peer is asked for T triangles too:

* pymeshlab ``meshing_decimation_quadric_edge_collapse`` with its planar
  options (``planarquadric``, ``preservenormal``, ``preserveboundary``,
  ``preservetopology``, ``optimalplacement``);
* fast-simplification (Fast-Quadric-Mesh-Simplification), ``target_count=T``;
* CGAL's variational shape approximation meshing
  (``approximate_triangle_mesh`` with anchors and triangles out), when
  ``benchmarks/peers/cgal_vsa_mesh`` is built (``benchmarks/peers/build.sh``):
  VSA takes a proxy count, not a triangle count, so the proxy count is
  bisected to the one whose output is closest to T.

Measured: triangles, symmetric Hausdorff distance to the input (to the
clean surface for noisy input; pymeshlab ``get_hausdorff_distance`` both
ways, vertices, edges and face samples) as a fraction of the bounding-box
diagonal, and whether the output is a closed, consistently oriented
manifold (every edge in exactly two faces, opposite ways).

Inputs: the CAD ground-truth models of ``quality.py`` and the CAD meshes
of the data folder (clean), then the same ground-truth models remeshed as
in ``quality.py`` section 2 with Gaussian vertex noise X = 5 and 10 % of
the mean edge (noisy), where meshseg's options (``project="surfaces"``,
``curved="decimate"``, both) get rows of their own at their own triangle
counts (the peers stay at the default's). Last, the speed target: ``simplify`` after
``segment`` on the noisy 400k-triangle box of ``bench_engine.py`` against
trimesh ``face_adjacency`` + ``face_adjacency_angles``, same process, best
of ``--repeat``.

    python benchmarks/bench_simplify.py [--data ../shared/data] [--repeat 3] [--quick]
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

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import bench_engine  # noqa: E402
import quality  # noqa: E402

VSA_PEER = os.path.join(HERE, "peers", "cgal_vsa_mesh")
CLEAN_MESHES = ("fandisk.off", "featuretype.STL", "nut.ply", "ADIS16480.STL")
HAUSDORFF_SAMPLES = 200_000


def closed_manifold(f):
    f = np.asarray(f, dtype=np.int64)
    if f.size == 0:
        return False
    d = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    if np.unique(d, axis=0).shape[0] != d.shape[0]:
        return False
    _, cnt = np.unique(np.sort(d, axis=1), axis=0, return_counts=True)
    return bool(np.all(cnt == 2))


def hausdorff(v0, f0, v1, f1):
    """Symmetric Hausdorff distance between two meshes (pymeshlab sampling)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(v0, np.float64), np.asarray(f0, np.int32)))
    ms.add_mesh(pymeshlab.Mesh(np.asarray(v1, np.float64), np.asarray(f1, np.int32)))
    out = 0.0
    for a, b in ((0, 1), (1, 0)):
        r = ms.get_hausdorff_distance(sampledmesh=a, targetmesh=b, samplevert=True, sampleedge=True,
                                      sampleface=True, samplenum=HAUSDORFF_SAMPLES,
                                      maxdist=pymeshlab.PercentageValue(100))
        out = max(out, float(r["max"]))
    return out


def pymeshlab_quadric(v, f, target):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(np.asarray(v, np.float64), np.asarray(f, np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(target), qualitythr=0.3, preserveboundary=True, preservenormal=True,
        preservetopology=True, optimalplacement=True, planarquadric=True, planarweight=0.001,
        autoclean=True,
    )
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


def fast_simplification_run(v, f, target):
    import fast_simplification

    return fast_simplification.simplify(np.asarray(v, np.float32), np.asarray(f, np.int32),
                                        target_count=int(target))


def vsa_run(off, proxies):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "vsa.off")
        subprocess.run([VSA_PEER, off, out, str(proxies)], check=True, capture_output=True, text=True)
        with open(out) as fh:
            if fh.read(3) != "OFF":
                raise RuntimeError("cgal_vsa_mesh wrote no OFF")
        return _read_off(out)


def _read_off(path):
    with open(path) as fh:
        tokens = fh.read().split()
    nv, nf = int(tokens[1]), int(tokens[2])
    vals = np.array(tokens[4:4 + 3 * nv], dtype=np.float64).reshape(nv, 3)
    rest = np.array(tokens[4 + 3 * nv:4 + 3 * nv + 4 * nf], dtype=np.int64).reshape(nf, 4)
    return vals, rest[:, 1:]


def vsa_at(v, f, target, max_steps=8):
    """VSA output whose triangle count is closest to `target` (bisection on proxies)."""
    with tempfile.TemporaryDirectory() as tmp:
        off = os.path.join(tmp, "in.off")
        quality.write_off(off, v, f)
        lo, hi = 1, max(2, len(f) // 3)
        best = None
        for _ in range(max_steps):
            mid = (lo + hi) // 2
            try:
                out = vsa_run(off, mid)
            except (subprocess.CalledProcessError, RuntimeError, ValueError):
                out = None
            n = len(out[1]) if out is not None else -1
            if out is not None and (best is None or abs(n - target) < abs(len(best[1]) - target)):
                best = out
            if n < target:
                lo = mid + 1
            else:
                hi = mid
            if lo >= hi:
                break
        return best


VARIANTS = (("meshseg project=surfaces", {"project": "surfaces"}),
            ("meshseg curved=decimate", {"curved": "decimate"}),
            ("meshseg surfaces + decimate", {"project": "surfaces", "curved": "decimate"}))
"""meshseg's options, each its own row (at its own triangle count) on the noisy meshes."""


def compare(name, v, f, ref_v, ref_f, x=None, variants=()):
    """One table row per method for mesh (v, f); distances to (ref_v, ref_f);
    `variants` adds a row per (label, simplify options)."""
    import meshseg

    diag = float(np.linalg.norm(ref_v.max(0) - ref_v.min(0)))
    t = time.perf_counter()
    seg = meshseg.segment(v, f)
    seg_sec = time.perf_counter() - t
    res = meshseg.simplify(v, f, seg)
    sec = time.perf_counter() - t
    target = res.faces.shape[0]
    rows = []

    def add(method, out, seconds, note=""):
        if out is None:
            rows.append([name, len(f), x, method, "-", "-", "-", seconds, note or "failed"])
            return
        ov, of = np.asarray(out[0], np.float64), np.asarray(out[1], np.int64)
        h = hausdorff(ref_v, ref_f, ov, of) / diag if len(of) else float("nan")
        rows.append([name, len(f), x, method, len(of), h, closed_manifold(of), seconds, note])

    add("meshseg simplify", (res.vertices, res.faces), sec,
        f"{res.n_regions} regions, {int(res.planar.sum())} planar, {res.n_untriangulable} kept")
    for label, options in variants:
        t = time.perf_counter()
        other = meshseg.simplify(v, f, seg, **options)
        add(label, (other.vertices, other.faces), seg_sec + time.perf_counter() - t,
            f"{int(other.planar.sum())} planar, {other.projected.size} projected, "
            f"{other.decimated.size} decimated")
    for method, fn in (("pymeshlab quadric (planar)", pymeshlab_quadric),
                       ("fast-simplification", fast_simplification_run)):
        t = time.perf_counter()
        try:
            out = fn(v, f, target)
        except Exception as exc:  # a peer failing is a result, not a crash
            out, note = None, f"{type(exc).__name__}"
        else:
            note = ""
        add(method, out, time.perf_counter() - t, note)
    if os.path.exists(VSA_PEER):
        t = time.perf_counter()
        add("CGAL VSA meshing", vsa_at(v, f, target), time.perf_counter() - t, "proxies bisected")
    return rows, res


def speed(repeat):
    import trimesh

    import meshseg

    v, f = bench_engine.make("box400k")
    meshseg.simplify(*bench_engine._small())
    seg = meshseg.segment(v, f)

    def adjacency():
        m = trimesh.Trimesh(v, f, process=False)
        m.face_adjacency
        return m.face_adjacency_angles

    ref = min(_timed(adjacency) for _ in range(repeat))
    simp = min(_timed(lambda: meshseg.simplify(v, f, seg)) for _ in range(repeat))
    res = meshseg.simplify(v, f, seg)
    return {"faces": int(len(f)), "trimesh_s": ref, "simplify_s": simp, "ratio": simp / ref,
            "out_faces": int(res.faces.shape[0]), "regions": int(res.n_regions)}


def _timed(fn):
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def fmt(x):
    if isinstance(x, float):
        if x != x:
            return "nan"
        return f"{x:.3g}" if abs(x) < 1e-2 or abs(x) >= 1e3 else f"{x:.4f}"
    if isinstance(x, bool):
        return "yes" if x else "**no**"
    return "-" if x is None else str(x)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.path.join(quality.REPO, "..", "shared", "data"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="one noise level, coarser remeshes")
    ap.add_argument("--json", help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    import meshseg

    rows, log = [], lambda s: print(s, file=sys.stderr, flush=True)  # noqa: E731
    for name, off in quality.cad_models(args.data):
        v, f, _, _ = quality.load_cad(off)
        log(f"clean {name}")
        r, _ = compare(name, v, f, v, f)
        rows += r
    for fname in CLEAN_MESHES:
        path = os.path.join(args.data, "meshes", fname)
        if os.path.exists(path):
            m = meshseg.read_mesh(path)
            log(f"clean {fname}")
            r, _ = compare(fname, m.vertices, m.faces, m.vertices, m.faces)
            rows += r
    noisy = []
    for name, off in quality.cad_models(args.data):
        v0, f0, _, _ = quality.load_cad(off)
        v, f, _, _, _ = quality.faithful_remesh(v0, f0, 3.0 if args.quick else 1.5)
        for x in ((5.0,) if args.quick else (5.0, 10.0)):
            vn = quality.add_noise(v, f, x, 0)
            sigma = x / 100.0 * quality.mean_edge_length(v, f)
            log(f"noisy {name} X = {x:g}")
            r, res = compare(name, vn, f, v, f, x, variants=VARIANTS)
            diag = float(np.linalg.norm(v.max(0) - v.min(0)))
            for row in r:
                row.append(sigma / diag)
            noisy += r
    sp = speed(args.repeat)
    head = ["model", "faces in", "X %", "method", "faces out", "Hausdorff / diag", "closed manifold",
            "seconds", "note"]
    print(f"# Planar simplification ({time.strftime('%Y-%m-%d')}, {platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}, meshseg {meshseg.__version__})\n")
    print("## Clean CAD\n")
    print("| " + " | ".join(head[:2] + head[3:]) + " |")
    print("|" + "---|" * (len(head) - 1))
    for r in rows:
        print("| " + " | ".join(fmt(c) for c in r[:2] + r[3:]) + " |")
    print("\n## Noisy CAD remeshes (distance to the clean remesh)\n")
    print("| " + " | ".join(head + ["sigma / diag"]) + " |")
    print("|" + "---|" * (len(head) + 1))
    for r in noisy:
        print("| " + " | ".join(fmt(c) for c in r) + " |")
    print(f"\n## Speed\n\nnoisy box, {sp['faces']:,} triangles ({sp['regions']} regions -> "
          f"{sp['out_faces']} triangles): simplify {sp['simplify_s']:.3f} s, trimesh face_adjacency + "
          f"face_adjacency_angles {sp['trimesh_s']:.3f} s, ratio {sp['ratio']:.2f} (best of {args.repeat})")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"clean": rows, "noisy": noisy, "speed": sp}, fh, default=str, indent=1)


if __name__ == "__main__":
    main()
