"""What meshseg sees in a mesh: counts, manifoldness, winding, components.

`mesh_statistics` summarises a welded triangle mesh without segmenting
it. ``meshseg info`` prints it and the ``.json`` report of ``meshseg
segment`` embeds it, so the numbers a user sees before and after a run are
the same.
"""

from __future__ import annotations

import numpy as np
from ._jit import njit

from ._validate import check_mesh
from .adjacency import build_topology
from .geometry import bounding_box, face_geometry

__all__ = ["mesh_statistics"]


def mesh_statistics(vertices, faces, *, topology=None):
    """Counts and checks of a triangle mesh, as plain Python numbers.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    topology : meshseg.adjacency.Topology, optional
        Precomputed ``build_topology(faces, n)``.

    Returns
    -------
    dict
        ``vertices``, ``triangles``, ``edges`` (unique), ``boundary_edges``
        (one face), ``non_manifold_edges`` (three or more faces),
        ``watertight`` (neither of those), ``degenerate_faces`` (no normal,
        see `meshseg.geometry`), ``components`` (faces sharing a vertex
        are connected), ``edge_components`` (faces sharing an edge are
        connected; what segmentation can merge across),
        ``inconsistent_edges`` (two-face edges whose faces run them in the
        same direction), ``consistently_oriented`` (no such edge),
        ``mean_edge_length``, ``bbox_min``, ``bbox_max`` (lists of 3) and
        ``surface_area``.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> s = mesh_statistics(box.vertices, box.faces)
    >>> s["triangles"], s["watertight"], s["components"], s["consistently_oriented"]
    (12, True, 1, True)
    """
    v, f = check_mesh(vertices, faces)
    topo = build_topology(f, v.shape[0]) if topology is None else topology
    _, areas, degenerate = face_geometry(v, f)
    edges = topo.edges
    m = f.shape[0]
    n_border, n_nonmanifold, length_sum, n_edge_comp, n_vert_comp, inconsistent = _summary(
        v, f, edges, topo.edge_face_offsets, topo.face_edges, topo.vertex_face_offsets,
        topo.vertex_faces, topo.face_pairs,
    )
    n_edges = int(edges.shape[0])
    lo, hi = bounding_box(v)
    return {
        "vertices": int(v.shape[0]),
        "triangles": int(m),
        "edges": n_edges,
        "boundary_edges": int(n_border),
        "non_manifold_edges": int(n_nonmanifold),
        "watertight": bool(n_edges > 0 and n_border == 0 and n_nonmanifold == 0),
        "degenerate_faces": int(np.count_nonzero(degenerate)),
        "components": int(n_vert_comp),
        "edge_components": int(n_edge_comp),
        "inconsistent_edges": int(inconsistent),
        "consistently_oriented": bool(inconsistent == 0),
        "mean_edge_length": float(length_sum / n_edges) if n_edges else 0.0,
        "bbox_min": lo.tolist(),
        "bbox_max": hi.tolist(),
        "surface_area": float(areas.sum()),
    }


@njit(cache=True, helper=True)
def _root(parent, x):
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True, helper=True)
def _components(parent):
    n = 0
    for f in range(parent.shape[0]):
        if _root(parent, f) == f:
            n += 1
    return n


@njit(cache=True)
def _summary(v, faces, edges, e_off, face_edges, vf_off, vf, face_pairs):
    """Border and non-manifold edge counts, total edge length, the numbers
    of edge- and vertex-connected face components, and the two-face edges
    both faces run in the same direction (one pass over each array)."""
    ne = edges.shape[0]
    n_border = 0
    n_nonmanifold = 0
    length = 0.0
    for e in range(ne):
        c = e_off[e + 1] - e_off[e]
        if c == 1:
            n_border += 1
        elif c > 2:
            n_nonmanifold += 1
        a, b = edges[e, 0], edges[e, 1]
        dx = v[a, 0] - v[b, 0]
        dy = v[a, 1] - v[b, 1]
        dz = v[a, 2] - v[b, 2]
        length += np.sqrt(dx * dx + dy * dy + dz * dz)
    m = faces.shape[0]
    parent = np.arange(m)
    for i in range(face_pairs.shape[0]):
        ra = _root(parent, face_pairs[i, 0])
        rb = _root(parent, face_pairs[i, 1])
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    n_edge = _components(parent)
    # Faces sharing a vertex: every face of a star joins the star's first.
    for x in range(vf_off.shape[0] - 1):
        if vf_off[x + 1] - vf_off[x] < 2:
            continue
        r0 = _root(parent, vf[vf_off[x]])
        for i in range(vf_off[x] + 1, vf_off[x + 1]):
            r = _root(parent, vf[i])
            if r != r0:
                lo = min(r, r0)
                parent[max(r, r0)] = lo
                r0 = lo
    n_vertex = _components(parent)
    # Direction sum per edge: +1 where a face runs it from its smaller
    # vertex, -1 otherwise (a face listing one edge twice counts each side).
    total = np.zeros(ne, dtype=np.int64)
    for f in range(m):
        for k in range(3):
            e = face_edges[f, k]
            if e >= 0:
                total[e] += 1 if faces[f, k] < faces[f, (k + 1) % 3] else -1
    inconsistent = 0
    for e in range(ne):
        if e_off[e + 1] - e_off[e] == 2 and total[e] != 0:
            inconsistent += 1
    return n_border, n_nonmanifold, length, n_edge, n_vertex, inconsistent
