"""Speed of `fit_surfaces` on the 1.31M-triangle noisy sphere beside stages 1+2.

Target (issue: surfaces): `fit_surfaces` for all regions of the segmentation
of ``icosphere8`` (bench_engine's noisy icosphere, 1,310,720 triangles) at
most 0.5x the seconds of stages 1+2 of the same `segment` call (normals and
adjacency included). Best of ``--repeat`` runs of each, in one process.

Target: ``segment(**PRESETS["cad"])`` on a CAD part refined to at least 1M
triangles at most 1.5x trimesh's ``face_adjacency`` +
``face_adjacency_angles`` on it, same run (``--cad PATH``: an OFF/PLY/STL
part, by default the trimesh STEP part of the shared data, else the MFCAD
part of tests/data; refined by midpoint subdivision, which keeps every
facet's plane, so the regions are the part's own).

    python benchmarks/bench_surfaces.py [--repeat 3] [--mesh icosphere8] [--cad PATH | --no-cad]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import bench_engine  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mesh", default="icosphere8")
    default_cad = os.path.join(HERE, "..", "..", "shared", "data", "groundtruth", "trimesh_step", "featuretype.off")
    if not os.path.exists(default_cad):
        default_cad = os.path.join(HERE, "..", "tests", "data", "0-0-1-2-4-23.off")
    ap.add_argument("--cad", default=os.path.abspath(default_cad))
    ap.add_argument("--no-cad", dest="cad", action="store_const", const=None)
    ap.add_argument("--cad-only", action="store_true", help="only the CAD preset's measurement")
    args = ap.parse_args(argv)
    if args.cad_only:
        import meshseg

        box = __import__("trimesh").creation.box()
        meshseg.segment(box.vertices, box.faces, **meshseg.PRESETS["cad"])  # warm-up (numba compile)
        cad_speed(args.cad, args.repeat)
        return 0
    import meshseg

    v, f = bench_engine.make(args.mesh)
    meshseg.segment(v[:0] if False else v, f, trim_angle=None)  # warm-up (numba compile)
    best_seg, best_fit = float("inf"), float("inf")
    for _ in range(args.repeat):
        t = time.perf_counter()
        seg = meshseg.segment(v, f, trim_angle=None)
        best_seg = min(best_seg, time.perf_counter() - t)
        t = time.perf_counter()
        surf = meshseg.fit_surfaces(v, f, seg.labels)
        best_fit = min(best_fit, time.perf_counter() - t)
    print(f"{args.mesh}: {f.shape[0]:,} triangles, {seg.n_regions} regions ({surf.summary()})")
    print(f"stages 1+2: {best_seg:.2f} s; fit_surfaces: {best_fit:.2f} s; ratio {best_fit / best_seg:.2f} (target <= 0.5)")
    if args.cad:
        cad_speed(args.cad, args.repeat)
    return 0


def refined_part(path, min_faces=1_000_000):
    import numpy as np
    import trimesh

    import meshseg

    mesh = meshseg.read_mesh(path)
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
    while f.shape[0] < min_faces:
        v, f = trimesh.remesh.subdivide(v, f)
    return v, f


def cad_speed(path, repeat):
    import numpy as np
    import trimesh

    import meshseg

    v, f = refined_part(path)
    cad = dict(meshseg.PRESETS["cad"])
    best_ref, best_cad, seg = float("inf"), float("inf"), None
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        tm = trimesh.Trimesh(v, f, process=False)
        tm.face_adjacency_angles  # computes face_adjacency first
        best_ref = min(best_ref, time.perf_counter() - t)
        t = time.perf_counter()
        seg = meshseg.segment(v, f, **cad)
        best_cad = min(best_cad, time.perf_counter() - t)
    stages = ", ".join(f"{k} {s:.2f} s" for k, s in seg.stage_seconds.items())
    print(f"{os.path.basename(path)} refined: {f.shape[0]:,} triangles; stage 1: "
          f"{seg.stage_region_counts['triangle_merging']:,} regions, final {seg.n_regions:,} "
          f"({seg.surfaces.summary()})")
    print(f"trimesh face_adjacency + face_adjacency_angles: {best_ref:.2f} s; PRESETS['cad']: {best_cad:.2f} s "
          f"({stages}); ratio {best_cad / best_ref:.2f} (target <= 1.5)")


if __name__ == "__main__":
    sys.exit(main())
