"""Per-face geometry: unit normals, areas and degenerate faces.

A triangle is **degenerate** (it has no normal) when either

* its height over its longest edge is at most ``SLIVER_TOL`` (1e-10) times
  that edge, so the direction of its cross product is set by rounding
  rather than by the geometry (this includes collinear and repeated
  vertices), or
* its longest edge is at most ``TINY_TOL`` (1e-12) times the diagonal of
  the mesh's bounding box, so its edges are at the rounding level of the
  coordinates themselves.

Well-shaped slivers (CAD tessellations are full of them) are kept: a
triangle 1e-6 high over a unit edge still has a trustworthy normal.
"""

from __future__ import annotations

import math

import numpy as np
from ._jit import njit

from ._validate import canonical

__all__ = [
    "SLIVER_TOL",
    "TINY_TOL",
    "face_geometry",
    "normalise_scale",
    "pair_dots",
]

SLIVER_TOL = 1e-10
TINY_TOL = 1e-12


def normalise_scale(vertices):
    """`vertices` scaled by a power of two so that the largest magnitude
    lies in [0.5, 1), and that power's exponent ``e`` (``vertices ==
    ldexp(result, e)``).

    The scaling is exact (only the exponents change; nothing underflows
    unless the input spans more than about 2**1000 itself), so every
    normal, every angle and every relative threshold comes out as for the
    unscaled input, bit for bit, while squares and cross products of the
    coordinates can no longer overflow or underflow: a mesh at 1e300 or
    1e-300 segments as it does at 1. (Translating to the bounding-box
    centre as well would round the coordinates.)
    """
    if vertices.size == 0:
        return vertices, 0
    lo, hi = bounding_box(vertices)
    biggest = max(float(np.abs(lo).max()), float(np.abs(hi).max()))
    if biggest == 0.0:
        return vertices, 0
    e = math.frexp(biggest)[1]
    if e == 0:
        return vertices, 0
    return np.ldexp(vertices, -e), e


def face_geometry(vertices, faces):
    """Unit normals, areas and the degenerate mask of every face.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    normals : (m, 3) float64
        Unit normals by the right-hand rule; rows of degenerate faces are 0.
    areas : (m,) float64
        Triangle areas (those of degenerate faces are kept as computed).
    degenerate : (m,) bool
        Faces without a usable normal (see the module notes).
    """
    vertices = canonical(vertices, np.float64)
    faces = canonical(faces, np.int64)
    if faces.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros(0), np.zeros(0, dtype=bool)
    lo, hi = bounding_box(vertices)
    with np.errstate(over="ignore"):  # (callers that normalise never overflow)
        diag = float(np.linalg.norm(hi - lo))
    return _face_geometry(vertices, faces, (TINY_TOL * diag) ** 2)


@njit(cache=True)
def bounding_box(vertices):
    """Columnwise min and max of (n, 3) float64 `vertices` (n >= 1), in one
    pass (numpy's reductions along axis 0 of an (n, 3) array are ~10x slower)."""
    lo = vertices[0].copy()
    hi = vertices[0].copy()
    for i in range(1, vertices.shape[0]):
        for j in range(3):
            x = vertices[i, j]
            if x < lo[j]:
                lo[j] = x
            if x > hi[j]:
                hi[j] = x
    return lo, hi


@njit(cache=True)
def _face_geometry(vertices, faces, tiny_sq):
    # One pass over the faces. From the face's first corner in coordinate
    # order, the rounding is that of ``np.cross``, ``einsum("ij,ij->i", x,
    # x)`` (which sums a row as (x0^2 + x2^2) + x1^2) and a true division by
    # the length.
    m = faces.shape[0]
    normals = np.zeros((m, 3))
    areas = np.empty(m)
    degenerate = np.empty(m, dtype=np.bool_)
    for i in range(m):
        a = faces[i, 0]
        b = faces[i, 1]
        c = faces[i, 2]
        # Start at the corner with the smallest coordinates (x, then y, then
        # z), keeping the winding: the rounding of the cross product then
        # does not depend on which corner the face lists first, nor on the
        # vertex numbering, so rotated faces and renumbered vertices give
        # the same normals bit for bit.
        if _before(vertices, b, a) and not _before(vertices, c, b):
            a, b, c = b, c, a
        elif _before(vertices, c, a) and _before(vertices, c, b):
            a, b, c = c, a, b
        a0 = vertices[a, 0]
        a1 = vertices[a, 1]
        a2 = vertices[a, 2]
        e10 = vertices[b, 0] - a0
        e11 = vertices[b, 1] - a1
        e12 = vertices[b, 2] - a2
        e20 = vertices[c, 0] - a0
        e21 = vertices[c, 1] - a1
        e22 = vertices[c, 2] - a2
        c0 = e11 * e22 - e12 * e21
        c1 = e12 * e20 - e10 * e22
        c2 = e10 * e21 - e11 * e20
        twice = math.sqrt((c0 * c0 + c2 * c2) + c1 * c1)
        e30 = e20 - e10
        e31 = e21 - e11
        e32 = e22 - e12
        l1 = (e10 * e10 + e12 * e12) + e11 * e11
        l2 = (e20 * e20 + e22 * e22) + e21 * e21
        l3 = (e30 * e30 + e32 * e32) + e31 * e31
        longest = max(max(l1, l2), l3)
        deg = twice <= SLIVER_TOL * longest or longest <= tiny_sq
        degenerate[i] = deg
        areas[i] = 0.5 * twice
        if not deg:
            normals[i, 0] = c0 / twice
            normals[i, 1] = c1 / twice
            normals[i, 2] = c2 / twice
    return normals, areas, degenerate


@njit(cache=True, inline="always", helper=True)
def _before(vertices, p, q):
    """Whether vertex p's coordinates come before q's (lexicographically)."""
    for j in range(3):
        if vertices[p, j] != vertices[q, j]:
            return vertices[p, j] < vertices[q, j]
    return False


def pair_dots(normals, pairs, *, unoriented=False):
    """Dot products of the unit normals of each face pair.

    The dot is ``a0*b0 + a1*b1 + a2*b2`` evaluated left to right, exactly as
    the jitted kernels evaluate it. This one function defines the pair angle used everywhere (stage 1, its
    reference implementation and the tests): ``ang(a, b) <= d`` is evaluated
    as ``dot(a, b) >= cos(d)``, with ``|dot|`` when `unoriented`.

    Parameters
    ----------
    normals : (m, 3) float64
    pairs : (k, 2) int64
    unoriented : bool

    Returns
    -------
    (k,) float64
    """
    a = normals[pairs[:, 0]]
    b = normals[pairs[:, 1]]
    # Written out term by term, in the order the jitted kernels use, so that
    # every implementation rounds the same way and ties compare equal.
    d = a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]
    if unoriented:
        np.abs(d, out=d)
    return d
