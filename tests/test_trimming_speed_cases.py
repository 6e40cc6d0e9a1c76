"""The fast paths of stage 3 give the results of the plain numpy expressions they replace."""

from __future__ import annotations

import numpy as np
from conftest import PROPERTY, small_meshes, subdivided_box
from hypothesis import given
from hypothesis import strategies as st

from meshseg import segment
from meshseg.adjacency import build_topology
from meshseg.boundary_trimming import (
    _compact_ids,
    _region_normals,
    trim_boundaries,
)
from meshseg.geometry import face_geometry
from meshseg.labels import relabel_first_appearance, split_connected


@PROPERTY
@given(small_meshes(), st.integers(0, 2**32 - 1), st.integers(1, 8))
def test_split_connected_equals_a_bfs(mesh, seed, k):
    v, f = mesh
    rng = np.random.default_rng(seed)
    lab = rng.integers(0, k, f.shape[0])
    pairs = build_topology(f, v.shape[0]).face_pairs
    # Reference: breadth-first search over same-label neighbours.
    nbrs = [[] for _ in range(f.shape[0])]
    for a, b in pairs.tolist():
        if lab[a] == lab[b]:
            nbrs[a].append(b)
            nbrs[b].append(a)
    comp = -np.ones(f.shape[0], dtype=np.int64)
    for s in range(f.shape[0]):
        if comp[s] >= 0:
            continue
        comp[s] = s
        todo = [s]
        while todo:
            x = todo.pop()
            for y in nbrs[x]:
                if comp[y] < 0:
                    comp[y] = s
                    todo.append(y)
    assert np.array_equal(split_connected(lab, pairs), relabel_first_appearance(comp))


def test_compact_ids_is_the_unique_inverse():
    rng = np.random.default_rng(0)
    for hi in (3, 1000, 10**12):
        lab = rng.integers(0, hi, 500)
        assert np.array_equal(_compact_ids(lab), np.unique(lab, return_inverse=True)[1])


def test_region_normals_match_bincount():
    v, f = subdivided_box(2)
    v = v + np.random.default_rng(1).normal(0, 0.02, v.shape)
    normals, areas, _ = face_geometry(v, f)
    lab = np.random.default_rng(2).integers(0, 7, f.shape[0])
    w = areas[:, None] * normals
    s = np.stack([np.bincount(lab, weights=w[:, i], minlength=7) for i in range(3)], axis=1)
    want = s / np.linalg.norm(s, axis=1)[:, None]
    assert np.array_equal(_region_normals(lab, normals, areas, 7), want)


def test_disconnected_input_regions_are_split():
    # Two far-apart faces of a box share a label: the output splits them.
    v, f = subdivided_box(2)
    lab = segment(v, f, trim_angle=None).labels.copy()
    lab[lab == lab[0]] = -1
    lab[lab == -1] = lab.max() + 1
    far = int(np.argmax(np.linalg.norm(v[f].mean(axis=1) - v[f[0]].mean(axis=0), axis=1)))
    lab[far] = lab[0]
    out = trim_boundaries(v, f, lab)
    pairs = build_topology(f, v.shape[0]).face_pairs
    assert np.array_equal(out, split_connected(out, pairs))
    assert out[0] != out[far]
