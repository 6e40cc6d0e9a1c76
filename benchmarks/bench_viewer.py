"""Size and speed of the HTML viewer page and of the PNG pictures.

For each mesh (bench_engine's noisy icosphere of 1.31M triangles and its
400k-triangle noisy box), in one run on the same machine:

- **HTML**: the bytes per triangle of ``STEM.html`` beyond the vendored
  three.js, and the seconds of `meshseg.html_viewer.write_html` on a fresh
  default segmentation (so its boundary network is computed inside the
  timed call) against stages 1+2 (``segment(..., trim_angle=None)``,
  normals and adjacency included);
- **PNG**: the seconds of ``Segmentation.to_png`` at 1600x1200 (colours,
  rasterising, lines, encoding, writing) against trimesh's
  ``face_adjacency`` + ``face_adjacency_angles`` on a fresh ``Trimesh`` of
  the same arrays.

Each time is the best of ``--repeat`` calls; the first call of every kernel
(compiling) is made before timing.

Run: ``python benchmarks/bench_viewer.py [--repeat 3] [--meshes icosphere8 box400k]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_engine import make  # noqa: E402


def best(fn, repeat, setup=None):
    times = []
    for _ in range(repeat):
        arg = setup() if setup else None
        t0 = time.perf_counter()
        fn(arg)
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--meshes", nargs="+", default=["icosphere8", "box400k"])
    args = ap.parse_args(argv)

    import numpy as np
    import trimesh

    import meshseg
    from meshseg import html_viewer

    lib_bytes = len(html_viewer._asset("three.min.js").encode("utf-8"))
    tmp = tempfile.mkdtemp()
    box = trimesh.creation.box()
    warm = meshseg.segment(box.vertices, box.faces)
    warm.to_html(os.path.join(tmp, "w.html"))
    warm.to_png(os.path.join(tmp, "w.png"), size=(64, 48))

    rows = []
    for name in args.meshes:
        v, f = make(name)
        m = f.shape[0]
        stages12 = best(lambda _: meshseg.segment(v, f, trim_angle=None), args.repeat)
        page = os.path.join(tmp, f"{name}.html")
        html_s = best(lambda seg: html_viewer.write_html(page, v, f, seg), args.repeat,
                      setup=lambda: meshseg.segment(v, f))
        per_tri = (os.path.getsize(page) - lib_bytes) / m
        seg = meshseg.segment(v, f)
        seg.boundaries  # noqa: B018  (the picture does not need it; computed outside the timing alike)
        pic = os.path.join(tmp, f"{name}.png")
        png_s = best(lambda _: seg.to_png(pic, size=(1600, 1200)), args.repeat)

        def adjacency(_):
            mesh = trimesh.Trimesh(v, f, process=False)
            mesh.face_adjacency  # noqa: B018
            mesh.face_adjacency_angles  # noqa: B018

        trimesh_s = best(adjacency, args.repeat)
        rows.append((name, m, per_tri, html_s, stages12, png_s, trimesh_s, os.path.getsize(pic)))
        del seg

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"Python {platform.python_version()}, numpy {np.__version__}, trimesh {trimesh.__version__}, "
          f"meshseg {meshseg.__version__}; three.js {lib_bytes:,} bytes; best of {args.repeat}")
    print()
    print("| mesh | faces | HTML B/triangle beyond three.js | HTML write s | stages 1+2 s | ratio |"
          " PNG 1600x1200 s | trimesh adjacency s | ratio | PNG bytes |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, m, per_tri, html_s, st12, png_s, tri_s, png_bytes in rows:
        print(f"| {name} | {m:,} | {per_tri:.1f} | {html_s:.3f} | {st12:.3f} | {html_s / st12:.2f} |"
              f" {png_s:.3f} | {tri_s:.3f} | {png_s / tri_s:.2f} | {png_bytes:,} |")


if __name__ == "__main__":
    main()
