"""Stage 2 on the shapes its drift-bounded re-scoring is built for (D6).

`meshseg.region_merging` finds a region's best pair from a heap keyed at a
stale reference normal, bounded by the drift since; these cases drive that
path hard (a big region absorbing many islands one by one, large drifts,
exact ties everywhere, ownership moving as regions grow) and compare the
whole merge sequence, to the last bit, with the slow reference.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import as_arrays, grid, subdivided_box

import naive
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry
from meshseg.labels import relabel_first_appearance
import meshseg.region_merging as rm
from meshseg.region_merging import region_merging_kernel


def run_both(v, f, labels, flip, unoriented):
    normals, areas, _ = face_geometry(v, f)
    labels = relabel_first_appearance(np.asarray(labels))
    topo = build_topology(f, v.shape[0])
    h = region_merging_kernel(labels, topo.face_pairs, normals, areas, flip, unoriented)
    ref = naive.region_merging(labels, f, normals, areas, flip, unoriented)
    # Without spare room every pool and heap must grow, between passes of
    # the merge loop, many times: the merge sequence may not change.
    saved = rm.ROOM
    rm.ROOM = False
    try:
        tight = region_merging_kernel(labels, topo.face_pairs, normals, areas, flip, unoriented)
    finally:
        rm.ROOM = saved
    np.testing.assert_array_equal(tight.merges, h.merges)
    np.testing.assert_array_equal(tight.merge_dots, h.merge_dots)
    return h, ref


def assert_same(h, ref):
    # The naive flip test can round differently at orthogonal merges (see
    # test_region_merging.comparable): compare up to the first one.
    n = next((i + 1 for i, (*_, d) in enumerate(ref) if abs(d) < 1e-9), len(ref))
    assert [(int(a), int(b)) for a, b in h.merges[:n]] == [(a, b) for a, b, _ in ref[:n]]
    np.testing.assert_array_equal(h.merge_dots[:n], np.array([d for *_, d in ref[:n]], dtype=np.float64))
    if n == len(ref):
        assert h.merges.shape[0] == n


def test_flat_grid_every_face_a_region_all_ties():
    v, f = grid(np.zeros((10, 10)))
    labels = np.arange(f.shape[0])
    h, ref = run_both(v, f, labels, np.zeros(f.shape[0], bool), False)
    assert np.all(h.merge_dots == 1.0)
    assert_same(h, ref)


@pytest.mark.parametrize("unoriented", [False, True])
def test_subdivided_box_every_face_a_region(unoriented):
    v, f = subdivided_box(2)
    labels = np.arange(f.shape[0])
    h, ref = run_both(v, f, labels, np.zeros(f.shape[0], bool), unoriented)
    assert_same(h, ref)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("unoriented", [False, True])
def test_big_region_absorbs_islands(seed, unoriented):
    rng = np.random.default_rng(seed)
    n = 18
    v, f = grid(rng.normal(scale=rng.choice([0.05, 0.3]), size=(n, n)), diagonals=rng.random((n - 1, n - 1)) < 0.5)
    m = f.shape[0]
    # About half the faces in one big (not necessarily connected) region, the
    # rest single-face islands: the big one absorbs them one by one.
    labels = np.where(rng.random(m) < 0.5, 0, np.arange(1, m + 1))
    flip = rng.random(m) < 0.5 if unoriented else np.zeros(m, bool)
    h, ref = run_both(v, f, labels, flip, unoriented)
    assert_same(h, ref)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("unoriented", [False, True])
def test_noisy_sphere_every_face_a_region(seed, unoriented):
    rng = np.random.default_rng(seed)
    v, f = as_arrays(trimesh.creation.icosphere(subdivisions=2))
    v = v + rng.normal(scale=0.02, size=v.shape)
    m = f.shape[0]
    flip = rng.random(m) < 0.5 if unoriented else np.zeros(m, bool)
    if unoriented:
        f = np.where(flip[:, None], f[:, ::-1], f)
    h, ref = run_both(v, f, np.arange(m), flip, unoriented)
    assert_same(h, ref)
