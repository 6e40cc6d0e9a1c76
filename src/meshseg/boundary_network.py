"""The region boundary network: boundary edges, junctions, chains and
segment-vertices of a labelling (paper 3.3, Eq. 3).

Terms (docs/ALGORITHM.md, stage 3). A mesh edge is a **boundary edge** when its
faces carry more than one label or it has a single face (mesh border). A
boundary vertex is a **junction** when three or more sides meet there
(labels of its faces, plus the mesh border as side ``-1``), when it is not
passed exactly once by the boundary (pinch: boundary degree not 2) or when
it lies on a non-manifold boundary edge. The boundary edges form **chains**:
maximal paths between junctions along which the same two sides face each
other, or closed cycles without any junction. A chain is stored as a vertex
path; it is closed when its first and last vertex are equal.

Segment-vertex extraction (Eq. 3) runs once per chain rather than once per
region loop. The two are the same: a fixed vertex is never removed, so
removing a vertex updates the ABV of neighbours within its own chain only,
and the greedy order inside a chain does not depend on the other chains.
The loop minimum ("a loop keeps at least 3") is applied to chains: a
closed chain keeps 3 vertices, and the two chains of a loop that has only
two fixed vertices (two chains joining the same two junctions around one
region) keep one interior vertex between them, in the same global greedy
order. Running per chain makes both sides of a chain agree on its
segment-vertices, which the boundary network needs.

The network is used by the pipeline (`Segmentation.boundaries`), the
writers and viewer (`meshseg.export`), boundary trimming
(`meshseg.boundary_trimming`) and planar simplification.

Every kernel is jitted (``cache=True``); the first call compiles them
(a few seconds), later calls and processes reuse the cache.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ._jit import njit
from .stable_sort import stable_argsort

from meshseg._validate import canonical, check_angle, check_labels, check_mesh
from meshseg.adjacency import build_topology
from meshseg.geometry import normalise_scale

__all__ = [
    "BoundaryNetwork",
    "boundary_network",
    "boundary_vertex_angles",
    "segment_vertices",
]


@dataclass(frozen=True)
class BoundaryNetwork:
    """Region boundaries of a labelling as chains of mesh vertices.

    Chain ``i`` is the vertex path
    ``chain_vertices[chain_offsets[i]:chain_offsets[i + 1]]`` between the two
    sides ``chain_regions[i]`` (``a < b``; ``a == -1`` for the mesh border).
    It is closed when its first and last vertices are equal.

    Attributes
    ----------
    n_regions : int
        ``labels.max() + 1``.
    chain_offsets : (c + 1,) int64
    chain_vertices : (s,) int64
    chain_regions : (c, 2) int64
    chain_closed : (c,) bool
    chain_lengths : (c,) float64
        Euclidean length of each chain.
    is_segment_vertex : (s,) bool
        Per entry of `chain_vertices`: kept by segment-vertex extraction
        (chain ends always are).
    junctions : (j,) int64
        Junction vertices, ascending: 3+ sides meet (the border counts as a
        side), or the boundary passes more than once (pinch).
    region_pairs : (q, 2) int64
        Adjacent regions ``(a, b)``, ``a < b``, sorted (the border excluded).
    pair_lengths : (q,) float64
        Shared boundary length of each pair.
    border_lengths : (n_regions,) float64
        Length of each region's mesh-border boundary.
    """

    n_regions: int
    chain_offsets: np.ndarray
    chain_vertices: np.ndarray
    chain_regions: np.ndarray
    chain_closed: np.ndarray
    chain_lengths: np.ndarray
    is_segment_vertex: np.ndarray
    junctions: np.ndarray
    region_pairs: np.ndarray
    pair_lengths: np.ndarray
    border_lengths: np.ndarray

    @property
    def n_chains(self) -> int:
        return int(self.chain_regions.shape[0])

    def chain(self, i):
        """Vertex path of chain `i`, (k,) int64 (a copy)."""
        return self.chain_vertices[self.chain_offsets[i] : self.chain_offsets[i + 1]].copy()

    def chain_segment_vertices(self, i):
        """Segment-vertices of chain `i` in chain order, (k,) int64."""
        s, e = self.chain_offsets[i], self.chain_offsets[i + 1]
        return self.chain_vertices[s:e][self.is_segment_vertex[s:e]].copy()

    def chains_between(self, a, b):
        """Indices of the chains between regions `a` and `b` (-1: mesh border).

        The order of `a` and `b` does not matter.

        Returns
        -------
        (k,) int64
        """
        lo, hi = min(int(a), int(b)), max(int(a), int(b))
        hit = (self.chain_regions[:, 0] == lo) & (self.chain_regions[:, 1] == hi)
        return np.flatnonzero(hit)

    def polylines(self, vertices, *, segment_only=False):
        """Chains as coordinate polylines.

        Parameters
        ----------
        vertices : (n, 3) float
        segment_only : bool
            Keep only segment-vertices (the simplified boundary).

        Returns
        -------
        list of (k, 3) float64
            One per chain, in chain order; a closed chain repeats its first
            point at the end.
        """
        v = np.asarray(vertices, dtype=np.float64)
        out = []
        for i in range(self.n_chains):
            ids = self.chain_segment_vertices(i) if segment_only else self.chain(i)
            out.append(v[ids])
        return out


def boundary_network(vertices, faces, labels, *, trim_angle=15.0, topology=None):
    """The boundary network of any labelling.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int
        Non-negative region ids (need not be contiguous).
    trim_angle : float
        Segment-vertex threshold ``δB`` in degrees (Eq. 3). In the network a
        mesh-border run is simplified like any other chain.
    topology : meshseg.adjacency.Topology, optional
        Precomputed `build_topology(faces, n)`.

    Returns
    -------
    BoundaryNetwork

    Examples
    --------
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> f = np.array([[0, 1, 2], [0, 2, 3]])
    >>> net = boundary_network(v, f, [0, 1])
    >>> net.region_pairs.tolist(), net.pair_lengths.round(3).tolist()
    ([[0, 1]], [1.414])
    """
    v, f = check_mesh(vertices, faces)
    angle = check_angle(trim_angle, "trim_angle")
    lab = check_labels(labels, f.shape[0])
    # on coordinates scaled by a power of two (exact): no square of a length
    # overflows or underflows; the lengths come back in the input's units
    v, exponent = normalise_scale(v)
    topo = _topology(f, v.shape[0], topology)
    vadj = _vertex_adjacency(topo.edges, v.shape[0])
    ch = _chains_of(v, lab, topo, vadj, angle, border_fixed=False)
    coff, cverts, cedges, cpair, seg, junction, _ = ch
    nc = cpair.shape[0]
    n_regions = int(lab.max()) + 1 if lab.size else 0

    ev = topo.edges
    safe = np.maximum(cedges, 0)
    el = np.linalg.norm(v[ev[safe, 0]] - v[ev[safe, 1]], axis=1)
    el[cedges < 0] = 0.0
    chain_id = np.repeat(np.arange(nc), np.diff(coff))
    lengths = np.bincount(chain_id, weights=el, minlength=nc)

    inner = cpair[:, 0] >= 0
    key = cpair[inner, 0] * (n_regions + 1) + cpair[inner, 1]
    uk, inv = np.unique(key, return_inverse=True)
    pairs = np.stack([uk // (n_regions + 1), uk % (n_regions + 1)], axis=1).astype(np.int64)
    plen = np.bincount(inv.reshape(-1), weights=lengths[inner], minlength=uk.size)
    border = np.bincount(cpair[~inner, 1], weights=lengths[~inner], minlength=n_regions)

    return BoundaryNetwork(
        n_regions=n_regions,
        chain_offsets=coff,
        chain_vertices=cverts,
        chain_regions=cpair,
        chain_closed=cverts[coff[:-1]] == cverts[coff[1:] - 1] if nc else np.zeros(0, bool),
        chain_lengths=np.ldexp(lengths, exponent),
        is_segment_vertex=seg,
        junctions=np.flatnonzero(junction).astype(np.int64),
        region_pairs=pairs.reshape(-1, 2),
        pair_lengths=np.ldexp(plen.astype(np.float64), exponent),
        border_lengths=np.ldexp(border.astype(np.float64), exponent),
    )


def boundary_vertex_angles(points):
    """ABV of every vertex of a closed polygon, in degrees.

    Parameters
    ----------
    points : (k, 3) float
        The loop in order, its first point not repeated.

    Returns
    -------
    (k,) float64
        Angle at ``points[i]`` between ``points[i-1] - points[i]`` and
        ``points[i+1] - points[i]``, in ``[0, 180]`` (180 where a point
        coincides with a neighbour).

    Examples
    --------
    >>> sq = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], float)
    >>> boundary_vertex_angles(sq).round(6).tolist()
    [90.0, 180.0, 90.0, 90.0, 90.0]
    """
    p = _loop_points(points)
    k = p.shape[0]
    idx = np.arange(k)
    return np.array([180.0 - _turn(p, (i - 1) % k, i, (i + 1) % k) for i in idx], dtype=np.float64)


def segment_vertices(points, fixed=None, *, trim_angle=15.0):
    """Segment-vertices of one closed loop (paper steps i-iii, Eq. 3).

    Repeatedly removes the non-fixed vertex whose ABV is closest to 180
    degrees (ties by position in the loop) while ``180 - ABV <= trim_angle``,
    recomputing the ABV of its two neighbours from their remaining
    neighbours; at least 3 vertices stay.

    Parameters
    ----------
    points : (k, 3) float
        The loop in order, its first point not repeated.
    fixed : (k,) bool, optional
        Vertices that are never removed (junctions, border); none by default.
    trim_angle : float
        ``δB`` in degrees.

    Returns
    -------
    (k,) bool
        True for the segment-vertices.

    Examples
    --------
    >>> sq = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], float)
    >>> segment_vertices(sq).tolist()
    [True, False, True, True, True]
    """
    p = _loop_points(points)
    angle = check_angle(trim_angle, "trim_angle")
    k = p.shape[0]
    if fixed is None:
        fx = np.zeros(k, dtype=bool)
    else:
        fx = np.asarray(fixed)
        if fx.dtype != np.bool_:
            raise TypeError(f"`fixed` must be bool, got dtype {fx.dtype}")
        if fx.shape != (k,):
            raise ValueError(f"`fixed` must have shape ({k},), got {fx.shape}")
    # Vertex ids are loop positions, so ties break by position.
    off = np.array([0, k + 1], dtype=np.int64)
    ids = np.concatenate([np.arange(k), [0]]).astype(np.int64)
    cand = np.concatenate([~fx, [False]])
    keep = _extract(p, off, ids, np.ones(1, bool), cand, np.full(1, 3, np.int64),
                    -np.ones((1, 2), np.int64), angle)
    return keep[:k].copy()


def _topology(faces, n, topology):
    if topology is None:
        return build_topology(faces, n)
    if topology.n_faces != faces.shape[0] or topology.n_vertices != n:
        raise ValueError(
            f"`topology` is for {topology.n_faces} faces / {topology.n_vertices} vertices, "
            f"got {faces.shape[0]} / {n}"
        )
    return topology


def _loop_points(points):
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"`points` must be (k, 3), got shape {p.shape}")
    if p.shape[0] < 3:
        raise ValueError(f"`points` must have at least 3 loop vertices, got {p.shape[0]}")
    return canonical(p, np.float64)


class _ChainScratch:
    """Mesh-sized flags of `_classify` and `_trace_chains`, kept between passes.

    Only the entries of the last call's boundary edges and vertices are ever
    set; the next call clears just those instead of allocating.
    """

    def __init__(self, n, ne):
        self.is_bnd = np.zeros(ne, dtype=np.bool_)
        self.used = np.zeros(ne, dtype=np.bool_)
        self.bdeg = np.zeros(n, dtype=np.int64)
        self.border = np.zeros(n, dtype=np.bool_)
        self.nonmanifold = np.zeros(n, dtype=np.bool_)
        self.junction = np.zeros(n, dtype=np.bool_)
        self.bedges = np.zeros(0, dtype=np.int64)
        self.bverts = np.zeros(0, dtype=np.int64)


def _chains_of(v, lab, topo, vadj, angle, *, border_fixed, candidates=None, scratch=None):
    """Chains of `lab` with their segment-vertex flags.

    `candidates` (ascending edge ids) must hold every boundary edge of `lab`
    (default: all edges); only those are looked at. With ``border_fixed``
    the boundary edges come back as an eighth item. `scratch`
    (`_ChainScratch`) is reused; the junction flags returned are its own,
    valid until the next call.
    """
    all_edges = candidates is None
    if all_edges:
        candidates = np.zeros(0, dtype=np.int64)
    if scratch is None:
        scratch = _ChainScratch(topo.n_vertices, topo.edges.shape[0])
    sc = scratch
    bverts, bedges = _classify(
        lab, topo.edges, topo.edge_face_offsets, topo.edge_faces,
        topo.vertex_face_offsets, topo.vertex_faces, candidates, all_edges, sc.is_bnd, sc.used,
        sc.bdeg, sc.border, sc.nonmanifold, sc.junction, sc.bedges, sc.bverts,
    )
    sc.bedges, sc.bverts = bedges, bverts
    is_bnd, bdeg, junction = sc.is_bnd, sc.bdeg, sc.junction
    coff, cverts, cedges, cpair = _trace_chains(
        topo.edges, topo.edge_face_offsets, topo.edge_faces, lab, is_bnd, bdeg, junction,
        vadj[0], vadj[1], vadj[2], bverts, bedges.shape[0], sc.used,
    )
    nc = cpair.shape[0]
    first = cverts[coff[:-1]]
    last = cverts[coff[1:] - 1]
    closed = first == last
    cand = ~junction[cverts]
    cand[coff[:-1][~closed]] = False
    cand[coff[1:][~closed] - 1] = False
    if border_fixed:
        cand &= np.repeat(cpair[:, 0] >= 0, np.diff(coff))
    min_keep = np.where(closed, 3, 2).astype(np.int64)
    partner = _chain_partners(coff, cverts, cpair, junction)
    groups = _two_chain_loops(coff, cverts, cpair, partner)
    seg = (
        _extract(v, coff, cverts, closed, cand, min_keep, groups, angle)
        if nc
        else np.zeros(0, bool)
    )
    if border_fixed:
        return coff, cverts, cedges, cpair, seg, junction, partner, bedges
    return coff, cverts, cedges, cpair, seg, junction, partner


def _two_chain_loops(coff, cverts, cpair, partner):
    """Loops made of two chains between the same two junctions, as (c, 2) group ids.

    Such a loop has only two fixed vertices, so its chains together keep at
    least one interior segment-vertex ("a loop keeps at least 3"). -1: none.
    """
    nc = cpair.shape[0]
    groups = -np.ones((nc, 2), dtype=np.int64)
    if nc == 0:
        return groups
    first = cverts[coff[:-1]]
    last = cverts[coff[1:] - 1]
    keys = {}
    for c in np.flatnonzero(first != last):
        for side in range(2):
            if cpair[c, side] < 0:
                continue
            q0, q1 = partner[c, 0, side], partner[c, 1, side]
            if q0 < 0 or q1 < 0 or q0 // 2 != q1 // 2 or q0 // 2 == c:
                continue
            key = (min(c, q0 // 2), max(c, q0 // 2), int(cpair[c, side]))
            g = keys.setdefault(key, len(keys))
            groups[c, 0 if groups[c, 0] < 0 else 1] = g
    return groups


def _chain_partners(coff, cverts, cpair, junction):
    """For each chain end and side region, the chain end continuing that region's loop.

    ``partner[c, end, side]`` is ``2 * c2 + end2`` or -1 (no chain end, or
    the region passes the junction more than once).
    """
    nc = cpair.shape[0]
    partner = -np.ones((nc, 2, 2), dtype=np.int64)
    if nc == 0:
        return partner
    first = cverts[coff[:-1]]
    last = cverts[coff[1:] - 1]
    open_ = ~((first == last) & ~junction[first])
    c = np.flatnonzero(open_)
    cc = np.repeat(c, 4)
    end = np.tile([0, 0, 1, 1], c.size)
    side = np.tile([0, 1, 0, 1], c.size)
    vert = np.where(end == 0, first[cc], last[cc])
    reg = cpair[cc, side]
    ok = reg >= 0
    cc, end, side, vert, reg = cc[ok], end[ok], side[ok], vert[ok], reg[ok]
    o = np.lexsort((side, end, cc, reg, vert))
    cc, end, side, vert, reg = cc[o], end[o], side[o], vert[o], reg[o]
    new = np.ones(vert.size, dtype=bool)
    new[1:] = (vert[1:] != vert[:-1]) | (reg[1:] != reg[:-1])
    gid = np.cumsum(new) - 1
    size = np.bincount(gid)[gid]
    start = np.flatnonzero(new)[gid]
    two = size == 2
    i = np.flatnonzero(two)
    mate = np.where(i == start[i], i + 1, i - 1)
    partner[cc[i], end[i], side[i]] = 2 * cc[mate] + end[mate]
    return partner


@njit(cache=True)
def _vertex_adjacency(edges, n):
    """CSR of each vertex's neighbours and the connecting edge ids (edge-id order)."""
    ne = edges.shape[0]
    off = np.zeros(n + 1, dtype=np.int64)
    for e in range(ne):
        off[edges[e, 0] + 1] += 1
        off[edges[e, 1] + 1] += 1
    for v in range(n):
        off[v + 1] += off[v]
    fill = off[:-1].copy()
    # int32 ids (a mesh has fewer than 2**31 vertices and edges): these
    # arrays are the largest stage 3 keeps.
    nbr = np.empty(2 * ne, dtype=np.int32)
    eid = np.empty(2 * ne, dtype=np.int32)
    for e in range(ne):
        a, b = edges[e, 0], edges[e, 1]
        nbr[fill[a]] = b
        eid[fill[a]] = e
        fill[a] += 1
        nbr[fill[b]] = a
        eid[fill[b]] = e
        fill[b] += 1
    return off, nbr, eid


@njit(cache=True)
def _classify(labels, edges, e_off, e_faces, vf_off, vf, candidates, all_edges, is_bnd, used, bdeg,
              border, nonmanifold, junction, old_edges, old_verts):
    """Boundary edges, boundary degree of each vertex and junctions.

    Fills the flags `is_bnd`, `bdeg` and `junction` (after clearing them and
    `used`, `border`, `nonmanifold` on `old_edges` / `old_verts`, the
    previous call's result). Only the `candidates` (ascending edge ids, a
    superset of the boundary edges; every edge with `all_edges`) are looked
    at. Returns the boundary vertices and the boundary edges, ascending.
    """
    for e in old_edges:
        is_bnd[e] = False
        used[e] = False
    for v in old_verts:
        bdeg[v] = 0
        border[v] = False
        nonmanifold[v] = False
        junction[v] = False
    nc = edges.shape[0] if all_edges else candidates.shape[0]
    bedges = np.empty(nc if not all_edges else nc // 8 + 16, dtype=np.int64)
    nbe = 0
    for ci in range(nc):
        e = ci if all_edges else candidates[ci]
        s, t = e_off[e], e_off[e + 1]
        if t == s:
            continue
        l0 = labels[e_faces[s]]
        if t - s == 1:
            border[edges[e, 0]] = True
            border[edges[e, 1]] = True
        else:
            lo = l0
            hi = l0
            for i in range(s + 1, t):
                x = labels[e_faces[i]]
                lo = min(lo, x)
                hi = max(hi, x)
            if lo == hi:
                continue
            if t - s > 2:
                nonmanifold[edges[e, 0]] = True
                nonmanifold[edges[e, 1]] = True
        is_bnd[e] = True
        if nbe == bedges.shape[0]:
            grown = np.empty(2 * nbe, dtype=np.int64)
            for i in range(nbe):  # no slice assignment (see region_merging._grow)
                grown[i] = bedges[i]
            bedges = grown
        bedges[nbe] = e
        nbe += 1
        bdeg[edges[e, 0]] += 1
        bdeg[edges[e, 1]] += 1
    bverts = np.empty(2 * nbe, dtype=np.int64)
    nbv = 0
    for i in range(nbe):
        for j in range(2):
            v = edges[bedges[i], j]
            if bdeg[v] > 0:
                bverts[nbv] = v
                nbv += 1
                bdeg[v] = -bdeg[v]  # collected
    # ascending (numba's np.sort would be a second sort to compile; the
    # ids as floats, exact below 2**53, use the float version of ours)
    keys = np.empty(nbv)
    for i in range(nbv):
        keys[i] = bverts[i]
    order = np.empty(nbv, dtype=np.int64)
    stable_argsort(keys, nbv, order)
    sorted_verts = np.empty(nbv, dtype=np.int64)
    for i in range(nbv):
        sorted_verts[i] = bverts[order[i]]
    bverts = sorted_verts
    for v in bverts:
        bdeg[v] = -bdeg[v]
        if bdeg[v] != 2 or nonmanifold[v]:
            junction[v] = True
            continue
        sides = 1 if border[v] else 0
        l1 = -1
        l2 = -1
        for i in range(vf_off[v], vf_off[v + 1]):
            x = labels[vf[i]]
            if x == l1 or x == l2:
                continue
            if l1 < 0:
                l1 = x
            elif l2 < 0:
                l2 = x
            else:
                sides = 3
                break
            sides += 1
        if sides >= 3:
            junction[v] = True
    return bverts, bedges[:nbe].copy()


@njit(cache=True, helper=True)
def _next_boundary_edge(v, vadj_off, vadj_edge, is_bnd, used, cursor):
    """The first unused boundary edge at `v`, in edge-id order, or -1.

    ``cursor[v]`` remembers where the last search at `v` stopped: edges
    before it are used or not boundary edges, and stay so, so each vertex's
    edges are scanned once in all (a vertex with many edges, such as the
    spine of a fan, would otherwise make the tracing quadratic).
    """
    for i in range(cursor[v], vadj_off[v + 1]):
        e = vadj_edge[i]
        if is_bnd[e] and not used[e]:
            cursor[v] = i
            return e
    cursor[v] = vadj_off[v + 1]
    return -1


@njit(cache=True)
def _trace_chains(edges, e_off, e_faces, labels, is_bnd, bdeg, junction, vadj_off, vadj_nbr,
                  vadj_edge, bverts, nb, used):
    """Chains: paths from junction to junction, then junction-free cycles.

    Deterministic: junctions by increasing vertex id, their boundary edges
    in edge-id order; a cycle starts at its lowest vertex. ``cedges[p]`` is
    the edge from position ``p`` to ``p + 1`` (-1 at a chain's last position).
    The sides of a chain are those of its first edge: ``(-1, label)`` on the
    mesh border, else the smallest and largest label of its faces.
    """
    cverts = np.empty(2 * nb + 1, dtype=np.int64)
    cedges = -np.ones(2 * nb + 1, dtype=np.int64)
    coff = np.zeros(nb + 1, dtype=np.int64)
    cpair = np.empty((nb, 2), dtype=np.int64)
    cursor = np.empty(vadj_off.shape[0] - 1, dtype=np.int64)
    for v in bverts:
        cursor[v] = vadj_off[v]
    nc = 0
    pos = 0
    for phase in range(2):
        for v in bverts:
            if junction[v] != (phase == 0):
                continue
            while True:
                e = _next_boundary_edge(v, vadj_off, vadj_edge, is_bnd, used, cursor)
                if e < 0:
                    break
                s0, s1 = e_off[e], e_off[e + 1]
                lo = labels[e_faces[s0]]
                hi = lo
                for i in range(s0 + 1, s1):
                    lo = min(lo, labels[e_faces[i]])
                    hi = max(hi, labels[e_faces[i]])
                cpair[nc, 0] = -1 if s1 - s0 == 1 else lo
                cpair[nc, 1] = hi
                cverts[pos] = v
                pos += 1
                cur = v
                while True:
                    used[e] = True
                    cedges[pos - 1] = e
                    nxt = edges[e, 0] + edges[e, 1] - cur
                    cverts[pos] = nxt
                    pos += 1
                    if junction[nxt] or nxt == v:
                        break
                    e = _next_boundary_edge(nxt, vadj_off, vadj_edge, is_bnd, used, cursor)
                    if e < 0:
                        break
                    cur = nxt
                nc += 1
                coff[nc] = pos
    return coff[: nc + 1].copy(), cverts[:pos].copy(), cedges[:pos].copy(), cpair[:nc].copy()


@njit(cache=True)
def _turn(points, u, v, w):
    """``180 - ABV`` at `v` in degrees, from its loop neighbours `u` and `w`."""
    c = _cos(points, v, u, w)
    if c == 2.0:  # a zero-length edge: no angle
        return 0.0
    c = min(1.0, max(-1.0, c))
    return 180.0 - math.degrees(math.acos(c))


@njit(cache=True, helper=True)
def _heap_push(hd, hv, hp, n, d, v, p):
    """Push (d, v, p) on the binary min-heap of tuples ``hd, hv, hp[:n]``; returns n + 1.

    The order is that of Python's tuples (and `heapq`): by d, then v, then p.
    """
    i = n
    while i > 0:
        up = (i - 1) >> 1
        if hd[up] < d or (hd[up] == d and (hv[up] < v or (hv[up] == v and hp[up] <= p))):
            break
        hd[i] = hd[up]
        hv[i] = hv[up]
        hp[i] = hp[up]
        i = up
    hd[i] = d
    hv[i] = v
    hp[i] = p
    return n + 1


@njit(cache=True, helper=True)
def _heap_pop(hd, hv, hp, n):
    """Remove the least entry of the heap (the caller reads ``[0]`` first); returns n - 1."""
    n -= 1
    d = hd[n]
    v = hv[n]
    p = hp[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        r = c + 1
        if r < n and (hd[r] < hd[c] or (hd[r] == hd[c] and (hv[r] < hv[c] or (hv[r] == hv[c] and hp[r] < hp[c])))):
            c = r
        if d < hd[c] or (d == hd[c] and (v < hv[c] or (v == hv[c] and p <= hp[c]))):
            break
        hd[i] = hd[c]
        hv[i] = hv[c]
        hp[i] = hp[c]
        i = c
    hd[i] = d
    hv[i] = v
    hp[i] = p
    return n


@njit(cache=True)
def _extract(points, off, verts, cyclic, cand, min_keep, groups, trim_angle):
    """Greedy segment-vertex extraction on every sequence of a CSR at once.

    Sequence ``c`` is ``verts[off[c]:off[c + 1]]``; a cyclic one repeats its
    first vertex at the end (that position mirrors the first). Candidates
    are removed while ``180 - ABV <= trim_angle``, the closest to 180 first
    (ties by vertex id), as long as the sequence keeps ``min_keep[c]``
    positions and each of its `groups` (two-chain loops) keeps one interior
    position. The sequences are otherwise independent, so one heap serves
    them all in the global greedy order.
    """
    s = verts.shape[0]
    nseq = off.shape[0] - 1
    keep = np.ones(s, dtype=np.bool_)
    prv = np.arange(s)
    nxt = np.arange(s)
    cur = np.full(s, np.inf)
    seq_of = np.zeros(s, dtype=np.int64)
    remaining = np.zeros(nseq, dtype=np.int64)
    # the heap of (d, vertex id, position), ordered as tuples; each removal
    # pushes at most two entries, so 3 * s + 1 bound the pushes
    hd = np.empty(3 * s + 1)
    hv = np.empty(3 * s + 1, dtype=np.int64)
    hp = np.empty(3 * s + 1, dtype=np.int64)
    hn = 0
    n_groups = 0
    for c in range(nseq):
        n_groups = max(n_groups, groups[c, 0] + 1, groups[c, 1] + 1)
    interior = np.zeros(n_groups, dtype=np.int64)
    for c in range(nseq):
        for g in groups[c]:
            if g >= 0:
                interior[g] += off[c + 1] - off[c] - 2
    for c in range(nseq):
        o = off[c]
        length = off[c + 1] - o - 1 if cyclic[c] else off[c + 1] - o
        remaining[c] = length
        for i in range(length):
            p = o + i
            seq_of[p] = c
            if cyclic[c]:
                prv[p] = o + (i - 1) % length
                nxt[p] = o + (i + 1) % length
            else:
                prv[p] = max(p - 1, o)
                nxt[p] = min(p + 1, o + length - 1)
        if length <= min_keep[c] or length < 3:
            continue
        for i in range(length):
            p = o + i
            if cand[p]:
                d = _turn(points, verts[prv[p]], verts[p], verts[nxt[p]])
                cur[p] = d
                if d <= trim_angle:
                    hn = _heap_push(hd, hv, hp, hn, d, verts[p], p)
    while hn > 0:
        d = hd[0]
        p = hp[0]
        hn = _heap_pop(hd, hv, hp, hn)
        if d > trim_angle:
            break
        if not keep[p] or d != cur[p]:
            continue
        c = seq_of[p]
        if remaining[c] <= min_keep[c]:
            continue
        blocked = False
        for g in groups[c]:
            if g >= 0 and interior[g] <= 1:
                blocked = True
        if blocked:
            continue
        keep[p] = False
        remaining[c] -= 1
        for g in groups[c]:
            if g >= 0:
                interior[g] -= 1
        a = prv[p]
        b = nxt[p]
        nxt[a] = b
        prv[b] = a
        for q in (a, b):
            if cand[q] and keep[q]:
                nd = _turn(points, verts[prv[q]], verts[q], verts[nxt[q]])
                cur[q] = nd
                if nd <= trim_angle:
                    hn = _heap_push(hd, hv, hp, hn, nd, verts[q], q)
    for c in range(nseq):
        if cyclic[c]:
            keep[off[c + 1] - 1] = keep[off[c]]
    return keep


@njit(cache=True, helper=True)
def _cos(vertices, v, p, x):
    """Cosine of the angle at `v` between `p` and `x`; 2.0 if an edge has zero length."""
    ax = vertices[p, 0] - vertices[v, 0]
    ay = vertices[p, 1] - vertices[v, 1]
    az = vertices[p, 2] - vertices[v, 2]
    bx = vertices[x, 0] - vertices[v, 0]
    by = vertices[x, 1] - vertices[v, 1]
    bz = vertices[x, 2] - vertices[v, 2]
    na = math.sqrt(ax * ax + ay * ay + az * az)
    nb = math.sqrt(bx * bx + by * by + bz * bz)
    if na == 0.0 or nb == 0.0:
        return 2.0
    return (ax * bx + ay * by + az * bz) / (na * nb)
