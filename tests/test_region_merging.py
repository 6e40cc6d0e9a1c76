"""Tests for meshseg.region_merging: stage 2 is exactly greedy (D5, D6)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import (
    PROPERTY,
    is_first_appearance,
    partition,
    region_angles,
    regions_connected,
    replay,
    small_meshes,
    tet,
)
from hypothesis import given
from hypothesis import strategies as st

import naive
from meshseg import segment
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry
from meshseg.labels import relabel_first_appearance
from meshseg import region_merging
from meshseg.region_merging import region_merging_kernel
from meshseg.triangle_merging import triangle_merging_kernel

stage1_angles = st.one_of(st.floats(2.0, 40.0), st.sampled_from([5.0, 10.0, 20.0]))


def stage1(v, f, tri_angle, lsc, unoriented):
    """Stage-1 labels as `segment` makes them, plus the arrays stage 2 takes."""
    normals, areas, degenerate = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    _, flip = triangle_merging_kernel(normals, degenerate, topo.face_pairs, tri_angle, lsc, unoriented)
    seg = segment(v, f, tri_angle=tri_angle, lsc=lsc, region_angle=30.0, trim_angle=None, unoriented=unoriented)
    return seg, normals, areas, flip, topo


def assert_same_run(hierarchy, ref):
    got = [(int(a), int(b)) for a, b in hierarchy.merges]
    assert got == [(a, b) for a, b, _ in ref]
    # The dots too, to the last bit: the order is exactly greedy (D6).
    np.testing.assert_array_equal(hierarchy.merge_dots, np.array([d for *_, d in ref], dtype=np.float64))


@PROPERTY
@given(small_meshes(), stage1_angles, st.booleans(), st.booleans(), st.lists(region_angles, min_size=1, max_size=2))
def test_merge_sequence_equals_naive(mesh, tri_angle, lsc, unoriented, thresholds):
    v, f = mesh
    seg, normals, areas, flip, _ = stage1(v, f, tri_angle, lsc, unoriented)
    base = seg.stage_labels["triangle_merging"]
    h = seg.hierarchy
    np.testing.assert_array_equal(h.base_labels, base)
    ref = naive.region_merging(base, f, normals, areas, flip, unoriented)
    assert_same_run(h, ref)
    # Every threshold: the hierarchy's prefix equals a fresh naive run to t.
    for t in thresholds + [30.0]:
        ref_t = naive.region_merging(base, f, normals, areas, flip, unoriented, region_angle=t)
        assert h.n_merges_at(t) == len(ref_t)
        want = relabel_first_appearance(replay(base, ref_t))
        np.testing.assert_array_equal(h.labels_at(t), want)
    np.testing.assert_array_equal(seg.stage_labels["region_merging"], h.labels_at(30.0))


@PROPERTY
@given(small_meshes(), st.integers(0, 2**32 - 1), st.booleans())
def test_kernel_on_arbitrary_labels_equals_naive(mesh, seed, unoriented):
    # Any labelling (regions need not be connected or planar) and any flips.
    v, f = mesh
    rng = np.random.default_rng(seed)
    m = f.shape[0]
    k = int(rng.integers(1, m + 1))
    labels = relabel_first_appearance(rng.integers(0, k, size=m))
    flip = rng.random(m) < 0.5
    normals, areas, _ = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    h = region_merging_kernel(labels, topo.face_pairs, normals, areas, flip, unoriented)
    assert_same_run(h, naive.region_merging(labels, f, normals, areas, flip, unoriented))


@PROPERTY
@given(small_meshes(), stage1_angles, st.booleans(), st.booleans(), region_angles, region_angles)
def test_hierarchy_prefixes_are_nested_and_connected(mesh, tri_angle, lsc, unoriented, t1, t2):
    v, f = mesh
    seg, *_ = stage1(v, f, tri_angle, lsc, unoriented)
    h = seg.hierarchy
    lo, hi = min(t1, t2), max(t1, t2)
    base = h.base_labels
    fine, coarse = h.labels_at(lo), h.labels_at(hi)
    assert h.n_merges_at(lo) <= h.n_merges_at(hi) <= h.merges.shape[0]
    np.testing.assert_array_equal(h.labels_at(None), base)
    for lab in (fine, coarse):
        assert is_first_appearance(lab.tolist())
        assert regions_connected(lab.tolist(), f)
    # Stage 2 only merges: base refines fine refines coarse.
    for finer, coarser in ((base, fine), (fine, coarse)):
        for region in partition(finer):
            assert len({int(coarser[i]) for i in region}) == 1
    assert coarse.max() <= fine.max() <= base.max()
    assert int(coarse.max()) + 1 == int(base.max()) + 1 - h.n_merges_at(hi)
    # Each merge joins two live, distinct regions into the smaller id.
    alive = set(range(int(base.max()) + 1))
    for a, b in h.merges.tolist():
        assert a < b and a in alive and b in alive
        alive.discard(b)
    np.testing.assert_allclose(h.merge_angles, np.degrees(np.arccos(np.clip(h.merge_dots, -1, 1))))
    cos_lo = math.cos(math.radians(lo))
    assert (h.merge_dots[: h.n_merges_at(lo)] >= cos_lo).all()


def test_closed_region_never_merges_D5():
    # A closed tetrahedron as one region, with a fin on one of its edges: the
    # tetrahedron's normal sum is ~0, so it has no normal and never merges.
    v, f = tet()
    v = np.concatenate([v, [[2.0, 2.0, -0.01]]])
    f = np.concatenate([f, [[1, 2, 4]]])
    normals, areas, _ = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    labels = np.array([0, 0, 0, 0, 1])
    h = region_merging_kernel(labels, topo.face_pairs, normals, areas, np.zeros(5, bool), False)
    assert h.merges.shape == (0, 2)
    assert naive.region_merging(labels, f, normals, areas, np.zeros(5, bool), False) == []


def ridge_on_a_plate(n_arc=24, n_x=8, arc=math.pi):
    """A plate z = 0 with a cylindrical ridge of radius 1 along x, spanning
    `arc` radians of the cylinder, meeting the plate along two creases."""
    t0 = (math.pi - arc) / 2
    thetas = np.linspace(t0, t0 + arc, n_arc + 1)
    ys = np.concatenate([
        np.linspace(3.0, math.cos(t0), 5)[:-1],
        np.cos(thetas),
        np.linspace(math.cos(t0 + arc), -3.0, 5)[1:],
    ])
    zs = np.concatenate([np.zeros(4), np.sin(thetas) - math.sin(t0), np.zeros(4)])
    xs = np.linspace(0.0, 4.0, n_x + 1)
    v = np.array([[x, y, z] for x in xs for y, z in zip(ys, zs)])
    c = len(ys)
    f = []
    for i in range(n_x):
        for j in range(c - 1):
            a, b, d, e = i * c + j, i * c + j + 1, (i + 1) * c + j, (i + 1) * c + j + 1
            f += [[a, b, d], [b, e, d]]
    return v, np.array(f, dtype=np.int64)


@pytest.mark.parametrize("arc, merges", [(math.pi, False), (math.pi / 3, True)])
def test_a_region_whose_normals_spread_widely_never_merges_D6b(arc, merges, monkeypatch):
    # LSC off keeps the ridge whole in stage 1. Over a half cylinder its
    # normals' mean resultant length is 2/pi < cos 30: its mean normal points
    # straight up like the plate's, yet it must not merge across the 90-degree
    # creases. A 60-degree ridge (length 0.95) is a region like any other.
    v, f = ridge_on_a_plate(arc=arc)
    normals, areas, _ = face_geometry(v, f)
    assert (normals[:, 2] > -1e-12).all()
    seg = segment(v, f, lsc=False, trim_angle=None)
    assert seg.stage_region_counts["triangle_merging"] == 3
    assert seg.stage_region_counts["region_merging"] == (1 if merges else 3)
    labels = seg.stage_labels["triangle_merging"]
    topo = build_topology(f, v.shape[0])
    h = region_merging_kernel(labels, topo.face_pairs, normals, areas, np.zeros(len(f), bool), False)
    ref = naive.region_merging(labels, f, normals, areas, np.zeros(len(f), bool), False)
    assert [[a, b] for a, b, _ in ref] == h.merges.tolist()
    # With only exact cancellation ruled out, the ridge's upward mean normal
    # would join both plate halves to it at an angle of 0.
    monkeypatch.setattr(region_merging, "NO_NORMAL_TOL", 1e-9)
    assert segment(v, f, lsc=False, trim_angle=None).stage_region_counts["region_merging"] == 1


def test_ties_go_to_the_smaller_region_pair_D6():
    # Four coplanar regions in a row: every adjacent pair has dot 1; the pair
    # (0, 1) merges first, then (0, 2), then (0, 3).
    v = np.array([[i, y, 0.0] for i in range(5) for y in (0.0, 1.0)])
    f = np.array([[2 * i, 2 * i + 2, 2 * i + 3] for i in range(4)] + [[2 * i, 2 * i + 3, 2 * i + 1] for i in range(4)])
    labels = np.array([0, 1, 2, 3, 0, 1, 2, 3])
    normals, areas, _ = face_geometry(v, f)
    topo = build_topology(f, v.shape[0])
    h = region_merging_kernel(labels, topo.face_pairs, normals, areas, np.zeros(8, bool), False)
    assert h.merges.tolist() == [[0, 1], [0, 2], [0, 3]]
    np.testing.assert_array_equal(h.merge_dots, [1.0, 1.0, 1.0])
