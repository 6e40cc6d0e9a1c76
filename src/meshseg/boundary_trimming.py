"""Stage 3, boundary trimming (paper 3.3), and the region boundary network.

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
   and are *noisy* (see "Noisy regions" below); if there is no such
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

**Noisy regions (D9, a project decision beyond the paper).** Whether a
surface is noisy is judged per triangle, on the mesh's own face normals
(not the filtered ones of `normal_smoothing`: noise is a property of the
surface, and the filter hides it while leaving the stage-1 fragments). A
non-degenerate triangle with at least two own neighbours (across a
manifold edge, same region, not degenerate) is *noisy* when both

(a) every own neighbour's normal is at least ``NOISE_ANGLE`` (1 degree)
    from its own, and
(b) its normal is at least ``NOISE_ANGLE`` from the linear interpolation
    of its own neighbours' normals at its centroid (on the line through
    the two neighbours' centroids, or by barycentric coordinates in the
    triangle of the three, the centroid projected into its plane).

(b) is a second difference of the normal field: a smooth surface's normals
are locally linear in position (exactly so on a cylinder or a sphere), so
it is ~0 on a finely meshed curved surface and about the noise itself on a
noisy one. (a) covers CAD tessellations, whose normals are piecewise
constant: on a faceted cylinder (b) sees the facet steps, but every
triangle there has a neighbour in its own plane (the other half of its
facet). A region with at least ``MIN_FACES`` (10) judged triangles is
noisy when at least half of them are (their median disagreement is at
least 1 degree), *clean* otherwise; with fewer it is too small to tell.
The counts are integers, so the verdict does not depend on any summation
order. Measured per region (30 triangles or more) after stage 2 on the CAD
parts of `benchmarks/quality.py`, the median is 0-0.9 degrees on every
clean CAD tessellation (flat, cylindrical, conical, strip and fan
tessellations), 1.2-9 degrees at noise X = 5-10 % of the edge length
(most regions 0.5-0.9 at X = 2, where stage 1 makes almost no
fragments). A curved surface meshed so coarsely that one triangle spans a
large part of its radius looks noisy too (small holes of the remeshed
`featuretype` part: 2-6 degrees without noise). The earlier test, a mean
dihedral angle of at least 1 degree, called every curved region rough,
clean or not, and let trimming absorb the small features around it: on
the clean Fusion 360 part 24013 (stage 2: 65 regions, the truth) it left
35, now 65. Ten judged triangles are needed for a verdict because a clean
verdict vetoes trimming: with three, as the earlier test had, a 5-triangle
noise fragment is sometimes called clean and stays (6 of them on the
1.31M-triangle noisy sphere of `benchmarks/bench_engine.py`).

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

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from meshseg._validate import TRIM_ORDER_MAX, canonical, check_angle, check_int, check_labels, check_mesh
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry, normalise_scale
from meshseg.labels import split_connected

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


# ----------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------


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
        chain_lengths=lengths,
        is_segment_vertex=seg,
        junctions=np.flatnonzero(junction).astype(np.int64),
        region_pairs=pairs.reshape(-1, 2),
        pair_lengths=plen.astype(np.float64),
        border_lengths=border.astype(np.float64),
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


# ----------------------------------------------------------------------------
# Python-side helpers
# ----------------------------------------------------------------------------

NOISE_ANGLE = 1.0
"""Per-triangle disagreement, in degrees, at which a triangle counts as noisy (`_face_noise`)."""
COS_NOISE = math.cos(math.radians(NOISE_ANGLE))
MIN_FACES = 10
"""A region with fewer judged triangles is too small to tell (`_noise_flag`)."""
SAME_ANGLE = 1.0
"""Regions whose normals agree within this many degrees may always trade triangles."""
COS_SAME = math.cos(math.radians(SAME_ANGLE))


def _region_normals(labels, normals, areas, k):
    """(k, 3) area-weighted unit normals of the regions (zero where they cancel).

    Sums of ``area * normal`` in face order, as ``np.bincount`` adds.
    """
    return _region_normals_kernel(labels, normals, areas, k)


@njit(cache=True)
def _region_normals_kernel(labels, normals, areas, k):
    s = np.zeros((k, 3), dtype=np.float64)
    for f in range(labels.shape[0]):
        r = labels[f]
        a = areas[f]
        s[r, 0] += a * normals[f, 0]
        s[r, 1] += a * normals[f, 1]
        s[r, 2] += a * normals[f, 2]
    out = np.zeros((k, 3), dtype=np.float64)
    for r in range(k):
        ln = math.sqrt(s[r, 0] * s[r, 0] + s[r, 1] * s[r, 1] + s[r, 2] * s[r, 2])
        if ln > 0:
            for i in range(3):
                out[r, i] = s[r, i] / ln
    return out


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


@njit(cache=True)
def _edge_lengths(vertices, edges):
    out = np.empty(edges.shape[0], dtype=np.float64)
    for e in range(edges.shape[0]):
        out[e] = _edge_len(vertices, edges[e, 0], edges[e, 1])
    return out


@njit(cache=True)
def _may_trim(noisy, rn, r, s):
    """Whether trimming may move triangles between regions r and s.

    Yes between regions whose normals agree within `SAME_ANGLE` (nothing
    there to keep); otherwise no when either side is a clean surface (its
    boundary is a feature), yes when at least one side is noisy and the
    other noisy or too small to tell.
    """
    d = rn[r, 0] * rn[s, 0] + rn[r, 1] * rn[s, 1] + rn[r, 2] * rn[s, 2]
    if d >= COS_SAME:
        return True
    if noisy[r] == 0 or noisy[s] == 0:
        return False  # a clean surface on either side
    return noisy[r] == 1 or noisy[s] == 1


@njit(cache=True)
def _face_noise(f, labels, csum, face_edges, e_off, e_faces, normals, degenerate, cos_noise):
    """Whether face `f` looks noisy within its region: 0 not judged, 1 no, 2 yes.

    Judged are non-degenerate faces with at least two *own* neighbours
    (across a manifold edge, same label, not degenerate). The face is noisy
    when both (a) every own neighbour's normal is at least ``NOISE_ANGLE``
    from its own (no neighbour continues its plane: on a CAD tessellation
    of a curved surface the other half of the facet does) and (b) its
    normal is at least ``NOISE_ANGLE`` from the linear interpolation of the
    own neighbours' normals at its centroid (along the line through two
    neighbours' centroids, or by barycentric coordinates in the triangle of
    three; a smooth surface's normals are locally linear, so this second
    difference is ~0 on a fine curved mesh and about the noise on a noisy
    one). A face whose neighbours' centroids coincide or are collinear is
    not judged. ``ang >= NOISE_ANGLE`` is evaluated as ``dot <= cos``.
    """
    if degenerate[f]:
        return 0
    r = labels[f]
    g0 = -1
    g1 = -1
    g2 = -1
    cnt = 0
    for j in range(3):
        e = face_edges[f, j]
        if e < 0 or e_off[e + 1] - e_off[e] != 2:
            continue
        g = e_faces[e_off[e]]
        if g == f:
            g = e_faces[e_off[e] + 1]
        if labels[g] != r or degenerate[g]:
            continue
        if cnt == 0:
            g0 = g
        elif cnt == 1:
            g1 = g
        else:
            g2 = g
        cnt += 1
    if cnt < 2:
        return 0
    n0 = normals[f, 0]
    n1 = normals[f, 1]
    n2 = normals[f, 2]
    # (a) no own neighbour within NOISE_ANGLE
    for g in (g0, g1, g2):
        if g >= 0 and n0 * normals[g, 0] + n1 * normals[g, 1] + n2 * normals[g, 2] > cos_noise:
            return 1  # a neighbour continues its plane: not noisy, whatever (b) says
    # Centroids times 3 (the factor cancels in the interpolation weights).
    p0, p1, p2 = csum[f, 0], csum[f, 1], csum[f, 2]
    a0, a1, a2 = csum[g0, 0], csum[g0, 1], csum[g0, 2]
    b0, b1, b2 = csum[g1, 0], csum[g1, 1], csum[g1, 2]
    if cnt == 2:
        d0 = b0 - a0
        d1 = b1 - a1
        d2 = b2 - a2
        ll = d0 * d0 + d1 * d1 + d2 * d2
        if ll == 0.0:
            return 0
        t = ((p0 - a0) * d0 + (p1 - a1) * d1 + (p2 - a2) * d2) / ll
        w0 = 1.0 - t
        s0 = w0 * normals[g0, 0] + t * normals[g1, 0]
        s1 = w0 * normals[g0, 1] + t * normals[g1, 1]
        s2 = w0 * normals[g0, 2] + t * normals[g1, 2]
    else:
        # Barycentric coordinates of p (projected) in the triangle a b c.
        c0, c1, c2 = csum[g2, 0], csum[g2, 1], csum[g2, 2]
        m0, m1, m2 = _cross(b0 - a0, b1 - a1, b2 - a2, c0 - a0, c1 - a1, c2 - a2)
        mm = m0 * m0 + m1 * m1 + m2 * m2
        if mm == 0.0:
            return 0
        x0, x1, x2 = _cross(b0 - p0, b1 - p1, b2 - p2, c0 - p0, c1 - p1, c2 - p2)
        wa = (x0 * m0 + x1 * m1 + x2 * m2) / mm
        x0, x1, x2 = _cross(c0 - p0, c1 - p1, c2 - p2, a0 - p0, a1 - p1, a2 - p2)
        wb = (x0 * m0 + x1 * m1 + x2 * m2) / mm
        wc = 1.0 - wa - wb
        s0 = wa * normals[g0, 0] + wb * normals[g1, 0] + wc * normals[g2, 0]
        s1 = wa * normals[g0, 1] + wb * normals[g1, 1] + wc * normals[g2, 1]
        s2 = wa * normals[g0, 2] + wb * normals[g1, 2] + wc * normals[g2, 2]
    # (b) angle(n, s) >= NOISE_ANGLE, as n . s <= cos * |s| (a vanishing s counts).
    ls = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    off = n0 * s0 + n1 * s1 + n2 * s2 <= cos_noise * ls
    return 2 if off else 1


@njit(cache=True)
def _corner_sums(vertices, faces):
    """(m, 3) sums of each face's corners (three times its centroid)."""
    out = np.empty((faces.shape[0], 3))
    for f in range(faces.shape[0]):
        for i in range(3):
            out[f, i] = vertices[faces[f, 0], i] + vertices[faces[f, 1], i] + vertices[faces[f, 2], i]
    return out


@njit(cache=True)
def _cross(x0, x1, x2, y0, y1, y2):
    return x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0


@njit(cache=True)
def _noise_flag(judged, noisy):
    """-1: fewer than `MIN_FACES` judged faces; 1: at least half of them noisy; else 0."""
    if judged < MIN_FACES:
        return -1
    return 1 if 2 * noisy >= judged else 0


@njit(cache=True)
def _face_states(labels, csum, face_edges, e_off, e_faces, normals, degenerate, cos_noise):
    """(m,) int8 `_face_noise` of every face."""
    out = np.empty(labels.shape[0], dtype=np.int8)
    for f in range(labels.shape[0]):
        out[f] = _face_noise(f, labels, csum, face_edges, e_off, e_faces, normals, degenerate,
                             cos_noise)
    return out


@njit(cache=True)
def _refresh_states(dirty, vf_off, vf, states, labels, csum, face_edges, e_off, e_faces, normals,
                    degenerate, cos_noise):
    """Recompute the states of the faces at `dirty` vertices: every face that
    changed label or has a neighbour that did (it shares two vertices with it)."""
    for v in range(dirty.shape[0]):
        if dirty[v]:
            for i in range(vf_off[v], vf_off[v + 1]):
                f = vf[i]
                states[f] = _face_noise(f, labels, csum, face_edges, e_off, e_faces, normals,
                                        degenerate, cos_noise)


@njit(cache=True)
def _noise_kernel(labels, states, k):
    """(k,) int8 noise flags of the regions (`_noise_flag` of their faces' states)."""
    judged = np.zeros(k, dtype=np.int64)
    hits = np.zeros(k, dtype=np.int64)
    for f in range(labels.shape[0]):
        x = states[f]
        if x > 0:
            judged[labels[f]] += 1
            if x == 2:
                hits[labels[f]] += 1
    out = np.empty(k, dtype=np.int8)
    for r in range(k):
        out[r] = _noise_flag(judged[r], hits[r])
    return out


@njit(cache=True)
def _stale_regions(dirty, vf_off, vf, labels, k):
    """(k,) bool: regions with a face at a `dirty` vertex (all that gained or lost faces)."""
    out = np.zeros(k, dtype=np.bool_)
    for v in range(dirty.shape[0]):
        if dirty[v]:
            for i in range(vf_off[v], vf_off[v + 1]):
                out[labels[vf[i]]] = True
    return out


@njit(cache=True)
def _update_region_stats(stale, reg_off, reg_faces, labels, normals, areas, states, noisy, rn):
    """Recompute `noisy` and `rn` of the `stale` regions in place.

    A region's faces ascending visit its faces in face order: the normal
    sums are those of `_region_normals_kernel` bit for bit, and the noise
    counts (integers) those of `_noise_kernel`.
    """
    for r in range(noisy.shape[0]):
        if not stale[r]:
            continue
        judged = 0
        hits = 0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for i in range(reg_off[r], reg_off[r + 1]):
            f = reg_faces[i]
            a = areas[f]
            s0 += a * normals[f, 0]
            s1 += a * normals[f, 1]
            s2 += a * normals[f, 2]
            x = states[f]
            if x > 0:
                judged += 1
                if x == 2:
                    hits += 1
        noisy[r] = _noise_flag(judged, hits)
        ln = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if ln > 0:
            rn[r, 0] = s0 / ln
            rn[r, 1] = s1 / ln
            rn[r, 2] = s2 / ln
        else:
            rn[r, 0] = 0.0
            rn[r, 1] = 0.0
            rn[r, 2] = 0.0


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


# ----------------------------------------------------------------------------
# Kernels
# ----------------------------------------------------------------------------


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
def _candidate_edges(bedges, dirty, vadj_off, vadj_edge, ne):
    """Ascending ids of `bedges` and of the edges at `dirty` vertices."""
    mark = np.zeros(ne, dtype=np.bool_)
    count = 0
    for e in bedges:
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
    for e in bedges:
        mark[e] = False
        out[k] = e
        k += 1
    for v in range(dirty.shape[0]):
        if dirty[v]:
            for j in range(vadj_off[v], vadj_off[v + 1]):
                e = vadj_edge[j]
                if mark[e]:
                    mark[e] = False
                    out[k] = e
                    k += 1
    return np.sort(out[:k])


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
            grown[:nbe] = bedges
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
    bverts = np.sort(bverts[:nbv])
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


@njit(cache=True)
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
    heap = [(np.inf, np.int64(-1), np.int64(-1))]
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
                    heap.append((d, verts[p], np.int64(p)))
    heapq.heapify(heap)
    while len(heap) > 0:
        d, _, p = heapq.heappop(heap)
        if p < 0 or d > trim_angle:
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
                    heapq.heappush(heap, (nd, verts[q], q))
    for c in range(nseq):
        if cyclic[c]:
            keep[off[c + 1] - 1] = keep[off[c]]
    return keep


@njit(cache=True)
def _ball(v0, depth, vadj_off, vadj_nbr, mark, dist, stamp, queue):
    """Breadth-first ball of mesh-edge radius `depth`; returns its size (members in `queue`)."""
    mark[v0] = stamp
    dist[v0] = 0
    queue[0] = v0
    head = 0
    tail = 1
    while head < tail:
        u = queue[head]
        head += 1
        du = dist[u]
        if du >= depth:
            continue
        for i in range(vadj_off[u], vadj_off[u + 1]):
            w = vadj_nbr[i]
            if mark[w] != stamp:
                mark[w] = stamp
                dist[w] = du + 1
                queue[tail] = w
                tail += 1
    return tail


@njit(cache=True)
def _edge_len(vertices, a, b):
    dx = vertices[a, 0] - vertices[b, 0]
    dy = vertices[a, 1] - vertices[b, 1]
    dz = vertices[a, 2] - vertices[b, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _edge_touches(e, region, e_off, e_faces, labels):
    for i in range(e_off[e], e_off[e + 1]):
        if labels[e_faces[i]] == region:
            return True
    return False


@njit(cache=True)
def _face_within(f, faces, mark, dist, stamp, lim):
    for k in range(3):
        v = faces[f, k]
        if mark[v] != stamp or dist[v] > lim:
            return False
    return True


@njit(cache=True)
def _heap_push(hk, hi, size, key, idx):
    """Push ``(key, idx)`` onto the binary min-heap ``hk, hi`` of `size` entries."""
    j = size
    while j > 0:
        parent = (j - 1) // 2
        if hk[parent] < key or (hk[parent] == key and hi[parent] < idx):
            break
        hk[j] = hk[parent]
        hi[j] = hi[parent]
        j = parent
    hk[j] = key
    hi[j] = idx
    return size + 1


@njit(cache=True)
def _heap_pop(hk, hi, size):
    """Remove the root of the heap; returns the new size (the root is read before)."""
    size -= 1
    key = hk[size]
    idx = hi[size]
    j = 0
    while True:
        c = 2 * j + 1
        if c >= size:
            break
        if c + 1 < size and (hk[c + 1] < hk[c] or (hk[c + 1] == hk[c] and hi[c + 1] < hi[c])):
            c += 1
        if key < hk[c] or (key == hk[c] and idx < hi[c]):
            break
        hk[j] = hk[c]
        hi[j] = hi[c]
        j = c
    if size > 0:
        hk[j] = key
        hi[j] = idx
    return size


@njit(cache=True)
def _shortest(src, dst, region, lim, bound, vertices, labels, e_off, e_faces, vadj_off, vadj_nbr,
              vadj_edge, slot_len, slot_faces, mark, dist, ball_stamp, queue, loc, stamp, sdd,
              sint, hk, hi):
    """Dijkstra from `src` to `dst` over edges of `region`'s faces inside the ball.

    The ball is ``queue[:nball]`` with ``loc`` its inverse and `mark`,
    `dist` marked by `ball_stamp`. Returns (length, edge ids of the path);
    length is inf when `dst` is unreachable or at least `bound` away.
    Vertices are settled by increasing (distance, position in the ball),
    the order of a linear scan that keeps the first minimum, so ties resolve
    the same way whatever the heap does. The per-vertex state (`sdd`;
    `sint` rows: stamp, settled stamp, edge and ball position towards
    `src`) is indexed by ball position, so it stays in cache, and is valid
    where stamped with this call's stamp, so nothing is cleared. Edge
    lengths and faces come from the adjacency slots (`_slot_data`).

    A vertex whose distance plus its straight line to `dst` reaches `bound`
    (with a margin far above rounding) is labelled but not queued: no path
    through it is shorter than `bound`, so it can neither be on the result
    nor give a vertex of the result its predecessor, and the result is the
    same as without the cut.
    """
    cut = bound * (1.0 + 1e-9)
    stamp[0] += 1
    ds = stamp[0]
    sst = sint[0]
    sdone = sint[1]
    spe = sint[2]
    spv = sint[3]
    ls = loc[src]
    ld = loc[dst]
    sst[ls] = ds
    sdd[ls] = 0.0
    spe[ls] = -1
    spv[ls] = -1
    size = _heap_push(hk, hi, 0, 0.0, ls)
    found = False
    while size > 0:
        best = hk[0]
        lu = hi[0]
        vu = queue[lu]
        size = _heap_pop(hk, hi, size)
        if sdone[lu] == ds or best != sdd[lu]:
            continue
        if best >= bound:
            break
        if lu == ld:
            found = True
            break
        sdone[lu] = ds
        for j in range(vadj_off[vu], vadj_off[vu + 1]):
            w = vadj_nbr[j]
            if mark[w] != ball_stamp or dist[w] > lim:
                continue
            lw = loc[w]
            if sdone[lw] == ds:
                continue
            fa = slot_faces[j, 0]
            fb = slot_faces[j, 1]
            if fb == -2:
                if not _edge_touches(vadj_edge[j], region, e_off, e_faces, labels):
                    continue
            elif labels[fa] != region and (fb < 0 or labels[fb] != region):
                continue
            nd = best + slot_len[j]
            if sst[lw] != ds or nd < sdd[lw]:
                sst[lw] = ds
                sdd[lw] = nd
                spe[lw] = vadj_edge[j]
                spv[lw] = lu
                if nd < bound and (w == dst or nd + _edge_len(vertices, w, dst) < cut):
                    if size >= hk.shape[0]:
                        hk = np.concatenate((hk, np.empty(hk.shape[0], dtype=np.float64)))
                        hi = np.concatenate((hi, np.empty(hi.shape[0], dtype=np.int64)))
                    size = _heap_push(hk, hi, size, nd, lw)
    if not found:
        return np.inf, np.zeros(0, dtype=np.int64)
    k = 0
    i = ld
    while spv[i] >= 0:
        k += 1
        i = spv[i]
    path = np.empty(k, dtype=np.int64)
    i = ld
    k = 0
    while spv[i] >= 0:
        path[k] = spe[i]
        k += 1
        i = spv[i]
    return sdd[ld], path


@njit(cache=True)
def _slot_data(vadj_off, vadj_edge, edge_len, e_off, e_faces):
    """Per vertex-adjacency slot: the edge's length and its faces.

    ``faces[j] = (f, g)`` for an edge of two faces, ``(f, -1)`` for a
    mesh-border edge and ``(-2, -2)`` otherwise (look the faces up).
    """
    s = vadj_edge.shape[0]
    length = np.empty(s, dtype=np.float64)
    faces = np.empty((s, 2), dtype=np.int32)
    for j in range(s):
        e = vadj_edge[j]
        length[j] = edge_len[e]
        c = e_off[e + 1] - e_off[e]
        if c == 2:
            faces[j, 0] = e_faces[e_off[e]]
            faces[j, 1] = e_faces[e_off[e] + 1]
        elif c == 1:
            faces[j, 0] = e_faces[e_off[e]]
            faces[j, 1] = -1
        else:
            faces[j, 0] = -2
            faces[j, 1] = -2
    return length, faces


@njit(cache=True)
def _touch(fs, nf, faces, depth, vadj_off, vadj_nbr, mark, dist, queue, stamp, touch, clock):
    """Record a label change of faces ``fs[:nf]``: a new `clock` tick on every vertex
    within `depth` mesh edges of them (multi-source breadth-first search)."""
    clock[0] += 1
    t = clock[0]
    stamp[0] += 1
    st = stamp[0]
    tail = 0
    for i in range(nf):
        for k in range(3):
            v = faces[fs[i], k]
            if mark[v] != st:
                mark[v] = st
                dist[v] = 0
                queue[tail] = v
                tail += 1
    head = 0
    while head < tail:
        u = queue[head]
        head += 1
        touch[u] = t
        du = dist[u]
        if du >= depth:
            continue
        for i in range(vadj_off[u], vadj_off[u + 1]):
            w = vadj_nbr[i]
            if mark[w] != st:
                mark[w] = st
                dist[w] = du + 1
                queue[tail] = w
                tail += 1


@njit(cache=True)
def _try_remove(dv, de, ra, rb, order, nball, vertices, faces, labels, face_edges,
                e_off, e_faces, vadj_off, vadj_nbr, vadj_edge, slot_len, slot_faces, dirty, vmark,
                vdist,
                vloc, queue, fmark, fvis, emark, stamp, ball_stamp, reach, tmark, tdist, tqueue,
                touch, clock, sdd, sint, hk, hi):
    """D7b: move the faces enclosed by the detour and the shorter shortest path.

    Returns 1 when faces moved, 0 when the removal fails and -1 when it
    failed on a vertex changed earlier in the pass (it is retried next pass).
    """
    for v in dv:
        if dirty[v]:
            return -1
    detour = 0.0
    for i in range(dv.shape[0] - 1):
        detour += _edge_len(vertices, dv[i], dv[i + 1])
    src = dv[0]
    dst = dv[dv.shape[0] - 1]
    # Only a path shorter than the detour counts, and `rb`'s only when it is
    # shorter than `ra`'s: each search stops at its bound.
    limit = detour * (1.0 - 1e-9)
    # No path is shorter than the straight line (the margin covers rounding).
    if _edge_len(vertices, src, dst) * (1.0 - 1e-12) >= limit:
        return 0
    la, pa = _shortest(src, dst, ra, order + 1, limit, vertices, labels, e_off, e_faces, vadj_off,
                       vadj_nbr, vadj_edge, slot_len, slot_faces, vmark, vdist, ball_stamp, queue,
                       vloc, stamp, sdd,
                       sint, hk, hi)
    lb, pb = _shortest(src, dst, rb, order + 1, min(la, limit), vertices, labels, e_off, e_faces,
                       vadj_off, vadj_nbr, vadj_edge, slot_len, slot_faces, vmark, vdist,
                       ball_stamp, queue, vloc,
                       stamp, sdd, sint, hk, hi)
    if lb < la:
        x, y, lp, path = rb, ra, lb, pb
    else:
        x, y, lp, path = ra, rb, la, pa
    if not lp < limit:
        return 0
    stamp[0] += 1
    ps = stamp[0]
    for e in path:
        emark[e] = ps
    # Flood fill of region x from the detour, stopped by the path.
    stamp[0] += 1
    es = stamp[0]  # members of the enclosed set
    stamp[0] += 1
    as_ = stamp[0]  # x faces next to it, outside it
    cap = 64 * (order + 1) * (order + 1)
    stack = np.empty(cap, dtype=np.int64)
    members = np.empty(cap, dtype=np.int64)
    ns = 0
    nm = 0
    for e in de:
        if emark[e] == ps:
            continue
        for i in range(e_off[e], e_off[e + 1]):
            g = e_faces[i]
            if labels[g] != x or fmark[g] == es:
                continue
            if nm >= cap or not _face_within(g, faces, vmark, vdist, ball_stamp, order + 1):
                return 0
            fmark[g] = es
            stack[ns] = g
            members[nm] = g
            ns += 1
            nm += 1
    if nm == 0:
        return 0
    while ns > 0:
        ns -= 1
        f = stack[ns]
        for k in range(3):
            e = face_edges[f, k]
            if e < 0 or emark[e] == ps:
                continue
            for i in range(e_off[e], e_off[e + 1]):
                g = e_faces[i]
                if g == f or labels[g] != x or fmark[g] == es:
                    continue
                if nm >= cap or not _face_within(g, faces, vmark, vdist, ball_stamp, order + 1):
                    return 0
                fmark[g] = es
                stack[ns] = g
                members[nm] = g
                ns += 1
                nm += 1
    for i in range(nm):
        for k in range(3):
            if dirty[faces[members[i], k]]:
                return -1
    # The faces of x bordering the enclosed set must stay connected without it.
    na = 0
    first_a = -1
    for i in range(nm):
        f = members[i]
        for k in range(3):
            e = face_edges[f, k]
            if e < 0:
                continue
            for j in range(e_off[e], e_off[e + 1]):
                g = e_faces[j]
                if labels[g] == x and fmark[g] != es and fmark[g] != as_:
                    fmark[g] = as_
                    na += 1
                    if first_a < 0:
                        first_a = g
    if na > 1:
        stamp[0] += 1
        vs = stamp[0]
        big = np.empty(nball * 8 + 8, dtype=np.int64)
        if not _face_within(first_a, faces, vmark, vdist, ball_stamp, order + 2):
            return 0
        fvis[first_a] = vs
        big[0] = first_a
        nbig = 1
        found = 1
        while nbig > 0 and found < na:
            nbig -= 1
            f = big[nbig]
            for k in range(3):
                e = face_edges[f, k]
                if e < 0:
                    continue
                for j in range(e_off[e], e_off[e + 1]):
                    g = e_faces[j]
                    if labels[g] != x or fmark[g] == es or fvis[g] == vs:
                        continue
                    if not _face_within(g, faces, vmark, vdist, ball_stamp, order + 2):
                        continue
                    if nbig >= big.shape[0]:
                        return 0
                    fvis[g] = vs
                    if fmark[g] == as_:
                        found += 1
                    big[nbig] = g
                    nbig += 1
        if found < na:
            return 0
    for i in range(nm):
        f = members[i]
        labels[f] = y
        for k in range(3):
            dirty[faces[f, k]] = True
    _touch(members, nm, faces, reach, vadj_off, vadj_nbr, tmark, tdist, tqueue, stamp, touch,
           clock)
    return 1


@njit(cache=True)
def _cpos(t, length, cyc, bwd):
    """Chain position of walk position `t`."""
    if cyc:
        t = t % length
        return (length - t) % length if bwd else t
    return length - t if bwd else t


@njit(cache=True)
def _pred_vertex(q, coff, cverts, seg):
    """Segment-vertex next to the junction end ``q = 2 * chain + end`` of a chain."""
    c = q // 2
    o = coff[c]
    length = coff[c + 1] - o - 1
    if q % 2 == 1:
        for k in range(length - 1, -1, -1):
            if seg[o + k]:
                return cverts[o + k]
    else:
        for k in range(1, length + 1):
            if seg[o + k]:
                return cverts[o + k]
    return -1


@njit(cache=True)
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


@njit(cache=True)
def _is_small(r, faces, reg_off, reg_faces, order, on_boundary, vadj_off, vadj_nbr, vmark,
              vdist, queue, rmark, stamp):
    """Whether region `r` lies within `order` mesh edges of one of its boundary vertices.

    Leaves ``rmark == stamp[0]`` on the region's vertices when it returns.
    Returns (small, touched-a-dirty-vertex is left to the caller).
    """
    stamp[0] += 1
    rs = stamp[0]
    nrv = 0
    v0 = -1
    for i in range(reg_off[r], reg_off[r + 1]):
        f = reg_faces[i]
        for j in range(3):
            v = faces[f, j]
            if rmark[v] != rs:
                rmark[v] = rs
                nrv += 1
                v0 = v
    if v0 < 0:
        return False
    # Within `order` of one vertex puts every vertex within 2 * order of any.
    stamp[0] += 1
    nb = _ball(v0, 2 * order, vadj_off, vadj_nbr, vmark, vdist, stamp[0], queue)
    hit = 0
    for i in range(nb):
        if rmark[queue[i]] == rs:
            hit += 1
    if hit < nrv:
        return False
    # The centres are collected first: the balls below reuse `queue`.
    centres = np.empty(nrv, dtype=np.int64)
    nce = 0
    for i in range(nb):
        u = queue[i]
        if rmark[u] == rs and on_boundary[u]:
            centres[nce] = u
            nce += 1
    for t in range(nce):
        stamp[0] += 1
        nb = _ball(centres[t], order, vadj_off, vadj_nbr, vmark, vdist, stamp[0], queue)
        hit = 0
        for i in range(nb):
            if rmark[queue[i]] == rs:
                hit += 1
        if hit == nrv:
            return True
    return False


@njit(cache=True)
def _absorb_small(noisy, rn, faces, labels, nb_off, nb_ids, on_border, on_boundary, reg_off, reg_faces,
                  order, dirty, vadj_off, vadj_nbr, vmark, vdist, queue, rmark, stamp, reach,
                  tmark, tdist, tqueue, touch, clock):
    """Small regions join a neighbour (D8, extended). Returns the number absorbed.

    A region is small when it lies within `order` mesh edges of one of its
    boundary vertices. A small region off the mesh border joins its only
    neighbour (D8), or else the neighbour sharing the longest boundary
    among those that are not small themselves (none: it stays).
    """
    k = on_border.shape[0]
    small = np.zeros(k, dtype=np.bool_)
    # A ball of radius `order` has at most `ball` vertices, and a region of
    # F faces has at least 3F / (max valence) vertices: bigger regions are
    # not small, without looking at them.
    dmax = 1
    for v in range(vadj_off.shape[0] - 1):
        dmax = max(dmax, vadj_off[v + 1] - vadj_off[v])
    ball = 1
    shell = 1
    for _ in range(order):
        shell *= dmax
        ball += shell
    # A noisy part is a few triangles: at most 2 N^2 (18 for N = 3), a third
    # of a regular N-ring. Without this bound a coarse fan (a cylinder's cap
    # of 64 triangles, all within 2 edges of each rim vertex) would count
    # as noise and vanish into the cylinder's side.
    max_faces = 2 * order * order
    for r in range(k):
        nf = reg_off[r + 1] - reg_off[r]
        if nf > max_faces or 3 * nf > ball * dmax:
            continue
        if nb_off[r + 1] > nb_off[r]:
            small[r] = _is_small(r, faces, reg_off, reg_faces, order, on_boundary, vadj_off,
                                 vadj_nbr, vmark, vdist, queue, rmark, stamp)
    # A region whose neighbourhood changed this pass (it touched an absorbed
    # region) waits for the next pass; the others see up-to-date neighbours.
    reg_dirty = np.zeros(k, dtype=np.bool_)
    gone = np.zeros(k, dtype=np.bool_)
    changed = 0
    for r in range(k):
        if not small[r] or on_border[r] or reg_dirty[r]:
            continue
        s = -1
        if nb_off[r + 1] - nb_off[r] == 1:
            if _may_trim(noisy, rn, r, nb_ids[nb_off[r]]):
                s = nb_ids[nb_off[r]]
        else:
            for i in range(nb_off[r], nb_off[r + 1]):
                if not small[nb_ids[i]] and noisy[nb_ids[i]] == 1:
                    s = nb_ids[i]
                    break
        if s < 0 or gone[s]:
            continue
        blocked = False
        for i in range(reg_off[r], reg_off[r + 1]):
            for j in range(3):
                blocked = blocked or dirty[faces[reg_faces[i], j]]
        if blocked:
            continue
        for i in range(reg_off[r], reg_off[r + 1]):
            f = reg_faces[i]
            labels[f] = s
            for j in range(3):
                dirty[faces[f, j]] = True
        _touch(reg_faces[reg_off[r]:], reg_off[r + 1] - reg_off[r], faces, reach, vadj_off,
               vadj_nbr, tmark, tdist, tqueue, stamp, touch, clock)
        gone[r] = True
        reg_dirty[r] = True
        for i in range(nb_off[r], nb_off[r + 1]):
            reg_dirty[nb_ids[i]] = True
        changed += 1
    return changed


@njit(cache=True)
def _chain_preds(coff, cverts, seg, partner):
    """``pred[c, end]``: the predecessors ``(p0, p1)`` of a walk starting at that chain end.

    They are the segment-vertices next to the junction on the chains that
    continue either region's loop there (-1: none); see `_trim_pass`.
    """
    nc = coff.shape[0] - 1
    pred = -np.ones((nc, 2, 2), dtype=np.int64)
    for c in range(nc):
        for end in range(2):
            p0 = -1
            p1 = -1
            for side in range(2):
                q = partner[c, end, side]
                if q >= 0:
                    pv = _pred_vertex(q, coff, cverts, seg)
                    if p0 < 0:
                        p0 = pv
                    elif pv != p0:
                        p1 = pv
            pred[c, end, 0] = p0
            pred[c, end, 1] = p1
    return pred


@njit(cache=True)
def _same_window(cverts, seg, o, length, cyc, bwd, iv, pcverts, pseg, po, plen, pcyc, pbwd, piv,
                 width, at_end):
    """Whether a walk from walk position `iv` reads the chain data a previous walk read.

    The previous walk (from `piv` on the previous pass's chain) saw `width`
    positions after its start and stopped at the last one: at a vertex
    outside the ball (or its start again), or past the chain's end when
    `at_end`. The new walk reads the same when it sees the same vertices and
    segment-vertex flags and stops at the same offset.
    """
    for i in range(1, width + 1):
        t = iv + i
        exists = not (t - iv > length or (not cyc and t > length))
        if i == width and at_end:
            return not exists
        if not exists:
            return False
        cp = _cpos(t, length, cyc, bwd)
        pcp = _cpos(piv + i, plen, pcyc, pbwd)
        if cverts[o + cp] != pcverts[po + pcp]:
            return False
        if i < width and seg[o + cp] != pseg[po + pcp]:
            return False
    return True


@njit(cache=True)
def _trim_pass(noisy, rn, vertices, faces, labels, face_edges, e_off, e_faces, vadj_off, vadj_nbr,
               vadj_edge, slot_len, slot_faces, coff, cverts, cedges, cpair, seg, cyclic, pred,
               nb_off, nb_ids,
               on_border, on_boundary, reg_off, reg_faces, order, cos_limit, dirty, vmark, vdist,
               vloc, queue, rmark, fmark, fvis, emark, stamp, tmark, tdist, tqueue, touch, clock,
               sdd, sint, hk, hi, rec, keys, walk_at, pcoff, pcverts, pseg, pcpair, pcyclic,
               pchain, prec):
    """One trimming pass: small regions, then noisy parts. Returns the number of changes.

    Walks that cannot succeed are skipped. ``rec[p, bwd]`` records the walk
    from chain position `p` in that direction: ``(time, width, at_end, P0,
    P1)``, `time` being the `clock` at which it failed without meeting a
    vertex changed in its pass (-1: it did not) and `width` how many chain
    positions it read after its start. Such a walk reads only its
    predecessors, those chain positions and the labels within ``order + 2``
    edges of its start. The walk from the same vertex along the same
    boundary edge (``walk_at[key]``, `key` from `keys`, into the previous
    pass's `prec`) that reads the same chain data, with no face within that
    distance changed since (`touch`, kept by `_touch` with one edge of
    margin), fails the same way: it is skipped and inherits the record.
    """
    reach = order + 3
    changed = _absorb_small(noisy, rn, faces, labels, nb_off, nb_ids, on_border, on_boundary, reg_off,
                            reg_faces, order, dirty, vadj_off, vadj_nbr, vmark, vdist, queue,
                            rmark, stamp, reach, tmark, tdist, tqueue, touch, clock)
    nc = cpair.shape[0]
    for c in range(nc):
        ra = cpair[c, 0]
        rb = cpair[c, 1]
        if ra < 0:
            continue
        if not _may_trim(noisy, rn, ra, rb):
            continue  # a crease between clean patches is a feature, not noise
        o = coff[c]
        length = coff[c + 1] - o - 1
        cyc = cyclic[c]
        npos = length if cyc else length + 1
        sv = np.empty(npos, dtype=np.int64)
        for bwd in (False, True):
            b = 1 if bwd else 0
            k = 0
            for t in range(npos):
                if seg[o + _cpos(t, length, cyc, bwd)]:
                    sv[k] = t
                    k += 1
            if cyc and k < 3:
                continue
            n_start = k if cyc else k - 1
            for j in range(n_start):
                iv = sv[j]
                pos = o + _cpos(iv, length, cyc, bwd)
                vv = cverts[pos]
                p0 = -1
                p1 = -1
                if cyc or j > 0:
                    p0 = cverts[o + _cpos(sv[(j - 1) % k], length, cyc, bwd)]
                else:
                    p0 = pred[c, b, 0]
                    p1 = pred[c, b, 1]
                if p0 < 0:
                    continue
                # The walk's first boundary edge, directed away from `vv`.
                nxt = cverts[o + _cpos(iv + 1, length, cyc, bwd)]
                e1 = cedges[o + _cpos(iv + 1, length, cyc, bwd)] if bwd else cedges[pos]
                key = 2 * e1 + (0 if vv < nxt else 1)
                keys[pos, b] = key
                r = walk_at[key]
                if r >= 0:
                    pp = r // 2
                    pb = r % 2
                    last = prec[pp, pb, 0]
                    pc = pchain[pp]
                    if (last >= 0 and touch[vv] <= last and prec[pp, pb, 2] < 2
                            and prec[pp, pb, 3] == p0 and prec[pp, pb, 4] == p1
                            and pcpair[pc, 0] == ra and pcpair[pc, 1] == rb):
                        po = pcoff[pc]
                        plen = pcoff[pc + 1] - po - 1
                        pcyc = pcyclic[pc]
                        piv = _cpos(pp - po, plen, pcyc, pb == 1)
                        if _same_window(cverts, seg, o, length, cyc, bwd, iv, pcverts, pseg, po,
                                        plen, pcyc, pb == 1, piv, prec[pp, pb, 1],
                                        prec[pp, pb, 2] == 1):
                            for i in range(5):
                                rec[pos, b, i] = prec[pp, pb, i]
                            continue
                if dirty[vv]:
                    continue
                start_clock = clock[0]
                stamp[0] += 1
                bs = stamp[0]
                _ball(vv, order, vadj_off, vadj_nbr, vmark, vdist, bs, queue)
                big = False
                nball = 0
                nseg = 0
                t = iv
                done = False
                clean = True
                at_end = 0
                while not done:
                    t += 1
                    if t - iv > length:
                        at_end = 2
                        break
                    if not cyc and t > length:
                        at_end = 1
                        break
                    cp = _cpos(t, length, cyc, bwd)
                    w = cverts[o + cp]
                    if w == vv or vmark[w] != bs or vdist[w] > order:
                        break
                    if not seg[o + cp]:
                        continue
                    nseg += 1
                    if nseg < 2:
                        continue
                    hit = _cos(vertices, vv, p0, w) <= cos_limit
                    if not hit and p1 >= 0:
                        hit = _cos(vertices, vv, p1, w) <= cos_limit
                    if not hit:
                        continue
                    if not big:
                        # The larger ball holds the smaller one with the same
                        # distances, so the walk goes on with the new stamp.
                        stamp[0] += 1
                        bs = stamp[0]
                        nball = _ball(vv, order + 2, vadj_off, vadj_nbr, vmark, vdist, bs, queue)
                        for i in range(nball):
                            vloc[queue[i]] = i
                        big = True
                    nd = t - iv
                    dv = np.empty(nd + 1, dtype=np.int64)
                    de = np.empty(nd, dtype=np.int64)
                    for i in range(nd + 1):
                        dv[i] = cverts[o + _cpos(iv + i, length, cyc, bwd)]
                    for i in range(nd):
                        if bwd:
                            de[i] = cedges[o + _cpos(iv + i + 1, length, cyc, bwd)]
                        else:
                            de[i] = cedges[o + _cpos(iv + i, length, cyc, bwd)]
                    res = _try_remove(dv, de, ra, rb, order, nball, vertices, faces, labels,
                                      face_edges, e_off, e_faces, vadj_off, vadj_nbr, vadj_edge,
                                      slot_len, slot_faces,
                                      dirty, vmark, vdist, vloc, queue, fmark, fvis, emark,
                                      stamp, bs, reach, tmark, tdist, tqueue, touch, clock,
                                      sdd, sint, hk, hi)
                    if res == 1:
                        changed += 1
                        done = True
                    elif res < 0:
                        clean = False
                if clean and not done:
                    rec[pos, b, 0] = start_clock
                    rec[pos, b, 1] = t - iv
                    rec[pos, b, 2] = at_end
                    rec[pos, b, 3] = p0
                    rec[pos, b, 4] = p1
    return changed
