"""Distances from points to a triangle set, exact up to a cap.

`nearest_triangles(points, triangles, cap)` returns, for every point, its
distance to the nearest triangle and that triangle's index, exactly
whenever the distance is at most `cap`; a point farther than `cap` from
every triangle gets a distance above `cap` (often ``inf``) and possibly
index -1. This is what a tolerance check needs ("is every point within D
of the surface, and how far is it?") without a spatial-tree dependency: the
triangles' bounding boxes, grown by `cap`, are put in a uniform grid, and a
point is compared only with the triangles registered in its cell. A
triangle within `cap` of a point has its grown box around the point, so it
is always among them.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit

__all__ = ["nearest_triangles"]

MAX_CELLS_PER_AXIS = 256
MAX_ENTRIES = 8_000_000


def nearest_triangles(points, triangles, cap):
    """Distance of every point to the nearest triangle, exact up to `cap`.

    Parameters
    ----------
    points : (p, 3) float
    triangles : (t, 3, 3) float
        Corner coordinates.
    cap : float
        Distances up to this are exact; larger ones are only known to be
        larger (``inf`` when no triangle's grown box holds the point).

    Returns
    -------
    distance : (p,) float64
    index : (p,) int64
        The nearest triangle (-1 where none was compared).
    """
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    t = np.ascontiguousarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    cap = float(cap)
    if not np.isfinite(cap) or cap < 0:
        raise ValueError(f"`cap` must be a finite distance >= 0, got {cap}")
    if p.shape[0] == 0 or t.shape[0] == 0:
        return np.full(p.shape[0], np.inf), np.full(p.shape[0], -1, dtype=np.int64)
    lo = t.min(axis=1) - cap
    hi = t.max(axis=1) + cap
    origin = lo.min(axis=0)
    extent = float((hi.max(axis=0) - origin).max())
    size = float(np.median((hi - lo).max(axis=1)))
    h = max(size, extent / MAX_CELLS_PER_AXIS, 1e-300)
    while True:
        c0 = np.floor((lo - origin) / h).astype(np.int64)
        c1 = np.floor((hi - origin) / h).astype(np.int64)
        count = np.prod(c1 - c0 + 1, axis=1)
        if int(count.sum()) <= MAX_ENTRIES:
            break
        h *= 2.0
    dims = np.floor((hi.max(axis=0) - origin) / h).astype(np.int64) + 1
    start = np.concatenate([[0], np.cumsum(count)])
    keys, owner = _register(c0, c1, dims, start)
    order = np.argsort(keys, kind="stable")
    keys, owner = keys[order], owner[order]
    pc = np.floor((p - origin) / h).astype(np.int64)
    inside = np.all((pc >= 0) & (pc < dims), axis=1)
    pk = np.where(inside, (pc[:, 0] * dims[1] + pc[:, 1]) * dims[2] + pc[:, 2], -1)
    first = np.searchsorted(keys, pk, side="left")
    last = np.searchsorted(keys, pk, side="right")
    last[~inside] = first[~inside]
    return _nearest(p, t, owner, first, last)


@njit(cache=True)
def _register(c0, c1, dims, start):
    """Cell keys of every triangle's grown box (flattened grid index) and the owners."""
    keys = np.empty(start[-1], dtype=np.int64)
    owner = np.empty(start[-1], dtype=np.int64)
    for i in range(c0.shape[0]):
        j = start[i]
        for x in range(c0[i, 0], c1[i, 0] + 1):
            for y in range(c0[i, 1], c1[i, 1] + 1):
                for z in range(c0[i, 2], c1[i, 2] + 1):
                    keys[j] = (x * dims[1] + y) * dims[2] + z
                    owner[j] = i
                    j += 1
    return keys, owner


@njit(cache=True)
def _nearest(p, t, owner, first, last):
    dist = np.full(p.shape[0], np.inf)
    index = np.full(p.shape[0], -1, dtype=np.int64)
    for i in range(p.shape[0]):
        best = np.inf
        bi = -1
        for j in range(first[i], last[i]):
            k = owner[j]
            d = _point_triangle_sq(p[i, 0], p[i, 1], p[i, 2], t[k])
            if d < best:
                best = d
                bi = k
        if bi >= 0:
            dist[i] = np.sqrt(best)
            index[i] = bi
    return dist, index


@njit(cache=True)
def _segment_sq(px, py, pz, ax, ay, az, bx, by, bz):
    dx, dy, dz = bx - ax, by - ay, bz - az
    wx, wy, wz = px - ax, py - ay, pz - az
    dd = dx * dx + dy * dy + dz * dz
    s = 0.0
    if dd > 0.0:
        s = min(1.0, max(0.0, (wx * dx + wy * dy + wz * dz) / dd))
    qx, qy, qz = wx - s * dx, wy - s * dy, wz - s * dz
    return qx * qx + qy * qy + qz * qz


@njit(cache=True)
def _point_triangle_sq(px, py, pz, tri):
    """Squared distance from a point to a triangle: to the nearest of its
    edges, or to its plane when the point's projection falls inside it (and
    the triangle is not degenerate: then it is its edges)."""
    ax, ay, az = tri[0, 0], tri[0, 1], tri[0, 2]
    bx, by, bz = tri[1, 0], tri[1, 1], tri[1, 2]
    cx, cy, cz = tri[2, 0], tri[2, 1], tri[2, 2]
    ux, uy, uz = bx - ax, by - ay, bz - az
    vx, vy, vz = cx - ax, cy - ay, cz - az
    nx = uy * vz - uz * vy
    ny = uz * vx - ux * vz
    nz = ux * vy - uy * vx
    nn = nx * nx + ny * ny + nz * nz
    d = _segment_sq(px, py, pz, ax, ay, az, bx, by, bz)
    d = min(d, _segment_sq(px, py, pz, bx, by, bz, cx, cy, cz))
    d = min(d, _segment_sq(px, py, pz, cx, cy, cz, ax, ay, az))
    # the plane only where it is well defined (corner angles above ~1e-10 rad)
    if nn > 1e-20 * (ux * ux + uy * uy + uz * uz) * (vx * vx + vy * vy + vz * vz):
        wx, wy, wz = px - ax, py - ay, pz - az
        # barycentric coordinates of the projection (signed areas over the normal)
        b1 = ((wy * vz - wz * vy) * nx + (wz * vx - wx * vz) * ny + (wx * vy - wy * vx) * nz) / nn
        b2 = ((uy * wz - uz * wy) * nx + (uz * wx - ux * wz) * ny + (ux * wy - uy * wx) * nz) / nn
        if b1 >= 0.0 and b2 >= 0.0 and b1 + b2 <= 1.0:
            h = wx * nx + wy * ny + wz * nz
            return min(d, h * h / nn)
    return d
