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

The LSC check is exact (the same partition as the max over all triangle
pairs) and fast. Each region keeps

* a bounding cone of its normals (axis, half-angle): when the two cones
  together span at most ``tri_angle`` the merge is accepted outright, and
  triangles whose cone distance to the other region is small are skipped;
* its **spherical convex hull**, the planar hull of the normals' gnomonic
  projection onto the tangent plane at one of its normals: for a query
  normal and a set inside a cap narrower than 90 degrees, the set lies
  within the query's cap of radius ``tri_angle`` exactly when all hull
  vertices do, because such caps are convex.

Hull points closer than ``1e-12`` to a hull edge are dropped, which can move
the largest angle by about that much; a decision whose smallest cosine lies
within ``1e-9`` of ``cos(tri_angle)`` is therefore re-checked over every
triangle pair of the two regions, so the result is the brute-force one.

"Within" means ``dot >= cos(tri_angle)`` with the dot product of
`meshseg.geometry.pair_dots` (``|dot|`` when unoriented). The hull is used
for ``tri_angle < 90`` (oriented) and ``tri_angle < 45`` (unoriented, where
the orientation of a merged region is then forced by any one pair); larger
thresholds fall back to the all-pairs check.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._validate import check_angle, check_bool, check_mesh
from .adjacency import build_topology
from .geometry import face_geometry, pair_dots
from .labels import relabel_first_appearance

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
    >>> merge_triangles(box.vertices, box.faces).max() + 1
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
    pairs = face_pairs
    if pairs.shape[0]:
        ok = ~(degenerate[pairs[:, 0]] | degenerate[pairs[:, 1]])
        pairs = pairs[ok]
    dots = pair_dots(normals, pairs, unoriented=unoriented)
    cos_t = math.cos(math.radians(tri_angle))
    keep = dots >= cos_t
    pairs = np.ascontiguousarray(pairs[keep])
    dots = np.ascontiguousarray(dots[keep])
    m = normals.shape[0]
    if not lsc:
        return _components(m, pairs, normals, unoriented)
    # Increasing angle = decreasing dot; the stable sort keeps the (i, j)
    # order of face_pairs among equal dots (D2).
    order = np.argsort(-dots, kind="stable")
    use_hull = tri_angle < (45.0 if unoriented else 90.0)
    return _lsc_merge(
        normals,
        pairs[order],
        cos_t,
        math.radians(tri_angle),
        unoriented,
        use_hull,
    )


# --------------------------------------------------------------------------
# Union-find with orientation parity: parity[x] is 1 when x's normal is
# reversed relative to its parent's. The parity to the root is the flip of a
# face within its region.


@njit(cache=True)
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


# --------------------------------------------------------------------------
# LSC merging.


@njit(cache=True)
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True)
def _angle(a, b):
    """Accurate angle between unit vectors a and b (atan2 of |a x b|, a.b)."""
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


@njit(cache=True)
def _brute_min_dot(normals, parent, parity, nxt, head_a, head_b, flip_b, absolute):
    """Smallest dot over all member pairs of two regions.

    Oriented by the regions' frames (B's reversed when `flip_b`), or the
    smallest ``|dot|`` when `absolute`.
    """
    best = 2.0
    fa = head_a
    while fa >= 0:
        _, pa = _find(parent, parity, fa)
        sa = -1.0 if pa else 1.0
        fb = head_b
        while fb >= 0:
            _, pb = _find(parent, parity, fb)
            sb = -1.0 if (pb ^ flip_b) else 1.0
            d = _dot(
                normals[fa, 0], normals[fa, 1], normals[fa, 2],
                normals[fb, 0], normals[fb, 1], normals[fb, 2],
            ) * (sa * sb)
            if absolute:
                d = abs(d)
            if d < best:
                best = d
            fb = nxt[fb]
        fa = nxt[fa]
    return best


@njit(cache=True)
def _turn(xs, ys, o, a, b):
    """Sine of the turn o -> a -> b (0 for coincident points)."""
    ax = xs[a] - xs[o]
    ay = ys[a] - ys[o]
    bx = xs[b] - xs[o]
    by = ys[b] - ys[o]
    la = math.sqrt(ax * ax + ay * ay)
    lb = math.sqrt(bx * bx + by * by)
    if la == 0.0 or lb == 0.0:
        return 0.0
    return (ax * by - ay * bx) / (la * lb)


@njit(cache=True)
def _hull_into(pts, n, c, out, tol, xs, ys, order, hull):
    """Planar convex hull of the gnomonic projections of unit vectors.

    pts[:n] are unit vectors within an open hemisphere around unit vector c.
    Writes the hull vertices (as the original unit vectors, counter-
    clockwise) into `out` and returns their number. Points within `tol` of
    a hull edge (and duplicates) are dropped.
    """
    # Orthonormal basis (u, w) of the plane orthogonal to c.
    if abs(c[0]) < 0.6:
        t0, t1, t2 = 1.0, 0.0, 0.0
    else:
        t0, t1, t2 = 0.0, 1.0, 0.0
    d = t0 * c[0] + t1 * c[1] + t2 * c[2]
    u0, u1, u2 = t0 - d * c[0], t1 - d * c[1], t2 - d * c[2]
    nu = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0, u1, u2 = u0 / nu, u1 / nu, u2 / nu
    w0 = c[1] * u2 - c[2] * u1
    w1 = c[2] * u0 - c[0] * u2
    w2 = c[0] * u1 - c[1] * u0
    for i in range(n):
        h = pts[i, 0] * c[0] + pts[i, 1] * c[1] + pts[i, 2] * c[2]
        xs[i] = (pts[i, 0] * u0 + pts[i, 1] * u1 + pts[i, 2] * u2) / h
        ys[i] = (pts[i, 0] * w0 + pts[i, 1] * w1 + pts[i, 2] * w2) / h
    # Sort by (x, y).
    if n > 24:
        order[:n] = np.argsort(xs[:n], kind="mergesort")
        # Fix ties in x by y (rare): insertion pass is cheap on sorted input.
        for i in range(1, n):
            j = i
            oi = order[i]
            while j > 0 and xs[order[j - 1]] == xs[oi] and ys[order[j - 1]] > ys[oi]:
                order[j] = order[j - 1]
                j -= 1
            order[j] = oi
    else:
        for i in range(n):
            j = i
            while j > 0 and (
                xs[order[j - 1]] > xs[i] or (xs[order[j - 1]] == xs[i] and ys[order[j - 1]] > ys[i])
            ):
                order[j] = order[j - 1]
                j -= 1
            order[j] = i
    # Andrew's monotone chain; `hull` holds indices into pts. A point is
    # popped when the turn's sine is at most `tol` (collinear, duplicate).
    k = 0
    for ii in range(n):
        i = order[ii]
        while k >= 2 and _turn(xs, ys, hull[k - 2], hull[k - 1], i) <= tol:
            k -= 1
        hull[k] = i
        k += 1
    lower = k + 1
    for ii in range(n - 2, -1, -1):
        i = order[ii]
        while k >= lower and _turn(xs, ys, hull[k - 2], hull[k - 1], i) <= tol:
            k -= 1
        hull[k] = i
        k += 1
    if k > 1:
        k -= 1  # the chain ends on its first point
    for j in range(k):
        out[j, 0] = pts[hull[j], 0]
        out[j, 1] = pts[hull[j], 1]
        out[j, 2] = pts[hull[j], 2]
    return k


@njit(cache=True)
def _lsc_merge(normals, pairs, cos_t, theta, unoriented, use_hull):
    m = normals.shape[0]
    parent = np.arange(m)
    parity = np.zeros(m, dtype=np.int64)
    size = np.ones(m, dtype=np.int64)
    # Member lists (for the exact fallback).
    nxt = -np.ones(m, dtype=np.int64)
    tail = np.arange(m)
    # Bounding cones, oriented as the region root.
    axis = normals.copy()
    rad = np.zeros(m)
    # Hull pool: region r's hull is pool[hstart[r]: hstart[r] + hlen[r]].
    cap = max(1024, 2 * m)
    pool = np.empty((cap, 3))
    pool[:m] = normals
    hstart = np.arange(m)
    hlen = np.ones(m, dtype=np.int64)
    hcap = np.ones(m, dtype=np.int64)
    top = m
    buf = np.empty((64, 3))
    hbuf = np.empty((64, 3))
    sx = np.empty(64)
    sy = np.empty(64)
    so = np.empty(64, dtype=np.int64)
    sh = np.empty(129, dtype=np.int64)
    ca = np.empty(3)
    cb = np.empty(3)
    cw = np.empty(3)
    cl = np.empty(3)
    near = 1e-9  # decisions this close to cos_t are re-checked pair by pair
    margin = 1e-9  # radians of slack on cone bounds
    for p in range(pairs.shape[0]):
        f = pairs[p, 0]
        g = pairs[p, 1]
        ra, pa = _find(parent, parity, f)
        rb, pb = _find(parent, parity, g)
        if ra == rb:
            continue
        # Orientation of B relative to A: forced by the visited pair.
        flip_b = 0
        if unoriented:
            d = _dot(
                normals[f, 0], normals[f, 1], normals[f, 2],
                normals[g, 0], normals[g, 1], normals[g, 2],
            )
            sign_fg = 1 if d < 0 else 0
            flip_b = pa ^ pb ^ sign_fg
        sb = -1.0 if flip_b else 1.0
        for j in range(3):
            ca[j] = axis[ra, j]
            cb[j] = sb * axis[rb, j]
        cone_gap = _angle(ca, cb)
        accept = False
        if size[ra] == 1 and size[rb] == 1:
            accept = True  # the pair itself is within tri_angle
        elif cone_gap + rad[ra] + rad[rb] <= theta - margin:
            accept = True
        elif not use_hull:
            accept = (
                _brute_min_dot(normals, parent, parity, nxt, ra, rb, flip_b, unoriented) >= cos_t
            )
        else:
            # Hull against hull, skipping points the other cone clears.
            lim_a = theta - rad[rb] - margin  # a passes if angle(a, cb) <= lim_a
            lim_b = theta - rad[ra] - margin
            ca_lim = math.cos(lim_a) if lim_a > 0 else 2.0
            cb_lim = math.cos(lim_b) if lim_b > 0 else 2.0
            best = 2.0
            sa0 = hstart[ra]
            sb0 = hstart[rb]
            stop = False
            for i in range(hlen[ra]):
                x0 = pool[sa0 + i, 0]
                x1 = pool[sa0 + i, 1]
                x2 = pool[sa0 + i, 2]
                if _dot(x0, x1, x2, cb[0], cb[1], cb[2]) >= ca_lim:
                    continue
                for j in range(hlen[rb]):
                    y0 = sb * pool[sb0 + j, 0]
                    y1 = sb * pool[sb0 + j, 1]
                    y2 = sb * pool[sb0 + j, 2]
                    if _dot(y0, y1, y2, ca[0], ca[1], ca[2]) >= cb_lim:
                        continue
                    d = _dot(x0, x1, x2, y0, y1, y2)
                    if d < best:
                        best = d
                        if best < cos_t - near:
                            stop = True
                            break
                if stop:
                    break
            if best < cos_t - near:
                accept = False
            elif best >= cos_t + near:
                accept = True
            else:
                accept = _brute_min_dot(normals, parent, parity, nxt, ra, rb, flip_b, False) >= cos_t
        if not accept:
            continue
        # ---- merge: the smaller region (loser) joins the larger (winner) ----
        # ca, cb are A's and B's cone axes in A's frame; B's frame is A's
        # times sb, and so is A's in B's (the relation is symmetric).
        if size[ra] >= size[rb]:
            w, l = ra, rb
            for j in range(3):
                cw[j] = ca[j]
                cl[j] = cb[j]
        else:
            w, l = rb, ra
            for j in range(3):
                cw[j] = axis[rb, j]
                cl[j] = sb * axis[ra, j]
        parent[l] = w
        parity[l] = flip_b
        size[w] += size[l]
        nxt[tail[w]] = l
        tail[w] = tail[l]
        # Merged cone, in the winner's frame.
        gap = _angle(cw, cl)
        r1 = rad[w]
        r2 = rad[l]
        if gap + r2 <= r1:
            rad[w] = r1
        elif gap + r1 <= r2:
            for j in range(3):
                axis[w, j] = cl[j]
            rad[w] = r2
        else:
            r = 0.5 * (gap + r1 + r2)
            t = r - r1  # rotate cw towards cl by t along their great circle
            s_g = math.sin(gap)
            wa = math.sin(gap - t) / s_g
            wb = math.sin(t) / s_g
            nrm = 0.0
            for j in range(3):
                axis[w, j] = wa * cw[j] + wb * cl[j]
                nrm += axis[w, j] * axis[w, j]
            nrm = math.sqrt(nrm)
            for j in range(3):
                axis[w, j] /= nrm
            rad[w] = r + 1e-12
        if not use_hull:
            continue
        nw = hlen[w]
        nl = hlen[l]
        n = nw + nl
        if n > buf.shape[0]:
            buf = np.empty((2 * n, 3))
            hbuf = np.empty((2 * n, 3))
            sx = np.empty(2 * n)
            sy = np.empty(2 * n)
            so = np.empty(2 * n, dtype=np.int64)
            sh = np.empty(4 * n + 1, dtype=np.int64)
        s0 = hstart[w]
        for i in range(nw):
            for j in range(3):
                buf[i, j] = pool[s0 + i, j]
        s1 = hstart[l]
        for i in range(nl):
            for j in range(3):
                buf[nw + i, j] = sb * pool[s1 + i, j]
        # Project at a member's normal: every member is within tri_angle of it.
        k = _hull_into(buf, n, buf[0], hbuf, 1e-12, sx, sy, so, sh)
        if k > hcap[w]:
            if top + 2 * k > pool.shape[0]:
                # Compact the live hulls; grow the pool if still short.
                live = 0
                for r in range(m):
                    if parent[r] == r and r != w:
                        live += hcap[r]
                newcap = pool.shape[0]
                while live + 2 * k > newcap // 2:
                    newcap *= 2
                newpool = np.empty((newcap, 3))
                t2 = 0
                for r in range(m):
                    if parent[r] == r and r != w:
                        for i in range(hlen[r]):
                            for j in range(3):
                                newpool[t2 + i, j] = pool[hstart[r] + i, j]
                        hstart[r] = t2
                        t2 += hcap[r]
                pool = newpool
                top = t2
            hstart[w] = top
            hcap[w] = 2 * k
            top += 2 * k
        s0 = hstart[w]
        for i in range(k):
            for j in range(3):
                pool[s0 + i, j] = hbuf[i, j]
        hlen[w] = k
        # Tighten the cone around the hull: centre at the mean of the hull
        # vertices, radius the largest angle to them (the cap then contains
        # the hull, hence every member).
        c0 = 0.0
        c1 = 0.0
        c2 = 0.0
        for i in range(k):
            c0 += hbuf[i, 0]
            c1 += hbuf[i, 1]
            c2 += hbuf[i, 2]
        nrm = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        cw[0] = c0 / nrm
        cw[1] = c1 / nrm
        cw[2] = c2 / nrm
        rmax = 0.0
        for i in range(k):
            ang = _angle(cw, hbuf[i])
            if ang > rmax:
                rmax = ang
        if rmax + 1e-12 < rad[w]:
            for j in range(3):
                axis[w, j] = cw[j]
            rad[w] = rmax + 1e-12
    roots = np.empty(m, dtype=np.int64)
    flip = np.zeros(m, dtype=np.bool_)
    for f in range(m):
        r, p = _find(parent, parity, f)
        roots[f] = r
        flip[f] = p == 1
    return roots, flip
