"""Stage 1 with the local shape constraint (paper Eq. 1): the exact, fast merge.

`meshseg.triangle_merging` visits the candidate pairs in angle order; with
LSC on, `_lsc_merge` merges two regions only when every triangle of one is
within ``tri_angle`` of every triangle of the other.

The LSC check is exact (the same partition as the max over all triangle
pairs) and fast. Each region keeps

* a bounding cone of its normals (axis, half-angle): when the two cones
  together span at most ``tri_angle`` the merge is accepted outright, and
  triangles whose cone distance to the other region is small are skipped;
* its member list;
* once needed, its **spherical convex hull**, the planar hull of the
  normals' gnomonic projection onto the tangent plane at the root's normal:
  for a query normal and a set inside a cap narrower than 90 degrees, the
  set lies within the query's cap of radius ``tri_angle`` exactly when all
  hull vertices do, because such caps are convex.

Hulls are lazy. When the cones cannot decide, each side offers its hull
vertices, or its members when it has at most `MEMBERS_MAX` triangles, or
else a hull built now from its members; from then on the region keeps its
hull up to date (merged with the other side's hull or members), together
with the tight cone around it (centre the mean of the hull vertices,
radius the largest angle to them). A region without a hull grows its cone
as the smallest cone holding both merged cones. Any superset of the hull
vertices drawn from the region gives the same largest angle, so the
choice changes no decision.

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

A rejection is remembered: regions only grow and a root keeps its id, so
once the regions rooted at ``a`` and ``b`` fail the constraint, any later
regions rooted at ``a`` and ``b`` fail it too (each holds the earlier one).
Each record keeps the last three roots it was rejected with (with the
relative orientation the pair forced, for `unoriented`), and a pair
between such roots is rejected without looking at hulls; on noisy planes
this answers about half of the rejections.

The merge loop is bound by memory latency, not arithmetic: pairs come in
angle order, i.e. from all over the mesh. So parent and parity share one
word (``link = 2 * parent + parity``), a region's cone, size, hull slot and
member-list tail share one 64-byte record, and the loop prefetches, in
four stages `PREFETCH` pairs apart, the links, the roots' records and the
member-list tails of the pairs ahead.
No array is reallocated inside the loop and the helpers it calls on every
step take scalars where they call into libm: numba's reference counting of
an array (an atomic increment and decrement) is otherwise paid per step,
which cost a fifth of the loop.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from ._prefetch import prefetch as _prefetch
from .stable_sort import stable_argsort

__all__ = []

# Regions of up to this many triangles are checked member by member; a
# larger one gets a hull the first time a cone test cannot decide.
MEMBERS_MAX = 8
# The spacing, in pairs, of the merge loop's four prefetch stages (the
# first looks 4 * PREFETCH pairs ahead).
PREFETCH = 8
# Initial hull pool rows: at least this many, and `POOL_PER_FACE` a face
# (it grows when full).
POOL_MIN = 1024
POOL_PER_FACE = 0.5
# Initial scratch room, in points (it grows when short).
SCRATCH_MIN = 64
# Remember each region's last rejections (see the module docstring).
REMEMBER_REJECTIONS = True


@njit(cache=True, helper=True)
def _dot(a0, a1, a2, b0, b1, b2):
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True, helper=True)
def _angle(a0, a1, a2, b0, b1, b2):
    """Accurate angle between unit vectors a and b (atan2 of |a x b|, a.b)."""
    cx = a1 * b2 - a2 * b1
    cy = a2 * b0 - a0 * b2
    cz = a0 * b1 - a1 * b0
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), a0 * b0 + a1 * b1 + a2 * b2)


@njit(cache=True, helper=True)
def _root(link, x):
    """Root of x and x's parity to it; ``link[x] = 2 * parent + parity``.

    Parent and parity share one word, so a step of the walk is one memory
    access. Path compression on the way back.
    """
    r = x
    p = 0
    v = link[r]
    while (v >> 1) != r:
        p ^= v & 1
        r = v >> 1
        v = link[r]
    y = x
    py = p
    v = link[y]
    while (v >> 1) != r:
        nx = v >> 1
        pn = py ^ (v & 1)
        link[y] = (r << 1) | py
        y = nx
        py = pn
        v = link[y]
    return r, p


@njit(cache=True, helper=True)
def _brute_min_dot(normals, link, nxt, head_a, head_b, flip_b, absolute):
    """Smallest dot over all member pairs of two regions.

    Oriented by the regions' frames (B's reversed when `flip_b`), or the
    smallest ``|dot|`` when `absolute`.
    """
    best = 2.0
    fa = head_a
    while fa >= 0:
        _, pa = _root(link, fa)
        sa = -1.0 if pa else 1.0
        fb = head_b
        while fb >= 0:
            _, pb = _root(link, fb)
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


@njit(cache=True, helper=True)
def _members(normals, link, nxt, r, sign, unoriented, out, n0):
    """Write the unit normals of region r's members, in r's frame times
    `sign`, to ``out[n0:]``; returns the new count."""
    n = n0
    f = r
    while f >= 0:
        s = sign
        if unoriented:
            _, pf = _root(link, f)
            if pf:
                s = -s
        out[n, 0] = s * normals[f, 0]
        out[n, 1] = s * normals[f, 1]
        out[n, 2] = s * normals[f, 2]
        n += 1
        f = nxt[f]
    return n


@njit(cache=True, helper=True)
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


@njit(cache=True, helper=True)
def _basis(c0, c1, c2):
    """An orthonormal basis (u, w) of the plane orthogonal to unit vector c."""
    if abs(c0) < 0.6:
        t0, t1, t2 = 1.0, 0.0, 0.0
    else:
        t0, t1, t2 = 0.0, 1.0, 0.0
    d = t0 * c0 + t1 * c1 + t2 * c2
    u0, u1, u2 = t0 - d * c0, t1 - d * c1, t2 - d * c2
    nu = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    u0, u1, u2 = u0 / nu, u1 / nu, u2 / nu
    w0 = c1 * u2 - c2 * u1
    w1 = c2 * u0 - c0 * u2
    w2 = c0 * u1 - c1 * u0
    return u0, u1, u2, w0, w1, w2


# Point sets longer than this are sorted by `stable_argsort`, shorter ones by
# insertion. The two sorts and the chain are separate kernels so that the
# common case never passes an array to a function that calls into a library:
# numba cannot prune the reference counting of array arguments around such
# a call, and an atomic increment and decrement per argument per call cost
# more than sorting a few dozen points.
SORT_SMALL = 24


@njit(cache=True, helper=True)
def _sort_long(xs, ys, n, order):
    """``order[:n]``: the points sorted by (x, y) (mergesort, then ties in x by y)."""
    stable_argsort(xs, n, order)
    for i in range(1, n):  # ties in x by y (rare)
        j = i
        oi = order[i]
        while j > 0 and xs[order[j - 1]] == xs[oi] and ys[order[j - 1]] > ys[oi]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = oi


@njit(cache=True, helper=True)
def _sort_short(xs, ys, n, order):
    """``order[:n]``: the points sorted by (x, y) (insertion sort)."""
    for i in range(n):
        j = i
        while j > 0 and (
            xs[order[j - 1]] > xs[i] or (xs[order[j - 1]] == xs[i] and ys[order[j - 1]] > ys[i])
        ):
            order[j] = order[j - 1]
            j -= 1
        order[j] = i


@njit(cache=True, helper=True)
def _monotone_chain(xs, ys, n, order, hull):
    """Andrew's monotone chain on points (xs, ys)[:n], sorted by (x, y) in
    ``order[:n]``; hull indices -> `hull`.

    Returns the number of hull vertices (counter-clockwise); see `_pops` for
    which points are dropped. `hull` (2n + 1) is scratch space.
    """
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


@njit(cache=True, helper=True)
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


@njit(cache=True, helper=True)
def _project(buf, sx, sy, n0, n1, bas):
    """Gnomonic projection of ``buf[n0:n1]`` at ``bas[0:3]`` onto the basis
    ``bas[3:6]``, ``bas[6:9]`` of its tangent plane."""
    for i in range(n0, n1):
        q0 = buf[i, 0]
        q1 = buf[i, 1]
        q2 = buf[i, 2]
        h = q0 * bas[0] + q1 * bas[1] + q2 * bas[2]
        sx[i] = (q0 * bas[3] + q1 * bas[4] + q2 * bas[5]) / h
        sy[i] = (q0 * bas[6] + q1 * bas[7] + q2 * bas[8]) / h


@njit(cache=True, helper=True)
def _set_basis(normals, r, bas):
    bas[0] = normals[r, 0]
    bas[1] = normals[r, 1]
    bas[2] = normals[r, 2]
    u0, u1, u2, w0, w1, w2 = _basis(normals[r, 0], normals[r, 1], normals[r, 2])
    bas[3] = u0
    bas[4] = u1
    bas[5] = u2
    bas[6] = w0
    bas[7] = w1
    bas[8] = w2


@njit(cache=True, helper=True)
def _grown_pool(pool, link, ri, need):
    """The live hulls compacted into a new pool with at least `need` free
    rows at its top (its size doubled until they are at most half of it);
    returns the pool and its top."""
    m = link.shape[0]
    live = 0
    for x in range(m):
        if (link[x] >> 1) == x and ri[x, 2] > 0:
            live += ri[x, 3]
    newcap = pool.shape[0]
    while live + need > newcap // 2:
        newcap *= 2
    npool = np.empty((newcap, 5))
    t2 = 0
    for x in range(m):
        if (link[x] >> 1) == x and ri[x, 2] > 0:
            s = ri[x, 1]
            for i in range(ri[x, 2]):
                for j in range(5):
                    npool[t2 + i, j] = pool[s + i, j]
            ri[x, 1] = t2
            t2 += ri[x, 3]
    return npool, t2


@njit(cache=True, helper=True)
def _store_hull(pool, top, ri, rf, r, buf, sx, sy, sh, k):
    """Make ``buf[sh[:k]]`` region r's hull, and its cone's axis the mean of
    the hull vertices.

    The pool must have room (r's slot holds k rows, or ``2 * k`` rows are
    free at `top`). Returns the new top and the largest squared chord from
    the axis to a hull vertex; the caller sets the cone's radius from it
    (``asin`` is a library call, and numba cannot prune the reference
    counting of array arguments around one).
    """
    if k > ri[r, 3]:
        ri[r, 1] = top
        ri[r, 3] = 2 * k
        top += 2 * k
    s0 = ri[r, 1]
    # The tight cone: centre at the mean of the hull vertices, radius the
    # largest angle to them (the cap then holds the hull, hence every member).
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
    ri[r, 2] = k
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
    rf[r, 0] = m0
    rf[r, 1] = m1
    rf[r, 2] = m2
    return top, chord


@njit(cache=True, helper=True)
def _chord_radius(chord):
    """The cone radius of `_store_hull`'s largest squared chord (with slack)."""
    return 2.0 * math.asin(min(1.0, 0.5 * math.sqrt(chord))) + 1e-12


@njit(cache=True, helper=True)
def _merged_cone(cw0, cw1, cw2, r1, c0, c1, c2, r2, gap):
    """The smallest cone covering the cones (cw, r1) and (c, r2): its axis
    and radius. `gap` is the angle between the axes, or negative when not
    yet computed."""
    if gap < 0.0:
        gap = _angle(cw0, cw1, cw2, c0, c1, c2)
    if gap + r2 <= r1:
        return cw0, cw1, cw2, r1
    if gap + r1 <= r2:
        return c0, c1, c2, r2
    r = 0.5 * (gap + r1 + r2)
    s_g = math.sin(gap)
    if r >= math.pi or s_g <= 1e-12:
        # (Nearly) opposite axes, or a cap past the whole sphere: the great
        # circle is undefined. A cone of radius pi covers everything (and
        # never decides a merge on its own).
        return cw0, cw1, cw2, math.pi
    t = r - r1  # rotate cw towards c by t along their great circle
    wa = math.sin(gap - t) / s_g
    wb = math.sin(t) / s_g
    n0 = wa * cw0 + wb * c0
    n1 = wa * cw1 + wb * c1
    n2 = wa * cw2 + wb * c2
    nrm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    return n0 / nrm, n1 / nrm, n2 / nrm, r + 1e-12


@njit(cache=True, helper=True)
def _n_points(ri, r):
    """How many points region r offers a hull: its hull's vertices, or its members."""
    return ri[r, 2] if ri[r, 2] > 0 else ri[r, 0]


@njit(cache=True, helper=True)
def _remembers(ri, r, key):
    """Whether region r's record holds the rejection `key` (2 * root + flip)."""
    return ri[r, 5] == key or ri[r, 6] == key or ri[r, 7] == key


@njit(cache=True, helper=True)
def _remember(ri, r, key):
    """Push the rejection `key` onto region r's record, dropping the oldest of three."""
    ri[r, 7] = ri[r, 6]
    ri[r, 6] = ri[r, 5]
    ri[r, 5] = key


def _lsc_merge(normals, pairs, cos_t, theta, unoriented, use_hull, members_max=None, prefetch=None):
    """Allocate the per-region state (numpy, so that large arrays get huge
    pages where the OS offers them) and run `_lsc_kernel`."""
    if members_max is None:
        members_max = MEMBERS_MAX
    if prefetch is None:
        prefetch = PREFETCH
    m = normals.shape[0]
    # int32 links (2 * parent + parity < 2**31 since m <= MAX_FACES < 2**30):
    # half the cache footprint of the array every step of the loop walks.
    link = np.empty(m, dtype=np.int32)
    nxt = np.empty(m, dtype=np.int32)
    # One 64-byte record per region, aligned to a cache line: cone axis and
    # radius (float64), then size, hull start, hull length (0: no hull),
    # hull capacity, member-list tail and three remembered rejections
    # (``2 * root + relative flip``, -1: none) (int32).
    raw = np.empty(8 * m + 8)
    off = (-raw.ctypes.data % 64) // 8
    rec = raw[off : off + 8 * m].reshape(m, 8)
    rf = rec[:, :4]
    ri = rec.view(np.int32)[:, 8:16]
    _init_records(normals, link, nxt, rf, ri)
    memo = REMEMBER_REJECTIONS and m < 2**30  # 2 * root + flip must fit an int32
    pool = np.empty((max(POOL_MIN, int(POOL_PER_FACE * m)) if use_hull else 1, 5))
    roots, flip = _lsc_kernel(
        normals, pairs, cos_t, theta, unoriented, use_hull, members_max, prefetch, memo, link, nxt, rf,
        ri, pool, SCRATCH_MIN
    )
    return roots, flip


@njit(cache=True)
def _init_records(normals, link, nxt, rf, ri):
    """Every face its own region: links, member lists and records (one pass)."""
    for f in range(normals.shape[0]):
        link[f] = 2 * f
        nxt[f] = -1
        rf[f, 0] = normals[f, 0]
        rf[f, 1] = normals[f, 1]
        rf[f, 2] = normals[f, 2]
        rf[f, 3] = 0.0
        ri[f, 0] = 1
        ri[f, 1] = 0
        ri[f, 2] = 0
        ri[f, 3] = 0
        ri[f, 4] = f
        ri[f, 5] = -1
        ri[f, 6] = -1
        ri[f, 7] = -1


@njit(cache=True)
def _lsc_kernel(
    normals, pairs, cos_t, theta, unoriented, use_hull, members_max, prefetch, memo, link, nxt, rf, ri,
    pool, scratch
):
    m = normals.shape[0]
    top = 0
    cap = max(scratch, 1)
    buf = np.empty((cap, 3))
    sx = np.empty(cap)
    sy = np.empty(cap)
    so = np.empty(cap, dtype=np.int64)
    sh = np.empty(2 * cap + 1, dtype=np.int64)
    pab = np.empty((2 * cap, 3))  # each side's candidate points: A's from 0, B's from cap
    bas = np.empty(9)
    near = 1e-9  # decisions this close to cos_t are re-checked pair by pair
    margin = 1e-9  # radians of slack on cone bounds
    npairs = pairs.shape[0]
    p0 = 0
    while p0 < npairs:
        # The scratch arrays and the hull pool are only reallocated here,
        # between passes of the loop over pairs: an array variable rebound
        # inside that loop costs numba's reference counting (two atomic
        # operations) on every step. A step that needs more room ends the
        # pass before it changes anything but hulls (which only ever refine
        # a region's description), and the next pass starts again at it.
        stop = npairs
        want_cap = 0
        want_rows = 0
        for p in range(p0, npairs):
            # Pairs come in angle order, i.e. from all over the mesh: start
            # the memory loads of later pairs now, one step of the chain a
            # stage, so that each stage reads only what the stage before
            # fetched: the faces' links, their parents' links, the records
            # of their grandparents (the roots, for 97% of the faces a pair
            # brings on the noisy benchmark spheres: path compression keeps
            # the trees flat), then the roots' member-list tails, normals
            # and hulls. The loads of many pairs then overlap.
            q = p + 4 * prefetch
            if q < npairs:
                _prefetch(link, pairs[q, 0])
                _prefetch(link, pairs[q, 1])
            q = p + 3 * prefetch
            if q < npairs:
                for e in range(2):
                    _prefetch(link, link[pairs[q, e]] >> 1)
            q = p + 2 * prefetch
            if q < npairs:
                for e in range(2):
                    x = link[link[pairs[q, e]] >> 1] >> 1
                    _prefetch(link, x)
                    _prefetch(rf, x)
            q = p + prefetch
            if q < npairs:
                for e in range(2):
                    x = link[link[pairs[q, e]] >> 1] >> 1
                    _prefetch(nxt, ri[x, 4])
                    if use_hull:
                        _prefetch(normals, x)
                        if ri[x, 2] > 0 and ri[x, 1] < pool.shape[0]:
                            _prefetch(pool, ri[x, 1])
            f = pairs[p, 0]
            g = pairs[p, 1]
            ra, pa = _root(link, f)
            rb, pb = _root(link, g)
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
            na = ri[ra, 0]
            nb = ri[rb, 0]
            # The angle between the two cone axes, once the cone test
            # computed it (the merge reuses it; -1: not computed).
            gap = -1.0
            if na == 1 and nb == 1:
                accept = True  # the pair itself is within tri_angle
            else:
                if memo and (_remembers(ri, ra, (rb << 1) | flip_b)
                             or _remembers(ri, rb, (ra << 1) | flip_b)):
                    continue
                gap = _angle(rf[ra, 0], rf[ra, 1], rf[ra, 2], sb * rf[rb, 0], sb * rf[rb, 1], sb * rf[rb, 2])
                if gap + rf[ra, 3] + rf[rb, 3] <= theta - margin:
                    accept = True
                elif not use_hull:
                    accept = _brute_min_dot(normals, link, nxt, ra, rb, flip_b, unoriented) >= cos_t
                else:
                    # Room for each side's candidate points: its hull when it
                    # has one, its members when it is small, else a hull
                    # built now (and kept) from its members.
                    need = 0
                    rows = 0
                    for side in range(2):
                        r = ra if side == 0 else rb
                        if ri[r, 2] == 0 and ri[r, 0] > members_max:
                            rows += 2 * ri[r, 0]
                        need = max(need, ri[r, 0] if ri[r, 2] == 0 else ri[r, 2])
                    if need > cap or top + rows > pool.shape[0]:
                        stop = p
                        want_cap = need
                        want_rows = rows
                        break
                    kab = 0
                    for side in range(2):
                        r = ra if side == 0 else rb
                        s = 1.0 if side == 0 else sb
                        if ri[r, 2] == 0 and ri[r, 0] > members_max:
                            n = _members(normals, link, nxt, r, 1.0, unoriented, buf, 0)
                            _set_basis(normals, r, bas)
                            _project(buf, sx, sy, 0, n, bas)
                            if n > SORT_SMALL:
                                _sort_long(sx, sy, n, so)
                            else:
                                _sort_short(sx, sy, n, so)
                            k = _monotone_chain(sx, sy, n, so, sh)
                            top, chord = _store_hull(pool, top, ri, rf, r, buf, sx, sy, sh, k)
                            rf[r, 3] = _chord_radius(chord)
                        o = side * cap
                        if ri[r, 2] > 0:
                            s0 = ri[r, 1]
                            k = ri[r, 2]
                            for i in range(k):
                                pab[o + i, 0] = s * pool[s0 + i, 0]
                                pab[o + i, 1] = s * pool[s0 + i, 1]
                                pab[o + i, 2] = s * pool[s0 + i, 2]
                        else:
                            k = _members(normals, link, nxt, r, s, unoriented, pab, o) - o
                        if side == 0:
                            kab = k
                    ka = kab
                    kb = k
                    # Hull against hull, skipping points the other cone clears
                    # (the cones may have just been tightened).
                    ca0 = rf[ra, 0]
                    ca1 = rf[ra, 1]
                    ca2 = rf[ra, 2]
                    cb0 = sb * rf[rb, 0]
                    cb1 = sb * rf[rb, 1]
                    cb2 = sb * rf[rb, 2]
                    lim_a = theta - rf[rb, 3] - margin  # x passes if angle(x, cb) <= lim_a
                    lim_b = theta - rf[ra, 3] - margin
                    ca_lim = math.cos(lim_a) if lim_a > 0 else 2.0
                    cb_lim = math.cos(lim_b) if lim_b > 0 else 2.0
                    kk = 0
                    for j in range(kb):
                        jb = cap + j
                        if _dot(pab[jb, 0], pab[jb, 1], pab[jb, 2], ca0, ca1, ca2) < cb_lim:
                            pab[cap + kk, 0] = pab[jb, 0]
                            pab[cap + kk, 1] = pab[jb, 1]
                            pab[cap + kk, 2] = pab[jb, 2]
                            kk += 1
                    best = 2.0
                    for i in range(ka):
                        x0 = pab[i, 0]
                        x1 = pab[i, 1]
                        x2 = pab[i, 2]
                        if _dot(x0, x1, x2, cb0, cb1, cb2) >= ca_lim:
                            continue
                        for j in range(kk):
                            d = _dot(x0, x1, x2, pab[cap + j, 0], pab[cap + j, 1], pab[cap + j, 2])
                            if d < best:
                                best = d
                        if best < cos_t - near:
                            break
                    if best < cos_t - near:
                        accept = False
                    elif best >= cos_t + near:
                        accept = True
                    else:
                        accept = _brute_min_dot(normals, link, nxt, ra, rb, flip_b, False) >= cos_t
            if not accept:
                if memo:
                    _remember(ri, ra, (rb << 1) | flip_b)
                    _remember(ri, rb, (ra << 1) | flip_b)
                continue
            # ---- merge: the smaller region (l) joins the larger (w) ----
            # B's frame is A's times sb, and so is A's in B's.
            if na >= nb:
                w, l = ra, rb
            else:
                w, l = rb, ra
            nw = ri[w, 2]
            nl = ri[l, 2]
            k = -1  # the merged hull's size; -1: no hull, or w's unchanged
            hull_path = use_hull and (nw > 0 or nl > 0)
            if hull_path:
                # Room for both sides' points and for the merged hull.
                n = _n_points(ri, w) + _n_points(ri, l)
                if n > cap or top + 2 * n > pool.shape[0]:
                    stop = p
                    want_cap = n
                    want_rows = 2 * n
                    break
                # The merged hull, projected at w's root normal. A region
                # without a hull contributes its members (before l is linked
                # to w, so that member parities are still relative to their
                # own roots).
                _set_basis(normals, w, bas)
                inside = False
                if nw >= 3 and ri[l, 0] == 1:
                    # A single triangle joining: usually inside the hull already.
                    q0 = sb * normals[l, 0]
                    q1 = sb * normals[l, 1]
                    q2 = sb * normals[l, 2]
                    h = q0 * bas[0] + q1 * bas[1] + q2 * bas[2]
                    qx = (q0 * bas[3] + q1 * bas[4] + q2 * bas[5]) / h
                    qy = (q0 * bas[6] + q1 * bas[7] + q2 * bas[8]) / h
                    inside = _inside(pool, ri[w, 1], nw, qx, qy)
                if not inside:
                    if nw > 0:
                        s0 = ri[w, 1]
                        for i in range(nw):
                            for j in range(3):
                                buf[i, j] = pool[s0 + i, j]
                            sx[i] = pool[s0 + i, 3]
                            sy[i] = pool[s0 + i, 4]
                        n = nw
                    else:
                        n = _members(normals, link, nxt, w, 1.0, unoriented, buf, 0)
                        _project(buf, sx, sy, 0, n, bas)
                    n0 = n
                    if nl > 0:
                        s1 = ri[l, 1]
                        for i in range(nl):
                            buf[n + i, 0] = sb * pool[s1 + i, 0]
                            buf[n + i, 1] = sb * pool[s1 + i, 1]
                            buf[n + i, 2] = sb * pool[s1 + i, 2]
                        n += nl
                    else:
                        n = _members(normals, link, nxt, l, sb, unoriented, buf, n)
                    _project(buf, sx, sy, n0, n, bas)
                    if n > SORT_SMALL:
                        _sort_long(sx, sy, n, so)
                    else:
                        _sort_short(sx, sy, n, so)
                    k = _monotone_chain(sx, sy, n, so, sh)
            link[l] = (w << 1) | flip_b
            ri[w, 0] += ri[l, 0]
            nxt[ri[w, 4]] = l
            ri[w, 4] = ri[l, 4]
            if hull_path:
                if k >= 0:
                    top, chord = _store_hull(pool, top, ri, rf, w, buf, sx, sy, sh, k)
                    rf[w, 3] = _chord_radius(chord)
            else:
                # Grow the cone to cover both (a hull tightens it instead).
                # The cones are those of the test (no hull tightened them),
                # and the angle between (w, l) is that between (ra, rb) bit
                # for bit: the cross product only changes sign.
                c0, c1, c2, cr = _merged_cone(
                    rf[w, 0], rf[w, 1], rf[w, 2], rf[w, 3],
                    sb * rf[l, 0], sb * rf[l, 1], sb * rf[l, 2], rf[l, 3], gap,
                )
                rf[w, 0] = c0
                rf[w, 1] = c1
                rf[w, 2] = c2
                rf[w, 3] = cr
        if stop == npairs:
            break
        if want_cap > cap:
            cap = 2 * want_cap
            buf = np.empty((cap, 3))
            sx = np.empty(cap)
            sy = np.empty(cap)
            so = np.empty(cap, dtype=np.int64)
            sh = np.empty(2 * cap + 1, dtype=np.int64)
            pab = np.empty((2 * cap, 3))
        if top + want_rows > pool.shape[0]:
            pool, top = _grown_pool(pool, link, ri, want_rows)
        p0 = stop
    roots = np.empty(m, dtype=np.int64)
    flip = np.zeros(m, dtype=np.bool_)
    for f in range(m):
        r, p = _root(link, f)
        roots[f] = r
        flip[f] = p == 1
    return roots, flip
