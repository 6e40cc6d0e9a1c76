"""Stage 3, boundary trimming (paper 3.3).

The region boundary network (chains, junctions, segment-vertices) is
`meshseg.boundary_network`; the noise judgement `meshseg.region_noise`; one
pass `meshseg.trimming_pass`, its removal of a noisy part
`meshseg.noisy_part_removal`. Terms as in `meshseg.boundary_network`.

Trimming repeats passes until a pass changes nothing (at most
`MAX_PASSES`). Each pass recomputes the chains (see the speed notes below)
and then, in this order:

1. **Small regions (D8, extended).** A region is *small* when it has at
   most ``2 * trim_order**2`` triangles (a noisy part is "a few
   triangles"; without this bound the hop criterion alone calls a coarse
   fan, such as a 64-triangle cylinder cap whose every vertex is within two
   edges of the rim, noise) and all its vertices lie within ``trim_order``
   mesh edges of one of its boundary vertices. A small region off the mesh border with a single neighbour
   joins it (D8). Project extension: a small region with several
   neighbours joins the neighbour it shares the longest boundary with
   (ties: smaller id) among the neighbours that are not small themselves
   and are *noisy* (see `meshseg.region_noise`); if there is no such
   neighbour it stays. The noise condition keeps clean CAD parts exact: on
   a coarse CAD tessellation every small patch is within N edges of its
   boundary, and without it the rule absorbed all 28 patches of the MFCAD
   part 1-7-11-11-14-23 into one region; next to a clean surface, flat or
   curved, a small region is never taken for noise by this rule. Reason: after stage 2 on the noisy box and
   icosahedron, most leftover regions are 1-5 triangles sitting on a
   crease or at a corner where 3-5 true faces meet, or pairs of tiny
   regions forming one island; their boundaries are too jagged for Eq. 4
   to fire, and D8 alone (one neighbour) misses them (icosahedron X = 10:
   17 of 20 seeds reach 20 regions with D8 alone, 20 of 20 with the
   extension; box: 10-20 regions instead of 6). They are noisy parts in
   the paper's sense (smaller than the ``N``-th order neighbourhood). The
   "not small" condition keeps coarse solids intact (a 12-triangle box or
   a 20-triangle icosahedron keep every face: all faces are small there).
   Regions are visited by increasing id; a region next to one absorbed in
   the same pass waits for the next pass.
2. **Noisy parts (Eq. 4, D7a, D7b).** Every chain between two regions is
   walked in both directions; each segment-vertex ``V`` is tested against
   the following segment-vertices ``X2, X3, ...`` while the chain path stays
   within ``trim_order`` mesh edges of ``V``. The predecessor ``P`` is the
   previous segment-vertex of the chain; at a junction it is the last
   segment-vertex of the chain that continues the loop of either region
   there (both are tried; a region that passes the junction more than
   once gives none). On the mesh border every vertex counts as fixed,
   as docs/ALGORITHM.md says. The first ``Xn`` (``n >= 2``) with
   ``cos(VP, VXn) <= cos(180 - trim_angle)`` whose removal succeeds wins.
   Removal computes, for each of the two regions, the shortest path from
   ``V`` to ``Xn`` over edges of that region's faces (Euclidean edge
   lengths, within ``trim_order + 1`` edges of ``V``) and takes the
   shorter one, if it is shorter than the detour. The faces of that region
   enclosed between the detour and the path (a flood fill that crosses
   neither) move to the other region.

Both rules move triangles between two regions only where `_may_trim`
allows it: when their normals agree within ``SAME_ANGLE`` (1 degree), or
when neither is clean and at least one is noisy. A D8 island next to a
clean surface, and a crease between clean surfaces, stay.

See `meshseg.region_noise` for **noisy regions (D9)**.

Within a pass, changes are applied in the fixed order above; a change whose
vertices were touched by an earlier change of the same pass waits for the
next pass, so a pass always works on up-to-date boundaries. A removal is
applied only if the losing region stays edge-connected, which is checked
locally (within ``trim_order + 2`` edges of ``V``); a move it cannot confirm
is skipped. Hence no region is ever cut in two, the region count never
grows and every change shortens the total boundary (the path is shorter
than the detour it replaces; a small region's shared boundary with its
target disappears), so the passes terminate.

Speed without changing the result: a pass skips every noisy-part walk
that would read the same chain data (predecessors, the chain vertices and
segment-vertex flags it passes) as a walk of the previous pass that failed
cleanly, when no face label within ``trim_order + 2`` edges of its start
has changed since (`_trim_pass`); such a walk would fail again. Later
passes thus only walk near the previous changes. Shortest paths stop at
the detour's length and do not queue a vertex whose distance plus its
straight line to the target reaches that bound (such a vertex can be
neither on the path found nor the predecessor of one of its vertices).
What does not change between passes (edge lengths, face normals and
areas, centroids, the vertex adjacency with per-slot edge lengths and
faces) is computed once per call. After the first pass, only the previous
boundary edges and the edges at vertices of moved faces are classified,
only the triangles at such a vertex are judged again (a triangle whose
label or neighbour's label changed has one), and only the regions with a
face at such a vertex get their noise verdict and normal recomputed (the
same sums in the same order). The final split into
connected regions (`meshseg.labels.split_connected`, one union-find
kernel) only splits input regions that were not connected.

Region ids are compacted in the order of the input ids, not of the faces,
so the result depends on the partition, the geometry and the vertex
numbering but not on the face order.

Every kernel is jitted (``cache=True``); the first call compiles them
(a few seconds), later calls and processes reuse the cache.
"""

from __future__ import annotations

import math

import numpy as np
from ._jit import njit

from meshseg._validate import TRIM_ORDER_MAX, check_angle, check_int, check_labels, check_mesh
from meshseg.boundary_network import (
    BoundaryNetwork,
    _ChainScratch,
    _chains_of,
    _topology,
    _vertex_adjacency,
    boundary_network,
    boundary_vertex_angles,
    segment_vertices,
)
from meshseg.geometry import face_geometry, normalise_scale
from meshseg.labels import split_connected
from meshseg.noisy_part_removal import _edge_len, _slot_data
from meshseg.region_noise import (
    COS_NOISE,
    _corner_sums,
    _face_states,
    _noise_kernel,
    _refresh_states,
    _region_normals,
    _stale_regions,
    _update_region_stats,
)
from meshseg.trimming_pass import _chain_preds, _trim_pass

__all__ = [
    "MAX_PASSES",
    "BoundaryNetwork",
    "boundary_network",
    "boundary_vertex_angles",
    "segment_vertices",
    "trim_boundaries",
]

MAX_PASSES = 64
"""Cap on trimming passes (each pass strictly shortens the boundary)."""


def trim_boundaries(vertices, faces, labels, *, trim_angle=15.0, trim_order=3, topology=None):
    """Stage 3: remove noisy boundary parts and noisy islands.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int
        Non-negative region ids, every region edge-connected (stage 2 output).
    trim_angle : float
        ``δB`` in degrees (Eq. 3 and 4; the paper uses 10-20).
    trim_order : int
        ``N``: noisy parts must lie within ``N`` mesh edges of where they
        start (D7a); islands within ``N`` edges of one of their boundary
        vertices (D8).
    topology : meshseg.adjacency.Topology, optional
        Precomputed `build_topology(faces, n)`.

    Returns
    -------
    (m,) int64
        Labels numbered by first appearance; every region edge-connected;
        never more regions than `labels` has.

    Notes
    -----
    See the module docstring for the exact procedure and the decisions it
    makes. The result depends only on the partition, the geometry and the
    vertex numbering, not on the face order.

    Examples
    --------
    A one-triangle island in a flat fan is absorbed:

    >>> t = np.linspace(0, 2 * np.pi, 7)[:-1]
    >>> v = np.vstack([[0, 0, 0], np.c_[np.cos(t), np.sin(t), 0 * t],
    ...                np.c_[2 * np.cos(t), 2 * np.sin(t), 0 * t]])
    >>> inner = [[0, 1 + i, 1 + (i + 1) % 6] for i in range(6)]
    >>> outer = [[1 + i, 7 + i, 7 + (i + 1) % 6] for i in range(6)]
    >>> outer += [[1 + i, 7 + (i + 1) % 6, 1 + (i + 1) % 6] for i in range(6)]
    >>> trim_boundaries(v, inner + outer, [1] + [0] * 17).tolist() == [0] * 18
    True
    """
    v, f = check_mesh(vertices, faces)
    angle = check_angle(trim_angle, "trim_angle")
    order = check_int(trim_order, "trim_order", 1, TRIM_ORDER_MAX)
    lab = check_labels(labels, f.shape[0])
    topo = _topology(f, v.shape[0], topology)
    v = normalise_scale(v)[0]  # exact: the same result at any scale
    geometry = face_geometry(v, f)
    return _trim_validated(v, f, lab, angle, order, topo, geometry, geometry[0])


def _trim_validated(v, f, labels, angle, order, topo, geometry, plain_normals):
    """`trim_boundaries` on validated input, with the faces' `face_geometry`.

    `geometry` holds the normals the stages compare (filtered ones with
    `normal_smoothing`); noise is judged on `plain_normals`, the mesh's own
    face normals.
    """
    # Compact ids in the order of the input ids (not of the faces), so that
    # the order regions are visited in does not depend on the face order.
    lab = _trim_passes(v, f, _compact_ids(labels), angle, order, topo, geometry, plain_normals)
    # The passes' arrays are freed by now: the split does not add to the peak.
    return split_connected(lab, topo.face_pairs)



# Stage 3 keeps vertex, edge and face ids, directed-edge keys and its change
# clock in int32 arrays: meshes up to about 700 million triangles.
MAX_EDGES = (2**31 - 2) // 2


def _trim_passes(v, f, lab, angle, order, topo, geometry, plain_normals):
    """The trimming passes on compact ids; returns the labels (not yet split)."""
    if topo.edges.shape[0] > MAX_EDGES or topo.face_pairs.shape[0] >= 2**31:
        raise ValueError(
            f"boundary trimming supports meshes of up to {MAX_EDGES:,} edges, got "
            f"{topo.edges.shape[0]:,} (skip it with trim_angle=None)"
        )
    n = v.shape[0]
    normals, areas, degenerate = geometry
    vadj_off, vadj_nbr, vadj_edge, edge_len, slot_len, slot_faces = _prepare(
        v, topo.edges, topo.edge_face_offsets, topo.edge_faces
    )
    vadj = (vadj_off, vadj_nbr, vadj_edge)
    work = _Work(n, f.shape[0], topo.edges.shape[0])
    cos_limit = -math.cos(math.radians(angle))
    noise_args = (_corner_sums(v, topo.faces), topo.face_edges, topo.edge_face_offsets,
                  topo.edge_faces, plain_normals, degenerate, COS_NOISE)
    # Walk records of the previous pass, found by their first directed edge.
    walk_at = -np.ones(2 * topo.edges.shape[0], dtype=np.int32)  # record ids < 2**31
    prev = _no_walks()
    # Edges that may be boundary edges: all at first, then the previous
    # boundary edges and the edges at vertices of faces that moved.
    candidates = None
    scratch = _ChainScratch(n, topo.edges.shape[0])
    stale = None
    on_boundary = np.zeros(n, dtype=np.bool_)
    for _ in range(MAX_PASSES):
        coff, cverts, cedges, cpair, seg, junction, partner, bedges = _chains_of(
            v, lab, topo, vadj, angle, border_fixed=True, candidates=candidates, scratch=scratch
        )
        nc = cpair.shape[0]
        first = cverts[coff[:-1]]
        cyclic = (first == cverts[coff[1:] - 1]) & ~junction[first]
        pred = _chain_preds(coff, cverts, seg, partner)
        # int32: clock values, chain widths and vertex ids, and 2 * edge + 1.
        rec = -np.ones((cverts.shape[0], 2, 5), dtype=np.int32)
        keys = -np.ones((cverts.shape[0], 2), dtype=np.int32)
        k = int(lab.max()) + 1
        nb_off, nb_ids, on_border = _region_neighbours(coff, cedges, cpair, edge_len, k)
        on_boundary[scratch.bverts] = True  # the chain vertices
        reg_off, reg_faces = _group_faces(lab, k)
        if stale is None:
            states = _face_states(lab, *noise_args)
            noisy = _noise_kernel(lab, states, k)
            rn = _region_normals(lab, normals, areas, k)
        else:
            # Only regions with faces at moved faces' vertices changed (a
            # face whose neighbour moved shares two vertices with it); the
            # others keep their values (the same sums, in the same order).
            noisy, rn = noisy[:k], rn[:k]
            _update_region_stats(stale, reg_off, reg_faces, lab, normals, areas, states, noisy, rn)
        work.dirty[:] = False
        changed = _trim_pass(
            noisy, rn, v, topo.faces, lab, topo.face_edges, topo.edge_face_offsets, topo.edge_faces,
            vadj[0], vadj[1], vadj[2], slot_len, slot_faces, coff, cverts, cedges, cpair, seg,
            cyclic, pred,
            nb_off, nb_ids, on_border, on_boundary, reg_off, reg_faces, order, cos_limit,
            work.dirty, work.vmark, work.vdist, work.vloc, work.queue, work.rmark,
            work.fmark, work.fvis, work.emark, work.stamp, work.tmark, work.tdist, work.tqueue,
            work.touch, work.clock, work.sdd, work.sint, work.hk, work.hi, rec, keys, walk_at,
            *prev[:-1],
        )
        if changed == 0:
            break
        on_boundary[scratch.bverts] = False
        stale = _stale_regions(work.dirty, topo.vertex_face_offsets, topo.vertex_faces, lab, k)
        _refresh_states(work.dirty, topo.vertex_face_offsets, topo.vertex_faces, states, lab, *noise_args)
        candidates = _candidate_edges(bedges, work.dirty, vadj[0], vadj[2], topo.edges.shape[0])
        old_keys = prev[-1]
        walk_at[old_keys[old_keys >= 0]] = -1
        hit = np.flatnonzero(keys.reshape(-1) >= 0)
        walk_at[keys.reshape(-1)[hit]] = hit
        chain_of = np.repeat(np.arange(nc), np.diff(coff))
        prev = (coff, cverts, seg, cpair, cyclic, chain_of, rec, keys.reshape(-1))
    return lab


@njit(cache=True)
def _prepare(v, edges, e_off, e_faces):
    """Stage 3's per-mesh arrays in one compiled call: vertex adjacency,
    edge and slot data."""
    vadj_off, vadj_nbr, vadj_edge = _vertex_adjacency(edges, v.shape[0])
    edge_len = _edge_lengths(v, edges)
    slot_len, slot_faces = _slot_data(vadj_off, vadj_edge, edge_len, e_off, e_faces)
    return vadj_off, vadj_nbr, vadj_edge, edge_len, slot_len, slot_faces


def _compact_ids(lab):
    """Ids ``0..k-1`` in the order of the input ids (``np.unique``'s inverse)."""
    if lab.size and int(lab.max()) <= 4 * lab.size + 1024:
        return _compact_kernel(lab, int(lab.max()))
    return np.unique(lab, return_inverse=True)[1].reshape(-1).astype(np.int64)


@njit(cache=True)
def _compact_kernel(lab, mx):
    rank = np.zeros(mx + 1, dtype=np.int64)
    for x in lab:
        rank[x] = 1
    k = 0
    for i in range(mx + 1):
        if rank[i]:
            rank[i] = k
            k += 1
    out = np.empty(lab.shape[0], dtype=np.int64)
    for f in range(lab.shape[0]):
        out[f] = rank[lab[f]]
    return out


@njit(cache=True, helper=True)
def _edge_lengths(vertices, edges):
    out = np.empty(edges.shape[0])
    for e in range(edges.shape[0]):
        out[e] = _edge_len(vertices, edges[e, 0], edges[e, 1])
    return out


def _no_walks():
    """The previous-pass walk data before the first pass: no chains, no walks."""
    e = np.zeros(0, dtype=np.int64)
    return (np.zeros(1, dtype=np.int64), e, np.zeros(0, dtype=np.bool_),
            np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.bool_), e,
            np.zeros((0, 2, 5), dtype=np.int32), np.zeros(0, dtype=np.int32))


class _Work:
    """Scratch arrays reused across passes; stamps avoid clearing them."""

    def __init__(self, n, m, e):
        self.dirty = np.zeros(n, dtype=np.bool_)
        # Stamps stay int64; distances, ball positions and vertex ids fit int32.
        self.vmark = np.zeros(n, dtype=np.int64)
        self.vdist = np.zeros(n, dtype=np.int32)
        self.vloc = np.zeros(n, dtype=np.int32)
        self.queue = np.zeros(n, dtype=np.int32)
        self.rmark = np.zeros(n, dtype=np.int64)
        self.fmark = np.zeros(m, dtype=np.int64)
        self.fvis = np.zeros(m, dtype=np.int64)
        self.emark = np.zeros(e, dtype=np.int64)
        self.stamp = np.zeros(1, dtype=np.int64)
        # Change tracking across passes (see `_trim_pass`).
        self.tmark = np.zeros(n, dtype=np.int64)
        self.tdist = np.zeros(n, dtype=np.int32)
        self.tqueue = np.zeros(n, dtype=np.int32)
        self.touch = -np.ones(n, dtype=np.int64)
        self.clock = np.zeros(1, dtype=np.int64)
        # Shortest-path state (see `_shortest`); the heap grows if it must.
        self.sdd = np.zeros(n, dtype=np.float64)
        self.sint = np.zeros((4, n), dtype=np.int64)
        self.hk = np.zeros(n + 64, dtype=np.float64)
        self.hi = np.zeros(n + 64, dtype=np.int64)


def _region_neighbours(coff, cedges, cpair, edge_len, k):
    """Neighbours of every region, longest shared boundary first (ties: smaller id).

    Returns CSR ``(offsets (k + 1,), ids)`` and a (k,) flag for regions on
    the mesh border.
    """
    nc = cpair.shape[0]
    border = np.zeros(k, dtype=np.bool_)
    if nc == 0:
        return np.zeros(k + 1, dtype=np.int64), np.zeros(0, dtype=np.int64), border
    safe = np.maximum(cedges, 0)
    el = np.where(cedges >= 0, edge_len[safe], 0.0)
    clen = np.bincount(np.repeat(np.arange(nc), np.diff(coff)), weights=el, minlength=nc)
    border[cpair[cpair[:, 0] < 0, 1]] = True
    inner = cpair[:, 0] >= 0
    r = np.concatenate([cpair[inner, 0], cpair[inner, 1]])
    o = np.concatenate([cpair[inner, 1], cpair[inner, 0]])
    w = np.concatenate([clen[inner], clen[inner]])
    key, inv = np.unique(r * k + o, return_inverse=True)
    tot = np.bincount(inv.reshape(-1), weights=w, minlength=key.size)
    kr, ko = key // k, key % k
    order = np.lexsort((ko, -tot, kr))
    off = np.zeros(k + 1, dtype=np.int64)
    np.cumsum(np.bincount(kr, minlength=k), out=off[1:])
    return off, ko[order].astype(np.int64), border


@njit(cache=True)
def _candidate_edges(bedges, dirty, vadj_off, vadj_edge, ne):
    """Ascending ids of `bedges` and of the edges at `dirty` vertices.

    The marks over all `ne` edges are read in order (the marking is O(ne)
    already), which gives the ids ascending without a sort.
    """
    mark = np.zeros(ne, dtype=np.bool_)
    count = 0
    for e in bedges:
        if not mark[e]:
            mark[e] = True
            count += 1
    for v in range(dirty.shape[0]):
        if dirty[v]:
            for j in range(vadj_off[v], vadj_off[v + 1]):
                e = vadj_edge[j]
                if not mark[e]:
                    mark[e] = True
                    count += 1
    out = np.empty(count, dtype=np.int64)
    k = 0
    for e in range(ne):
        if mark[e]:
            out[k] = e
            k += 1
    return out


@njit(cache=True)
def _group_faces(labels, k):
    """CSR of the faces of each label ``0..k-1`` (ascending)."""
    m = labels.shape[0]
    off = np.zeros(k + 1, dtype=np.int64)
    for f in range(m):
        off[labels[f] + 1] += 1
    for r in range(k):
        off[r + 1] += off[r]
    fill = off[:-1].copy()
    out = np.empty(m, dtype=np.int64)
    for f in range(m):
        out[fill[labels[f]]] = f
        fill[labels[f]] += 1
    return off, out
