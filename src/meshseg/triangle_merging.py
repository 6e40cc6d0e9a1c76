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

A hull point is dropped only when the floating-point orientation test puts
it on or to the right of its neighbours' chord, so rounding can move the
largest angle by no more than about 1e-15; a decision whose smallest cosine
lies within ``1e-9`` of ``cos(tri_angle)`` is nevertheless re-checked over
every triangle pair of the two regions, so the result is the brute-force
one.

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
def _scan_min_dot(normals, parent, parity, ra, rb, flip_b):
    """`_brute_min_dot` without member lists: finds the members by a full scan.

    Used only for near-ties, whose probability is of the order of 1e-9 per
    check, so the O(m) scan costs nothing on average.
    """
    m = normals.shape[0]
    na = 0
    nb = 0
    ia = np.empty(m, dtype=np.int64)
    ib = np.empty(m, dtype=np.int64)
    for f in range(m):
        r, _ = _find(parent, parity, f)
        if r == ra:
            ia[na] = f
            na += 1
        elif r == rb:
            ib[nb] = f
            nb += 1
    best = 2.0
    for i in range(na):
        fa = ia[i]
        _, pa = _find(parent, parity, fa)
        sa = -1.0 if pa else 1.0
        for j in range(nb):
            fb = ib[j]
            _, pb = _find(parent, parity, fb)
            sb = -1.0 if (pb ^ flip_b) else 1.0
            d = _dot(
                normals[fa, 0], normals[fa, 1], normals[fa, 2],
                normals[fb, 0], normals[fb, 1], normals[fb, 2],
            ) * (sa * sb)
            if d < best:
                best = d
    return best


@njit(cache=True)
def _pops(xs, ys, o, a, b):
    """Whether the chain o -> a -> b drops a: a right turn, or a on the way.

    Exact sign of the floating-point cross product: a point is dropped only
    when it is not to the left of o -> b, so a hull may keep a point that is
    barely extreme (harmless: any superset of the hull vertices drawn from
    the region gives the same largest angle) but never loses one by more
    than rounding. A collinear reversal (a and b on opposite sides of o,
    which near-equal x coordinates can produce) keeps a.
    """
    ax = xs[a] - xs[o]
    ay = ys[a] - ys[o]
    bx = xs[b] - xs[o]
    by = ys[b] - ys[o]
    cr = ax * by - ay * bx
    if cr < 0.0:
        return True
    if cr > 0.0:
        return False
    return ax * bx + ay * by >= 0.0


@njit(cache=True)
def _basis(c):
    """An orthonormal basis (u, w) of the plane orthogonal to unit vector c."""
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
    return u0, u1, u2, w0, w1, w2


@njit(cache=True)
def _chain(xs, ys, n, order, hull):
    """Andrew's monotone chain on points (xs, ys)[:n]; hull indices -> `hull`.

    Returns the number of hull vertices (counter-clockwise); see `_pops` for
    which points are dropped. `order` (n) and `hull` (2n + 1) are scratch
    space.
    """
    if n > 24:
        order[:n] = np.argsort(xs[:n], kind="mergesort")
        for i in range(1, n):  # ties in x by y (rare)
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
    k = 0
    for ii in range(n):
        i = order[ii]
        while k >= 2 and _pops(xs, ys, hull[k - 2], hull[k - 1], i):
            k -= 1
        hull[k] = i
        k += 1
    lower = k + 1
    for ii in range(n - 2, -1, -1):
        i = order[ii]
        while k >= lower and _pops(xs, ys, hull[k - 2], hull[k - 1], i):
            k -= 1
        hull[k] = i
        k += 1
    if k > 1:
        k -= 1  # the chain ends on its first point
    return k


@njit(cache=True)
def _inside(pool, s, k, x, y):
    """Whether (x, y) is inside or on the convex CCW polygon pool[s:s+k, 3:5] (k >= 3)."""
    for i in range(k):
        j = i + 1 if i + 1 < k else 0
        ax = pool[s + j, 3] - pool[s + i, 3]
        ay = pool[s + j, 4] - pool[s + i, 4]
        bx = x - pool[s + i, 3]
        by = y - pool[s + i, 4]
        if ax * by - ay * bx < 0.0:
            return False
    return True


@njit(cache=True)
def _lsc_merge(normals, pairs, cos_t, theta, unoriented, use_hull):
    m = normals.shape[0]
    parent = np.arange(m)
    parity = np.zeros(m, dtype=np.int64)
    # Per-region records, one cache line each, since regions are visited in
    # angle order, i.e. all over the mesh: cone axis (in the frame of the
    # region root) and radius; size, hull start, hull length, hull capacity.
    rf = np.empty((m, 4))
    rf[:, :3] = normals
    rf[:, 3] = 0.0
    ri = np.empty((m, 4), dtype=np.int64)
    ri[:, 0] = 1
    ri[:, 1] = np.arange(m)
    ri[:, 2] = 1
    ri[:, 3] = 1
    # Member lists, for the all-pairs check (without hulls); roots head them.
    nl_ = m if not use_hull else 1
    nxt = -np.ones(nl_, dtype=np.int64)
    tail = np.arange(nl_)
    # Hulls: region r's hull vertices are pool[s: s + len] with columns 0-2
    # the unit vectors in r's frame and 3-4 their gnomonic projection at the
    # root's own normal (a member, so every member is within tri_angle of it).
    cap = max(1024, m + m // 2) if use_hull else 1
    pool = np.empty((cap, 5))
    if use_hull:
        pool[:m, :3] = normals
        pool[:m, 3:] = 0.0
    top = m
    buf = np.empty((64, 3))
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
        # Orientation of B's frame relative to A's: forced by the visited pair.
        flip_b = 0
        if unoriented:
            d = _dot(
                normals[f, 0], normals[f, 1], normals[f, 2],
                normals[g, 0], normals[g, 1], normals[g, 2],
            )
            flip_b = pa ^ pb ^ (1 if d < 0 else 0)
        sb = -1.0 if flip_b else 1.0
        single = ri[ra, 0] == 1 and ri[rb, 0] == 1
        if single:
            accept = True  # the pair itself is within tri_angle
        else:
            for j in range(3):
                ca[j] = rf[ra, j]
                cb[j] = sb * rf[rb, j]
            if _angle(ca, cb) + rf[ra, 3] + rf[rb, 3] <= theta - margin:
                accept = True
            elif not use_hull:
                accept = (
                    _brute_min_dot(normals, parent, parity, nxt, ra, rb, flip_b, unoriented) >= cos_t
                )
            else:
                # Hull against hull, skipping points the other cone clears.
                lim_a = theta - rf[rb, 3] - margin  # x passes if angle(x, cb) <= lim_a
                lim_b = theta - rf[ra, 3] - margin
                ca_lim = math.cos(lim_a) if lim_a > 0 else 2.0
                cb_lim = math.cos(lim_b) if lim_b > 0 else 2.0
                best = 2.0
                sa0 = ri[ra, 1]
                sb0 = ri[rb, 1]
                for i in range(ri[ra, 2]):
                    x0 = pool[sa0 + i, 0]
                    x1 = pool[sa0 + i, 1]
                    x2 = pool[sa0 + i, 2]
                    if _dot(x0, x1, x2, cb[0], cb[1], cb[2]) >= ca_lim:
                        continue
                    for j in range(ri[rb, 2]):
                        y0 = sb * pool[sb0 + j, 0]
                        y1 = sb * pool[sb0 + j, 1]
                        y2 = sb * pool[sb0 + j, 2]
                        if _dot(y0, y1, y2, ca[0], ca[1], ca[2]) >= cb_lim:
                            continue
                        d = _dot(x0, x1, x2, y0, y1, y2)
                        if d < best:
                            best = d
                    if best < cos_t - near:
                        break
                if best < cos_t - near:
                    accept = False
                elif best >= cos_t + near:
                    accept = True
                else:
                    accept = _scan_min_dot(normals, parent, parity, ra, rb, flip_b) >= cos_t
        if not accept:
            continue
        # ---- merge: the smaller region (l) joins the larger (w) ----
        # B's frame is A's times sb, and so is A's in B's.
        if ri[ra, 0] >= ri[rb, 0]:
            w, l = ra, rb
        else:
            w, l = rb, ra
        l_single = ri[l, 0] == 1
        parent[l] = w
        parity[l] = flip_b
        ri[w, 0] += ri[l, 0]
        if not use_hull:
            nxt[tail[w]] = l
            tail[w] = tail[l]
        if not use_hull:
            # Grow the cone to cover both (the hull path tightens it instead).
            for j in range(3):
                cw[j] = rf[w, j]
                cl[j] = sb * rf[l, j]
            gap = _angle(cw, cl)
            r1 = rf[w, 3]
            r2 = rf[l, 3]
            if gap + r2 <= r1:
                pass
            elif gap + r1 <= r2:
                for j in range(3):
                    rf[w, j] = cl[j]
                rf[w, 3] = r2
            else:
                r = 0.5 * (gap + r1 + r2)
                t = r - r1  # rotate cw towards cl by t along their great circle
                s_g = math.sin(gap)
                wa = math.sin(gap - t) / s_g
                wb = math.sin(t) / s_g
                nrm = 0.0
                for j in range(3):
                    rf[w, j] = wa * cw[j] + wb * cl[j]
                    nrm += rf[w, j] * rf[w, j]
                nrm = math.sqrt(nrm)
                for j in range(3):
                    rf[w, j] /= nrm
                rf[w, 3] = r + 1e-12
            continue
        # Hull of the merged region, projected at w's root normal.
        u0, u1, u2, w0, w1, w2 = _basis(normals[w])
        c0 = normals[w, 0]
        c1 = normals[w, 1]
        c2 = normals[w, 2]
        nw = ri[w, 2]
        s0 = ri[w, 1]
        if l_single and nw >= 3:
            # A single triangle joining: usually inside the hull already.
            q0 = sb * normals[l, 0]
            q1 = sb * normals[l, 1]
            q2 = sb * normals[l, 2]
            h = q0 * c0 + q1 * c1 + q2 * c2
            qx = (q0 * u0 + q1 * u1 + q2 * u2) / h
            qy = (q0 * w0 + q1 * w1 + q2 * w2) / h
            if _inside(pool, s0, nw, qx, qy):
                continue
        nl = ri[l, 2]
        n = nw + nl
        if n > buf.shape[0]:
            buf = np.empty((2 * n, 3))
            sx = np.empty(2 * n)
            sy = np.empty(2 * n)
            so = np.empty(2 * n, dtype=np.int64)
            sh = np.empty(4 * n + 1, dtype=np.int64)
        for i in range(nw):
            for j in range(3):
                buf[i, j] = pool[s0 + i, j]
            sx[i] = pool[s0 + i, 3]
            sy[i] = pool[s0 + i, 4]
        s1 = ri[l, 1]
        for i in range(nl):
            q0 = sb * pool[s1 + i, 0]
            q1 = sb * pool[s1 + i, 1]
            q2 = sb * pool[s1 + i, 2]
            buf[nw + i, 0] = q0
            buf[nw + i, 1] = q1
            buf[nw + i, 2] = q2
            h = q0 * c0 + q1 * c1 + q2 * c2
            sx[nw + i] = (q0 * u0 + q1 * u1 + q2 * u2) / h
            sy[nw + i] = (q0 * w0 + q1 * w1 + q2 * w2) / h
        k = _chain(sx, sy, n, so, sh)
        if k > ri[w, 3]:
            if top + 2 * k > pool.shape[0]:
                # Compact the live hulls; grow the pool if still short.
                live = 0
                for r in range(m):
                    if parent[r] == r and r != w:
                        live += ri[r, 3]
                newcap = pool.shape[0]
                while live + 2 * k > newcap // 2:
                    newcap *= 2
                npool = np.empty((newcap, 5))
                t2 = 0
                for r in range(m):
                    if parent[r] == r and r != w:
                        for i in range(ri[r, 2]):
                            for j in range(5):
                                npool[t2 + i, j] = pool[ri[r, 1] + i, j]
                        ri[r, 1] = t2
                        t2 += ri[r, 3]
                pool = npool
                top = t2
            ri[w, 1] = top
            ri[w, 3] = 2 * k
            top += 2 * k
        s0 = ri[w, 1]
        # Write the hull, and the tight cone around it: centre at the mean of
        # the hull vertices, radius the largest angle to them (the cap then
        # holds the hull, hence every member).
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        for i in range(k):
            src = sh[i]
            pool[s0 + i, 0] = buf[src, 0]
            pool[s0 + i, 1] = buf[src, 1]
            pool[s0 + i, 2] = buf[src, 2]
            pool[s0 + i, 3] = sx[src]
            pool[s0 + i, 4] = sy[src]
            m0 += buf[src, 0]
            m1 += buf[src, 1]
            m2 += buf[src, 2]
        ri[w, 2] = k
        nrm = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        m0 /= nrm
        m1 /= nrm
        m2 /= nrm
        chord = 0.0
        for i in range(k):
            e0 = pool[s0 + i, 0] - m0
            e1 = pool[s0 + i, 1] - m1
            e2 = pool[s0 + i, 2] - m2
            cd = e0 * e0 + e1 * e1 + e2 * e2
            if cd > chord:
                chord = cd
        rf[w, 0] = m0
        rf[w, 1] = m1
        rf[w, 2] = m2
        rf[w, 3] = 2.0 * math.asin(min(1.0, 0.5 * math.sqrt(chord))) + 1e-12
    roots = np.empty(m, dtype=np.int64)
    flip = np.zeros(m, dtype=np.bool_)
    for f in range(m):
        r, p = _find(parent, parity, f)
        roots[f] = r
        flip[f] = p == 1
    return roots, flip
