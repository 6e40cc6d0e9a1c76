"""Stage 1: iterative triangle merging (paper section 3.1).

Adjacent, non-degenerate triangle pairs are visited once in increasing
normal angle (ties: smaller face index first, then larger; D2). A pair merges
its two regions when the constraint holds:

* LSC on (paper Eq. 1): every triangle of one region is within `tri_angle`
  of every triangle of the other;
* LSC off (Eq. 2): only the pair itself must be within `tri_angle`, which
  every visited pair is, so the stage is the connected components of the
  graph of pairs within `tri_angle` (D4).

A triangle never merged is a region of its own (D3).

With LSC on, the merge itself (cones, spherical hulls, remembered
rejections) is `meshseg.shape_constraint`.
"""

from __future__ import annotations

import math

import numpy as np
from ._jit import njit

from ._validate import canonical, check_angle, check_bool, check_mesh, index_pairs
from .adjacency import build_topology
from .geometry import face_geometry
from .labels import relabel_first_appearance
from .shape_constraint import _lsc_merge
from .stable_sort import stable_argsort

__all__ = ["merge_triangles"]


def merge_triangles(vertices, faces, *, tri_angle=20.0, lsc=True, unoriented=False):
    """Stage 1 of the paper: iterative triangle merging.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    tri_angle : float
        δTri in degrees, in (0, 180).
    lsc : bool
        Local shape constraint (paper Eq. 1) on or off (Eq. 2).
    unoriented : bool
        Treat normals as lines (``|dot|``), for inconsistently wound meshes.

    Returns
    -------
    (m,) int64
        Region labels numbered by first appearance. Degenerate faces are
        regions of their own here (`meshseg.segment` assigns them after).

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> int(merge_triangles(box.vertices, box.faces).max()) + 1
    6
    """
    vertices, faces = check_mesh(vertices, faces)
    tri_angle = check_angle(tri_angle, "tri_angle")
    lsc = check_bool(lsc, "lsc")
    unoriented = check_bool(unoriented, "unoriented")
    normals, _, degenerate = face_geometry(vertices, faces)
    topo = build_topology(faces, vertices.shape[0])
    roots, _ = triangle_merging_kernel(
        normals, degenerate, topo.face_pairs, tri_angle, lsc, unoriented
    )
    return relabel_first_appearance(roots)


def triangle_merging_kernel(normals, degenerate, face_pairs, tri_angle, lsc, unoriented):
    """Run stage 1 on prepared arrays (no validation).

    Returns
    -------
    roots : (m,) int64
        A representative face of each face's region.
    flip : (m,) bool
        Faces whose normal is reversed to agree with their region (only
        ever set when `unoriented`).
    """
    cos_t = math.cos(math.radians(tri_angle))
    normals = canonical(normals, np.float64)
    pairs, dots = _candidates(
        normals,
        canonical(degenerate, np.bool_),
        index_pairs(face_pairs),
        cos_t,
        unoriented,
    )
    m = normals.shape[0]
    if not lsc:
        return _components(m, pairs, normals, unoriented)
    use_hull = tri_angle < (45.0 if unoriented else 90.0)
    ordered = _pairs_in_angle_order(pairs, dots)
    del pairs, dots  # freed before the merge allocates its records
    return _lsc_merge(
        normals,
        ordered,
        cos_t,
        math.radians(tri_angle),
        unoriented,
        use_hull,
    )


@njit(cache=True)
def _candidates(normals, degenerate, face_pairs, cos_t, unoriented):
    """The pairs of non-degenerate faces within the angle, and their dots.

    The dot is `meshseg.geometry.pair_dots`'s, term by term in the same
    order, so the rounding is the same.
    """
    n = face_pairs.shape[0]
    pairs = np.empty((n, 2), dtype=np.int32)  # face ids < MAX_FACES
    dots = np.empty(n)
    k = 0
    for i in range(n):
        a = face_pairs[i, 0]
        b = face_pairs[i, 1]
        if degenerate[a] or degenerate[b]:
            continue
        d = normals[a, 0] * normals[b, 0] + normals[a, 1] * normals[b, 1] + normals[a, 2] * normals[b, 2]
        if unoriented:
            d = abs(d)
        if d >= cos_t:
            pairs[k, 0] = a
            pairs[k, 1] = b
            dots[k] = d
            k += 1
    return pairs[:k], dots[:k]


def _pairs_in_angle_order(pairs, dots):
    """``pairs[np.argsort(-dots, kind="stable")]``, faster.

    Each dot becomes a uint64 key: the float's order-preserving bits
    (decreasing dot), less the smallest, shifted right just enough to leave
    room for the position below them. Positions make the keys distinct, so
    numpy's fast unstable sort serves; runs whose shifted bits tie (dots
    within 2**shift units of each other) are then reordered by the exact
    dot, stably.
    """
    keys, shift, pbits = _order_keys(dots)
    keys.sort()
    return _sorted_pairs(pairs, keys, shift, pbits, dots)


@njit(cache=True)
def _sorted_pairs(pairs, keys, shift, pbits, dots):
    """The pairs in the order of the sorted keys (`_pairs_in_angle_order`),
    gathered in one pass; a run of keys whose shifted bits tie is first
    reordered by the exact dot."""
    n = keys.shape[0]
    mask = (np.uint64(1) << np.uint64(pbits)) - np.uint64(1)
    pb = np.uint64(pbits)
    out = np.empty((n, 2), dtype=pairs.dtype)
    i = 0
    while i < n:
        j = i + 1
        if shift != 0:  # (with shift 0 the keys hold the exact order)
            hi = keys[i] >> pb
            while j < n and (keys[j] >> pb) == hi:
                j += 1
            if j - i > 1:
                # Positions ascend within the run: a stable sort on -dot
                # gives (decreasing dot, position).
                if j - i <= 16:
                    for a in range(i + 1, j):
                        x = keys[a]
                        dx = dots[np.int64(x & mask)]
                        b = a - 1
                        while b >= i and dots[np.int64(keys[b] & mask)] < dx:
                            keys[b + 1] = keys[b]
                            b -= 1
                        keys[b + 1] = x
                else:
                    _sort_run(keys, i, j, dots, mask)
        for t in range(i, j):
            idx = np.int64(keys[t] & mask)
            out[t, 0] = pairs[idx, 0]
            out[t, 1] = pairs[idx, 1]
        i = j
    return out


@njit(cache=True)
def _order_keys(dots):
    n = dots.shape[0]
    bits = dots.view(np.uint64)
    top = np.uint64(1) << np.uint64(63)
    keys = np.empty(n, dtype=np.uint64)
    lo = ~np.uint64(0)
    hi = np.uint64(0)
    for i in range(n):
        b = bits[i]
        if dots[i] == 0.0:
            b = np.uint64(0)  # -0.0 ties with 0.0
        # Increasing in the float; then complemented: increasing angle.
        u = ~b if (b & top) else (b | top)
        k = ~u
        keys[i] = k
        if k < lo:
            lo = k
        if k > hi:
            hi = k
    pbits = 1
    while (np.uint64(1) << np.uint64(pbits)) < np.uint64(n):
        pbits += 1
    span = hi - lo
    shift = 0
    room = np.uint64(64 - pbits)
    while (span >> np.uint64(shift)) >> room:
        shift += 1
    for i in range(n):
        keys[i] = (((keys[i] - lo) >> np.uint64(shift)) << np.uint64(pbits)) | np.uint64(i)
    return keys, shift, pbits


@njit(cache=True, helper=True)
def _sort_run(keys, i, j, dots, mask):
    """Stable sort of ``keys[i:j]`` by decreasing dot of their positions
    (``key & mask``); its own kernel: the temporaries would otherwise cost
    reference counting on every step of `_sorted_pairs`' loop."""
    run = keys[i:j].copy()
    pos = (run & mask).astype(np.int64)
    neg = -dots[pos]
    sub = np.empty(j - i, np.int64)
    stable_argsort(neg, j - i, sub)
    for a in range(j - i):
        keys[i + a] = run[sub[a]]


# --------------------------------------------------------------------------
# Union-find with orientation parity: parity[x] is 1 when x's normal is
# reversed relative to its parent's. The parity to the root is the flip of a
# face within its region.


@njit(cache=True, helper=True)
def _find(parent, parity, x):
    # First pass: root and parity of x.
    root = x
    p = 0
    while parent[root] != root:
        p ^= parity[root]
        root = parent[root]
    # Second pass: path compression, fixing parities on the way.
    y = x
    py = p
    while parent[y] != root:
        nxt = parent[y]
        pn = py ^ parity[y]
        parent[y] = root
        parity[y] = py
        y = nxt
        py = pn
    return root, p


@njit(cache=True)
def _components_kernel(m, pairs, normals, unoriented):
    parent = np.arange(m)
    parity = np.zeros(m, dtype=np.int64)
    size = np.ones(m, dtype=np.int64)
    for i in range(pairs.shape[0]):
        a = pairs[i, 0]
        b = pairs[i, 1]
        ra, pa = _find(parent, parity, a)
        rb, pb = _find(parent, parity, b)
        if ra == rb:
            continue
        rel = 0
        if unoriented:
            d = (
                normals[a, 0] * normals[b, 0]
                + normals[a, 1] * normals[b, 1]
                + normals[a, 2] * normals[b, 2]
            )
            rel = 1 if d < 0 else 0
        if size[ra] < size[rb]:
            ra, rb = rb, ra
        parent[rb] = ra
        parity[rb] = pa ^ pb ^ rel
        size[ra] += size[rb]
    roots = np.empty(m, dtype=np.int64)
    flip = np.zeros(m, dtype=np.bool_)
    for f in range(m):
        r, p = _find(parent, parity, f)
        roots[f] = r
        flip[f] = p == 1
    return roots, flip


def _components(m, pairs, normals, unoriented):
    return _components_kernel(m, pairs, normals, unoriented)
