"""What meshseg sees in a mesh: counts, manifoldness, winding, components.

`mesh_statistics` summarises a welded triangle mesh without segmenting
it. ``meshseg info`` prints it and the ``.json`` report of ``meshseg
segment`` embeds it, so the numbers a user sees before and after a run are
the same.
"""

from __future__ import annotations

import numpy as np

from ._validate import check_mesh
from .adjacency import build_topology
from .geometry import face_geometry
from .labels import split_connected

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
    valence = topo.edge_valence
    edges = topo.edges
    lengths = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    m = f.shape[0]
    zeros = np.zeros(m, dtype=np.int64)
    edge_comp = split_connected(zeros, topo.face_pairs)
    vert_comp = split_connected(zeros, _vertex_face_pairs(topo))
    inconsistent = _inconsistent_edges(f, topo.face_edges, valence)
    return {
        "vertices": int(v.shape[0]),
        "triangles": int(m),
        "edges": int(edges.shape[0]),
        "boundary_edges": int(np.count_nonzero(valence == 1)),
        "non_manifold_edges": int(np.count_nonzero(valence > 2)),
        "watertight": bool(edges.shape[0] > 0 and np.all(valence == 2)),
        "degenerate_faces": int(np.count_nonzero(degenerate)),
        "components": int(vert_comp.max()) + 1 if m else 0,
        "edge_components": int(edge_comp.max()) + 1 if m else 0,
        "inconsistent_edges": inconsistent,
        "consistently_oriented": inconsistent == 0,
        "mean_edge_length": float(lengths.mean()) if lengths.size else 0.0,
        "bbox_min": v.min(axis=0).tolist(),
        "bbox_max": v.max(axis=0).tolist(),
        "surface_area": float(areas.sum()),
    }


def _vertex_face_pairs(topo):
    """Pairs of consecutive faces in each vertex star: connects every star."""
    off = topo.vertex_face_offsets
    star = topo.vertex_faces
    if star.size < 2:
        return np.zeros((0, 2), dtype=np.int64)
    same = np.ones(star.size - 1, dtype=bool)
    # a pair (j, j + 1) crosses into the next vertex's star where j + 1 starts one
    starts = off[1:-1]
    same[starts[(starts > 0) & (starts < star.size)] - 1] = False
    j = np.flatnonzero(same)
    return np.stack([star[j], star[j + 1]], axis=1)


def _inconsistent_edges(faces, face_edges, valence):
    """Two-face edges traversed in the same direction by both faces."""
    nxt = np.roll(faces, -1, axis=1)
    sign = np.where(faces < nxt, 1, -1)
    ok = face_edges >= 0
    # a face with a repeated corner can list one edge twice; count each side once
    total = np.bincount(face_edges[ok], weights=sign[ok], minlength=valence.shape[0])
    return int(np.count_nonzero((valence == 2) & (total != 0)))
