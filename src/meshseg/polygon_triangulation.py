"""Triangulation of a planar polygon with holes through its own vertices.

The triangulator is mapbox-earcut (ISC licence, the one trimesh uses). This
module adds what planar simplification needs on top of it:

- **Every polygon vertex is used.** Earcut drops a vertex that lies exactly
  on the line through its neighbours (zero turn). Such a vertex is put back
  by splitting the output triangle whose boundary edge passes through it,
  so that a neighbouring region that keeps the vertex meets this one
  without a T-junction. A sliver (a triangle of less than ``SLIVER`` of
  the polygon's area, a nearly collinear vertex) is removed and its
  middle vertex put back the same way.
- **The result is checked, never trusted.** The polygon is refused (None)
  when a loop has fewer than 3 vertices or repeats a vertex, when two loop
  edges cross or touch anywhere but at their shared end (a sliver, a
  self-touching loop), when the orientations are not one counter-clockwise
  outer loop and clockwise holes inside its area, or when the triangles do
  not cover exactly the polygon's area (relative difference above 1e-9),
  one of them is a sliver, or the triangles' boundary edges are not
  exactly the loop edges in loop direction.
"""

from __future__ import annotations

import numpy as np

__all__ = ["triangulate_polygon", "loop_area"]

AREA_RTOL = 1e-9
"""Allowed relative difference between the triangles' total area and the polygon's."""
SLIVER = 1e-12
"""Triangles below this fraction of the polygon's area count as slivers (no area)."""


def loop_area(points):
    """Signed area of a closed 2D loop (counter-clockwise positive).

    Parameters
    ----------
    points : (k, 2) float
        The loop in order, its first point not repeated.
    """
    p = np.asarray(points, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def triangulate_polygon(points, loop_ends):
    """Triangles through the vertices of a 2D polygon with holes, or None.

    Parameters
    ----------
    points : (k, 2) float
        The loops' vertices, loop after loop, each in order (first point not
        repeated). The first loop is the outer boundary, counter-clockwise;
        the others are holes, clockwise.
    loop_ends : (r,) int
        End index (exclusive) of each loop in `points`; the last is ``k``.

    Returns
    -------
    (t, 3) int64 or None
        Counter-clockwise triangles indexing `points`, using every point;
        None when the polygon is refused (see the module docstring).

    Examples
    --------
    A square with a square hole:

    >>> sq = [[0, 0], [4, 0], [4, 4], [0, 4], [1, 1], [1, 3], [3, 3], [3, 1]]
    >>> len(triangulate_polygon(sq, [4, 8]))
    8
    """
    import mapbox_earcut

    p = np.ascontiguousarray(points, dtype=np.float64)
    ends = np.asarray(loop_ends, dtype=np.int64).reshape(-1)
    k = p.shape[0]
    if p.ndim != 2 or p.shape[1] != 2 or ends.size == 0 or ends[-1] != k:
        raise ValueError("`points` must be (k, 2) and `loop_ends` must end at k")
    if not np.all(np.isfinite(p)):
        return None
    starts = np.concatenate([[0], ends[:-1]])
    if np.any(ends - starts < 3):
        return None
    if np.unique(p, axis=0).shape[0] != k:
        return None  # a repeated point: a self-touching loop
    areas = np.array([loop_area(p[s:e]) for s, e in zip(starts, ends)])
    if areas[0] <= 0 or np.any(areas[1:] >= 0):
        return None
    target = float(areas.sum())
    if target <= 0:
        return None
    if _edges_cross(p, starts, ends):
        return None
    tri = np.asarray(mapbox_earcut.triangulate_float64(p, ends.astype(np.uint32)), dtype=np.int64)
    tri = tri.reshape(-1, 3)
    if tri.shape[0] == 0:
        return None
    tri = _orient(p, tri)
    # Slivers (a vertex on the line through two others, up to rounding)
    # are dropped; their middle vertex is put back like one earcut dropped.
    a = _areas(p, tri)
    tri = tri[a > SLIVER * target]
    missing = np.setdiff1d(np.arange(k), tri.ravel())
    if missing.size:
        tri = _insert_missing(p, tri, missing, starts, ends)
        if tri is None:
            return None
    a = _areas(p, tri)
    if np.any(a <= SLIVER * target):
        return None
    if abs(a.sum() - target) > AREA_RTOL * target:
        return None
    if not _boundary_is_the_loops(tri, starts, ends):
        return None
    return tri


def _boundary_is_the_loops(tri, starts, ends):
    """Whether each directed edge appears once and those without a reverse
    are exactly the loop edges (no T-junction, no gap, no overlap)."""
    d = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    k = int(ends[-1])
    key = d[:, 0] * k + d[:, 1]
    if np.unique(key).size != key.size:
        return False
    rev = np.isin(d[:, 1] * k + d[:, 0], key)
    loop_a = np.arange(k)
    loop_b = loop_a + 1
    for s, e in zip(starts, ends):
        loop_b[e - 1] = s
    return np.array_equal(np.sort(key[~rev]), np.sort(loop_a * k + loop_b))


def _areas(p, tri):
    a, b, c = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def _orient(p, tri):
    """All triangles counter-clockwise if earcut's are clockwise (one
    triangle against the others is then caught by the checks)."""
    if _areas(p, tri).sum() < 0:
        return tri[:, [0, 2, 1]].copy()
    return tri


def _insert_missing(p, tri, missing, starts, ends):
    """Put back loop vertices earcut dropped (they lie on an output boundary
    edge between their loop neighbours): split the triangle of that edge."""
    tri = [list(t) for t in tri.tolist()]
    owner = {}  # directed edge -> triangle index
    for i, t in enumerate(tri):
        for j in range(3):
            owner[(t[j], t[(j + 1) % 3])] = i
    used = np.zeros(p.shape[0], dtype=bool)
    used[np.asarray(tri, dtype=np.int64).ravel()] = True
    for q in missing.tolist():
        # The dropped vertex lies on the edge between the nearest used
        # vertices before and after it along its loop.
        r = int(np.searchsorted(ends, q, side="right"))
        s, e = int(starts[r]), int(ends[r])
        length = e - s
        a = b = -1
        for d in range(1, length):
            x = s + (q - s - d) % length
            if used[x]:
                a = x
                break
        for d in range(1, length):
            x = s + (q - s + d) % length
            if used[x]:
                b = x
                break
        if a < 0 or b < 0 or a == b or (a, b) not in owner:
            return None
        i = owner.pop((a, b))
        t = tri[i]
        j = t.index(a)
        c = t[(j + 2) % 3]
        tri[i] = [a, q, c]
        tri.append([q, b, c])
        k = len(tri) - 1
        owner[(a, q)] = i
        owner[(q, c)] = i
        owner[(c, a)] = i
        owner[(q, b)] = k
        owner[(b, c)] = k
        owner[(c, q)] = k
        used[q] = True
    return np.asarray(tri, dtype=np.int64)


def _edges_cross(p, starts, ends):
    """Whether two loop edges meet anywhere but at the end they share."""
    a_idx = np.arange(p.shape[0])
    b_idx = a_idx + 1
    for s, e in zip(starts, ends):
        b_idx[e - 1] = s
    # edges sorted by their smallest x: an edge can only meet the ones after
    # it whose smallest x is at most its largest
    order = np.argsort(np.minimum(p[a_idx, 0], p[b_idx, 0]), kind="stable")
    a_idx, b_idx = a_idx[order], b_idx[order]
    a, b = p[a_idx], p[b_idx]
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    n = a.shape[0]
    scale = float(np.abs(p).max()) or 1.0
    eps = 1e-12 * scale * scale
    stop = np.searchsorted(lo[:, 0], hi[:, 0], side="right")
    for i0 in range(0, n, 256):
        i1 = min(n, i0 + 256)
        j1 = int(stop[i0:i1].max())
        if j1 <= i0 + 1:
            continue
        ai, bi = a[i0:i1, None], b[i0:i1, None]
        lw, hw = lo[i0:j1], hi[i0:j1]
        over = (lw[None, :, 0] <= hi[i0:i1, None, 0]) & (hw[None, :, 0] >= lo[i0:i1, None, 0])
        over &= (lw[None, :, 1] <= hi[i0:i1, None, 1]) & (hw[None, :, 1] >= lo[i0:i1, None, 1])
        over &= np.arange(i0, j1)[None, :] > np.arange(i0, i1)[:, None]
        ii, jj = np.nonzero(over)
        if ii.size == 0:
            continue
        jj = jj + i0
        gi = ii + i0
        shares = (a_idx[gi] == a_idx[jj]) | (a_idx[gi] == b_idx[jj]) | (b_idx[gi] == a_idx[jj]) | (
            b_idx[gi] == b_idx[jj])
        P, Q = ai[ii, 0], bi[ii, 0]
        R, S = a[jj], b[jj]
        d1 = _cross2(Q - P, R - P)
        d2 = _cross2(Q - P, S - P)
        d3 = _cross2(S - R, P - R)
        d4 = _cross2(S - R, Q - R)
        proper = (((d1 > eps) & (d2 < -eps)) | ((d1 < -eps) & (d2 > eps))) & (
            ((d3 > eps) & (d4 < -eps)) | ((d3 < -eps) & (d4 > eps)))
        if np.any(proper):
            return True
        # Touching: an end of one edge on the other (not a shared end), or
        # collinear overlap of adjacent edges (a spike).
        for (x, y, z, dz) in ((P, Q, R, d1), (P, Q, S, d2), (R, S, P, d3), (R, S, Q, d4)):
            on = (np.abs(dz) <= eps) & _between(x, y, z)
            same_end = np.all(z == x, axis=1) | np.all(z == y, axis=1)
            if np.any(on & ~same_end & ~shares):
                return True
        # adjacent edges folding back onto each other
        if np.any(shares):
            sh = shares
            ux, uy = Q - P, S - R
            col = np.abs(_cross2(ux, uy)) <= eps
            if np.any(sh & col):
                # collinear adjacent edges: fold-back when they overlap beyond the shared point
                for t in np.flatnonzero(sh & col):
                    pts = {tuple(P[t]), tuple(Q[t]), tuple(R[t]), tuple(S[t])}
                    if len(pts) < 4:
                        # share one point: overlap if the other ends are on the same side
                        shared = [x for x in (tuple(P[t]), tuple(Q[t])) if x in (tuple(R[t]), tuple(S[t]))]
                        if not shared:
                            continue
                        c = np.array(shared[0])
                        o1 = P[t] if tuple(Q[t]) == shared[0] else Q[t]
                        o2 = R[t] if tuple(S[t]) == shared[0] else S[t]
                        if np.dot(o1 - c, o2 - c) > 0:
                            return True
    return False


def _cross2(u, v):
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _between(x, y, z):
    """Whether z lies within the bounding box of segment x-y (collinearity checked apart)."""
    lo = np.minimum(x, y)
    hi = np.maximum(x, y)
    return np.all((z >= lo) & (z <= hi), axis=1)
