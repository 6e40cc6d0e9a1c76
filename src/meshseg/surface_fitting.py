"""Least-squares fits of one primitive surface to one set of points.

Every fit takes the points `p` (n, 3), their weights `w` (n,) (the area each
point stands for) and their unit normals `nrm` (n, 3), and returns the
parameters as a dict (see `meshseg.surfaces.Surfaces.parameters`). The fits
work in a frame centred on the weighted centroid and scaled by the weighted
RMS radius of the points, so their tolerances are scale-free:

* plane: weighted principal component analysis (the exact total least
  squares plane), then iteratively reweighted (Huber) passes;
* sphere: the algebraic fit ``|p|^2 = 2 c.p + d`` (linear), then
  Gauss-Newton on the geometric distance ``|p - c| - r``;
* cylinder: the axis is the direction most orthogonal to the normals (the
  smallest eigenvector of their scatter), the axis point the least-squares
  meeting point of the normal lines projected onto the plane across the
  axis, the radius their mean distance; then Gauss-Newton on
  ``|(p - c) x a| - r`` over axis, point and radius;
* cone and torus (surfaces of revolution): the axis is the line that meets
  every normal line best (a linear line complex: the smallest eigenvector of
  a 6x6 Plücker form, Pottmann & Randrup 1998); the profile in the
  (distance from axis, height) half-plane is then a line (cone) or a circle
  (torus), fitted in 2-D; then Levenberg-Marquardt over all parameters.

Gauss-Newton steps are iteratively reweighted with Huber's weights (k =
1.345) at the scale ``max(1.4826 MAD, scale_floor)``, so that a few stray
points (a vertex of the next patch) do not pull the fit. Everything is
deterministic: no sampling. The fits run compiled
(`meshseg.surface_fit_kernels`); their numpy form is the test suite's
reference.
"""

from __future__ import annotations

import math

import numpy as np

from .surface_fit_kernels import HUBER_K, fit_packed
from .surface_measures import KIND_CODES, unpack

__all__ = ["KINDS", "N_PARAMETERS", "fit", "distances", "surface_normals", "principal_curvature"]

KINDS = ("plane", "cylinder", "cone", "sphere", "torus")
N_PARAMETERS = {"plane": 3, "sphere": 4, "cylinder": 5, "cone": 6, "torus": 7}


# ----------------------------------------------------------------------------
# geometry of each kind: signed distance and unit normal


def _radial(q, axis):
    h = q @ axis
    rv = q - h[:, None] * axis
    rho = np.sqrt(np.einsum("ij,ij->i", rv, rv))
    return h, rv, rho


def distances(kind, par, p):
    """Signed distance of points `p` (n, 3) to the surface `par` of `kind`."""
    if kind == "plane":
        return p @ par["normal"] - par["offset"]
    if kind == "sphere":
        return np.linalg.norm(p - par["center"], axis=1) - par["radius"]
    if kind == "cylinder":
        _, _, rho = _radial(p - par["point"], par["axis"])
        return rho - par["radius"]
    if kind == "cone":
        a = par["half_angle"]
        h, _, rho = _radial(p - par["apex"], par["axis"])
        # distance to the nappe around +axis (exact on that side of the apex)
        return rho * math.cos(a) - h * math.sin(a)
    if kind == "torus":
        h, _, rho = _radial(p - par["center"], par["axis"])
        return np.hypot(rho - par["major_radius"], h) - par["minor_radius"]
    raise ValueError(f"unknown surface kind {kind!r}")


def surface_normals(kind, par, p):
    """Unit normals of the surface at the points nearest to `p` (n, 3)."""
    n = p.shape[0]
    if kind == "plane":
        return np.broadcast_to(par["normal"], (n, 3)).copy()
    if kind == "sphere":
        return _unit(p - par["center"])
    if kind == "cylinder":
        _, rv, _ = _radial(p - par["point"], par["axis"])
        return _unit(rv)
    if kind == "cone":
        a = par["half_angle"]
        _, rv, _ = _radial(p - par["apex"], par["axis"])
        return _unit(math.cos(a) * _unit(rv) - math.sin(a) * par["axis"])
    if kind == "torus":
        h, rv, rho = _radial(p - par["center"], par["axis"])
        e = _unit(rv)
        return _unit((rho - par["major_radius"])[:, None] * e + h[:, None] * par["axis"])
    raise ValueError(f"unknown surface kind {kind!r}")


def principal_curvature(kind, par, p):
    """Largest absolute principal curvature of the surface near `p` (an upper
    bound over the points), for the tessellation allowance."""
    if kind == "plane":
        return 0.0
    if kind in ("sphere", "cylinder"):
        return 1.0 / par["radius"]
    if kind == "cone":
        _, _, rho = _radial(p - par["apex"], par["axis"])
        rmin = float(rho.min()) if rho.size else 0.0
        return math.cos(par["half_angle"]) / max(rmin, 1e-300)
    if kind == "torus":
        return 1.0 / par["minor_radius"]
    raise ValueError(f"unknown surface kind {kind!r}")


def _unit(x):
    length = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.where(length > 0, length, 1.0)


def fit(kind, p, w, nrm, scale_floor=0.0, screen=None):
    """Fit a primitive of `kind` to weighted points with normals.

    Parameters
    ----------
    kind : one of `KINDS`
    p : (n, 3) float64
    w : (n,) float64, positive
    nrm : (n, 3) float64 unit normals at the points
    scale_floor : float
        Smallest residual scale of the Huber weights, in the units of `p`
        (the expected noise; 0 for exact data).
    screen : float, optional
        Give up (None) when the closed-form estimate's RMS distance is above
        this (in the units of `p`), before the iterations (all kinds but
        the plane); the estimate of a surface of that kind is close, and
        iterating costs most of the fit.

    Returns
    -------
    dict or None
        The parameters in the units of `p` (None when the points cannot
        determine them, for example collinear points).
    """
    if kind not in KIND_CODES:
        raise ValueError(f"unknown surface kind {kind!r}")
    if p.shape[0] == 0:
        return None
    ok, vec = fit_packed(KIND_CODES[kind], p, w, nrm, scale_floor, screen)
    return unpack(kind, vec) if ok else None
