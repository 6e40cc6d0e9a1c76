"""Make the README's pictures (docs/images/*.png), run by hand from the repository root.

The paper's noisy icosahedron (X = 10, `meshseg.demo.noisy_icosahedron`)
after each stage, as the paper's Figure 6 shows it, and the bundled CAD
part after the three stages, all with the default parameters, rendered by
`Segmentation.to_png` (the same bytes on every run).
"""

from __future__ import annotations

import os
import sys

import meshseg
import meshseg.demo

SIZE = (480, 360)


def main(outdir="docs/images"):
    os.makedirs(outdir, exist_ok=True)
    v, f = meshseg.demo.noisy_icosahedron()
    seg = meshseg.segment(v, f)
    written = []
    for n, stage in enumerate(seg.stage_labels, start=1):
        path = os.path.join(outdir, f"icosahedron_x10.stage{n}.png")
        seg.to_png(path, size=SIZE, stage=stage)
        written.append((path, seg.stage_region_counts[stage]))
    mesh = meshseg.read_mesh(meshseg.demo.bundled_model_path())
    seg = meshseg.segment(mesh.vertices, mesh.faces)
    path = os.path.join(outdir, "featuretype.png")
    seg.to_png(path, size=SIZE)
    written.append((path, seg.n_regions))
    for path, k in written:
        print(f"{path}: {k} regions, {os.path.getsize(path):,} bytes")


if __name__ == "__main__":
    main(*sys.argv[1:])
