"""Stage 3's removal of a noisy boundary part (D7b): the shortest path
through either region between two segment-vertices, and the move of the
faces it encloses with the detour.

See `meshseg.boundary_trimming` for the procedure. Shortest paths stop at
the detour's length and do not queue a vertex whose distance plus its
straight line to the target reaches that bound. Every kernel is jitted
(``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from ._jit import njit


@njit(cache=True, helper=True)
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


@njit(cache=True, helper=True)
def _edge_len(vertices, a, b):
    dx = vertices[a, 0] - vertices[b, 0]
    dy = vertices[a, 1] - vertices[b, 1]
    dz = vertices[a, 2] - vertices[b, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, helper=True)
def _edge_touches(e, region, e_off, e_faces, labels):
    for i in range(e_off[e], e_off[e + 1]):
        if labels[e_faces[i]] == region:
            return True
    return False


@njit(cache=True, helper=True)
def _face_within(f, faces, mark, dist, stamp, lim):
    for k in range(3):
        v = faces[f, k]
        if mark[v] != stamp or dist[v] > lim:
            return False
    return True


@njit(cache=True, helper=True)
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


@njit(cache=True, helper=True)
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


@njit(cache=True, helper=True)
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
                        hk = np.concatenate((hk, np.empty(hk.shape[0])))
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


@njit(cache=True, helper=True)
def _slot_data(vadj_off, vadj_edge, edge_len, e_off, e_faces):
    """Per vertex-adjacency slot: the edge's length and its faces.

    ``faces[j] = (f, g)`` for an edge of two faces, ``(f, -1)`` for a
    mesh-border edge and ``(-2, -2)`` otherwise (look the faces up).
    """
    s = vadj_edge.shape[0]
    length = np.empty(s)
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


@njit(cache=True, helper=True)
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


@njit(cache=True, helper=True)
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
