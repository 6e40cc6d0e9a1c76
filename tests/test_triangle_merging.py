"""Tests for meshseg.triangle_merging: stage 1 against its definition (D2-D4)."""

from __future__ import annotations

import math

import numpy as np
from conftest import (
    grid,
    PROPERTY,
    bfs_components,
    is_first_appearance,
    neighbours,
    partition,
    regions_connected,
    small_meshes,
    tri_angles,
)
from hypothesis import given
from hypothesis import strategies as st

import naive
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry, pair_dots
from meshseg.labels import relabel_first_appearance
from meshseg.triangle_merging import merge_triangles, triangle_merging_kernel


def all_pair_dots(normals, unoriented):
    """Dot of every pair of faces, rounded exactly as `pair_dots` rounds."""
    m = normals.shape[0]
    ii, jj = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    pairs = np.stack([ii.ravel(), jj.ravel()], axis=1)
    return pair_dots(normals, pairs, unoriented=unoriented).reshape(m, m)


@PROPERTY
@given(small_meshes(), tri_angles, st.booleans(), st.booleans())
def test_stage1_equals_naive(mesh, tri_angle, lsc, unoriented):
    v, f = mesh
    got = merge_triangles(v, f, tri_angle=tri_angle, lsc=lsc, unoriented=unoriented)
    want = naive.triangle_merging(v, f, tri_angle, lsc, unoriented)
    np.testing.assert_array_equal(got, want)


@PROPERTY
@given(small_meshes(), st.floats(5.0, 60.0), st.booleans())
def test_stage1_tied_angles_follow_face_order_D2(mesh, tri_angle, unoriented):
    # The kernel called directly, on the faces in reverse order: ties then
    # resolve differently, and both runs must still match the reference.
    v, f = mesh
    f = f[::-1].copy()
    normals, _, degenerate = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    roots, _ = triangle_merging_kernel(normals, degenerate, topo.face_pairs, tri_angle, True, unoriented)
    want = naive.triangle_merging(v, f, tri_angle, True, unoriented)
    np.testing.assert_array_equal(relabel_first_appearance(roots), want)


@PROPERTY
@given(small_meshes(), tri_angles, st.booleans(), st.booleans())
def test_stage1_labels_every_face_first_appearance_connected(mesh, tri_angle, lsc, unoriented):
    v, f = mesh
    labels = merge_triangles(v, f, tri_angle=tri_angle, lsc=lsc, unoriented=unoriented)
    assert labels.shape == (f.shape[0],) and labels.dtype == np.int64
    assert is_first_appearance(labels.tolist())
    assert regions_connected(labels.tolist(), f)
    _, _, degenerate = face_geometry(v, f)
    # D3: a degenerate face (no normal) is never merged in stage 1.
    for d in np.flatnonzero(degenerate):
        assert (labels == labels[d]).sum() == 1


@PROPERTY
@given(small_meshes(), tri_angles, st.booleans())
def test_lsc_every_pair_of_a_region_within_tri_angle(mesh, tri_angle, unoriented):
    v, f = mesh
    normals, _, degenerate = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    roots, flip = triangle_merging_kernel(normals, degenerate, topo.face_pairs, tri_angle, True, unoriented)
    cos_t = math.cos(math.radians(tri_angle))
    dots = all_pair_dots(normals, unoriented)
    ok = ~degenerate
    same = (roots[:, None] == roots[None, :]) & ok[:, None] & ok[None, :]
    assert (dots[same] >= cos_t).all()
    if not unoriented:
        assert not flip.any()
    elif tri_angle < 60.0:
        # Lines pairwise within t < 60 degrees have one consistent
        # orientation (b, c within 2t < 180 - t of each other); the flips
        # must realise it: every pair agrees once flipped.
        signed = all_pair_dots(normals * np.where(flip, -1.0, 1.0)[:, None], False)
        assert (signed[same] >= cos_t).all()


@PROPERTY
@given(small_meshes(), tri_angles, st.booleans())
def test_lsc_off_is_connected_components_D4(mesh, tri_angle, unoriented):
    v, f = mesh
    normals, _, degenerate = face_geometry(v, f)
    cos_t = math.cos(math.radians(tri_angle))

    def within(a, b):
        if degenerate[a] or degenerate[b]:
            return False
        d = float(pair_dots(normals, np.array([[a, b]]), unoriented=unoriented)[0])
        return d >= cos_t

    comp = bfs_components(len(f), neighbours(f), within)
    labels = merge_triangles(v, f, tri_angle=tri_angle, lsc=False, unoriented=unoriented)
    assert partition(labels) == partition(comp)


@PROPERTY
@given(small_meshes(), st.floats(1.0, 170.0), st.floats(1.0, 170.0), st.booleans())
def test_lsc_off_larger_tri_angle_never_adds_regions(mesh, t1, t2, unoriented):
    v, f = mesh
    lo, hi = min(t1, t2), max(t1, t2)
    fine = merge_triangles(v, f, tri_angle=lo, lsc=False, unoriented=unoriented)
    coarse = merge_triangles(v, f, tri_angle=hi, lsc=False, unoriented=unoriented)
    # Components of a subgraph refine those of the larger graph.
    for region in partition(fine):
        assert len({int(coarse[i]) for i in region}) == 1


def test_lsc_on_can_gain_regions_as_tri_angle_grows():
    # By definition (greedy merging under Eq. 1), not a bug: at 42 degrees
    # an early merge is accepted that at 41 was rejected, and the larger
    # region it makes then blocks two later merges. So no monotonicity is
    # asserted for LSC on.
    v, f = grid([[-0.1, 0.6, -0.4], [0.1, 0.2, -0.2], [0.7, 0.3, -0.2]])
    counts = {}
    for t in (41.0, 42.0):
        got = merge_triangles(v, f, tri_angle=t, lsc=True)
        np.testing.assert_array_equal(got, naive.triangle_merging(v, f, t, True, False))
        counts[t] = int(got.max()) + 1
    assert counts == {41.0: 3, 42.0: 4}


def test_lsc_with_two_identical_normals_in_a_region():
    # A strip of six faces; faces 2 and 3 are coplanar (identical normals).
    # Faces 0 and 4 are 52.85 degrees apart, so with tri_angle=48 face 0 may
    # not join the region {1, 2, 3, 4} (Eq. 1): the answer is [0 1 1 1 1 1].
    # Moving one vertex by 1e-9 (normals no longer identical) gives it.
    v, f = grid([[0.2, 0.0, 0.0, 0.2], [-0.2, 0.2, 0.2, -0.2]])
    want = naive.triangle_merging(v, f, 48.0, True, False)
    np.testing.assert_array_equal(want, [0, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(merge_triangles(v, f, tri_angle=48.0), want)
