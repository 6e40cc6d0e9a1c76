"""`mesh_statistics` against counts made the slow way from the face list."""

from __future__ import annotations

import math

import numpy as np
import trimesh
from conftest import PROPERTY, small_meshes
from hypothesis import given

from meshseg.stats import mesh_statistics


def reference(v, f):
    # Sides of each face, a side with a repeated corner dropped.
    sides = {}
    for i, face in enumerate(f.tolist()):
        for k in range(3):
            a, b = face[k], face[(k + 1) % 3]
            if a != b:
                sides.setdefault((min(a, b), max(a, b)), []).append((i, 1 if a < b else -1))
    faces_of = {e: sorted({i for i, _ in s}) for e, s in sides.items()}

    def count_components(joins):
        parent = list(range(len(f)))

        def root(x):
            while parent[x] != x:
                x = parent[x]
            return x

        for group in joins:
            for g in group[1:]:
                ra, rb = root(group[0]), root(g)
                if ra != rb:
                    parent[rb] = ra
        return sum(root(x) == x for x in range(len(f)))

    stars = {}
    for i, face in enumerate(f.tolist()):
        for x in set(face):
            stars.setdefault(x, []).append(i)
    lengths = [math.dist(v[a], v[b]) for a, b in sides]
    return {
        "edges": len(sides),
        "boundary_edges": sum(len(fs) == 1 for fs in faces_of.values()),
        "non_manifold_edges": sum(len(fs) > 2 for fs in faces_of.values()),
        "edge_components": count_components(list(faces_of.values())),
        "components": count_components(list(stars.values())),
        "inconsistent_edges": sum(
            len(faces_of[e]) == 2 and sum(d for _, d in s) != 0 for e, s in sides.items()
        ),
        "mean_edge_length": float(np.mean(lengths)) if lengths else 0.0,
    }


@PROPERTY
@given(small_meshes())
def test_statistics_match_the_face_list(mesh):
    v, f = mesh
    got = mesh_statistics(v, f)
    want = reference(v, f)
    for key in ("edges", "boundary_edges", "non_manifold_edges", "edge_components", "components",
                "inconsistent_edges"):
        assert got[key] == want[key], key
    assert math.isclose(got["mean_edge_length"], want["mean_edge_length"], rel_tol=1e-12)
    assert got["watertight"] == (want["edges"] > 0 and want["boundary_edges"] == 0
                                 and want["non_manifold_edges"] == 0)
    assert got["consistently_oriented"] == (want["inconsistent_edges"] == 0)
    assert got["triangles"] == len(f) and got["vertices"] == len(v)


def test_statistics_of_known_shapes():
    box = trimesh.creation.box()
    s = mesh_statistics(box.vertices, box.faces)
    assert (s["edges"], s["watertight"], s["components"], s["consistently_oriented"]) == (18, True, 1, True)
    f = np.array(box.faces)
    f[0] = f[0][::-1]  # one face wound the other way: its three edges disagree
    s = mesh_statistics(box.vertices, f)
    assert (s["inconsistent_edges"], s["consistently_oriented"]) == (3, False)
    # Two triangles touching at one vertex: one component, two edge components.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    s = mesh_statistics(v, np.array([[0, 1, 2], [0, 3, 4]]))
    assert (s["components"], s["edge_components"], s["boundary_edges"]) == (1, 2, 6)
