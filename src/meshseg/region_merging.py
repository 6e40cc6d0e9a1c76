"""Stage 2: iterative region merging (paper section 3.2).

A region's normal is the area-weighted sum of its triangles' unit normals,
normalised (D5). Repeatedly the adjacent pair of regions with the smallest
angle between normals merges (ties: the pair of smaller region ids first,
compared as ``(min id, max id)``), until that angle exceeds `region_angle`.
The order is exactly greedy (D6).

Conventions, so that the result is defined to the last bit:

* the initial sum of region ``r`` adds ``area * normal`` over its faces in
  face order; a merged region keeps the smaller id ``a`` of the two and its
  sum is ``S[a] + s * S[b]``, with ``s = -1`` only when `unoriented` and
  ``S[a] . S[b] < 0`` (the regions are then flipped to agree);
* "smallest angle" is "largest ``dot(N_a, N_b)``" (``|dot|`` when
  unoriented), and the pair merges while ``dot >= cos(region_angle)``;
* a region whose sum has length at most ``cos(30 deg)`` times its area has
  no normal and never merges (docs/ALGORITHM.md D6b). ``|S| / area`` is
  the mean resultant length of the region's normals: 1 for a plane, about
  0.99 for a noisy one, at least ``cos(tri_angle)`` for every stage-1
  region with LSC on, but about 0 for a whole cylinder or a closed surface
  and about 0.7 for a 45-degree conical chamfer ring. The mean normal of
  such a region points along an axis, not at its surface: a hole's wall
  would otherwise merge with the plane it is drilled in at an angle of 0,
  across a 90-degree crease (LSC off, where stage 1 keeps curved patches
  whole). The rule does not depend on `region_angle`, so every threshold
  still replays a prefix of one merge sequence.

The merge sequence is recorded **to the end** (until no adjacent pair with
normals is left), not only up to `region_angle`: because the process is
greedy, the run for any threshold ``t`` is the prefix of that sequence
before the first merge whose angle exceeds ``t``. `RegionHierarchy` replays
any prefix, so every coarser or finer stage-2 result comes without
recomputing.

Every adjacent pair is tracked by exactly one of its regions, the owner:
the one with more triangles (ties: the smaller id). Ownership only ever
moves to a region that just grew by a merge. Each region keeps its best
owned pair, and a heap of regions keyed by that pair gives the global best.

Drift-bounded re-scoring, so that a large region absorbing small ones one by
one does not rescan all its neighbours each time. Region ``r`` keeps its
owned neighbours ``y`` in a binary heap keyed by ``alpha_y``, the angle
(``atan2(|u x v|, u . v)``, between lines when unoriented) from a reference
normal ``ref_r`` (r's normal at the last rebuild) to ``N_y``. A neighbour's
normal only changes when it merges, and then its old entries are stale (each
entry carries the neighbour's version) and the merge re-inserts it. With
``D`` the angle from ``ref_r`` to the current ``N_r``, the true angle of the
pair is at least ``alpha_y - D``; so r's exact best is found by visiting the
entries in increasing ``alpha`` until ``alpha > U(best - 1e-12) + D +
1e-9``, ``U`` an upper bound of ``acos`` (within 0.1% below 30 degrees):
every pair beyond has a dot strictly below the best (the margins cover the
rounding of angles and dots), and ties are settled by the exact rule among
the visited ones. The heap is rebuilt at the current normal
(dropping stale and repeated entries) when ``D`` exceeds 0.05 rad, when the
visits since the last rebuild outnumber twice its live size, or when stale
entries do.

A merge of ``a`` and ``b`` keeps the larger of the two heaps (and its
reference normal) for ``a``; the candidates re-scored are the live entries
of the other heap and the regions that own pairs with ``a`` or ``b`` (each
region lists them; ids resolve through union-find and the list is compacted
when it must grow). An owned candidate is pushed onto ``a``'s heap; an owner
``y`` gets ``a`` pushed onto its heap and its best compared with the new
pair, or recomputed when it was with ``a`` or ``b``. The work of a merge is
thus about the smaller region's pairs, not ``a``'s degree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ._jit import njit

from ._validate import canonical, index_pairs
from .labels import relabel_first_appearance

__all__ = ["RegionHierarchy", "region_merging_kernel", "NO_NORMAL_TOL"]

# A region merges only while |sum of area * normal| > NO_NORMAL_TOL * area (D6b).
NO_NORMAL_TOL = math.cos(math.radians(30.0))
# A heap is re-keyed at its region's normal once that drifted this far (radians).
_MAX_DRIFT = 0.05
# Initial room of stage 2's pools and region heap beyond what the start
# needs (False: none, so that every growth path runs; for tests).
ROOM = True


@dataclass(frozen=True, eq=False)
class RegionHierarchy:
    """The recorded stage-2 merge sequence over a base labelling.

    Attributes
    ----------
    base_labels : (m,) int64
        The stage-1 labels the merges start from (``0..k-1``).
    merges : (q, 2) int64
        Region ids ``(a, b)``, ``a < b``, merged at each step; the merged
        region is ``a`` from then on.
    merge_dots : (q,) float64
        ``dot`` of the two region normals at each merge (``|dot|`` when
        unoriented); the angle is ``degrees(arccos(dot))``.
    """

    base_labels: np.ndarray
    merges: np.ndarray
    merge_dots: np.ndarray

    @property
    def merge_angles(self) -> np.ndarray:
        """(q,) float64: angle in degrees between the normals at each merge."""
        return np.degrees(np.arccos(np.clip(self.merge_dots, -1.0, 1.0)))

    def n_merges_at(self, region_angle) -> int:
        """Length of the merge prefix that the greedy run with `region_angle` makes."""
        if region_angle is None:
            return 0
        cos_t = math.cos(math.radians(float(region_angle)))
        below = self.merge_dots < cos_t
        return int(np.argmax(below)) if below.any() else int(self.merge_dots.shape[0])

    def labels_at(self, region_angle) -> np.ndarray:
        """(m,) int64 stage-2 labels for `region_angle` (degrees), first-appearance order."""
        n = self.n_merges_at(region_angle)
        if not self.base_labels.size:
            return relabel_first_appearance(self.base_labels)
        k = int(self.base_labels.max()) + 1
        merges = canonical(self.merges[:n], np.int64).reshape(-1, 2)
        return _replay_labels(k, merges, canonical(self.base_labels, np.int64))


@njit(cache=True, helper=True)
def _replay(k, merges):
    parent = np.arange(k)
    for i in range(merges.shape[0]):
        parent[merges[i, 1]] = merges[i, 0]
    # Merged ids always point to smaller ids: resolve in increasing order.
    for r in range(k):
        parent[r] = parent[parent[r]]
    return parent


@njit(cache=True)
def _replay_labels(k, merges, base_labels):
    """``relabel_first_appearance(_replay(k, merges)[base_labels])`` in one pass."""
    root = _replay(k, merges)
    rank = -np.ones(k, dtype=np.int64)
    out = np.empty(base_labels.shape[0], dtype=np.int64)
    nxt = 0
    for f in range(base_labels.shape[0]):
        r = root[base_labels[f]]
        if rank[r] < 0:
            rank[r] = nxt
            nxt += 1
        out[f] = rank[r]
    return out


@njit(cache=True)
def _region_pairs(k, labels, face_pairs):
    """Adjacent region pairs ``(a, b)``, ``a < b``, each once, grouped by ``a``.

    One pass over the face pairs collects those across regions (a small
    part of them), which a counting sort groups by ``a`` and a marker
    deduplicates; within a group the order is the face-pair order, which
    the greedy run does not depend on.
    """
    p = face_pairs.shape[0]
    lo_of = np.empty(p, dtype=np.int32)  # region ids < k <= MAX_FACES
    hi_of = np.empty(p, dtype=np.int32)
    c = 0
    for i in range(p):
        x = labels[face_pairs[i, 0]]
        y = labels[face_pairs[i, 1]]
        if x != y:
            lo_of[c] = min(x, y)
            hi_of[c] = max(x, y)
            c += 1
    cnt = np.zeros(k + 1, dtype=np.int64)
    for i in range(c):
        cnt[lo_of[i] + 1] += 1
    for r in range(k):
        cnt[r + 1] += cnt[r]
    hi = np.empty(c, dtype=np.int32)
    pos = cnt[:k].copy()
    for i in range(c):
        lo = lo_of[i]
        hi[pos[lo]] = hi_of[i]
        pos[lo] += 1
    mark = -np.ones(k, dtype=np.int64)
    out = np.empty((c, 2), dtype=np.int64)
    q = 0
    for a in range(k):
        for i in range(cnt[a], cnt[a + 1]):
            b = hi[i]
            if mark[b] != a:
                mark[b] = a
                out[q, 0] = a
                out[q, 1] = b
                q += 1
    return out[:q]


def region_merging_kernel(labels, face_pairs, normals, areas, flip, unoriented):
    """Run stage 2 to the end on prepared arrays (no validation).

    Parameters
    ----------
    labels : (m,) int64
        Stage-1 labels ``0..k-1``.
    face_pairs : (p, 2) int64
    normals : (m, 3) float64
        Unit face normals (zero rows for degenerate faces).
    areas : (m,) float64
    flip : (m,) bool
        Faces reversed to agree with their region (unoriented mode).
    unoriented : bool

    Returns
    -------
    RegionHierarchy
    """
    labels = canonical(labels, np.int64)
    k = int(labels.max()) + 1
    rp = _region_pairs(k, labels, index_pairs(face_pairs))
    sign = np.where(flip, -1.0, 1.0) if unoriented else np.ones(labels.shape[0])
    merges, dots = _greedy(
        k,
        labels,
        canonical(normals, np.float64),
        canonical(areas, np.float64),
        sign,
        rp,
        unoriented,
        NO_NORMAL_TOL,
        _MAX_DRIFT,
        ROOM,
    )
    return RegionHierarchy(base_labels=labels, merges=merges, merge_dots=dots)


# --------------------------------------------------------------------------
# Heap of (key = -dot, lo, hi, region, stamp); lexicographic on the first 3.


@njit(cache=True, helper=True)
def _less(hk, hlo, hhi, i, j):
    if hk[i] != hk[j]:
        return hk[i] < hk[j]
    if hlo[i] != hlo[j]:
        return hlo[i] < hlo[j]
    return hhi[i] < hhi[j]


@njit(cache=True, helper=True)
def _swap(hk, hlo, hhi, hr, hs, i, j):
    hk[i], hk[j] = hk[j], hk[i]
    hlo[i], hlo[j] = hlo[j], hlo[i]
    hhi[i], hhi[j] = hhi[j], hhi[i]
    hr[i], hr[j] = hr[j], hr[i]
    hs[i], hs[j] = hs[j], hs[i]


@njit(cache=True, helper=True)
def _sift_up(hk, hlo, hhi, hr, hs, i):
    while i > 0:
        p = (i - 1) // 2
        if _less(hk, hlo, hhi, i, p):
            _swap(hk, hlo, hhi, hr, hs, i, p)
            i = p
        else:
            break


@njit(cache=True, helper=True)
def _sift_down(hk, hlo, hhi, hr, hs, n, i):
    while True:
        a = 2 * i + 1
        if a >= n:
            break
        b = a + 1
        c = a
        if b < n and _less(hk, hlo, hhi, b, a):
            c = b
        if _less(hk, hlo, hhi, c, i):
            _swap(hk, hlo, hhi, hr, hs, c, i)
            i = c
        else:
            break


@njit(cache=True, helper=True)
def _find(parent, x):
    root = x
    while parent[root] != root:
        root = parent[root]
    while parent[x] != root:
        nxt = parent[x]
        parent[x] = root
        x = nxt
    return root


@njit(cache=True, helper=True)
def _better(d1, a1, b1, d2, a2, b2):
    """Whether pair 1 (dot d1, ids a1 < b1) comes before pair 2."""
    if d1 != d2:
        return d1 > d2
    if a1 != a2:
        return a1 < a2
    return b1 < b2


@njit(cache=True, helper=True)
def _owns(size, r, y):
    """Whether region r (not y) tracks the edge (r, y): the larger region does."""
    if size[r] != size[y]:
        return size[r] > size[y]
    return r < y


@njit(cache=True, helper=True)
def _pair_dot(N, r, y, unoriented):
    d = N[r, 0] * N[y, 0] + N[r, 1] * N[y, 1] + N[r, 2] * N[y, 2]
    if unoriented:
        d = abs(d)
    return d


_SHIFT = 32  # a heap entry's key packs (region id << 32) | version of that region
_VMASK = (1 << 32) - 1
# Margins of the drift bound (see `_query`): in angle (radians) and in dot.
_ANG_MARGIN = 1e-9
_DOT_MARGIN = 1e-12


@njit(cache=True, helper=True)
def _ang6(x0, x1, x2, y0, y1, y2, unoriented):
    """Angle in radians between unit vectors x and y (as lines when unoriented).

    On scalars: a helper that takes arrays can cost numba's reference
    counting of each array (two atomic operations) on every call."""
    cx = x1 * y2 - x2 * y1
    cy = x2 * y0 - x0 * y2
    cz = x0 * y1 - x1 * y0
    d = x0 * y0 + x1 * y1 + x2 * y2
    if unoriented:
        d = abs(d)
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), d)


@njit(cache=True, helper=True)
def _hsift_up(ha, hk, s0, i):
    while i > 0:
        p = (i - 1) >> 1
        if ha[s0 + i] < ha[s0 + p]:
            ha[s0 + i], ha[s0 + p] = ha[s0 + p], ha[s0 + i]
            hk[s0 + i], hk[s0 + p] = hk[s0 + p], hk[s0 + i]
            i = p
        else:
            break


@njit(cache=True, helper=True)
def _hsift_down(ha, hk, s0, n, i):
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and ha[s0 + c + 1] < ha[s0 + c]:
            c += 1
        if ha[s0 + c] < ha[s0 + i]:
            ha[s0 + i], ha[s0 + c] = ha[s0 + c], ha[s0 + i]
            hk[s0 + i], hk[s0 + c] = hk[s0 + c], hk[s0 + i]
            i = c
        else:
            break


@njit(cache=True, helper=True)
def _block_rows(cap, r, need):
    """Rows `_move_block` takes from the top of the pool for block r to hold `need` entries."""
    return 0 if cap[r] >= need else max(2 * need, 4)


@njit(cache=True, helper=True)
def _move_block(pa, pk, s0, cnt, cap, top, r, need):
    """Make block r of the pool (pa, pk) hold `need` entries: a block that
    must grow moves to the top, with twice the room. The caller makes sure
    the pool has the rows (`_block_rows`); returns the new top."""
    if cap[r] < need:
        newcap = max(2 * need, 4)
        o = s0[r]
        for i in range(cnt[r]):
            pa[top + i] = pa[o + i]
            pk[top + i] = pk[o + i]
        s0[r] = top
        cap[r] = newcap
        top += newcap
    return top


@njit(cache=True, helper=True)
def _compacted(pa, pk, s0, cnt, cap, need):
    """The live blocks (cap > 0) of the pool (pa, pk) copied to a fresh pool
    twice their total size plus `need` (and 64); returns it and its top."""
    live = need
    for q in range(cap.shape[0]):
        live += cap[q]
    na = np.empty(2 * live + 64, dtype=pa.dtype)
    nk = np.empty(2 * live + 64, dtype=np.int64)
    t = 0
    for q in range(cap.shape[0]):
        if cap[q] == 0:
            continue
        o = s0[q]
        for i in range(cnt[q]):
            na[t + i] = pa[o + i]
            nk[t + i] = pk[o + i]
        s0[q] = t
        t += cap[q]
    return na, nk, t


@njit(cache=True, helper=True)
def _rebuild(r, ha, hk, hs0, hn, N, ref, ver, mark, tick, unoriented):
    """Drop stale and repeated entries of r's heap, re-key them at r's current normal."""
    s0 = hs0[r]
    c = 0
    for i in range(s0, s0 + hn[r]):
        key = hk[i]
        y = key >> _SHIFT
        if ver[y] != (key & _VMASK) or mark[y] == tick:
            continue
        mark[y] = tick
        ha[s0 + c] = _ang6(N[r, 0], N[r, 1], N[r, 2], N[y, 0], N[y, 1], N[y, 2], unoriented)
        hk[s0 + c] = key
        c += 1
    hn[r] = c
    for i in range(c // 2 - 1, -1, -1):
        _hsift_down(ha, hk, s0, c, i)
    ref[r, 0] = N[r, 0]
    ref[r, 1] = N[r, 1]
    ref[r, 2] = N[r, 2]


@njit(cache=True, helper=True)
def _query(r, ha, hk, hs0, hn, N, ver, unoriented, drift, aa, ai):
    """Exact best owned pair of r: returns (dot, partner or -1, entries visited).

    The heap holds r's owned neighbours y keyed by alpha_y, the angle from
    r's reference normal to N_y; r's normal is within `drift` of the
    reference, so the true angle is at least ``alpha_y - drift``. Entries are
    visited in increasing alpha (best-first over the heap's tree, without
    changing it) until alpha exceeds ``_acos_above(best - 1e-12) + drift +
    1e-9`` (an upper bound of ``acos``: more visits, never fewer): every
    later y then has a dot strictly below the best (the margins cover the
    rounding of the angles and dots), so ties are settled among the visited
    ones by the exact rule.
    """
    s0 = hs0[r]
    # (Loops without `break` and one return: numba then prunes the
    # reference counting of the array arguments; see `_ang6`.)
    n = hn[r]
    while n > 0 and ver[hk[s0] >> _SHIFT] != (hk[s0] & _VMASK):  # stale roots go for good
        n -= 1
        if n > 0:
            ha[s0] = ha[s0 + n]
            hk[s0] = hk[s0 + n]
            _hsift_down(ha, hk, s0, n, 0)
    hn[r] = n
    bd = -np.inf
    bn = -1
    visits = 0
    astop = np.inf
    m = 0
    if n > 0:
        m = 1
        aa[0] = ha[s0]
        ai[0] = 0
    while m > 0 and aa[0] <= astop:
        i = ai[0]
        m -= 1
        if m > 0:
            aa[0] = aa[m]
            ai[0] = ai[m]
            _hsift_down(aa, ai, 0, m, 0)
        visits += 1
        key = hk[s0 + i]
        y = key >> _SHIFT
        if ver[y] == (key & _VMASK):
            d = _pair_dot(N, r, y, unoriented)
            if bn < 0 or _better(d, min(r, y), max(r, y), bd, min(r, bn), max(r, bn)):
                bd = d
                bn = y
                astop = _acos_above(bd - _DOT_MARGIN) + drift + _ANG_MARGIN
        c = 2 * i + 1
        if c < n:
            aa[m] = ha[s0 + c]
            ai[m] = c
            m += 1
            _hsift_up(aa, ai, 0, m - 1)
            if c + 1 < n:
                aa[m] = ha[s0 + c + 1]
                ai[m] = c + 1
                m += 1
                _hsift_up(aa, ai, 0, m - 1)
    return bd, bn, visits


@njit(cache=True, error_model="numpy", helper=True)
def _acos_above(t):
    """An upper bound on ``acos(t)`` (pi for t <= -1), within 0.1% of it
    below 30 degrees, from arithmetic and a square root only: `_query`
    then calls no library function, whose array arguments numba would
    reference-count on every call.

    ``acos(t) = 2 asin(y)`` with ``y = sqrt((1 - t) / 2)``, and ``asin(y) =
    y + y^3/6 + 3y^5/40 + ...`` has every coefficient after the first at
    most 1/6, so ``asin(y) <= y + y^3 / (6 (1 - y^2))``. (numpy's error
    model: the divisor is at least 1.5, and a division that may raise would
    put the reference counting back.)
    """
    if t <= -1.0:
        return math.pi
    y = math.sqrt(0.5 * (1.0 - t))
    yy = y * y
    if yy >= 0.75:
        return math.pi
    return min(math.pi, 2.0 * (y + y * yy / (6.0 * (1.0 - yy))))


@njit(cache=True, helper=True)
def _push_region(hk, hlo, hhi, hr, hs, hn, r, y, d, st):
    """Push region r with best pair (r, y) of dot d onto the region heap; returns the new size."""
    hk[hn] = -d
    hlo[hn] = min(r, y)
    hhi[hn] = max(r, y)
    hr[hn] = r
    hs[hn] = st
    _sift_up(hk, hlo, hhi, hr, hs, hn)
    return hn + 1


@njit(cache=True)
def _greedy(k, labels, normals, areas, sign, rp, unoriented, tol, max_drift, room):
    m = labels.shape[0]
    S = np.zeros((k, 3))
    A = np.zeros(k)
    size = np.zeros(k, dtype=np.int64)
    for f in range(m):
        r = labels[f]
        w = areas[f] * sign[f]
        S[r, 0] += w * normals[f, 0]
        S[r, 1] += w * normals[f, 1]
        S[r, 2] += w * normals[f, 2]
        A[r] += areas[f]
        size[r] += 1
    N = np.zeros((k, 3))
    valid = np.zeros(k, dtype=np.bool_)
    for r in range(k):
        ln = math.sqrt(S[r, 0] * S[r, 0] + S[r, 1] * S[r, 1] + S[r, 2] * S[r, 2])
        if ln > tol * A[r] and ln > 0.0:
            valid[r] = True
            N[r, 0] = S[r, 0] / ln
            N[r, 1] = S[r, 1] / ln
            N[r, 2] = S[r, 2] / ln
    ref = N.copy()
    ver = np.zeros(k, dtype=np.int64)
    # Owned heaps (pool ha/hk, block r at hs0[r], hn[r] entries of hc[r]) and
    # lists of the neighbours that own their pair with r (pool oa/ok, unused
    # floats). Pairs with a region without normal are left out for good.
    hn = np.zeros(k, dtype=np.int64)
    on = np.zeros(k, dtype=np.int64)
    for i in range(rp.shape[0]):
        x = rp[i, 0]
        y = rp[i, 1]
        if not valid[x] or not valid[y]:
            continue
        if _owns(size, x, y):
            hn[x] += 1
            on[y] += 1
        else:
            hn[y] += 1
            on[x] += 1
    hs0 = np.zeros(k, dtype=np.int64)
    hc = hn.copy()
    os0 = np.zeros(k, dtype=np.int64)
    oc = on.copy()
    htop = 0
    otop = 0
    for r in range(k):
        hs0[r] = htop
        htop += hc[r]
        os0[r] = otop
        otop += oc[r]
    hsize = 2 * htop + 64 if room else htop + 1
    osize = 2 * otop + 64 if room else otop + 1
    ha = np.empty(hsize)
    hk = np.empty(hsize, dtype=np.int64)
    oa = np.zeros(osize)
    ok = np.empty(osize, dtype=np.int64)
    hn[:] = 0
    on[:] = 0
    for i in range(rp.shape[0]):
        x = rp[i, 0]
        y = rp[i, 1]
        if not valid[x] or not valid[y]:
            continue
        if not _owns(size, x, y):
            x, y = y, x
        hk[hs0[x] + hn[x]] = y << _SHIFT
        hn[x] += 1
        ok[os0[y] + on[y]] = x
        on[y] += 1
    hlive = np.zeros(k, dtype=np.int64)
    work = np.zeros(k, dtype=np.int64)
    mark = -np.ones(k, dtype=np.int64)
    mark2 = -np.ones(k, dtype=np.int64)
    tick = 0
    tick2 = 0
    auxn = 16
    for r in range(k):
        auxn = max(auxn, hn[r] + 2)
    aa = np.empty(auxn)
    ai = np.empty(auxn, dtype=np.int64)
    parent = np.arange(k)
    best_d = np.full(k, -np.inf)
    best_nb = -np.ones(k, dtype=np.int64)
    stamp = np.zeros(k, dtype=np.int64)
    # Heap of regions keyed by their best owned pair (lazy deletion by stamp).
    hcap = max(16, 2 * k) if room else k + 1
    gk = np.empty(hcap)
    glo = np.empty(hcap, dtype=np.int64)
    ghi = np.empty(hcap, dtype=np.int64)
    gr = np.empty(hcap, dtype=np.int64)
    gs = np.empty(hcap, dtype=np.int64)
    gn = 0
    for r in range(k):
        if hn[r] == 0:
            continue
        tick += 1
        _rebuild(r, ha, hk, hs0, hn, N, ref, ver, mark, tick, unoriented)
        hlive[r] = hn[r]
        bd, bn, _ = _query(r, ha, hk, hs0, hn, N, ver, unoriented, 0.0, aa, ai)
        best_d[r] = bd
        best_nb[r] = bn
        if bn >= 0:
            gk[gn] = -bd
            glo[gn] = min(r, bn)
            ghi[gn] = max(r, bn)
            gr[gn] = r
            gs[gn] = 0
            gn += 1
    for i in range(gn // 2 - 1, -1, -1):
        _sift_down(gk, glo, ghi, gr, gs, gn, i)

    cand = np.empty(k + 1, dtype=np.int64)  # distinct regions
    pending = np.empty(k + 2, dtype=np.int64)  # regions whose best pair is recomputed
    merges = np.empty((max(k - 1, 0), 2), dtype=np.int64)
    mdots = np.empty(max(k - 1, 0))
    q = 0
    # The pools and heaps are only reallocated here, between passes of the
    # merge loop: an array variable rebound inside that loop costs numba's
    # reference counting (two atomic operations) on every step. Each merge
    # first collects its candidates and the room they may take (reading
    # only); when some array is short the pass ends before the merge and the
    # next one starts again with it.
    while gn > 0:
        want_h = 0
        want_o = 0
        want_g = 0
        want_a = 0
        while gn > 0:
            r = gr[0]
            if parent[r] != r or gs[0] != stamp[r] or best_nb[r] < 0:
                gn -= 1
                if gn > 0:
                    _swap(gk, glo, ghi, gr, gs, 0, gn)
                    _sift_down(gk, glo, ghi, gr, gs, gn, 0)
                continue
            x = best_nb[r]
            a = min(r, x)
            b = max(r, x)
            # Candidates: the live entries of the heap a does not keep (a
            # keeps the longer one, with its reference normal) and both
            # owner lists, each region once, a and b left out.
            keep_a = hn[a] >= hn[b]
            lr = b if keep_a else a
            ls0 = hs0[lr]
            lcnt = hn[lr]
            tick += 1
            mark[a] = tick
            mark[b] = tick
            nc = 0
            for i in range(ls0, ls0 + lcnt):
                key = hk[i]
                y = key >> _SHIFT
                if ver[y] == (key & _VMASK) and mark[y] != tick:
                    mark[y] = tick
                    cand[nc] = y
                    nc += 1
            n_heap = nc
            for z in (a, b):
                for i in range(os0[z], os0[z] + on[z]):
                    y = _find(parent, ok[i])
                    if mark[y] != tick and valid[y]:
                        mark[y] = tick
                        cand[nc] = y
                        nc += 1
            # The most room the merge can take: a's heap and owner list
            # grown once for all candidates, one entry more on each
            # candidate's heap or owner list, one region-heap push each.
            hkeep = hn[a] if keep_a else hn[b]
            hckeep = hc[a] if keep_a else hc[b]
            rows_h = 0 if hkeep + nc <= hckeep else max(2 * (hkeep + nc), 4)
            rows_o = _block_rows(oc, a, nc)
            longest = hkeep + nc
            for ci in range(nc):
                y = cand[ci]
                rows_h += _block_rows(hc, y, hn[y] + 1)
                rows_o += _block_rows(oc, y, on[y] + 1)
                longest = max(longest, hn[y] + 1)
            if (htop + rows_h > ha.shape[0] or otop + rows_o > oa.shape[0]
                    or gn + nc > gk.shape[0] or longest + 2 > aa.shape[0]):
                want_h = rows_h
                want_o = rows_o
                want_g = gn + nc
                want_a = longest + 2
                break
            gn -= 1
            if gn > 0:
                _swap(gk, glo, ghi, gr, gs, 0, gn)
                _sift_down(gk, glo, ghi, gr, gs, gn, 0)
            d = best_d[r]
            merges[q, 0] = a
            merges[q, 1] = b
            mdots[q] = d
            q += 1
            # New sum, normal and size of a.
            s = 1.0
            if unoriented:
                if S[a, 0] * S[b, 0] + S[a, 1] * S[b, 1] + S[a, 2] * S[b, 2] < 0.0:
                    s = -1.0
            S[a, 0] = S[a, 0] + s * S[b, 0]
            S[a, 1] = S[a, 1] + s * S[b, 1]
            S[a, 2] = S[a, 2] + s * S[b, 2]
            A[a] += A[b]
            size[a] += size[b]
            parent[b] = a
            stamp[b] += 1
            stamp[a] += 1
            valid[b] = False
            ver[a] += 1
            ver[b] += 1
            ln = math.sqrt(S[a, 0] * S[a, 0] + S[a, 1] * S[a, 1] + S[a, 2] * S[a, 2])
            if ln > tol * A[a] and ln > 0.0:
                N[a, 0] = S[a, 0] / ln
                N[a, 1] = S[a, 1] / ln
                N[a, 2] = S[a, 2] / ln
            else:
                valid[a] = False
            best_nb[a] = -1
            best_nb[b] = -1
            if not keep_a:
                hs0[a] = hs0[b]
                hn[a] = hn[b]
                hc[a] = hc[b]
                hlive[a] = hlive[b]
                work[a] = work[b]
                ref[a, 0] = ref[b, 0]
                ref[a, 1] = ref[b, 1]
                ref[a, 2] = ref[b, 2]
            hn[b] = 0
            hc[b] = 0
            on[b] = 0
            oc[b] = 0
            on[a] = 0
            if not valid[a]:
                hn[a] = 0
                hc[a] = 0
                oc[a] = 0
            else:
                if hn[a] + nc > hc[a]:
                    htop = _move_block(ha, hk, hs0, hn, hc, htop, a, hn[a] + nc)
                if nc > oc[a]:
                    otop = _move_block(oa, ok, os0, on, oc, otop, a, nc)
            # Re-score the pairs of a with the candidates; the pairs with the
            # entries of a's kept heap keep their keys (the drift bound covers them).
            n_pending = 0
            for ci in range(nc):
                y = cand[ci]
                stale = best_nb[y] >= 0 and _find(parent, best_nb[y]) == a
                if valid[a] and _owns(size, a, y):
                    ha[hs0[a] + hn[a]] = _ang6(ref[a, 0], ref[a, 1], ref[a, 2], N[y, 0], N[y, 1], N[y, 2], unoriented)
                    hk[hs0[a] + hn[a]] = (y << _SHIFT) | ver[y]
                    hn[a] += 1
                    _hsift_up(ha, hk, hs0[a], hn[a] - 1)
                    if ci >= n_heap:
                        # y owned its pair with a's part: a goes onto y's owner list.
                        if on[y] == oc[y]:
                            tick2 += 1
                            mark2[y] = tick2
                            c = 0
                            for i in range(os0[y], os0[y] + on[y]):
                                z = _find(parent, ok[i])
                                if mark2[z] != tick2 and valid[z]:
                                    mark2[z] = tick2
                                    ok[os0[y] + c] = z
                                    c += 1
                            on[y] = c
                        if on[y] + 1 > oc[y]:
                            otop = _move_block(oa, ok, os0, on, oc, otop, y, on[y] + 1)
                        ok[os0[y] + on[y]] = a
                        on[y] += 1
                    if not stale:
                        continue
                elif valid[a]:
                    # y owns (y, a).
                    ok[os0[a] + on[a]] = y
                    on[a] += 1
                    if hn[y] + 1 > hc[y]:
                        htop = _move_block(ha, hk, hs0, hn, hc, htop, y, hn[y] + 1)
                    ha[hs0[y] + hn[y]] = _ang6(ref[y, 0], ref[y, 1], ref[y, 2], N[a, 0], N[a, 1], N[a, 2], unoriented)
                    hk[hs0[y] + hn[y]] = (a << _SHIFT) | ver[a]
                    hn[y] += 1
                    _hsift_up(ha, hk, hs0[y], hn[y] - 1)
                    if not stale:
                        dy = _pair_dot(N, a, y, unoriented)
                        if best_nb[y] < 0 or _better(
                            dy, min(a, y), max(a, y), best_d[y], min(y, best_nb[y]), max(y, best_nb[y])
                        ):
                            best_d[y] = dy
                            best_nb[y] = a
                            stamp[y] += 1
                            gn = _push_region(gk, glo, ghi, gr, gs, gn, y, a, dy, stamp[y])
                        continue
                elif not stale:
                    continue
                # y's best pair was with a's part: recompute it (below).
                pending[n_pending] = y
                n_pending += 1
            if valid[a]:
                pending[n_pending] = a
                n_pending += 1
            # The exact best owned pair of each region to refresh, its heap
            # rebuilt first when that pays. Written out here rather than as
            # a helper, which would take a dozen arrays across a library
            # call (see `_ang6`); the order of the refreshes changes nothing,
            # since each reads and writes only its own region's heap and best.
            for ti in range(n_pending):
                y = pending[ti]
                drift = _ang6(ref[y, 0], ref[y, 1], ref[y, 2], N[y, 0], N[y, 1], N[y, 2], unoriented)
                if drift > max_drift or work[y] > 2 * hlive[y] + 32 or hn[y] > 2 * hlive[y] + 32:
                    tick += 1
                    _rebuild(y, ha, hk, hs0, hn, N, ref, ver, mark, tick, unoriented)
                    hlive[y] = hn[y]
                    work[y] = 0
                    drift = 0.0
                ybd, ybn, visits = _query(y, ha, hk, hs0, hn, N, ver, unoriented, drift, aa, ai)
                work[y] += visits
                best_d[y] = ybd
                best_nb[y] = ybn
                if y != a:
                    stamp[y] += 1
                if ybn >= 0:
                    gn = _push_region(gk, glo, ghi, gr, gs, gn, y, ybn, ybd, stamp[y])
        if gn == 0:
            break
        if htop + want_h > ha.shape[0]:
            ha, hk, htop = _compacted(ha, hk, hs0, hn, hc, want_h)
        if otop + want_o > oa.shape[0]:
            oa, ok, otop = _compacted(oa, ok, os0, on, oc, want_o)
        while want_g > gk.shape[0]:
            gk, glo, ghi, gr, gs = _grow(gk, glo, ghi, gr, gs)
        if want_a > aa.shape[0]:
            aa = np.empty(2 * want_a)
            ai = np.empty(2 * want_a, dtype=np.int64)
    return merges[:q].copy(), mdots[:q].copy()


@njit(cache=True, helper=True)
def _grow(hk, hlo, hhi, hr, hs):
    """The heap's arrays at twice their size (copied by a loop: an array
    assigned to a slice makes numba compile its shape-mismatch message)."""
    n = hk.shape[0]
    nk = np.empty(2 * n)
    nlo = np.empty(2 * n, dtype=np.int64)
    nhi = np.empty(2 * n, dtype=np.int64)
    nr = np.empty(2 * n, dtype=np.int64)
    ns = np.empty(2 * n, dtype=np.int64)
    for i in range(n):
        nk[i] = hk[i]
        nlo[i] = hlo[i]
        nhi[i] = hhi[i]
        nr[i] = hr[i]
        ns[i] = hs[i]
    return nk, nlo, nhi, nr, ns
