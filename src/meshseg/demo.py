"""The inputs of ``meshseg demo``: the paper's noisy icosahedron and a CAD part.

Kim, Yun & Lee (ACCV 2002) test on an icosahedron whose faces are split
into small triangles and whose vertices are moved by Gaussian noise of
``X`` percent of the mean edge length. `noisy_icosahedron` rebuilds it
(the paper's figure uses X = 10 and reports 1,256 / 54 / 22 regions after
the three stages: `PAPER_ICOSAHEDRON_COUNTS`). `bundled_model_path` is a
CAD part shipped with the package (MIT, from trimesh), so the demo runs
offline after a plain install.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = [
    "PAPER_ICOSAHEDRON_COUNTS",
    "bundled_model_path",
    "noisy_icosahedron",
]

#: Regions after each stage for the X = 10 icosahedron, as the paper reports.
PAPER_ICOSAHEDRON_COUNTS = {
    "triangle_merging": 1256,
    "region_merging": 54,
    "boundary_trimming": 22,
}


def noisy_icosahedron(*, noise=0.10, subdivisions=4, seed=2002):
    """The paper's flat-subdivided icosahedron with Gaussian vertex noise.

    Parameters
    ----------
    noise : float
        Standard deviation of the noise per coordinate, as a fraction of
        the mean edge length of the subdivided mesh (X / 100; the paper's
        figure uses X = 10).
    subdivisions : int
        Times each triangle is split into four (``trimesh.remesh.subdivide``,
        new vertices on the flat faces, not projected to the sphere):
        4 gives 20 * 4**4 = 5,120 triangles.
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same
        mesh.

    Returns
    -------
    vertices : (n, 3) float64
    faces : (m, 3) int64

    Examples
    --------
    >>> v, f = noisy_icosahedron()
    >>> v.shape, f.shape
    ((2562, 3), (5120, 3))
    """
    import trimesh

    ico = trimesh.creation.icosahedron()
    v = np.asarray(ico.vertices, dtype=np.float64)
    f = np.asarray(ico.faces, dtype=np.int64)
    for _ in range(int(subdivisions)):
        v, f = trimesh.remesh.subdivide(v, f)
    f = np.asarray(f, dtype=np.int64)
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    mean_edge = float(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1).mean())
    rng = np.random.default_rng(seed)
    v = v + rng.normal(0.0, float(noise) * mean_edge, size=v.shape)
    return np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64)


def bundled_model_path():
    """Path of the bundled CAD model ``featuretype.STL`` (MIT, trimesh).

    Returns
    -------
    str
    """
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "featuretype.STL")
