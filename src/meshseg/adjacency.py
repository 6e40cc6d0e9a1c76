"""Mesh topology: vertex stars, unique edges and face adjacency.

Everything here works on vertex indices only (after welding). Two faces are
adjacent when they share an edge; at a non-manifold edge (3+ faces) every
pair of its faces is adjacent (docs/ALGORITHM.md D1) while it has at most
`FAN_LIMIT` faces; the faces of a larger fan are adjacent to their
neighbours in ascending face order only, closing a ring (D1b), so that the
pairs stay linear in the input. Faces that touch only at a
vertex are not adjacent. A face with a repeated vertex index has fewer than
three edges: ``(a, a, b)`` has the single edge ``(a, b)``.

`build_topology` computes it all in O(m * valence) without sorting: each
edge is found through the vertex star of one endpoint, which is faster than
the sort-and-group that trimesh's ``face_adjacency`` uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ._jit import njit

from ._prefetch import prefetch
from ._validate import canonical
from .stable_sort import stable_argsort

__all__ = ["Topology", "build_topology", "MAX_FACES", "FAN_LIMIT"]

# D1b: an edge with more faces than this is a fan whose faces form a ring
# (each adjacent to the next in ascending order, the last to the first)
# instead of every pair of them.
FAN_LIMIT = 16

# How far ahead the topology loops prefetch: vertices in `_edges_and_faces`,
# faces in `_face_pairs`.
PREFETCH_VERTICES = 8
PREFETCH_FACES = 8

# The largest mesh whose topology fits int32 indices: the vertex stars and
# the edge-face lists hold up to 3 entries per face.
MAX_FACES = (2**31 - 1) // 3


@dataclass(frozen=True)
class Topology:
    """Connectivity of a triangle mesh (no geometry).

    Index arrays are int32 (half the memory of int64, and half the memory
    traffic of every kernel that walks them); `build_topology` refuses
    meshes too large for them (`MAX_FACES`).

    Attributes
    ----------
    n_vertices : int
    faces : (m, 3) int64
        The validated input faces (not a copy).
    vertex_face_offsets : (n + 1,) int32
        CSR offsets: the faces around vertex ``v`` are
        ``vertex_faces[vertex_face_offsets[v]:vertex_face_offsets[v + 1]]``,
        ascending.
    vertex_faces : (s,) int32
    edges : (e, 2) int32
        Unique undirected edges, ``edges[:, 0] < edges[:, 1]``, sorted by
        ``(edges[:, 0], edges[:, 1])``.
    face_edges : (m, 3) int32
        Edge id of side ``k`` (corners ``k`` and ``k + 1``) of each face; -1
        where the side collapses (repeated vertex).
    edge_face_offsets : (e + 1,) int32
    edge_faces : (t,) int32
        CSR: the faces of edge ``i``, ascending.
    face_pairs : (p, 2) int32
        Every adjacent face pair once, ``i < j``, sorted by ``(i, j)``.
    """

    n_vertices: int
    faces: np.ndarray
    vertex_face_offsets: np.ndarray
    vertex_faces: np.ndarray
    edges: np.ndarray
    face_edges: np.ndarray
    edge_face_offsets: np.ndarray
    edge_faces: np.ndarray
    face_pairs: np.ndarray

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def edge_valence(self) -> np.ndarray:
        """(e,) number of faces on each edge: 1 border, 2 manifold, 3+ non-manifold."""
        return np.diff(self.edge_face_offsets)

    def face_neighbors(self, f: int) -> np.ndarray:
        """Faces adjacent to face `f` (sharing an edge; D1, D1b), ascending."""
        out = []
        for e in self.face_edges[f]:
            if e >= 0:
                on = self.edge_faces[self.edge_face_offsets[e] : self.edge_face_offsets[e + 1]]
                if on.shape[0] > FAN_LIMIT:
                    i = int(np.searchsorted(on, f))
                    on = on[[i - 1, (i + 1) % on.shape[0]]]
                out.append(on)
        if not out:
            return np.zeros(0, dtype=np.int32)
        nb = np.unique(np.concatenate(out))
        return nb[nb != f]


def build_topology(faces, n_vertices):
    """Build the `Topology` of validated `faces` over `n_vertices` vertices.

    Parameters
    ----------
    faces : (m, 3) int64, C-contiguous, indices in ``[0, n_vertices)``
    n_vertices : int

    Returns
    -------
    Topology

    Raises
    ------
    ValueError
        If the mesh has more than `MAX_FACES` faces or 2**31 vertices.
    """
    m = np.shape(faces)[0]
    if m > MAX_FACES or n_vertices >= 2**31:
        raise ValueError(
            f"the mesh has {m:,} faces and {int(n_vertices):,} vertices; meshseg's "
            f"int32 topology holds at most {MAX_FACES:,} faces and 2**31 - 1 vertices"
        )
    faces = canonical(faces, np.int64)
    offsets, star, edges, face_edges, e_off, e_faces, pairs = _topology_arrays(faces, int(n_vertices))
    return Topology(
        n_vertices=int(n_vertices),
        faces=faces,
        vertex_face_offsets=offsets,
        vertex_faces=star,
        edges=edges,
        face_edges=face_edges,
        edge_face_offsets=e_off,
        edge_faces=e_faces,
        face_pairs=pairs,
    )


@njit(cache=True)
def _topology_arrays(faces, n):
    """All of `build_topology`'s arrays in one compiled call (one cached
    kernel to load per process instead of three)."""
    offsets, star = _vertex_stars(faces, n)
    edges, face_edges, e_off, e_faces = _edges_and_faces(faces, offsets, star)
    pairs = _face_pairs(face_edges, e_off, e_faces)
    return offsets, star, edges, face_edges, e_off, e_faces, pairs


@njit(cache=True, helper=True)
def _vertex_stars(faces, n):
    """CSR of the faces around each vertex (a face listed once per distinct corner)."""
    m = faces.shape[0]
    counts = np.zeros(n + 1, dtype=np.int32)
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        counts[a + 1] += 1
        if b != a:
            counts[b + 1] += 1
        if c != a and c != b:
            counts[c + 1] += 1
    for v in range(n):
        counts[v + 1] += counts[v]
    fill = counts[:-1].copy()
    star = np.empty(np.int64(counts[n]), dtype=np.int32)
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        star[fill[a]] = f
        fill[a] += 1
        if b != a:
            star[fill[b]] = f
            fill[b] += 1
        if c != a and c != b:
            star[fill[c]] = f
            fill[c] += 1
    return counts, star


@njit(cache=True, helper=True)
def _edges_and_faces(faces, offsets, star):
    """Unique edges, the edge of each face side, and the faces of each edge.

    Vertex-centric: edge ``(a, b)``, ``a < b``, is found in the star of
    ``a``; the faces around ``a`` that contain ``b`` are its faces, already
    ascending because the star is.
    """
    m = faces.shape[0]
    n = offsets.shape[0] - 1
    face_edges = np.full((m, 3), -1, dtype=np.int32)
    edges = np.empty((3 * m, 2), dtype=np.int32)
    e_off = np.zeros(3 * m + 1, dtype=np.int32)
    e_faces = np.empty(3 * m, dtype=np.int32)
    n_edges = 0
    n_inc = 0
    # Each face around a has at most two sides at a: one buffer fits all.
    cap = 1
    for a in range(n):
        cap = max(cap, 2 * (offsets[a + 1] - offsets[a]))
    buf_b = np.empty(cap, dtype=np.int64)
    buf_g = np.empty(cap, dtype=np.int64)
    buf_k = np.empty(cap, dtype=np.int64)
    order = np.empty(cap, dtype=np.int64)
    key_b = np.empty(cap)  # buf_b as floats (exact below 2**53): one sort kernel for all keys
    for a in range(n):
        # The faces around a come from all over the face array: start
        # loading those of a later vertex now.
        if a + PREFETCH_VERTICES < n:
            for i in range(offsets[a + PREFETCH_VERTICES], offsets[a + PREFETCH_VERTICES + 1]):
                prefetch(faces, star[i])
                prefetch(face_edges, star[i])
        # Every side (a, b) with b > a of the faces around a: (b, face, side).
        nb = 0
        for i in range(offsets[a], offsets[a + 1]):
            g = star[i]
            f0 = faces[g, 0]
            f1 = faces[g, 1]
            f2 = faces[g, 2]
            if f0 != f1 and f1 != f2 and f0 != f2:
                # The usual face: a is one corner c, on sides c (to the next
                # corner) and c - 1 (from the previous one).
                c = 0 if f0 == a else (1 if f1 == a else 2)
                nx = faces[g, (c + 1) % 3]
                pv = faces[g, (c + 2) % 3]
                if nx > a:
                    buf_b[nb] = nx
                    buf_g[nb] = g
                    buf_k[nb] = c
                    nb += 1
                if pv > a:
                    buf_b[nb] = pv
                    buf_g[nb] = g
                    buf_k[nb] = (c + 2) % 3
                    nb += 1
                continue
            for k in range(3):
                p = faces[g, k]
                q = faces[g, (k + 1) % 3]
                if p == q:
                    continue
                if p == a and q > a:
                    b = q
                elif q == a and p > a:
                    b = p
                else:
                    continue
                buf_b[nb] = b
                buf_g[nb] = g
                buf_k[nb] = k
                nb += 1
        if nb == 0:
            continue
        # Group by b, keeping the star order (faces ascending) within a group:
        # a stable sort on b does both. The edges of a get ids in increasing b.
        if nb > 32:
            for i in range(nb):
                key_b[i] = buf_b[i]
            stable_argsort(key_b, nb, order)
        else:
            for i in range(nb):
                x = buf_b[i]
                j = i - 1
                while j >= 0 and buf_b[order[j]] > x:
                    order[j + 1] = order[j]
                    j -= 1
                order[j + 1] = i
        j = 0
        while j < nb:
            b = buf_b[order[j]]
            eid = n_edges
            edges[eid, 0] = a
            edges[eid, 1] = b
            n_edges += 1
            last_g = -1
            while j < nb and buf_b[order[j]] == b:
                g = buf_g[order[j]]
                face_edges[g, buf_k[order[j]]] = eid
                if g != last_g:  # (a, b, a) has this edge on two sides
                    e_faces[n_inc] = g
                    n_inc += 1
                    last_g = g
                j += 1
            e_off[n_edges] = n_inc
    return edges[:n_edges].copy(), face_edges, e_off[: n_edges + 1].copy(), e_faces[:n_inc].copy()


@njit(cache=True, helper=True)
def _ring_position(e_faces, lo, hi, f):
    """Index of face `f` in the ascending ``e_faces[lo:hi]``."""
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if e_faces[mid] <= f:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, helper=True)
def ring_neighbours(e_faces, lo, hi, f):
    """The faces before and after face `f` in the ring ``e_faces[lo:hi]`` of
    a fan (D1b; ascending, the last followed by the first)."""
    i = _ring_position(e_faces, lo, hi, f)
    prev = e_faces[hi - 1] if i == lo else e_faces[i - 1]
    nxt = e_faces[lo] if i == hi - 1 else e_faces[i + 1]
    return prev, nxt


@njit(cache=True, helper=True)
def _adjacent_on(e, f, g, e_off, e_faces):
    """Whether faces f and g, both on edge e, are adjacent through it (D1, D1b)."""
    lo = e_off[e]
    hi = e_off[e + 1]
    if hi - lo <= FAN_LIMIT:
        return True
    prev, nxt = ring_neighbours(e_faces, lo, hi, f)
    return g == prev or g == nxt


@njit(cache=True, helper=True)
def _shares_earlier_edge(face_edges, f, k, g, e_off, e_faces):
    """Whether face g is adjacent to f through one of f's sides 0..k-1 (so
    the pair was emitted there)."""
    for k2 in range(k):
        e = face_edges[f, k2]
        if e < 0:
            continue
        for j in range(3):
            if face_edges[g, j] == e and _adjacent_on(e, f, g, e_off, e_faces):
                return True
    return False


@njit(cache=True, helper=True)
def _face_pairs(face_edges, e_off, e_faces):
    m = face_edges.shape[0]
    # Room for every pair of faces on each edge (k faces -> k(k-1)/2 pairs,
    # or k for a ring, D1b): exact unless two faces share more than one edge,
    # so one pass fills it.
    upper = 0
    for e in range(e_off.shape[0] - 1):
        d = e_off[e + 1] - e_off[e]
        upper += d * (d - 1) // 2 if d <= FAN_LIMIT else d
    pairs = np.empty((upper, 2), dtype=np.int32)
    n = 0
    for f in range(m):
        # The edges of a later face, then the face lists of a nearer one:
        # start their loads now (edge ids come from all over the mesh).
        if f + 2 * PREFETCH_FACES < m:
            for k in range(3):
                e = face_edges[f + 2 * PREFETCH_FACES, k]
                if e >= 0:
                    prefetch(e_off, e)
        if f + PREFETCH_FACES < m:
            for k in range(3):
                e = face_edges[f + PREFETCH_FACES, k]
                if e >= 0:
                    prefetch(e_faces, e_off[e])
        start = n
        for k in range(3):
            e = face_edges[f, k]
            if e < 0:
                continue
            lo = e_off[e]
            hi = e_off[e + 1]
            if hi - lo <= FAN_LIMIT:
                for i in range(lo, hi):
                    g = e_faces[i]
                    if g > f and not _shares_earlier_edge(face_edges, f, k, g, e_off, e_faces):
                        pairs[n, 0] = f
                        pairs[n, 1] = g
                        n += 1
                continue
            # A fan (D1b): f's ring neighbours, the previous and the next.
            prev, nxt = ring_neighbours(e_faces, lo, hi, f)
            for g in (prev, nxt):
                if g > f and not _shares_earlier_edge(face_edges, f, k, g, e_off, e_faces):
                    dup = False
                    for j in range(start, n):
                        if pairs[j, 1] == g:
                            dup = True
                    if not dup:
                        pairs[n, 0] = f
                        pairs[n, 1] = g
                        n += 1
        # Insertion sort of f's few partners, so pairs are sorted by (i, j).
        for i in range(start + 1, n):
            x = pairs[i, 1]
            j = i - 1
            while j >= start and pairs[j, 1] > x:
                pairs[j + 1, 1] = pairs[j, 1]
                j -= 1
            pairs[j + 1, 1] = x
    if n < upper:
        return pairs[:n].copy()
    return pairs
