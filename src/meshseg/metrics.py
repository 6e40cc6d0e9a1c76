"""Segmentation quality: the Princeton benchmark measures and two distortions.

The four comparison measures follow the evaluation code of the Princeton
Segmentation Benchmark [1]_ (``segEval``, file ``EvaluationMethods.h``,
shipped with PSB v1.0), not only the paper's prose. Where the two differ,
or where the code has a defect, the docstring of the measure says which
was followed and why. In every comparison, `labels_a` plays the part of
``segEval``'s first argument (the segmentation being evaluated) and
`labels_b` that of the second (the reference, e.g. a human segmentation);
only the Hamming parts ``Rm`` and ``Rf`` depend on that order.

Label ids are arbitrary non-negative integers: regions are the sets of
faces that share an id (as ``segEval``'s ``CreateSegmentation`` builds
them; a region need not be connected), and the ids are renumbered
internally.

The two distortions score one labelling on its own: `l21_distortion`
(normal deviation, the L2,1 metric of variational shape approximation
[2]_) and `l2_distortion` (deviation from a plane, the L2 metric of [2]_).

References
----------
.. [1] X. Chen, A. Golovinskiy and T. Funkhouser, "A Benchmark for 3D Mesh
   Segmentation", ACM Trans. Graph. 28(3) (Proc. SIGGRAPH 2009), 73.
   https://segeval.cs.princeton.edu/
.. [2] D. Cohen-Steiner, P. Alliez and M. Desbrun, "Variational Shape
   Approximation", ACM Trans. Graph. 23(3) (Proc. SIGGRAPH 2004), 905-914.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ._jit import njit

from meshseg._validate import check_labels, check_mesh
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry

__all__ = [
    "Hamming",
    "ConsistencyErrors",
    "cut_discrepancy",
    "hamming_distance",
    "rand_index_error",
    "consistency_errors",
    "l21_distortion",
    "l2_distortion",
    "evaluate",
]


class Hamming(NamedTuple):
    """Hamming distance of two labellings and its two directional parts."""

    distance: float
    """``(rm + rf) / 2``."""
    rm: float
    """Missing rate: area not covered by the best match of each region of `labels_b`."""
    rf: float
    """False-alarm rate: area not covered by the best match of each region of `labels_a`."""


class ConsistencyErrors(NamedTuple):
    """Global and local consistency error of two labellings."""

    gce: float
    lce: float


# --------------------------------------------------------------------------
# Shared preparation: validate once, then work on plain arrays.
# --------------------------------------------------------------------------


class _Mesh:
    """Validated mesh with the data every measure needs, computed lazily."""

    def __init__(self, vertices, faces):
        self.vertices, self.faces = check_mesh(vertices, faces)
        self.n_faces = self.faces.shape[0]
        self.normals, self.areas, self.degenerate = face_geometry(self.vertices, self.faces)
        self._topology = None
        self._graph = None
        self._radius = None

    def labels(self, labels, name):
        """Validated labels renumbered ``0..k-1``, and ``k``."""
        lab = check_labels(labels, self.n_faces, name)
        uniq, inverse = np.unique(lab, return_inverse=True)
        return inverse.reshape(-1).astype(np.int64), int(uniq.size)

    @property
    def topology(self):
        if self._topology is None:
            self._topology = build_topology(self.faces, self.vertices.shape[0])
        return self._topology

    @property
    def graph(self):
        """CSR of the edge graph: ``(offsets, neighbours, lengths)``."""
        if self._graph is None:
            edges = self.topology.edges
            length = np.linalg.norm(
                self.vertices[edges[:, 0]] - self.vertices[edges[:, 1]], axis=1
            )
            src = np.concatenate([edges[:, 0], edges[:, 1]])
            dst = np.concatenate([edges[:, 1], edges[:, 0]])
            order = np.argsort(src, kind="stable")
            counts = np.bincount(src, minlength=self.vertices.shape[0])
            offsets = np.zeros(self.vertices.shape[0] + 1, dtype=np.int64)
            np.cumsum(counts, out=offsets[1:])
            self._graph = (
                offsets,
                np.ascontiguousarray(dst[order], dtype=np.int64),
                np.ascontiguousarray(np.concatenate([length, length])[order]),
            )
        return self._graph

    @property
    def average_radius(self):
        """GAPS ``R3Mesh::AverageRadius``: area-weighted mean distance of the
        face centroids from the area-weighted centroid of the surface."""
        if self._radius is None:
            total = float(self.areas.sum())
            if total > 0.0:
                cent = self.vertices[self.faces].mean(axis=1)
                centroid = (self.areas[:, None] * cent).sum(axis=0) / total
                dist = np.linalg.norm(cent - centroid, axis=1)
                self._radius = float((self.areas * dist).sum() / total)
            else:
                self._radius = 0.0
        return self._radius

    def cut_vertices(self, labels):
        """Vertices on an edge whose faces carry two or more labels."""
        topo = self.topology
        per_incidence = labels[topo.edge_faces]
        starts = topo.edge_face_offsets[:-1]
        lo = np.minimum.reduceat(per_incidence, starts)
        hi = np.maximum.reduceat(per_incidence, starts)
        cut = topo.edges[lo != hi]
        return np.unique(cut.ravel())

    def distances_from(self, sources):
        """Edge-graph geodesic distance of every vertex to `sources` (inf if unreachable)."""
        offsets, nbrs, lengths = self.graph
        return _multi_source_dijkstra(
            offsets, nbrs, lengths, np.ascontiguousarray(sources, dtype=np.int64)
        )


class _Cut:
    """The cut vertices of one labelling and the distances to them."""

    def __init__(self, mesh, labels):
        self.vertices = mesh.cut_vertices(labels)
        self.distance = mesh.distances_from(self.vertices) if self.vertices.size else None


def _contingency(a, b, kb):
    """Non-empty cells ``(i, j)`` of the contingency table and their face ids.

    Sparse, so that two fine labellings never allocate ``k_a * k_b`` cells.
    """
    code = a * kb + b
    cells, inverse = np.unique(code, return_inverse=True)
    return cells // kb, cells % kb, inverse.reshape(-1)


# --------------------------------------------------------------------------
# Cut discrepancy
# --------------------------------------------------------------------------


def cut_discrepancy(vertices, faces, labels_a, labels_b):
    """Cut discrepancy of two labellings (PSB [1]_, section 4.1).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels_a, labels_b : (m,) int
        Region id of each face (any non-negative ids).

    Returns
    -------
    float
        ``CD >= 0``, or NaN when it is undefined (see Notes).

    Notes
    -----
    The cut ``C_x`` of a labelling is the set of vertices on an edge whose
    faces carry different labels (border edges never cut). With ``d(v, C)``
    the shortest-path distance from vertex ``v`` to the nearest vertex of
    ``C`` in the graph of mesh edges weighted by edge length (Dijkstra, as
    ``ComputeDistancesFromVertices`` in ``segEval``),

    .. math::

        CD = \\frac{\\sum_{v \\in C_a} d(v, C_b) + \\sum_{v \\in C_b} d(v, C_a)}
                  {(|C_a| + |C_b|)\\, \\bar r}

    where :math:`\\bar r` is GAPS's ``R3Mesh::AverageRadius``: the
    area-weighted mean distance of the face centroids from the
    area-weighted centroid of the surface (not a mean over vertices). This
    pools both directions into one mean, as ``EvaluateCutDiscrepancy``
    does; the paper's text averages the two directional means instead.
    The two agree when ``|C_a| = |C_b|``. Either way the measure is
    symmetric.

    Degenerate cases, as ``segEval``: when neither labelling has a cut the
    score is 0 (``segEval`` prints "neither of the meshes has been
    segmented, hence the score is 0"); when exactly one has a cut there is
    nothing to measure the distance to and the result is NaN, which
    ``segEval`` expresses by writing no score (its averages then skip the
    pair, as `evaluate` does). A cut vertex in a connected piece where the
    other labelling has no cut has no finite distance; ``segEval`` would
    add ``FLT_MAX`` to the sum, here such vertices are left out of both
    sums and counts (NaN if nothing is left). A mesh of zero area has no
    radius: NaN.

    The Dijkstra kernel is jitted: the first call in a fresh environment
    compiles it (about 1-2 s, then cached on disk); afterwards a 30k-face
    mesh takes a few milliseconds per search.

    Examples
    --------
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> f = np.array([[0, 1, 2], [0, 2, 3]])
    >>> float(cut_discrepancy(v, f, [0, 1], [5, 7]))
    0.0
    """
    mesh = _Mesh(vertices, faces)
    a, _ = mesh.labels(labels_a, "labels_a")
    b, _ = mesh.labels(labels_b, "labels_b")
    return _cut_discrepancy(mesh, _Cut(mesh, a), _Cut(mesh, b))


def _cut_discrepancy(mesh, cut_a, cut_b):
    if cut_a.vertices.size == 0 and cut_b.vertices.size == 0:
        return 0.0
    if cut_a.vertices.size == 0 or cut_b.vertices.size == 0:
        return float("nan")
    d_ab = cut_b.distance[cut_a.vertices]  # each cut vertex of a to the cut of b
    d_ba = cut_a.distance[cut_b.vertices]
    d = np.concatenate([d_ab, d_ba])
    d = d[np.isfinite(d)]
    radius = mesh.average_radius
    if d.size == 0 or radius <= 0.0:
        return float("nan")
    return float(d.sum() / d.size / radius)


@njit(cache=True, helper=True)
def _heap_push(keys, vals, size, key, val):
    i = size
    keys[i] = key
    vals[i] = val
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        vals[parent], vals[i] = vals[i], vals[parent]
        i = parent
    return size + 1


@njit(cache=True, helper=True)
def _heap_pop(keys, vals, size):
    """Remove the root; the caller reads it first. Returns the new size."""
    size -= 1
    keys[0] = keys[size]
    vals[0] = vals[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            child = left + 1
        if keys[i] <= keys[child]:
            break
        keys[child], keys[i] = keys[i], keys[child]
        vals[child], vals[i] = vals[i], vals[child]
        i = child
    return size


@njit(cache=True)
def _multi_source_dijkstra(offsets, nbrs, lengths, sources):
    """Distances to the nearest source; binary heap with lazy deletion.

    Every relaxation pushes at most one entry per directed edge, so the
    heap never holds more than ``len(nbrs) + len(sources)`` entries.
    """
    n = offsets.shape[0] - 1
    dist = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.bool_)
    cap = nbrs.shape[0] + sources.shape[0] + 1
    keys = np.empty(cap, dtype=np.float64)
    vals = np.empty(cap, dtype=np.int64)
    size = 0
    for s in sources:
        if dist[s] > 0.0:
            dist[s] = 0.0
            size = _heap_push(keys, vals, size, 0.0, s)
    while size > 0:
        d = keys[0]
        v = vals[0]
        size = _heap_pop(keys, vals, size)
        if done[v]:
            continue
        done[v] = True
        for i in range(offsets[v], offsets[v + 1]):
            w = nbrs[i]
            nd = d + lengths[i]
            if nd < dist[w]:
                dist[w] = nd
                size = _heap_push(keys, vals, size, nd, w)
    return dist


# --------------------------------------------------------------------------
# Region-overlap measures
# --------------------------------------------------------------------------


def hamming_distance(vertices, faces, labels_a, labels_b):
    """Hamming distance with its missing and false-alarm rates (PSB [1]_, 4.2).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels_a : (m,) int
        The labelling being evaluated (``segEval``'s first argument).
    labels_b : (m,) int
        The reference (its second argument).

    Returns
    -------
    Hamming
        ``(distance, rm, rf)``, each in ``[0, 1]``.

    Notes
    -----
    Area weighted, as ``EvaluateHammingDistance``. With
    :math:`I_{ij} = \\mathrm{area}(A_i \\cap B_j)` and total area
    :math:`S`, each region is matched to the region of the other labelling
    it overlaps most:

    .. math::

        R_m = 1 - \\frac{1}{S} \\sum_j \\max_i I_{ij}, \\qquad
        R_f = 1 - \\frac{1}{S} \\sum_i \\max_j I_{ij}, \\qquad
        HD = \\frac{R_m + R_f}{2}.

    ``HD`` is symmetric; swapping the labellings swaps ``Rm`` and ``Rf``.
    A mesh of zero total area gives zeros (every face area is 0, so no
    area is misassigned).
    """
    mesh = _Mesh(vertices, faces)
    a, _ = mesh.labels(labels_a, "labels_a")
    b, kb = mesh.labels(labels_b, "labels_b")
    return _hamming(mesh, a, b, kb)


def _hamming(mesh, a, b, kb):
    rows, cols, cell = _contingency(a, b, kb)
    inter = np.bincount(cell, weights=mesh.areas, minlength=rows.size)
    total = float(mesh.areas.sum())
    if total <= 0.0:
        return Hamming(0.0, 0.0, 0.0)
    ka = int(rows.max()) + 1
    # Sum the misassigned area region by region, (region area - best
    # overlap) >= 0, rather than total - sum(best): no cancellation, and a
    # region matched exactly contributes exactly 0.
    best_for_b = np.zeros(kb, dtype=np.float64)
    np.maximum.at(best_for_b, cols, inter)
    best_for_a = np.zeros(ka, dtype=np.float64)
    np.maximum.at(best_for_a, rows, inter)
    area_b = np.bincount(cols, weights=inter, minlength=kb)
    area_a = np.bincount(rows, weights=inter, minlength=ka)
    rm = float(np.maximum(area_b - best_for_b, 0.0).sum()) / total
    rf = float(np.maximum(area_a - best_for_a, 0.0).sum()) / total
    return Hamming(0.5 * (rm + rf), rm, rf)


def _pairs(n):
    n = np.asarray(n, dtype=np.float64)
    return n * (n - 1.0) / 2.0


def rand_index_error(vertices, faces, labels_a, labels_b):
    """One minus the Rand index over face pairs (PSB [1]_, section 4.4).

    Parameters
    ----------
    vertices : (n, 3) float
        Not used by the measure (it counts faces); validated for a uniform
        signature.
    faces : (m, 3) int
    labels_a, labels_b : (m,) int

    Returns
    -------
    float
        The fraction of the ``m (m - 1) / 2`` face pairs on which the two
        labellings disagree (together in one, apart in the other), in
        ``[0, 1]``; 0 when ``m = 1``.

    Notes
    -----
    Faces are counted, not weighted by area, as ``EvaluateRandIndex``.
    From the contingency table :math:`n_{ij} = |A_i \\cap B_j|`, in
    O(m log m) and without forming pairs,

    .. math::

        1 - RI = \\Big[\\sum_i \\binom{|A_i|}{2} + \\sum_j \\binom{|B_j|}{2}
                 - 2 \\sum_{ij} \\binom{n_{ij}}{2}\\Big] \\Big/ \\binom{m}{2}.

    ``segEval`` divides by ``m * ((m - 1) / 2)`` in integer arithmetic,
    which for even ``m`` overstates the score by a factor
    ``(m - 1) / (m - 2)`` (1.00003 on a 30k-face mesh; a division by zero
    at ``m = 2``). The exact pair count of the paper's definition is used.
    """
    mesh = _Mesh(vertices, faces)
    a, _ = mesh.labels(labels_a, "labels_a")
    b, kb = mesh.labels(labels_b, "labels_b")
    return _rand_index_error(a, b, kb)


def _rand_index_error(a, b, kb):
    m = a.shape[0]
    if m < 2:
        return 0.0
    _, _, cell = _contingency(a, b, kb)
    s = (
        _pairs(np.bincount(a)).sum()
        + _pairs(np.bincount(b)).sum()
        - 2.0 * _pairs(np.bincount(cell)).sum()
    )
    return float(min(1.0, max(0.0, s / _pairs(m))))


def consistency_errors(vertices, faces, labels_a, labels_b):
    """Global and Local Consistency Error (PSB [1]_, section 4.3).

    Parameters
    ----------
    vertices : (n, 3) float
        Not used by the measure (it counts faces); validated for a uniform
        signature.
    faces : (m, 3) int
    labels_a, labels_b : (m,) int

    Returns
    -------
    ConsistencyErrors
        ``(gce, lce)``, both in ``[0, 1]``, ``lce <= gce``; both 0 when
        either labelling is trivial.

    Notes
    -----
    With :math:`R(S, f)` the region of labelling ``S`` holding face ``f``,
    the local refinement error is
    :math:`E(S_1, S_2, f) = |R(S_1, f) \\setminus R(S_2, f)| / |R(S_1, f)|`,
    and over the ``m`` faces

    .. math::

        GCE = \\frac{1}{m} \\min\\Big\\{\\sum_f E(a, b, f), \\sum_f E(b, a, f)\\Big\\},
        \\qquad
        LCE = \\frac{1}{m} \\sum_f \\min\\{E(a, b, f), E(b, a, f)\\}.

    Faces are counted, as in the paper and the ``GCE``/``LCE`` columns of
    ``EvaluateConsistencyError`` (it also writes ``GCEa``/``LCEa``, which
    mix area differences with face-count weights; not provided). ``segEval``
    returns 0 without computing when either labelling has one region or
    one region per face; the formula gives 0 there anyway (one labelling
    then refines the other), so no special case is needed. Since a sum of
    minima is at most the minimum of the sums, ``LCE <= GCE``.
    """
    mesh = _Mesh(vertices, faces)
    a, _ = mesh.labels(labels_a, "labels_a")
    b, kb = mesh.labels(labels_b, "labels_b")
    return _consistency(a, b, kb)


def _consistency(a, b, kb):
    m = a.shape[0]
    rows, cols, cell = _contingency(a, b, kb)
    n = np.bincount(cell).astype(np.float64)
    size_a = np.bincount(a).astype(np.float64)[rows]
    size_b = np.bincount(b).astype(np.float64)[cols]
    # Every one of the n faces in cell (i, j) has the same errors.
    e_ab = (size_a - n) / size_a
    e_ba = (size_b - n) / size_b
    gce = min(float((n * e_ab).sum()), float((n * e_ba).sum())) / m
    lce = float((n * np.minimum(e_ab, e_ba)).sum()) / m
    return ConsistencyErrors(gce, lce)


# --------------------------------------------------------------------------
# Distortions of one labelling
# --------------------------------------------------------------------------


def _sum_by(lab, values, k):
    """(k, c) column sums of the (m, c) `values` over the rows of each label
    (``np.add.at`` without its per-element cost: one bincount a column)."""
    return np.stack([np.bincount(lab, weights=values[:, j], minlength=k) for j in range(values.shape[1])], axis=1)


def l21_distortion(vertices, faces, labels):
    """L2,1 (normal) distortion of a labelling ([2]_, section 2.2).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int

    Returns
    -------
    float
        :math:`\\sum_R \\sum_{f \\in R} a_f \\, \\|n_f - N_R\\|^2 \\ge 0`, in
        units of area: ``a_f`` the face area, ``n_f`` its unit normal and
        ``N_R`` the unit area-weighted mean normal of region ``R``.

    Notes
    -----
    ``N_R`` is the unit vector minimising the region's term, whose value
    is ``2 (A_R - |sum_f a_f n_f|)``. When the area-weighted normals of a
    region cancel exactly (a closed surface) every unit ``N_R`` is
    optimal and the term is ``2 A_R``. Degenerate faces (no normal, see
    `meshseg.geometry`) are left out. A planar region scores 0; a cube
    labelled as one region scores twice its area.
    """
    mesh = _Mesh(vertices, faces)
    lab, k = mesh.labels(labels, "labels")
    return _l21(mesh, lab, k)


def _l21(mesh, lab, k):
    normals = mesh.normals
    w = np.where(mesh.degenerate, 0.0, mesh.areas)
    s = _sum_by(lab, w[:, None] * normals, k)
    length = np.linalg.norm(s, axis=1)
    unit = np.divide(s, length[:, None], out=np.zeros_like(s), where=length[:, None] > 0)
    diff = normals - unit[lab]
    per_face = w * np.einsum("ij,ij->i", diff, diff)
    # Cancelled normals: no direction to subtract, the term is 2 * area.
    per_face = np.where(length[lab] > 0, per_face, 2.0 * w)
    return float(per_face.sum())


def l2_distortion(vertices, faces, labels):
    """L2 (planarity) distortion of a labelling ([2]_, section 2.2).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int

    Returns
    -------
    float
        :math:`\\sum_R \\min_P \\int_R d(x, P)^2 \\, dA \\ge 0`, in units of
        length to the fourth: the squared distance of the region's
        surface to its least-squares plane ``P``, integrated exactly.

    Notes
    -----
    A triangle ``(p_0, p_1, p_2)`` of area ``a`` has first moment
    :math:`\\int x\\,dA = a\\,s/3` and second moment
    :math:`\\int x x^T dA = \\frac{a}{12}\\big(\\sum_k p_k p_k^T + s s^T\\big)`,
    :math:`s = p_0 + p_1 + p_2`. Summed over a region of area ``A`` and
    centroid ``c`` they give the covariance
    :math:`C = \\int (x - c)(x - c)^T dA`; the optimal plane passes
    through ``c`` normal to the eigenvector of the smallest eigenvalue,
    which is the region's term. Coordinates are taken relative to ``c``
    (two passes) so that a planar region far from the origin scores 0 to
    rounding, and the score is invariant under rigid motions.
    """
    mesh = _Mesh(vertices, faces)
    lab, k = mesh.labels(labels, "labels")
    return _l2(mesh, lab, k)


def _l2(mesh, lab, k):
    corners = mesh.vertices[mesh.faces]  # (m, 3, 3)
    a = mesh.areas
    area = np.bincount(lab, weights=a, minlength=k)
    centre = corners.mean(axis=1)
    first = _sum_by(lab, a[:, None] * centre, k)
    # A region of zero area has no centroid; any point gives it 0.
    plain = _sum_by(lab, centre, k) / np.bincount(lab, minlength=k)[:, None]
    c = np.divide(first, area[:, None], out=plain, where=area[:, None] > 0)
    q = corners - c[lab][:, None, :]
    s = q.sum(axis=1)
    second = np.einsum("fki,fkj->fij", q, q) + np.einsum("fi,fj->fij", s, s)
    cov = _sum_by(lab, ((a / 12.0)[:, None, None] * second).reshape(-1, 9), k).reshape(k, 3, 3)
    # The first moment about c is zero, so cov is already centred.
    lam = np.linalg.eigvalsh(cov)[:, 0]
    return float(np.maximum(lam, 0.0).sum())


# --------------------------------------------------------------------------
# All measures against one or more references
# --------------------------------------------------------------------------


def evaluate(vertices, faces, labels, ground_truths):
    """Score `labels` against one or more reference labellings, PSB style.

    Each measure is computed against every reference and averaged, as the
    benchmark averages over its human segmentations of a model.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int
        The labelling to score (the first argument of every measure).
    ground_truths : (m,) int, or sequence of (m,) int
        One reference labelling or several.

    Returns
    -------
    dict
        ``cut_discrepancy``, ``hamming``, ``hamming_rm``, ``hamming_rf``,
        ``rand_index_error``, ``gce``, ``lce`` (means over the references),
        ``n_regions`` (of `labels`), ``n_regions_ground_truth`` (mean),
        ``n_ground_truths``, ``l21_distortion`` and ``l2_distortion`` (of
        `labels`, see `l21_distortion` and `l2_distortion`) and
        ``l21_distortion_ground_truth`` and ``l2_distortion_ground_truth``
        (means over the references), which need no reference to compare
        with but say whether `labels` describes the surface with flatter
        or more coherent regions than the references do.
        ``cut_discrepancy`` averages only the references for which it is
        defined (see `cut_discrepancy`) and is NaN when it is defined for
        none.

    Raises
    ------
    ValueError
        If `ground_truths` is empty or a labelling does not match `faces`.

    Examples
    --------
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> f = np.array([[0, 1, 2], [0, 2, 3]])
    >>> evaluate(v, f, [0, 1], [[0, 1], [3, 4]])["rand_index_error"]
    0.0
    """
    mesh = _Mesh(vertices, faces)
    lab, k = mesh.labels(labels, "labels")
    refs = _as_label_list(ground_truths, mesh.n_faces)
    cut = _Cut(mesh, lab)
    rows = []
    for idx, ref in enumerate(refs):
        b, kb = mesh.labels(ref, f"ground_truths[{idx}]")
        hd = _hamming(mesh, lab, b, kb)
        ce = _consistency(lab, b, kb)
        rows.append(
            {
                "cut_discrepancy": _cut_discrepancy(mesh, cut, _Cut(mesh, b)),
                "hamming": hd.distance,
                "hamming_rm": hd.rm,
                "hamming_rf": hd.rf,
                "rand_index_error": _rand_index_error(lab, b, kb),
                "gce": ce.gce,
                "lce": ce.lce,
                "n_regions_ground_truth": float(kb),
                "l21_distortion_ground_truth": _l21(mesh, b, kb),
                "l2_distortion_ground_truth": _l2(mesh, b, kb),
            }
        )
    out = {}
    for key in rows[0]:
        vals = np.array([r[key] for r in rows], dtype=np.float64)
        vals = vals[np.isfinite(vals)]
        out[key] = float(vals.mean()) if vals.size else float("nan")
    out["n_regions"] = k
    out["n_ground_truths"] = len(refs)
    out["l21_distortion"] = _l21(mesh, lab, k)
    out["l2_distortion"] = _l2(mesh, lab, k)
    return out


def _as_label_list(ground_truths, n_faces):
    if isinstance(ground_truths, np.ndarray) and ground_truths.ndim == 1:
        return [ground_truths]
    if isinstance(ground_truths, np.ndarray) and ground_truths.ndim == 2:
        refs = list(ground_truths)
    else:
        try:
            refs = list(ground_truths)
        except TypeError:
            raise TypeError(
                "`ground_truths` must be a labelling or a sequence of labellings, "
                f"got {type(ground_truths).__name__}"
            ) from None
        # A flat list of ints is one labelling, not m labellings of length 1.
        if refs and all(np.ndim(r) == 0 for r in refs):
            refs = [np.asarray(refs)]
    if not refs:
        raise ValueError("`ground_truths` is empty: give at least one reference labelling")
    return refs
