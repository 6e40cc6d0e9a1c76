"""Tests for meshseg.adjacency: `build_topology` against brute force (D1)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PROPERTY, edge_map, face_sides, fan_meshes, small_meshes, tet
from hypothesis import given

import naive
from meshseg.adjacency import FAN_LIMIT, MAX_FACES, build_topology


def check_topology(vertices, faces):
    n = vertices.shape[0]
    topo = build_topology(faces, n)
    # Face pairs: every pair sharing an edge once, i < j, sorted (O(m^2) reference).
    ref = naive.adjacent_pairs(faces)
    np.testing.assert_array_equal(topo.face_pairs, ref)
    assert topo.face_pairs.shape[1] == 2
    for name in ("vertex_face_offsets", "vertex_faces", "edges", "face_edges", "edge_face_offsets",
                 "edge_faces", "face_pairs"):
        assert getattr(topo, name).dtype == np.int32, name

    # Edges: the unique undirected sides, (lo, hi) sorted.
    emap = edge_map(faces)
    ref_edges = np.array(sorted(emap), dtype=np.int64).reshape(-1, 2)
    np.testing.assert_array_equal(topo.edges, ref_edges)
    eid = {tuple(e): i for i, e in enumerate(ref_edges.tolist())}

    # Faces of each edge, ascending, each face once.
    assert topo.edge_face_offsets[0] == 0
    assert topo.edge_face_offsets.shape == (len(ref_edges) + 1,)
    for i, e in enumerate(ref_edges.tolist()):
        got = topo.edge_faces[topo.edge_face_offsets[i] : topo.edge_face_offsets[i + 1]]
        assert got.tolist() == sorted(set(emap[tuple(e)]))
    np.testing.assert_array_equal(topo.edge_valence, [len(set(emap[tuple(e)])) for e in ref_edges.tolist()])

    # Side k of face f is the edge of corners k, k+1, or -1 when they coincide.
    for f, face in enumerate(faces.tolist()):
        for k in range(3):
            a, b = face[k], face[(k + 1) % 3]
            want = -1 if a == b else eid[(min(a, b), max(a, b))]
            assert topo.face_edges[f, k] == want

    # Vertex stars: the faces with a corner at v, ascending, once each.
    for v in range(n):
        got = topo.vertex_faces[topo.vertex_face_offsets[v] : topo.vertex_face_offsets[v + 1]]
        assert got.tolist() == [f for f, face in enumerate(faces.tolist()) if v in face]

    # face_neighbors agrees with the pairs.
    nb = {f: set() for f in range(len(faces))}
    for a, b in ref.tolist():
        nb[a].add(b)
        nb[b].add(a)
    for f in range(len(faces)):
        assert topo.face_neighbors(f).tolist() == sorted(nb[f])
    return topo


@PROPERTY
@given(small_meshes())
def test_topology_equals_brute_force(mesh):
    check_topology(*mesh)


def test_tet_every_pair_adjacent():
    v, f = tet()
    topo = check_topology(v, f)
    assert topo.face_pairs.tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    assert topo.edges.shape == (6, 2)
    assert (topo.edge_valence == 2).all()


def test_non_manifold_edge_pairs_every_face_D1():
    # Three faces on the edge (0, 1) and one face touching only at vertex 0.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [-1, 0, 0], [-1, 1, 0]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [0, 5, 6]])
    topo = check_topology(v, f)
    assert topo.face_pairs.tolist() == [[0, 1], [0, 2], [1, 2]]
    e01 = topo.edges.tolist().index([0, 1])
    assert topo.edge_valence[e01] == 3


def test_faces_sharing_two_edges_are_one_pair():
    # A duplicated face (either winding) shares three edges: still one pair.
    v, f = tet()
    f = np.concatenate([f, f[:1, ::-1]])
    topo = check_topology(v, f)
    assert topo.face_pairs.tolist().count([0, 4]) == 1


def test_repeated_index_face_has_one_edge():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 0, 1], [1, 0, 1]])
    topo = check_topology(v, f)
    assert topo.face_edges[1].tolist().count(-1) == 1
    assert sorted(face_sides(f[2])) == [(0, 1)]
    assert topo.face_pairs.tolist() == [[0, 1], [0, 2], [1, 2]]


def test_too_large_for_int32_topology_is_refused():
    # A broadcast view: the shape of a huge mesh without its memory.
    faces = np.broadcast_to(np.array([[0, 1, 2]]), (MAX_FACES + 1, 3))
    with pytest.raises(ValueError, match="int32 topology holds at most"):
        build_topology(faces, 3)
    with pytest.raises(ValueError, match="2\\*\\*31 - 1 vertices"):
        build_topology(np.array([[0, 1, 2]]), 2**31)


# --------------------------------------------------------------------------
# D1b: fans of more than FAN_LIMIT faces on one edge form a ring.

@PROPERTY
@given(fan_meshes())
def test_fans_form_rings_D1b(mesh):
    check_topology(*mesh)


def test_fan_rule_D1b_small_fan_keeps_every_pair_large_fan_is_a_ring():
    for k, want in ((FAN_LIMIT, FAN_LIMIT * (FAN_LIMIT - 1) // 2), (FAN_LIMIT + 1, FAN_LIMIT + 1)):
        f = np.c_[np.zeros(k, int), np.ones(k, int), np.arange(2, k + 2)]
        topo = build_topology(f, k + 2)
        assert topo.face_pairs.shape[0] == want
    pairs = {tuple(p) for p in topo.face_pairs.tolist()}
    assert pairs == {(i, i + 1) for i in range(k - 1)} | {(0, k - 1)}


def test_many_faces_on_one_edge_is_linear():
    # 200,000 faces on one edge, and 100,000 copies of one triangle: one pair
    # a face (all pairs would be 2e10 and 5e9), built in well under a second.
    k = 200_000
    f = np.c_[np.zeros(k, int), np.ones(k, int), np.arange(2, k + 2)]
    topo = build_topology(f, k + 2)
    assert topo.face_pairs.shape[0] == k
    topo = build_topology(np.tile([[0, 1, 2]], (k // 2, 1)), 3)
    assert topo.face_pairs.shape[0] == k // 2
    assert (np.diff(topo.face_pairs[:, 0]) >= 0).all()
