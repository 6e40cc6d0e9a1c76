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

import numpy as np

__all__ = [
    "SLIVER_TOL",
    "TINY_TOL",
    "face_geometry",
    "pair_dots",
]

SLIVER_TOL = 1e-10
TINY_TOL = 1e-12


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
    a = vertices[faces[:, 0]]
    e1 = vertices[faces[:, 1]] - a
    e2 = vertices[faces[:, 2]] - a
    cross = np.cross(e1, e2)
    twice_area = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    e3 = e2 - e1
    longest_sq = np.maximum(
        np.maximum(np.einsum("ij,ij->i", e1, e1), np.einsum("ij,ij->i", e2, e2)),
        np.einsum("ij,ij->i", e3, e3),
    )
    diag = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    degenerate = (twice_area <= SLIVER_TOL * longest_sq) | (
        longest_sq <= (TINY_TOL * diag) ** 2
    )
    normals = np.zeros_like(cross)
    ok = ~degenerate
    normals[ok] = cross[ok] / twice_area[ok, None]
    return normals, 0.5 * twice_area, degenerate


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
