"""Speed of `fit_surfaces` on the 1.31M-triangle noisy sphere beside stages 1+2.

Target (issue: surfaces): `fit_surfaces` for all regions of the segmentation
of ``icosphere8`` (bench_engine's noisy icosphere, 1,310,720 triangles) at
most 0.5x the seconds of stages 1+2 of the same `segment` call (normals and
adjacency included). Best of ``--repeat`` runs of each, in one process.

    python benchmarks/bench_surfaces.py [--repeat 3] [--mesh icosphere8]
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
    args = ap.parse_args(argv)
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
