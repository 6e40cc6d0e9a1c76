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
* a region whose sum has length at most ``1e-9`` times its area (a closed
  surface, or only degenerate faces) has no normal and never merges.

The merge sequence is recorded **to the end** (until no adjacent pair with
normals is left), not only up to `region_angle`: because the process is
greedy, the run for any threshold ``t`` is the prefix of that sequence
before the first merge whose angle exceeds ``t``. `RegionHierarchy` replays
any prefix, so every coarser or finer stage-2 result comes without
recomputing.

Every adjacent pair is tracked by exactly one of its regions, the one with
more triangles (ties: the smaller id), and each region keeps its best
tracked pair; a heap of regions keyed by that pair gives the global best.
After a merge only the merged region's pairs are re-scored (a neighbour is
rescanned only when its best pair involved the merged regions). A large
region absorbing small ones thus costs one scan of its neighbour list per
merge and one heap push, instead of a push for every neighbour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .labels import relabel_first_appearance

__all__ = ["RegionHierarchy", "region_merging_kernel", "NO_NORMAL_TOL"]

NO_NORMAL_TOL = 1e-9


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
        k = int(self.base_labels.max()) + 1 if self.base_labels.size else 0
        root = _replay(k, self.merges[:n])
        return relabel_first_appearance(root[self.base_labels])


@njit(cache=True)
def _replay(k, merges):
    parent = np.arange(k)
    for i in range(merges.shape[0]):
        parent[merges[i, 1]] = merges[i, 0]
    # Merged ids always point to smaller ids: resolve in increasing order.
    for r in range(k):
        parent[r] = parent[parent[r]]
    return parent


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
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    k = int(labels.max()) + 1
    la = labels[face_pairs[:, 0]]
    lb = labels[face_pairs[:, 1]]
    cross = la != lb
    rp = np.stack([np.minimum(la[cross], lb[cross]), np.maximum(la[cross], lb[cross])], axis=1)
    if rp.shape[0]:
        key = rp[:, 0] * k + rp[:, 1]
        key = np.unique(key)
        rp = np.stack([key // k, key % k], axis=1)
    rp = np.ascontiguousarray(rp, dtype=np.int64).reshape(-1, 2)
    sign = np.where(flip, -1.0, 1.0) if unoriented else np.ones(labels.shape[0])
    merges, dots = _greedy(
        k,
        labels,
        np.ascontiguousarray(normals),
        np.ascontiguousarray(areas, dtype=np.float64),
        sign,
        rp,
        unoriented,
        NO_NORMAL_TOL,
    )
    return RegionHierarchy(base_labels=labels, merges=merges, merge_dots=dots)


# --------------------------------------------------------------------------
# Heap of (key = -dot, lo, hi, region, stamp); lexicographic on the first 3.


@njit(cache=True)
def _less(hk, hlo, hhi, i, j):
    if hk[i] != hk[j]:
        return hk[i] < hk[j]
    if hlo[i] != hlo[j]:
        return hlo[i] < hlo[j]
    return hhi[i] < hhi[j]


@njit(cache=True)
def _swap(hk, hlo, hhi, hr, hs, i, j):
    hk[i], hk[j] = hk[j], hk[i]
    hlo[i], hlo[j] = hlo[j], hlo[i]
    hhi[i], hhi[j] = hhi[j], hhi[i]
    hr[i], hr[j] = hr[j], hr[i]
    hs[i], hs[j] = hs[j], hs[i]


@njit(cache=True)
def _sift_up(hk, hlo, hhi, hr, hs, i):
    while i > 0:
        p = (i - 1) // 2
        if _less(hk, hlo, hhi, i, p):
            _swap(hk, hlo, hhi, hr, hs, i, p)
            i = p
        else:
            break


@njit(cache=True)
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


@njit(cache=True)
def _find(parent, x):
    root = x
    while parent[root] != root:
        root = parent[root]
    while parent[x] != root:
        nxt = parent[x]
        parent[x] = root
        x = nxt
    return root


@njit(cache=True)
def _better(d1, a1, b1, d2, a2, b2):
    """Whether pair 1 (dot d1, ids a1 < b1) comes before pair 2."""
    if d1 != d2:
        return d1 > d2
    if a1 != a2:
        return a1 < a2
    return b1 < b2


@njit(cache=True)
def _owns(size, r, y):
    """Whether region r (not y) tracks the edge (r, y): the larger region does."""
    if size[r] != size[y]:
        return size[r] > size[y]
    return r < y


@njit(cache=True)
def _pair_dot(N, r, y, unoriented):
    d = N[r, 0] * N[y, 0] + N[r, 1] * N[y, 1] + N[r, 2] * N[y, 2]
    if unoriented:
        d = abs(d)
    return d


@njit(cache=True)
def _rescan(r, pool, start, cnt, parent, mark, tick, valid, N, size, unoriented):
    """Compact r's neighbour list (resolving merged ids) and return its best owned pair."""
    bd = -np.inf
    bn = -1
    t0 = start[r]
    c = 0
    mark[r] = tick
    for j in range(t0, t0 + cnt[r]):
        z = _find(parent, pool[j])
        if mark[z] == tick:
            continue
        mark[z] = tick
        pool[t0 + c] = z
        c += 1
        if not valid[r] or not valid[z] or not _owns(size, r, z):
            continue
        dz = _pair_dot(N, r, z, unoriented)
        if bn < 0 or _better(dz, min(r, z), max(r, z), bd, min(r, bn), max(r, bn)):
            bd = dz
            bn = z
    cnt[r] = c
    return bd, bn


@njit(cache=True)
def _greedy(k, labels, normals, areas, sign, rp, unoriented, tol):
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
    # Neighbour lists in a pool: region r's list is pool[start[r]: start[r] + cnt[r]].
    deg = np.zeros(k, dtype=np.int64)
    for i in range(rp.shape[0]):
        deg[rp[i, 0]] += 1
        deg[rp[i, 1]] += 1
    start = np.zeros(k, dtype=np.int64)
    cap = np.zeros(k, dtype=np.int64)
    total = 0
    for r in range(k):
        start[r] = total
        cap[r] = deg[r]
        total += deg[r]
    pool = np.empty(max(2 * total, 16), dtype=np.int64)
    cnt = np.zeros(k, dtype=np.int64)
    for i in range(rp.shape[0]):
        a = rp[i, 0]
        b = rp[i, 1]
        pool[start[a] + cnt[a]] = b
        cnt[a] += 1
        pool[start[b] + cnt[b]] = a
        cnt[b] += 1
    top = total
    parent = np.arange(k)
    mark = -np.ones(k, dtype=np.int64)
    tick = 0
    best_d = np.full(k, -np.inf)
    best_nb = -np.ones(k, dtype=np.int64)
    stamp = np.zeros(k, dtype=np.int64)
    # Heap of regions keyed by their best owned pair (lazy deletion by stamp).
    hcap = max(16, 2 * k)
    hk = np.empty(hcap)
    hlo = np.empty(hcap, dtype=np.int64)
    hhi = np.empty(hcap, dtype=np.int64)
    hr = np.empty(hcap, dtype=np.int64)
    hs = np.empty(hcap, dtype=np.int64)
    hn = 0
    for r in range(k):
        tick += 1
        bd, bn = _rescan(r, pool, start, cnt, parent, mark, tick, valid, N, size, unoriented)
        best_d[r] = bd
        best_nb[r] = bn
        if bn >= 0:
            hk[hn] = -bd
            hlo[hn] = min(r, bn)
            hhi[hn] = max(r, bn)
            hr[hn] = r
            hs[hn] = 0
            hn += 1
    for i in range(hn // 2 - 1, -1, -1):
        _sift_down(hk, hlo, hhi, hr, hs, hn, i)

    merges = np.empty((max(k - 1, 0), 2), dtype=np.int64)
    mdots = np.empty(max(k - 1, 0))
    q = 0
    while hn > 0:
        r = hr[0]
        st = hs[0]
        hn -= 1
        if hn > 0:
            _swap(hk, hlo, hhi, hr, hs, 0, hn)
            _sift_down(hk, hlo, hhi, hr, hs, hn, 0)
        if parent[r] != r or st != stamp[r] or best_nb[r] < 0:
            continue
        x = best_nb[r]
        a = min(r, x)
        b = max(r, x)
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
        valid[b] = False
        ln = math.sqrt(S[a, 0] * S[a, 0] + S[a, 1] * S[a, 1] + S[a, 2] * S[a, 2])
        if ln > tol * A[a] and ln > 0.0:
            N[a, 0] = S[a, 0] / ln
            N[a, 1] = S[a, 1] / ln
            N[a, 2] = S[a, 2] / ln
        else:
            valid[a] = False
        # Union of the two neighbour lists, resolved and deduplicated, in the
        # longer list's storage (or a fresh block).
        tick += 1
        mark[a] = tick
        mark[b] = tick
        if cnt[a] >= cnt[b]:
            big, small = a, b
        else:
            big, small = b, a
        need = cnt[a] + cnt[b]
        n_new = 0
        s0 = start[big]
        for i in range(s0, s0 + cnt[big]):
            y = _find(parent, pool[i])
            if mark[y] != tick:
                mark[y] = tick
                pool[s0 + n_new] = y
                n_new += 1
        if need > cap[big]:
            if top + 2 * need > pool.shape[0]:
                newpool = np.empty(2 * pool.shape[0] + 2 * need, dtype=np.int64)
                newpool[:top] = pool[:top]
                pool = newpool
            for i in range(n_new):
                pool[top + i] = pool[s0 + i]
            s0 = top
            cap[big] = 2 * need
            top += 2 * need
        s1 = start[small]
        for i in range(s1, s1 + cnt[small]):
            y = _find(parent, pool[i])
            if mark[y] != tick:
                mark[y] = tick
                pool[s0 + n_new] = y
                n_new += 1
        start[a] = s0
        cap[a] = cap[big]
        cnt[a] = n_new
        cnt[b] = 0
        stamp[a] += 1
        # Re-score: a's owned pairs, and the neighbours whose pairs with a
        # (or whose best partner) changed.
        bd = -np.inf
        bn = -1
        for i in range(s0, s0 + n_new):
            y = pool[i]
            old = best_nb[y]
            if old >= 0 and _find(parent, old) == a:
                # y's best pair was with a or b: recompute it from scratch.
                tick += 1
                ybd, ybn = _rescan(y, pool, start, cnt, parent, mark, tick, valid, N, size, unoriented)
                best_d[y] = ybd
                best_nb[y] = ybn
                stamp[y] += 1
                if ybn >= 0:
                    if hn == hk.shape[0]:
                        hk, hlo, hhi, hr, hs = _grow(hk, hlo, hhi, hr, hs)
                    hk[hn] = -ybd
                    hlo[hn] = min(y, ybn)
                    hhi[hn] = max(y, ybn)
                    hr[hn] = y
                    hs[hn] = stamp[y]
                    hn += 1
                    _sift_up(hk, hlo, hhi, hr, hs, hn - 1)
                if not _owns(size, a, y):
                    continue
            if not valid[a] or not valid[y]:
                continue
            dy = _pair_dot(N, a, y, unoriented)
            if _owns(size, a, y):
                if bn < 0 or _better(dy, min(a, y), max(a, y), bd, min(a, bn), max(a, bn)):
                    bd = dy
                    bn = y
            elif old < 0 or _find(parent, old) != a:
                if best_nb[y] < 0 or _better(
                    dy, min(a, y), max(a, y), best_d[y], min(y, best_nb[y]), max(y, best_nb[y])
                ):
                    best_d[y] = dy
                    best_nb[y] = a
                    stamp[y] += 1
                    if hn == hk.shape[0]:
                        hk, hlo, hhi, hr, hs = _grow(hk, hlo, hhi, hr, hs)
                    hk[hn] = -dy
                    hlo[hn] = min(a, y)
                    hhi[hn] = max(a, y)
                    hr[hn] = y
                    hs[hn] = stamp[y]
                    hn += 1
                    _sift_up(hk, hlo, hhi, hr, hs, hn - 1)
        best_d[a] = bd
        best_nb[a] = bn
        if bn >= 0:
            if hn == hk.shape[0]:
                hk, hlo, hhi, hr, hs = _grow(hk, hlo, hhi, hr, hs)
            hk[hn] = -bd
            hlo[hn] = min(a, bn)
            hhi[hn] = max(a, bn)
            hr[hn] = a
            hs[hn] = stamp[a]
            hn += 1
            _sift_up(hk, hlo, hhi, hr, hs, hn - 1)
    return merges[:q].copy(), mdots[:q].copy()


@njit(cache=True)
def _grow(hk, hlo, hhi, hr, hs):
    n = hk.shape[0]
    nk = np.empty(2 * n)
    nlo = np.empty(2 * n, dtype=np.int64)
    nhi = np.empty(2 * n, dtype=np.int64)
    nr = np.empty(2 * n, dtype=np.int64)
    ns = np.empty(2 * n, dtype=np.int64)
    nk[:n] = hk
    nlo[:n] = hlo
    nhi[:n] = hhi
    nr[:n] = hr
    ns[:n] = hs
    return nk, nlo, nhi, nr, ns
