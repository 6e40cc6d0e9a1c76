"""Regression tests for cases the property tests found, kept explicit."""

from __future__ import annotations

import math

import numpy as np
import pytest

import naive
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry
from meshseg.labels import relabel_first_appearance
from meshseg.triangle_merging import merge_triangles, triangle_merging_kernel


def _ridge_grid():
    """A 5 x 5 grid with heights +-0.2: many normals lie on great circles.

    Their gnomonic projections are collinear up to rounding, with x
    coordinates differing by 1e-17: a hull that dropped "nearly collinear"
    points lost a true extreme point here and merged a region whose
    normals spread 52.9 degrees at tri_angle 48.
    """
    h = np.array(
        [
            [0.0, 0.2, 0.2, 0.2, 0.2],
            [0.2, -0.2, -0.2, -0.2, -0.2],
            [-0.2, 0.2, 0.0, 0.0, 0.2],
            [-0.2, 0.2, -0.2, -0.2, -0.2],
            [0.2, 0.0, 0.0, 0.2, -0.2],
        ]
    )
    xs, ys = np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij")
    v = np.stack([xs.ravel(), ys.ravel(), h.ravel()], axis=1)
    f = []
    for i in range(4):
        for j in range(4):
            a = 5 * i + j
            b, c, d = a + 1, a + 5, a + 6
            f += [[a, c, b], [c, d, b]]
    return v, np.array(f, dtype=np.int64)


@pytest.mark.parametrize("reverse", [False, True])
@pytest.mark.parametrize("tri_angle", [20.0, 30.0, 45.0, 48.0, 60.0])
def test_collinear_projected_normals_keep_their_hull(reverse, tri_angle):
    v, f = _ridge_grid()
    if reverse:
        f = f[::-1].copy()
    got = merge_triangles(v, f, tri_angle=tri_angle)
    np.testing.assert_array_equal(got, naive.triangle_merging(v, f, tri_angle, True, False))
    normals, _, _ = face_geometry(v, f)
    cos_t = math.cos(math.radians(tri_angle))
    for r in range(got.max() + 1):
        n = normals[got == r]
        assert (n @ n.T).min() >= cos_t - 1e-12


def test_near_tie_decisions_match_the_definition():
    # tri_angle equal (to rounding) to an angle that occurs between two
    # normals of the mesh: the hull decision lands within 1e-9 of cos(tri_angle)
    # and is re-checked over all pairs, which must agree with the definition.
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(40):
        xs, ys = np.meshgrid(np.arange(5.0), np.arange(5.0), indexing="ij")
        z = rng.normal(scale=0.3, size=xs.shape)
        v = np.stack([xs.ravel(), ys.ravel(), z.ravel()], axis=1)
        f = []
        for i in range(4):
            for j in range(4):
                a = 5 * i + j
                f += [[a, a + 5, a + 1], [a + 5, a + 6, a + 1]]
        f = np.array(f, dtype=np.int64)
        normals, _, degenerate = face_geometry(v, f)
        d = np.clip(normals @ normals.T, -1.0, 1.0)
        iu = np.triu_indices(len(f), 1)
        angles = np.degrees(np.arccos(d[iu]))
        for t in rng.choice(angles[(angles > 5) & (angles < 60)], size=3, replace=False):
            t = float(t)
            topo = build_topology(f, v.shape[0])
            roots, _ = triangle_merging_kernel(normals, degenerate, topo.face_pairs, t, True, False)
            np.testing.assert_array_equal(
                relabel_first_appearance(roots), naive.triangle_merging(v, f, t, True, False)
            )
            checked += 1
    assert checked == 120


def test_opposite_cones_in_the_all_pairs_path():
    # Unoriented, tri_angle >= 45 (the all-pairs path): two regions whose
    # cone axes are exactly opposite made the merged cone's axis 0/0.
    v = np.array(
        [[-0.5, -1.0, -1.5], [-0.5, -1.0, 1.5], [-0.5, 1.0, -1.5], [-0.5, 1.0, 1.5],
         [0.5, -1.0, -1.5], [0.5, -1.0, 1.5], [0.5, 1.0, -1.5], [0.5, 1.0, 1.5],
         [19.24196574, 18.58883448, 20.04860946], [20.24196574, 18.58883448, 20.04860946],
         [19.24196574, 19.58883448, 20.34860946], [19.52099738, 20.22260046, 20.1991887],
         [20.52099738, 20.22260046, 20.1991887], [19.52099738, 21.22260046, 20.4991887]]
    )
    f = np.array(
        [[1, 3, 0], [2, 7, 6], [0, 3, 2], [3, 7, 2], [7, 5, 6], [2, 4, 0], [4, 1, 0],
         [5, 1, 4], [1, 7, 3], [6, 4, 2], [6, 5, 4], [8, 9, 10], [5, 7, 1], [11, 12, 13]]
    )
    for t in (46.0, 91.0, 135.0, 179.0):
        got = merge_triangles(v, f, tri_angle=t, unoriented=True)
        np.testing.assert_array_equal(got, naive.triangle_merging(v, f, t, True, True))
