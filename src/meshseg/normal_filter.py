"""Feature-preserving face-normal filtering, an optional pre-pass for noisy meshes.

Bilateral normal filtering (Zheng, Fu, Au & Tai, "Bilateral Normal
Filtering for Mesh Denoising", IEEE TVCG 17(10), 2011), without its vertex
update: only the normals the segmentation looks at change, the vertices stay
where they are. One iteration replaces every face normal ``n_i`` by

    n_i' = normalize( sum_j  A_j * exp(-|c_i - c_j|^2 / (2 sigma_s^2)
                                      - |n_i - n_j|^2 / (2 c_r^2)) * n_j )

over ``j`` in the neighbourhood of face ``i`` (``i`` itself included),
where ``A_j`` is the area, ``c_j`` the centroid and ``n_j`` the current
normal of face ``j``. Neighbours on the other side of a crease differ by a
large ``|n_i - n_j|`` and hardly count, so creases stay sharp while noise
within a surface is averaged away.

Decisions beyond the paper (docs/ALGORITHM.md, "Optional pre-pass", NF1-NF7):

* Neighbourhood: the faces sharing an edge with face ``i`` (``"edge"``,
  the default) or sharing a vertex (``"vertex"``, the paper's choice).
  At a non-manifold edge every face on it counts (as D1). The face itself
  is always in its neighbourhood (weight ``A_i``).
* Jacobi iterations: every face is updated from the previous iteration's
  normals, so the result does not depend on the order of the faces (up to
  the rounding of the sums).
* ``sigma_r`` is an angle in degrees (default 8). The range term uses the
  chord ``|n_i - n_j| = 2 sin(angle / 2)``, as the paper does, and
  ``sigma_r`` becomes the chord ``c_r = 2 sin(sigma_r / 2)``: a neighbour
  ``sigma_r`` away gets the weight ``exp(-1/2)``.
* ``sigma_s`` defaults to the mean distance between the centroids of
  edge-adjacent faces (the paper's choice); it is a length in mesh units.
* Degenerate faces (`meshseg.geometry`) have no normal: they keep a zero
  row and are skipped as neighbours.
* ``unoriented``: normals are lines. The range term uses ``|n_i . n_j|``
  and a neighbour pointing away (``n_i . n_j < 0``) is flipped before it is
  added, so the filtered normal keeps the side of the face's own one.
* Should the weighted sum vanish (it cannot with the face's own term unless
  neighbours point exactly the other way), the normal is kept as it was;
  a sum counts as vanished when its length is at most 1e-12 times the sum
  of its weights (what is left is rounding, with no direction).

Guided filtering (``method="guided"``; Zhang, Deng, Zhang, Bouaziz & Liu,
"Guided Mesh Normal Filtering", Pacific Graphics 2015) keeps the formula
but takes the range term from guidance normals, ``|g_i - g_j|`` for
``|n_i - n_j|``. Each face's patch is its vertex ring (the face and every
face sharing a vertex with it); its consistency is

    H(P) = max_{a, b in P} |n_a - n_b|  *  max_e phi(e) / (eps + sum_e phi(e))

over the edges ``e`` between two faces of the patch, ``phi(e) = |n_a - n_b|``
for the faces ``a``, ``b`` of ``e``, and ``eps = 1e-3``. The guidance of face
``i`` is the area-weighted mean normal of the most consistent patch that
contains it (smallest ``H``; the patches are scanned in ascending face order
and a later one wins only when its ``H`` is smaller by more than 1e-12, so
that symmetric patches, whose ``H`` differ by rounding only, keep the first).
Near a crease that patch lies on one side, so the guidance is sharp even
where the noise hides the crease from the normals themselves. Decisions
beyond that paper (NF8): the guidance is recomputed from the current
normals every pass (Jacobi, as NF2); with ``unoriented`` a patch's members
are flipped to agree with its own face first; the neighbourhood defaults to
the paper's vertex ring; only the normals are filtered (no vertex update).

The defaults were chosen on the remeshed noisy CAD parts of
``benchmarks/quality.py``: a small ``sigma_r`` keeps 45-degree chamfers
apart, but also keeps noise beyond about ``2 sigma_r`` (it looks like a
feature), so the filter removes most of the noise, not all of it.

Cost: O(m * neighbourhood) a pass. The edge neighbourhood keeps its
neighbour lists and spatial weights (56 bytes a face) and needs one ``exp``
per neighbour and pass; the vertex neighbourhood walks the vertex stars of
the three corners every pass. Guided filtering keeps every face's vertex
ring (about 13 faces) with a spatial weight per entry, and scores every
patch again each pass (O(m * ring^2)); a pass takes about eight times as
long as a bilateral one.
"""

from __future__ import annotations

import math

import numpy as np
from ._jit import njit

from ._validate import SMOOTHING_MAX, check_angle, check_bool, check_int, check_mesh, real_number
from .adjacency import build_topology
from .geometry import face_geometry, normalise_scale

__all__ = ["filter_normals", "NEIGHBORHOODS", "METHODS"]

NEIGHBORHOODS = ("vertex", "edge")
METHODS = ("bilateral", "guided")
# The defaults of `filter_normals`, which `segment(normal_smoothing=k)` uses;
# the neighbourhood is the method's own.
SIGMA_R = 8.0
NEIGHBORHOOD = {"bilateral": "edge", "guided": "vertex"}
# Guided filtering: the small constant of a patch's consistency measure, and
# how much better a later patch's consistency must be to win a tie.
GUIDED_EPS = 1e-3
TIE = 1e-12
# A weighted sum of unit normals shorter than this times its total weight
# has cancelled (NF7).
CANCEL = 1e-12


def filter_normals(
    vertices,
    faces,
    *,
    iterations=5,
    sigma_r=SIGMA_R,
    sigma_s=None,
    neighborhood=None,
    unoriented=False,
    method="bilateral",
):
    """Bilateral or guided filtering of the face normals of a triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    iterations : int
        Number of filtering passes, in [0, 10000]; 0 returns the plain face normals.
    sigma_r : float
        Range scale in degrees, in (0, 180): neighbours whose normals differ
        by much more than this (a crease, or strong noise) hardly count.
    sigma_s : float or None
        Spatial scale, a length > 0 in mesh units. None: the mean distance
        between the centroids of edge-adjacent faces.
    neighborhood : {"edge", "vertex"} or None
        The faces sharing an edge, or a vertex, with each face. None: the
        method's own, ``"edge"`` for bilateral, ``"vertex"`` for guided.
    unoriented : bool
        Treat normals as lines (``|dot|``), for inconsistently wound input.
    method : {"bilateral", "guided"}
        The range term compares the normals themselves (bilateral), or
        guidance normals taken from each face's most consistent vertex-ring
        patch (guided; see the module notes), which keeps 45-degree creases
        under stronger noise but merges faint ones.

    Returns
    -------
    normals : (m, 3) float64
        Unit filtered normals; rows of degenerate faces are 0.

    Raises
    ------
    TypeError
        If an array has the wrong dtype or a parameter the wrong type.
    ValueError
        If the mesh is invalid (see `meshseg.segment`), `iterations` is
        negative, `sigma_r` is outside (0, 180), `sigma_s` is not positive
        or `neighborhood` or `method` is unknown.

    Notes
    -----
    Zheng, Fu, Au & Tai, "Bilateral Normal Filtering for Mesh Denoising",
    IEEE TVCG 17(10), 2011, the normal-filtering step only; guided: Zhang,
    Deng, Zhang, Bouaziz & Liu, "Guided Mesh Normal Filtering", Computer
    Graphics Forum 34(7), 2015. See the module notes for the choices the
    papers leave open.

    Examples
    --------
    A noisy box: the normals' typical deviation from their side drops.

    >>> import numpy as np, trimesh
    >>> box = trimesh.creation.box().subdivide().subdivide().subdivide()
    >>> rng = np.random.default_rng(0)
    >>> v = box.vertices + rng.normal(scale=0.01, size=box.vertices.shape)
    >>> def spread(n):  # median angle to the true side normal, degrees
    ...     return np.degrees(np.median(np.arccos(np.einsum("ij,ij->i", n, box.face_normals))))
    >>> n = filter_normals(v, box.faces, iterations=5)
    >>> bool(spread(n) < 0.7 * spread(trimesh.Trimesh(v, box.faces).face_normals))
    True
    """
    vertices, faces = check_mesh(vertices, faces)
    method = check_method(method)
    params = check_filter_parameters(iterations, sigma_r, sigma_s, neighborhood, method)
    unoriented = check_bool(unoriented, "unoriented")
    # Scale invariance (docs/ALGORITHM.md "Scale"): an exact power-of-two
    # scaling of the mesh, and of `sigma_s` with it.
    vertices, exponent = normalise_scale(vertices)
    if params[2] is not None:
        params = (params[0], params[1], math.ldexp(params[2], -exponent), params[3])
    normals, areas, degenerate = face_geometry(vertices, faces)
    topo = build_topology(faces, vertices.shape[0])
    return _filter(vertices, faces, topo, normals, areas, degenerate, *params, unoriented, method)


def filter_normals_prepared(vertices, faces, topo, normals, areas, degenerate, iterations, unoriented,
                            method="bilateral"):
    """`filter_normals` with its default scales and the method's own
    neighbourhood, on validated input and its `face_geometry` and `Topology`
    (what `segment` has at hand)."""
    return _filter(vertices, faces, topo, normals, areas, degenerate, iterations, SIGMA_R, None,
                   NEIGHBORHOOD[method], unoriented, method)


def check_method(method, name="method"):
    """`method` if it names one of `METHODS`."""
    if not isinstance(method, str):
        raise TypeError(f"`{name}` must be one of {METHODS}, got {type(method).__name__}")
    if method not in METHODS:
        raise ValueError(f"`{name}` must be one of {METHODS}, got {method!r}")
    return method


def check_filter_parameters(iterations, sigma_r, sigma_s, neighborhood, method="bilateral"):
    """Validated ``(iterations, sigma_r, sigma_s, neighborhood)`` of
    `filter_normals` (a None neighbourhood becomes `method`'s own)."""
    iterations = check_int(iterations, "iterations", 0, SMOOTHING_MAX)
    sigma_r = check_angle(sigma_r, "sigma_r")
    if sigma_s is not None:
        value = real_number(sigma_s, "sigma_s", "a real length or None")
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"`sigma_s` must be a finite length > 0, got {sigma_s!r}")
        sigma_s = value
    if neighborhood is None:
        neighborhood = NEIGHBORHOOD[method]
    if not isinstance(neighborhood, str):
        raise TypeError(f"`neighborhood` must be one of {NEIGHBORHOODS}, got {type(neighborhood).__name__}")
    if neighborhood not in NEIGHBORHOODS:
        raise ValueError(f"`neighborhood` must be one of {NEIGHBORHOODS}, got {neighborhood!r}")
    return iterations, sigma_r, sigma_s, neighborhood


def _filter(vertices, faces, topo, normals, areas, degenerate, iterations, sigma_r, sigma_s, neighborhood,
            unoriented, method="bilateral"):
    """`filter_normals` on validated input with its geometry and topology."""
    if iterations == 0:
        return normals.copy()
    centroids = _centroids(vertices, faces)
    if sigma_s is None:
        sigma_s = _mean_pair_distance(centroids, topo.face_pairs)
        if not sigma_s > 0.0:
            # No adjacent faces (or all coincident): only the face itself counts.
            return normals.copy()
    chord_r = 2.0 * math.sin(math.radians(sigma_r) / 2.0)
    inv_s = 1.0 / (2.0 * sigma_s * sigma_s)
    inv_r = 1.0 / (2.0 * chord_r * chord_r)
    guided = method == "guided"
    if neighborhood == "edge" or guided:
        # About three neighbours a face: their lists and spatial weights are
        # cheaper to keep (56 bytes a face) than to find again every pass.
        # Guided filtering needs them for its patches' edges in any case.
        off, nbr, w_space = _edge_neighbours(topo.face_pairs, degenerate, centroids, areas, inv_s)
    if guided:
        ring_off, ring = _vertex_rings(faces, topo.vertex_face_offsets, topo.vertex_faces, degenerate)
        f_off, f_nbr, f_w = off, nbr, w_space
        if neighborhood == "vertex":
            f_off, f_nbr, f_w = ring_off, ring, _spatial_weights(ring_off, ring, centroids, areas, inv_s)
        return _lists_kernel(normals, areas, degenerate, f_off, f_nbr, f_w, iterations, inv_r, unoriented, True,
                             off, nbr, ring_off, ring, GUIDED_EPS)
    if neighborhood == "edge":
        # (the patch arguments are unused without guidance)
        return _lists_kernel(normals, areas, degenerate, off, nbr, w_space, iterations, inv_r, unoriented, False,
                             off, nbr, off, nbr, GUIDED_EPS)
    return _bilateral_kernel(
        centroids,
        normals,
        areas,
        degenerate,
        faces,
        topo.vertex_face_offsets,
        topo.vertex_faces,
        iterations,
        inv_s,
        inv_r,
        unoriented,
    )


@njit(cache=True)
def _edge_neighbours(pairs, degenerate, centroids, areas, inv_s):
    """CSR lists of the non-degenerate edge neighbours of every face, with
    ``A_j * exp(-|c_i - c_j|^2 * inv_s)``; a face's list is ascending."""
    m = degenerate.shape[0]
    off = np.zeros(m + 1, dtype=np.int64)
    for i in range(pairs.shape[0]):
        a = pairs[i, 0]
        b = pairs[i, 1]
        if not (degenerate[a] or degenerate[b]):
            off[a + 1] += 1
            off[b + 1] += 1
    for f in range(m):
        off[f + 1] += off[f]
    fill = off[:-1].copy()
    nbr = np.empty(off[m], dtype=np.int64)
    w_space = np.empty(off[m])
    # Pairs are sorted by (a, b), so every list fills in ascending order.
    for i in range(pairs.shape[0]):
        a = pairs[i, 0]
        b = pairs[i, 1]
        if degenerate[a] or degenerate[b]:
            continue
        e0 = centroids[a, 0] - centroids[b, 0]
        e1 = centroids[a, 1] - centroids[b, 1]
        e2 = centroids[a, 2] - centroids[b, 2]
        g = math.exp(-(e0 * e0 + e1 * e1 + e2 * e2) * inv_s)
        nbr[fill[a]] = b
        w_space[fill[a]] = areas[b] * g
        fill[a] += 1
        nbr[fill[b]] = a
        w_space[fill[b]] = areas[a] * g
        fill[b] += 1
    return off, nbr, w_space


@njit(cache=True, helper=True)
def _range_term(n0, n1, n2, g0, g1, g2, unoriented):
    """Sign and squared chord ``|n - g|^2`` of neighbour normal g for normal n
    (g flipped to agree when `unoriented` and it points away)."""
    d = n0 * g0 + n1 * g1 + n2 * g2
    sign = 1.0
    if unoriented and d < 0.0:
        d = -d
        sign = -1.0
    return sign, max(0.0, 2.0 - 2.0 * d)


@njit(cache=True, helper=True)
def _unit_or(s0, s1, s2, n0, n1, n2, weight):
    """The sum s normalised, or n when s vanishes (or overflows): when its
    length is at most `CANCEL` times `weight`, the sum of its terms' weights,
    what is left is rounding and has no direction."""
    length = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if length > CANCEL * weight and math.isfinite(length):
        return s0 / length, s1 / length, s2 / length
    return n0, n1, n2


@njit(cache=True)
def _lists_kernel(normals, areas, degenerate, off, nbr, w_space, iterations, inv_r, unoriented, guided,
                  e_off, e_nbr, ring_off, ring, eps):
    """`_bilateral_kernel` over precomputed neighbour lists and spatial
    weights (an entry for the face itself is skipped); when `guided`, the range term is on guidance normals,
    recomputed from the current normals every pass (the patches' edges are
    ``e_off``/``e_nbr``, their faces ``ring_off``/``ring``)."""
    m = normals.shape[0]
    cur = normals.copy()
    nxt = np.zeros((m, 3))
    # The guidance's scratch (empty unless guided).
    n_g = m if guided else 0
    pos = np.full(n_g, -1, dtype=np.int64)
    widest = 0
    for f in range(n_g):
        widest = max(widest, ring_off[f + 1] - ring_off[f])
    buf = np.empty((widest, 3))
    score = np.empty(n_g)
    mean = np.zeros((n_g, 3))
    guide = np.zeros((n_g, 3))
    for _ in range(iterations):
        if guided:
            _guidance(cur, areas, degenerate, e_off, e_nbr, ring_off, ring, eps, unoriented, pos, buf, score,
                      mean, guide)
        for f in range(m):
            if degenerate[f]:
                continue
            n0 = cur[f, 0]
            n1 = cur[f, 1]
            n2 = cur[f, 2]
            a = areas[f]
            s0 = a * n0
            s1 = a * n1
            s2 = a * n2
            total = a
            for j in range(off[f], off[f + 1]):
                g = nbr[j]
                if g == f:  # (a vertex ring holds the face itself)
                    continue
                g0 = cur[g, 0]
                g1 = cur[g, 1]
                g2 = cur[g, 2]
                sign, chord2 = _range_term(n0, n1, n2, g0, g1, g2, unoriented)
                if guided:
                    # The chord as a difference: two faces with the same
                    # guidance (duplicates, even reversed ones) get a range
                    # weight of exactly 1.
                    t = _side(guide[f, 0], guide[f, 1], guide[f, 2], guide[g, 0], guide[g, 1], guide[g, 2],
                              unoriented)
                    chord2 = _chord2(guide[f, 0], guide[f, 1], guide[f, 2],
                                     t * guide[g, 0], t * guide[g, 1], t * guide[g, 2])
                w = sign * w_space[j] * math.exp(-chord2 * inv_r)
                s0 += w * g0
                s1 += w * g1
                s2 += w * g2
                total += abs(w)
            nxt[f, 0], nxt[f, 1], nxt[f, 2] = _unit_or(s0, s1, s2, n0, n1, n2, total)
        cur, nxt = nxt, cur
    return cur


@njit(cache=True)
def _vertex_rings(faces, v_off, v_faces, degenerate):
    """CSR lists of every face's vertex ring: the non-degenerate faces that
    share a vertex with it, itself included (unless degenerate), ascending."""
    m = faces.shape[0]
    stamp = np.full(m, -1, dtype=np.int64)
    off = np.zeros(m + 1, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for f in range(m):
                off[f + 1] += off[f]
            ring = np.empty(off[m], dtype=np.int64)
            stamp[:] = -1
        for f in range(m):
            if degenerate[f]:
                continue
            n = 0
            for k in range(3):
                v = faces[f, k]
                for j in range(v_off[v], v_off[v + 1]):
                    g = v_faces[j]
                    if stamp[g] == f or degenerate[g]:
                        continue
                    stamp[g] = f
                    if sweep == 1:
                        ring[off[f] + n] = g
                    n += 1
            if sweep == 0:
                off[f + 1] = n
            else:
                # Insertion sort: a ring holds about 13 faces.
                lo = off[f]
                for p in range(lo + 1, lo + n):
                    x = ring[p]
                    q = p - 1
                    while q >= lo and ring[q] > x:
                        ring[q + 1] = ring[q]
                        q -= 1
                    ring[q + 1] = x
    return off, ring


@njit(cache=True)
def _spatial_weights(ring_off, ring, centroids, areas, inv_s):
    """``A_j * exp(-|c_i - c_j|^2 * inv_s)`` for every entry j of face i's
    vertex ring, aligned with `ring` (the ring serves as the neighbour list;
    `_lists_kernel` skips the face itself)."""
    m = ring_off.shape[0] - 1
    w_space = np.zeros(ring.shape[0])
    for f in range(m):
        for j in range(ring_off[f], ring_off[f + 1]):
            g = ring[j]
            if g == f:
                continue
            e0 = centroids[f, 0] - centroids[g, 0]
            e1 = centroids[f, 1] - centroids[g, 1]
            e2 = centroids[f, 2] - centroids[g, 2]
            w_space[j] = areas[g] * math.exp(-(e0 * e0 + e1 * e1 + e2 * e2) * inv_s)
    return w_space


@njit(cache=True, helper=True)
def _chord2(a0, a1, a2, b0, b1, b2):
    """``|a - b|^2``."""
    return (a0 - b0) ** 2 + (a1 - b1) ** 2 + (a2 - b2) ** 2


@njit(cache=True, helper=True)
def _side(j0, j1, j2, a0, a1, a2, unoriented):
    """+1, or -1 when `unoriented` and a points away from j.

    Scalars, not array rows: numba counts references to an array argument
    of a helper it does not inline (two atomic operations a call), which
    cost most of a guidance pass.
    """
    if unoriented and j0 * a0 + j1 * a1 + j2 * a2 < 0.0:
        return -1.0
    return 1.0


@njit(cache=True, helper=True)
def _guidance(cur, areas, degenerate, e_off, e_nbr, ring_off, ring, eps, unoriented, pos, buf, score, mean,
              guide):
    """Write the guidance normals of `cur` to `guide` (module notes): every
    patch's consistency and mean, then each face takes the mean of the most
    consistent patch holding it. `pos` is (m,) scratch, `buf` holds the
    largest ring's normals."""
    m = cur.shape[0]
    for j in range(m):
        score[j] = np.inf
        if degenerate[j]:
            continue
        lo = ring_off[j]
        k = ring_off[j + 1] - lo
        # The members' normals, oriented to agree with the patch's own face
        # (unoriented), and each member's row in them.
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        total = 0.0
        for p in range(k):
            a = ring[lo + p]
            pos[a] = lo + p
            sa = _side(cur[j, 0], cur[j, 1], cur[j, 2], cur[a, 0], cur[a, 1], cur[a, 2], unoriented)
            buf[p, 0] = sa * cur[a, 0]
            buf[p, 1] = sa * cur[a, 1]
            buf[p, 2] = sa * cur[a, 2]
            s0 += areas[a] * buf[p, 0]
            s1 += areas[a] * buf[p, 1]
            s2 += areas[a] * buf[p, 2]
            total += areas[a]
        d_max = 0.0
        phi_max = 0.0
        phi_sum = 0.0
        for p in range(k):
            a0 = buf[p, 0]
            a1 = buf[p, 1]
            a2 = buf[p, 2]
            for q in range(p + 1, k):
                d_max = max(d_max, _chord2(a0, a1, a2, buf[q, 0], buf[q, 1], buf[q, 2]))
            # The patch's edges, each once (from its smaller face).
            a = ring[lo + p]
            for t in range(e_off[a], e_off[a + 1]):
                b = e_nbr[t]
                q = pos[b] - lo
                if b > a and 0 <= q < k and ring[lo + q] == b:
                    phi = math.sqrt(_chord2(a0, a1, a2, buf[q, 0], buf[q, 1], buf[q, 2]))
                    phi_sum += phi
                    phi_max = max(phi_max, phi)
        score[j] = math.sqrt(d_max) * phi_max / (eps + phi_sum)
        mean[j, 0], mean[j, 1], mean[j, 2] = _unit_or(s0, s1, s2, cur[j, 0], cur[j, 1], cur[j, 2], total)
    for i in range(m):
        if degenerate[i]:
            continue
        # The patches holding i are those of the faces of i's ring, in
        # ascending order; a later patch wins only by more than TIE, so that
        # scores equal but for rounding (symmetric patches) keep the first.
        best = np.inf
        k = i
        for p in range(ring_off[i], ring_off[i + 1]):
            j = ring[p]
            if score[j] < best - TIE:
                best = score[j]
                k = j
        s = _side(cur[i, 0], cur[i, 1], cur[i, 2], mean[k, 0], mean[k, 1], mean[k, 2], unoriented)
        guide[i, 0] = s * mean[k, 0]
        guide[i, 1] = s * mean[k, 1]
        guide[i, 2] = s * mean[k, 2]


@njit(cache=True)
def _centroids(vertices, faces):
    m = faces.shape[0]
    out = np.empty((m, 3))
    for i in range(m):
        for k in range(3):
            out[i, k] = (vertices[faces[i, 0], k] + vertices[faces[i, 1], k] + vertices[faces[i, 2], k]) / 3.0
    return out


@njit(cache=True)
def _mean_pair_distance(centroids, pairs):
    p = pairs.shape[0]
    if p == 0:
        return 0.0
    total = 0.0
    for i in range(p):
        a = pairs[i, 0]
        b = pairs[i, 1]
        d0 = centroids[a, 0] - centroids[b, 0]
        d1 = centroids[a, 1] - centroids[b, 1]
        d2 = centroids[a, 2] - centroids[b, 2]
        total += math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    return total / p


@njit(cache=True)
def _bilateral_kernel(centroids, normals, areas, degenerate, faces, v_off, v_faces, iterations, inv_s, inv_r,
                      unoriented):
    """`iterations` Jacobi passes of the bilateral normal filter over the
    vertex neighbourhood.

    A face's neighbours are found through the vertex stars of its corners;
    ``stamp[g] == base + f`` marks face ``g`` as already added for face
    ``f`` in this pass (``base`` grows with the pass, so nothing is reset).
    """
    m = normals.shape[0]
    cur = normals.copy()
    nxt = np.zeros((m, 3))
    stamp = np.full(m, -1, dtype=np.int64)
    for it in range(iterations):
        base = m * it
        for f in range(m):
            if degenerate[f]:
                continue
            seen = base + f
            n0 = cur[f, 0]
            n1 = cur[f, 1]
            n2 = cur[f, 2]
            c0 = centroids[f, 0]
            c1 = centroids[f, 1]
            c2 = centroids[f, 2]
            # The face itself: spatial and range weights 1.
            a = areas[f]
            s0 = a * n0
            s1 = a * n1
            s2 = a * n2
            total = a
            for k in range(3):
                v = faces[f, k]
                for j in range(v_off[v], v_off[v + 1]):
                    g = v_faces[j]
                    if g == f or stamp[g] == seen:
                        continue
                    stamp[g] = seen
                    if degenerate[g]:
                        continue
                    g0 = cur[g, 0]
                    g1 = cur[g, 1]
                    g2 = cur[g, 2]
                    sign, chord2 = _range_term(n0, n1, n2, g0, g1, g2, unoriented)
                    e0 = c0 - centroids[g, 0]
                    e1 = c1 - centroids[g, 1]
                    e2 = c2 - centroids[g, 2]
                    dist2 = e0 * e0 + e1 * e1 + e2 * e2
                    w = sign * areas[g] * math.exp(-(dist2 * inv_s + chord2 * inv_r))
                    s0 += w * g0
                    s1 += w * g1
                    s2 += w * g2
                    total += abs(w)
            nxt[f, 0], nxt[f, 1], nxt[f, 2] = _unit_or(s0, s1, s2, n0, n1, n2, total)
        cur, nxt = nxt, cur
    return cur
