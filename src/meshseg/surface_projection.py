"""Projection of curved regions onto their fitted primitives
(``meshseg.simplify(..., project="surfaces")``).

A region that `meshseg.fit_surfaces` finds to be a cylinder, cone, sphere
or torus within its tolerance, with an RMS vertex distance of at most
`FIT_RMS` times the measured noise (the primitive explains all but the
noise), and that the planar rule did not flatten, is *projected*: it keeps
its triangles, but

* every vertex of it off the region boundaries moves to the nearest point of
  the primitive (a Gauss-Newton step on the signed distance: ``x - d(x)
  n(x)``, repeated `STEPS` times, exact for spheres, cylinders and tori),
  unless it is more than `OUTLIER` times the noise from it (a vertex of
  another surface that the segmentation put in this region);
* a boundary vertex all of whose regions are flattened planes or projected
  primitives moves to the point nearest to it where the signed distances to
  all its regions' surfaces are least squares (`STEPS` Gauss-Newton steps,
  each the minimum-norm solution of the linearised system, directions the
  surfaces do not constrain left free, as the planar rule does): onto the
  intersection curve of a plane and a cylinder, the corner of three
  surfaces, and so on; a move longer than `OUTLIER` times the noise is not
  made. Both regions beside a boundary use the same moved vertex, so no
  crack opens;
* a boundary vertex of a region that keeps its triangles unmoved (a
  freeform one) stays where it is;
* every move is at most ``tolerance`` (a longer one is shortened);
* a triangle of a projected region that would face against its input
  triangle (no positive dot product) puts its three vertices back, until
  none does (`Primitives.untangle`); a region still failing that check at
  the end is not projected and the simplification is done again.

Noise is thereby removed from projected regions: their vertices lie on the
fitted surface, which is about ``noise / sqrt(n)`` from the true one.
"""

from __future__ import annotations

import numpy as np

from meshseg.surface_fitting import distances, surface_normals

__all__ = ["Primitives", "PRIMITIVES", "STEPS"]

PRIMITIVES = ("cylinder", "cone", "sphere", "torus")
"""The fitted kinds a region is projected onto."""
STEPS = 4
"""Gauss-Newton steps of every projection."""
FIT_RMS = 1.25
"""A region is projected when its fit's RMS vertex distance is at most this many
times the measured noise (`Surfaces.noise`): the primitive explains all but the noise."""
OUTLIER = 4.0
"""A vertex farther than this many times the noise from its region's primitive
is taken to belong to another surface and is not projected."""


class Primitives:
    """The fitted primitive of every projected region and the moves onto them."""

    def __init__(self, surfaces, k):
        self.kind = {}
        self.par = {}
        self.plane = np.zeros(k, dtype=bool)
        self.fitted = np.zeros(k, dtype=bool)
        self.freeform = np.zeros(k, dtype=bool)
        self.noise = float(surfaces.noise)
        for r in range(min(k, len(surfaces))):
            kd = str(surfaces.kind[r])
            tight = surfaces.rms_distance[r] <= FIT_RMS * self.noise
            if kd == "plane":
                self.plane[r] = True
            elif kd == "freeform":
                self.freeform[r] = True
            elif kd in PRIMITIVES and tight:
                self.fitted[r] = True
                self.kind[r] = kd
                self.par[r] = surfaces.parameters(r)

    def flat(self, plane_rms, plane_max, n_faces):
        """Regions that may be flattened: fitted planes, and freeform regions
        whose least-squares plane is about as far as noise alone puts it: RMS
        distance `plane_rms` at most `FIT_RMS` times the noise and largest
        distance `plane_max` at most twice ``(3 + sqrt(2 ln n))`` times it
        (the largest of n Gaussian residuals; n the region's vertex count,
        about half its `n_faces`; twice, for boundary vertices on the far
        side of a crease). Strong noise fails the fits' normal-angle test on
        true planes; a plane that took a few triangles of a neighbouring
        fillet has them farther."""
        n = np.maximum(n_faces / 2.0, 2.0)
        bound = 2.0 * (3.0 + np.sqrt(2.0 * np.log(n))) * self.noise
        noisy = (plane_rms <= FIT_RMS * self.noise) & (plane_max <= bound)
        return self.plane | (self.freeform & noisy)

    def surface(self, r, x):
        """(signed distance, unit normal) of the points `x` to region r's primitive."""
        return distances(self.kind[r], self.par[r], x), surface_normals(self.kind[r], self.par[r], x)

    def interior(self, v, f, lab, projected, on_chain, tol):
        """Positions with the vertices of projected regions off every chain on
        their primitive (a vertex of one region only)."""
        pos = v.copy()
        for r in np.flatnonzero(projected):
            t = f[lab == r]
            ids = np.unique(t)
            ids = ids[~on_chain[ids]]
            d0, _ = self.surface(r, v[ids])
            ids = ids[np.abs(d0) <= OUTLIER * self.noise]
            if ids.size == 0:
                continue
            x = v[ids].copy()
            for _ in range(STEPS):
                d, n = self.surface(r, x)
                x = x - d[:, None] * n
            pos[ids] = _shorten(v[ids], x, tol)
        return pos

    def move(self, v, uniq, ids, regions, pn, pd, planar_only, lsq, tol):
        """Boundary vertices `uniq` (incidences ``ids`` into it, ``regions``)
        moved to the least-squares point of their regions' surfaces (planes
        ``pn . x = pd`` or primitives); `lsq` is the planar rule's solver."""
        x = v[uniq].copy()
        prim = self.fitted[regions]
        for step in range(STEPS):
            g = pn[regions].copy()
            d = np.einsum("ij,ij->i", g, x[ids]) - pd[regions]
            for r in np.unique(regions[prim]):
                s = prim & (regions == r)
                d[s], g[s] = self.surface(int(r), x[ids[s]])
            off = np.einsum("ij,ij->i", g, x[ids]) - d
            delta, _ = lsq(x, ids, np.arange(ids.size), g, off, uniq.size)
            if step > 0:
                delta[planar_only] = 0.0
            x = x + delta
        x = _shorten(v[uniq], x, tol)
        far = ~planar_only & (np.linalg.norm(x - v[uniq], axis=1) > OUTLIER * self.noise)
        x[far] = v[uniq][far]
        return x

    def untangle(self, v, pos, f, lab, projected):
        """`pos` with the vertices of the projected regions' triangles that
        turned against their input triangles put back, until none does."""
        pos = pos.copy()
        t = f[projected[lab]]
        for _ in range(20):
            turned = _turned(v, pos, t)
            if not turned.any():
                break
            back = np.unique(t[turned])
            pos[back] = v[back]
        return pos

    def faces_ok(self, v, pos, f, lab, r):
        """Region r's triangles at `pos` all face along their input triangles."""
        return not _turned(v, pos, f[lab == r]).any()


def _turned(v, pos, t):
    """Triangles `t` whose normal at `pos` has no positive dot product with the input's."""
    n0 = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    n1 = np.cross(pos[t[:, 1]] - pos[t[:, 0]], pos[t[:, 2]] - pos[t[:, 0]])
    return np.einsum("ij,ij->i", n0, n1) <= 0


def _shorten(a, b, tol):
    d = b - a
    ln = np.linalg.norm(d, axis=1)
    scale = np.where(ln > tol, tol / np.where(ln > 0, ln, 1.0), 1.0)
    return a + d * scale[:, None]
