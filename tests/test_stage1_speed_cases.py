"""Stage 1's speed-ups against the definition, with every code path forced.

`meshseg.triangle_merging` checks small regions member by member and builds
hulls lazily (`MEMBERS_MAX`), prefetches ahead (`PREFETCH`), keeps hulls
in a growing pool (`POOL_MIN`, `POOL_PER_FACE`; scratch room
`SCRATCH_MIN`) and remembers rejections
(`REMEMBER_REJECTIONS`). None of these may change a result: each test
runs with the knobs at their extremes and compares with `naive`.
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
import pytest
import trimesh
from conftest import PROPERTY, small_meshes, tri_angles
from hypothesis import given
from hypothesis import strategies as st

import naive
import meshseg.shape_constraint as tm
import meshseg.triangle_merging as stage1
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry
from meshseg.labels import relabel_first_appearance
from meshseg.triangle_merging import merge_triangles, triangle_merging_kernel

# (MEMBERS_MAX, PREFETCH, POOL_MIN): hulls for every region / never a hull
# for small meshes; no prefetch / far prefetch; a pool that must grow.
# Remembered rejections on and off.
KNOBS = [
    (0, 0, 1, True),
    (0, 8, 4, False),
    (3, 1, 2, True),
    (64, 2, 1, False),
    (10**9, 8, 1024, True),
    (tm.MEMBERS_MAX, tm.PREFETCH, 1, True),
    (tm.MEMBERS_MAX, tm.PREFETCH, tm.POOL_MIN, False),
]


@contextmanager
def knobs(members_max, prefetch, pool_min, memo):
    # A small pool_min also starts the pool and the scratch arrays at (almost)
    # nothing, so that the loop must stop and grow them, again and again.
    tight = pool_min < 8
    saved = (tm.MEMBERS_MAX, tm.PREFETCH, tm.POOL_MIN, tm.REMEMBER_REJECTIONS, tm.POOL_PER_FACE,
             tm.SCRATCH_MIN)
    tm.MEMBERS_MAX, tm.PREFETCH, tm.POOL_MIN, tm.REMEMBER_REJECTIONS = members_max, prefetch, pool_min, memo
    if tight:
        tm.POOL_PER_FACE, tm.SCRATCH_MIN = 0.0, 1
    try:
        yield
    finally:
        (tm.MEMBERS_MAX, tm.PREFETCH, tm.POOL_MIN, tm.REMEMBER_REJECTIONS, tm.POOL_PER_FACE,
         tm.SCRATCH_MIN) = saved


def noisy_sphere(subdivisions, x, seed):
    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.array(s.vertices, dtype=np.float64)
    f = np.array(s.faces, dtype=np.int64)
    e = s.edges_unique
    mean_edge = float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())
    rng = np.random.default_rng(seed)
    return v + rng.normal(scale=x / 100.0 * mean_edge, size=v.shape), f


@PROPERTY
@given(small_meshes(), tri_angles, st.booleans(), st.sampled_from(KNOBS))
def test_stage1_equals_naive_whatever_the_knobs(mesh, tri_angle, unoriented, k):
    v, f = mesh
    with knobs(*k):
        got = merge_triangles(v, f, tri_angle=tri_angle, unoriented=unoriented)
    np.testing.assert_array_equal(got, naive.triangle_merging(v, f, tri_angle, True, unoriented))


@pytest.mark.parametrize("x, tri_angle", [(0.5, 30.0), (2.0, 20.0), (5.0, 20.0), (12.0, 10.0), (5.0, 40.0)])
@pytest.mark.parametrize("k", KNOBS)
def test_noisy_sphere_equals_naive(x, tri_angle, k):
    # Long merge sequences and, with a tiny pool, repeated compaction.
    v, f = noisy_sphere(3, x, seed=int(10 * x + tri_angle))
    with knobs(*k):
        got = merge_triangles(v, f, tri_angle=tri_angle)
    np.testing.assert_array_equal(got, naive.triangle_merging(v, f, tri_angle, True, False))


@pytest.mark.parametrize("sigma, tri_angle", [(0.01, 20.0), (0.05, 20.0), (0.02, 8.0)])
@pytest.mark.parametrize("k", KNOBS)
def test_curved_grid_regions_of_hundreds_of_faces_equal_naive(sigma, tri_angle, k):
    # A gently curved noisy grid: regions of hundreds of triangles, so hulls
    # are built from many members (the sorted branch of the chain).
    n = 30
    xs, ys = np.meshgrid(np.arange(n + 1.0), np.arange(n + 1.0), indexing="ij")
    rng = np.random.default_rng(int(1000 * sigma + tri_angle))
    z = 0.01 * (xs - n / 2) ** 2 + rng.normal(scale=sigma, size=xs.shape)
    v = np.stack([xs.ravel(), ys.ravel(), z.ravel()], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    with knobs(*k):
        got = merge_triangles(v, f, tri_angle=tri_angle)
    assert np.bincount(got).max() >= 100
    np.testing.assert_array_equal(got, naive.triangle_merging(v, f, tri_angle, True, False))


@pytest.mark.parametrize("tri_angle", [10.0, 30.0, 44.0])
@pytest.mark.parametrize("k", KNOBS)
def test_unoriented_sphere_with_flipped_faces_equals_naive(tri_angle, k):
    v, f = noisy_sphere(3, 3.0, seed=3)
    rng = np.random.default_rng(4)
    flip = rng.random(f.shape[0]) < 0.4
    f = f.copy()
    f[flip] = f[flip][:, ::-1]
    with knobs(*k):
        got = merge_triangles(v, f, tri_angle=tri_angle, unoriented=True)
    np.testing.assert_array_equal(got, naive.triangle_merging(v, f, tri_angle, True, True))


def test_flip_is_the_parity_to_the_region_root():
    # Unoriented: a face is flipped exactly when its normal disagrees with
    # its region's root face.
    v, f = noisy_sphere(3, 3.0, seed=5)
    rng = np.random.default_rng(6)
    flip_in = rng.random(f.shape[0]) < 0.5
    f = f.copy()
    f[flip_in] = f[flip_in][:, ::-1]
    normals, _, degenerate = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    roots, flip = triangle_merging_kernel(normals, degenerate, topo.face_pairs, 20.0, True, True)
    d = np.einsum("ij,ij->i", normals, normals[roots])
    assert np.array_equal(flip, d < 0)
    assert not flip[roots].any()
    cos_t = math.cos(math.radians(20.0))
    s = np.where(flip, -1.0, 1.0)[:, None] * normals
    labels = relabel_first_appearance(roots)
    for r in range(labels.max() + 1):
        n = s[labels == r]
        assert (n @ n.T).min() >= cos_t - 1e-12


@PROPERTY
@given(st.integers(0, 2**32 - 1), st.integers(1, 400), st.integers(0, 40))
def test_angle_order_is_a_stable_sort_on_decreasing_dot(seed, n, cluster):
    # Dots over all of [-1, 1] (so the keys must drop low bits: shift > 0),
    # with a cluster of values a few ulps apart and exact ties (runs of
    # tied keys longer and shorter than the insertion-sort limit).
    rng = np.random.default_rng(seed)
    dots = rng.uniform(-1.0, 1.0, n)
    if cluster:
        base = rng.uniform(-1.0, 1.0)
        near = base + np.arange(cluster) * np.spacing(base) * rng.integers(0, 3, cluster)
        dots = np.concatenate([dots, near, near[: cluster // 2]])
        rng.shuffle(dots)
    dots[rng.random(dots.shape[0]) < 0.05] = 0.0
    pairs = np.stack([np.arange(dots.shape[0]), np.arange(dots.shape[0])[::-1]], 1).astype(np.int32)
    got = stage1._pairs_in_angle_order(pairs, dots)
    want = pairs[np.argsort(-dots, kind="stable")]
    np.testing.assert_array_equal(got, want)
