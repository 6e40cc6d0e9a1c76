"""`fit_surfaces`: the primitive surface of every region, and its kind.

For every region (the faces with one label) a plane, cylinder, sphere, cone
and torus are fitted in turn (`meshseg.surface_fitting`) to the region's
vertices, each weighted by the area it stands for (a third of the area of
its faces in the region) and carrying the area-weighted mean normal of those
faces. The region's kind is the first of ``KINDS`` (plane, cylinder, cone,
sphere, torus) whose fit is within tolerance, ``"freeform"`` when none is
(docs/ALGORITHM.md, section "Surfaces").

Tolerance. Nothing is set per part: the tolerances come from

* the measured noise of the mesh: ``noise`` is the area-weighted median,
  over regions of at least 10 vertices, of the residual of their best fit
  among plane, cylinder and sphere (``rms * sqrt(n / (n - p))``), or, when
  smaller, the median residual of paraboloid fits of small patches (each
  region cut by a grid of cubes 4 edge lengths wide), which bounds the
  noise of any smooth surface;
* the tessellation: a vertex of a tessellation lies on the surface, so the
  vertex distances carry no tessellation error; a face is compared with the
  triangle its vertices make once moved onto the surface (its chord
  triangle), whose normal a perfect tessellation has exactly; and an edge
  of length L along which the normal turns by theta sags by ``L theta / 8``
  from the surface (theta the surface's turn, at most the mesh's own), the
  allowance for meshes whose vertices lie on the chords of another
  tessellation (remeshes);
* the face shapes: vertex noise s tilts a face by s / h_i per vertex
  (h_i its heights), so the RMS tilt from noise is ``noise * shape`` with
  ``shape`` the RMS over the region of sqrt(sum_i 1 / h_i^2);
* a floor for exact data: 1e-6 of the bounding-box diagonal (the
  precision of single-precision coordinates such as STL's).

A fit is within tolerance when its RMS vertex distance is at most
``floor + 2 noise + sag_rms``, its largest vertex distance at most
``floor + (3 + sqrt(2 ln n)) noise + sag_max`` (the largest of n Gaussian
residuals), and its RMS chord-normal angle at most ``2 (floor + noise)
shape``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ._validate import check_labels, check_mesh
from .geometry import face_geometry, normalise_scale
from .surface_batch import (Gathered, face_setup, fit_planes_many, gather_many, region_setup, sample_faces,
                            shapes_many)
from .surface_measures import finish_many
from .surface_measures import many as measure_many
from .surface_measures import measure as measure_surface
from .surface_fitting import KINDS, N_PARAMETERS, distances, fit, surface_normals

__all__ = ["Surfaces", "fit_surfaces", "KINDS", "SurfaceMesh"]

FLOOR_REL = 1e-6
MAX_FIT_POINTS = 2000
NOISE_MIN_VERTICES = 10
DEFLECTION = math.radians(15.0)  # a face further from its surface's normals is a facet of a polyhedron
SCREEN = 3.0  # cone and torus: closed-form estimates this far outside tolerance are not iterated
NOISE_PATCHES = 400
FIRST_KINDS = ("plane", "cylinder", "sphere")  # fitted before the noise is known (`first_fits`)
PLURAL = {"plane": "planes", "cylinder": "cylinders", "sphere": "spheres", "cone": "cones",
          "torus": "tori", "freeform": "freeform", "empty": "empty"}


@dataclass(frozen=True, eq=False)
class Surfaces:
    """The fitted surface of every region (arrays indexed by region id).

    Attributes
    ----------
    kind : (k,) str
        ``"plane"``, ``"cylinder"``, ``"sphere"``, ``"cone"``, ``"torus"``,
        ``"freeform"`` (no primitive within tolerance) or ``"empty"`` (a
        label no face has).
    rms_distance, max_distance : (k,) float64
        RMS (area-weighted) and largest distance of the region's vertices to
        the surface, in mesh units. For freeform regions, to the closest
        primitive tried.
    rms_distance_rel, max_distance_rel : (k,) float64
        The same divided by the bounding-box diagonal.
    rms_angle : (k,) float64
        RMS (area-weighted) angle in degrees between face normals and the
        surface's normals (as lines).
    fit_ratio : (k,) float64
        The largest of the three measures over its tolerance: <= 1 is within
        tolerance.
    noise, normal_noise : float
        The measured noise the tolerances were derived from (mesh units,
        degrees).
    diagonal : float
        Bounding-box diagonal of the mesh.
    """

    kind: np.ndarray
    rms_distance: np.ndarray
    max_distance: np.ndarray
    rms_distance_rel: np.ndarray
    max_distance_rel: np.ndarray
    rms_angle: np.ndarray
    fit_ratio: np.ndarray
    noise: float
    normal_noise: float
    diagonal: float
    _parameters: tuple = field(repr=False)

    def __len__(self):
        return int(self.kind.shape[0])

    def rescaled(self, exponent):
        """The same surfaces for the mesh scaled by ``2**exponent`` (exact):
        distances, points, radii, offsets, the noise and the diagonal scale;
        directions, angles, ratios and relative distances stay."""
        e = int(exponent)
        if not e:
            return self
        return replace(self, rms_distance=np.ldexp(self.rms_distance, e), max_distance=np.ldexp(self.max_distance, e),
                       noise=math.ldexp(self.noise, e), diagonal=math.ldexp(self.diagonal, e),
                       _parameters=tuple(_in_units(par, e) for par in self._parameters))

    def parameters(self, region) -> dict:
        """The surface parameters of `region` (copies).

        plane: ``normal`` (unit, agreeing with the faces), ``offset``
        (``normal . x = offset``); cylinder: ``axis`` (unit), ``point`` (on
        the axis, nearest the region's centroid), ``radius``; sphere:
        ``center``, ``radius``; cone: ``apex``, ``axis`` (unit, from the apex
        into the cone), ``half_angle`` (radians); torus: ``axis``,
        ``center``, ``major_radius``, ``minor_radius``. Freeform regions give
        ``{"closest": kind, ...}`` with the closest primitive's parameters;
        empty ones ``{}``.
        """
        region = int(region)
        if not 0 <= region < len(self):
            raise IndexError(f"region {region} out of range 0..{len(self) - 1}")
        return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in self._parameters[region].items()}

    def counts(self) -> dict:
        """Regions per kind, in the order of `KINDS` then freeform."""
        out = {}
        for kind in KINDS + ("freeform",):
            n = int(np.count_nonzero(self.kind == kind))
            if n:
                out[kind] = n
        return out

    def summary(self) -> str:
        """For example ``"41 planes, 12 cylinders, 2 cones"``."""
        parts = []
        for kind, n in self.counts().items():
            name = kind if n == 1 else PLURAL[kind]
            if kind == "freeform":
                name = "freeform"
            parts.append(f"{n:,} {name}")
        return ", ".join(parts) if parts else "no regions"

    def records(self):
        """One plain dict per region (kind, measures, parameters as lists)."""
        out = []
        for r in range(len(self)):
            par = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self._parameters[r].items()}
            out.append({
                "region": r,
                "kind": str(self.kind[r]),
                "rms_distance": float(self.rms_distance[r]),
                "max_distance": float(self.max_distance[r]),
                "rms_distance_rel": float(self.rms_distance_rel[r]),
                "max_distance_rel": float(self.max_distance_rel[r]),
                "rms_angle": float(self.rms_angle[r]),
                "parameters": par,
            })
        return out


class SurfaceMesh:
    """Per-face and per-vertex data the fits share, and the tolerances."""

    def __init__(self, vertices, faces, normals=None, areas=None, degenerate=None):
        self.vertices = vertices
        self.faces = faces
        if normals is None:
            normals, areas, degenerate = face_geometry(vertices, faces)
        self.normals = normals
        self.areas = areas
        self.degenerate = degenerate
        self.fw = np.where(degenerate, 0.0, areas)  # weight of a face's normal
        self.centroids, self.edge_sq, self.edge_max = face_setup(vertices, faces)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        self.diagonal = float(np.linalg.norm(hi - lo))
        self.floor = FLOOR_REL * self.diagonal
        self.noise = 0.0
        self.normal_noise = 0.0
        self._gather = None

    # -- region data ---------------------------------------------------------

    def gather_arrays(self):
        """(faces, areas, fw, normals, slot) as the compiled gathering takes
        them; `slot` is its scratch, one -1 per vertex (made once)."""
        if self._gather is None:
            nv = self.vertices.shape[0]
            self._gather = (np.ascontiguousarray(self.faces, dtype=np.int64),
                            np.ascontiguousarray(self.areas, dtype=np.float64),
                            np.ascontiguousarray(self.fw, dtype=np.float64),
                            np.ascontiguousarray(self.normals, dtype=np.float64),
                            np.full(nv, -1, dtype=np.int64))
        return self._gather

    def gather(self, fidx):
        """Vertices (ids ascending, weights, unit normals) and local faces of
        the faces `fidx`: `gather_reference`, compiled (`surface_batch`)."""
        fidx = np.ascontiguousarray(fidx, dtype=np.int64)
        g = gather_many(self, fidx, np.array([0, fidx.shape[0]], dtype=np.int64))
        return g.vid, g.w, g.nrm, g.tri

    def gather_reference(self, fidx):
        """`gather` in numpy (one ``unique`` of the corners and ``bincount``s)."""
        corners = self.faces[fidx].ravel()
        vid, inv = np.unique(corners, return_inverse=True)
        a3 = np.repeat(self.areas[fidx] / 3.0, 3)
        w = np.bincount(inv, weights=a3, minlength=vid.shape[0])
        fn = np.repeat(self.normals[fidx] * self.fw[fidx, None], 3, axis=0)
        nrm = np.stack([np.bincount(inv, weights=fn[:, j], minlength=vid.shape[0]) for j in range(3)], axis=1)
        length = np.linalg.norm(nrm, axis=1)
        nrm = nrm / np.where(length > 0, length, 1.0)[:, None]
        if not (w > 0).any():  # all faces without area: count the vertices alike
            w = np.ones_like(w)
        return vid, w, nrm, inv.reshape(-1, 3)


    # -- noise ---------------------------------------------------------------

    def set_noise(self, fits, regions, labels):
        """Set `noise` and `normal_noise` from first fits of the regions.

        `fits[r]` maps kinds to (parameters, measures). For every region of at
        least ``NOISE_MIN_VERTICES`` vertices, its best fit among the kinds
        tried (plane, cylinder, sphere) leaves the residual
        ``rms * sqrt(n / (n - p))`` (n vertices, p parameters): on a region
        that is one of these primitives, the noise alone. The noise is the
        area-weighted median over regions, so a minority of area that is no
        such primitive (cones, tori, freeform, regions across two surfaces)
        does not move it; `normal_noise` is the RMS chord-normal angle of the
        same fits, by the same median.
        """
        res_d, res_n, wts = [], [], []
        for fidx, cand in zip(regions, fits):
            if not cand:
                continue
            n = cand["_n"]
            if n < NOISE_MIN_VERTICES:
                continue
            best = None
            for kind, val in cand.items():
                if kind.startswith("_") or val[0] is None:
                    continue
                par, m = val
                r = m[0] * math.sqrt(n / (n - N_PARAMETERS[kind]))
                if best is None or r < best[0]:
                    best = (r, m[2])
            if best is None:
                continue
            res_d.append(best[0])
            res_n.append(best[1])
            wts.append(float(self.areas[fidx].sum()))
        noise = (_weighted_median(np.array(res_d), np.array(wts)),
                 _weighted_median(np.array(res_n), np.array(wts))) if wts else None
        local = self.patch_noise(labels)
        if noise is None or (local is not None and local[0] < noise[0]):
            noise = local
        if noise is not None:
            self.noise, self.normal_noise = noise

    def patch_noise(self, labels):
        """Noise and normal noise from paraboloid fits of small patches.

        Each region is cut into patches by a grid of cubes of side 4 RMS edge
        lengths (patches stay within a region, so never cross a crease);
        patches of at least 10 vertices (at most ``NOISE_PATCHES`` of them,
        every k-th in grid order) get the least-squares height field ``h =
        a u^2 + b uv + c v^2 + d u + e v + f`` over their best plane. A
        smooth surface is its osculating paraboloid up to third-order terms
        over a small patch, so the residual (times sqrt(n / (n - 6))) bounds
        the noise from above whatever the kind of surface; on a coarse
        tessellation it overestimates it. Returns the area-weighted medians
        (None when no patch qualifies).
        """
        fa = self.areas
        total = float(fa.sum())
        if labels.size == 0 or not total > 0:
            return None
        cell = 4.0 * math.sqrt(float(fa @ self.edge_sq) / total)
        if not cell > 0:
            return None
        lo = self.vertices.min(axis=0)
        ijk = np.floor((self.centroids - lo) / cell).astype(np.int64)
        dims = ijk.max(axis=0) + 1
        key = ((labels * dims[0] + ijk[:, 0]) * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
        _, chunk = np.unique(key, return_inverse=True)
        chunk = chunk.ravel()
        n_chunks = int(chunk.max()) + 1
        sizes = np.bincount(chunk, minlength=n_chunks)
        big = np.flatnonzero(sizes >= 6)
        if big.shape[0] > NOISE_PATCHES:
            big = big[:: int(math.ceil(big.shape[0] / NOISE_PATCHES))]
        order = np.argsort(chunk, kind="stable")
        bounds = np.searchsorted(chunk[order], np.arange(n_chunks + 1))
        res_d, res_n, wts = [], [], []
        sizes_big = bounds[big + 1] - bounds[big]
        poff = np.concatenate([[0], np.cumsum(sizes_big)])
        pfaces = order[np.repeat(bounds[big] - poff[:-1], sizes_big) + np.arange(poff[-1])]
        g = gather_many(self, pfaces, poff)
        for i in range(big.shape[0]):
            fidx, vid, w, nrm, tri = g.region(i)
            if vid.shape[0] < NOISE_MIN_VERTICES:
                continue
            out = _paraboloid_residuals(self.vertices[vid], w, tri, self.normals[fidx], self.fw[fidx])
            if out is None:
                continue
            res_d.append(out[0])
            res_n.append(out[1])
            wts.append(float(fa[fidx].sum()))
        if not wts:
            return None
        return _weighted_median(np.array(res_d), np.array(wts)), _weighted_median(np.array(res_n), np.array(wts))

    # -- fitting a region ----------------------------------------------------

    def measure(self, kind, par, fidx, vid, w, nrm, tri):
        """RMS and largest vertex distance, RMS chord-normal angle (radians),
        the tessellation allowances (RMS and largest chord sag), and the
        largest angle between a face's normal and the surface's at one of its
        corners (radians): `meshseg.surface_measures.measure`, the compiled
        form of `measure_reference`."""
        return measure_surface(kind, par, self.vertices, vid, w, nrm, tri, fidx,
                               self.normals, self.areas, self.degenerate)

    def measure_reference(self, kind, par, fidx, vid, w, nrm, tri):
        """`measure` in numpy, array by array (the reference of the kernel)."""
        pts = self.vertices[vid]
        sd = distances(kind, par, pts)
        d = np.abs(sd)
        rms_d = math.sqrt(float(w @ (d * d)) / float(w.sum()))
        max_d = float(d.max())
        sn = surface_normals(kind, par, pts)
        good = ~self.degenerate[fidx]
        rms_a = 0.0
        if good.any():
            # the face normal against the normal of the triangle its vertices
            # make once moved onto the surface: exact for any tessellation
            proj = pts - sd[:, None] * sn
            t = proj[tri[good]]
            cn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
            cl = np.linalg.norm(cn, axis=1)
            c = np.abs(np.einsum("ij,ij->i", cn, self.normals[fidx[good]])) / np.where(cl > 0, cl, 1.0)
            ang = np.arccos(np.clip(c, 0.0, 1.0))
            ang[cl == 0] = 0.0
            fa = self.areas[fidx[good]]
            rms_a = math.sqrt(float(fa @ (ang * ang)) / max(float(fa.sum()), 1e-300))
        # chord sag of every edge: L theta / 8, theta the turn of the normal
        # along it: the surface's, but at most the mesh's own (vertex normals)
        a, b = tri, np.roll(tri, -1, axis=1)
        length = np.linalg.norm(pts[a] - pts[b], axis=2)
        th_s = np.arccos(np.clip(np.abs(np.einsum("ijk,ijk->ij", sn[a], sn[b])), 0.0, 1.0))
        th_m = np.arccos(np.clip(np.abs(np.einsum("ijk,ijk->ij", nrm[a], nrm[b])), 0.0, 1.0))
        sag = length * np.minimum(th_s, th_m) / 8.0
        # how far each face's normal is from the surface's at its own corners
        dev = 0.0
        if good.any():
            fn = self.normals[fidx[good]]
            cc = np.abs(np.einsum("ijk,ik->ij", sn[tri[good]], fn))
            dev = float(np.arccos(np.clip(cc.min(), 0.0, 1.0)))
        return rms_d, max_d, rms_a, math.sqrt(float(np.mean(sag * sag))), float(sag.max()), dev

    def ratio(self, n, shape, rms_d, max_d, rms_a, sag_rms, sag_max, dev):
        """The largest of the three measures over its tolerance.

        `shape` is the region's RMS of sqrt(sum_i 1 / h_i^2) over its faces
        (h_i the heights of a face): a vertex displaced by s along the normal
        tilts a face by s / h_i, so independent vertex noise of RMS `noise`
        tilts the faces by ``noise * shape`` RMS (exactly, to first order).
        """
        tol_rms = self.floor + 2.0 * self.noise + sag_rms
        tol_max = self.floor + (3.0 + math.sqrt(2.0 * math.log(max(n, 2)))) * self.noise + sag_max
        tol_ang = 2.0 * (self.floor + self.noise) * shape
        tol_dev = DEFLECTION + (3.0 + math.sqrt(2.0 * math.log(max(n, 2)))) * (self.floor + self.noise) * shape
        return max(_over(rms_d, tol_rms), _over(max_d, tol_max), _over(rms_a, tol_ang), _over(dev, tol_dev))

    def ratio_many(self, n, shape, rms_d, max_d, rms_a, sag_rms, sag_max, dev):
        """`ratio` of arrays of regions."""
        n = np.asarray(n, dtype=np.float64)
        shape = np.asarray(shape, dtype=np.float64)
        spread = 3.0 + np.sqrt(2.0 * np.log(np.maximum(n, 2)))
        tol_rms = self.floor + 2.0 * self.noise + sag_rms
        tol_max = self.floor + spread * self.noise + sag_max
        tol_ang = 2.0 * (self.floor + self.noise) * shape
        tol_dev = DEFLECTION + spread * (self.floor + self.noise) * shape
        return np.maximum.reduce([_over_many(rms_d, tol_rms), _over_many(max_d, tol_max),
                                  _over_many(rms_a, tol_ang), _over_many(dev, tol_dev)])

    def prepare(self, fidx, gathered=None):
        """What the fits of the faces `fidx` need (gathered once, or given as
        `gathered`, the (vid, w, nrm, tri) of `gather`): the full vertex
        data, a sample of it for fitting and screening (every k-th vertex by
        id, and the faces whose smallest vertex is among them: the same
        whatever the order of the faces), the RMS edge length, the shape
        factor (see `ratio`) and a memo of what the fits compute once for
        all kinds (the sample's normal turn)."""
        vid, w, nrm, tri = self.gather(fidx) if gathered is None else gathered
        _, areas, fw, _, _ = self.gather_arrays()
        fidx = np.ascontiguousarray(fidx, dtype=np.int64)
        ebar, shape = region_setup(fidx, areas, self.edge_sq, fw)
        full = (fidx, vid, w, nrm, tri)
        if vid.shape[0] <= MAX_FIT_POINTS:
            return full, full, ebar, shape, {}
        step = int(math.ceil(vid.shape[0] / MAX_FIT_POINTS))
        fsel, used, new = sample_faces(np.ascontiguousarray(tri, dtype=np.int64), vid.shape[0], step)
        sample = (fidx[fsel], vid[used], w[used], nrm[used], new[tri[fsel]])
        return full, sample, ebar, shape, {}

    def fit_kind(self, kind, prep, first=False, screen_all=False):
        """(parameters, measures on the sample) of one kind, or (None, None).

        `first`: a first fit (`first_fits`, made before the noise is known),
        whose Huber scale is floored at `floor` alone. `screen_all`: screen
        the closed-form estimates of cylinders and spheres too (as those of
        cones and tori always are)."""
        (fidx, vid, _, _, _), (sf, svid, sw, snrm, stri) = prep[:2]
        if kind != "plane" and (fidx.shape[0] <= 2 or vid.shape[0] < N_PARAMETERS[kind] + 1):
            return None, None
        screen = None
        if kind in ("cone", "torus") or (screen_all and kind != "plane"):
            memo = prep[4]  # the sample's turn, computed once for all kinds
            if "turn" not in memo:
                memo["turn"] = self.turn(snrm, stri)
            screen = SCREEN * (self.floor + 2.0 * self.noise + prep[2] * memo["turn"])
        floor = self.floor if first else self.floor + self.noise
        par = fit(kind, self.vertices[svid], sw, snrm, scale_floor=floor, screen=screen)
        if par is None:
            return None, None
        return par, self.measure(kind, par, sf, svid, sw, snrm, stri)

    @staticmethod
    def turn(nrm, tri):
        """RMS turn (radians) of the vertex normals along the edges, over 8:
        the mesh's own chord sag per unit edge length, which bounds the
        tessellation allowance of any fit."""
        a, b = tri, np.roll(tri, -1, axis=1)
        th = np.arccos(np.clip(np.abs(np.einsum("ijk,ijk->ij", nrm[a], nrm[b])), 0.0, 1.0))
        return math.sqrt(float(np.mean(th * th))) / 8.0 if th.size else 0.0

    def first_fits(self, fidx, kinds=FIRST_KINDS, gathered=None):
        prep = self.prepare(fidx, gathered)
        out = {"_n": int(prep[0][1].shape[0]), "_prep": prep}
        for kind in kinds:
            out[kind] = self.fit_kind(kind, prep, first=True)
        return out

    def select(self, fidx, kinds=KINDS, cache=None, force_small=True, screen_all=False):
        """(kind, parameters, rms_d, max_d, rms_angle_rad, ratio) of the faces `fidx`.

        The first kind of `kinds` within tolerance, else ("freeform", the
        closest fit's parameters with ``closest``, ...). `cache` holds fits
        already made (`first_fits`). With `force_small`, a region of one or
        two triangles is a plane whatever its fit.
        """
        prep = cache["_prep"] if cache else self.prepare(fidx)
        full, sample, _, shape = prep[:4]
        n = int(full[1].shape[0])
        small = force_small and fidx.shape[0] <= 2
        best = None
        for kind in kinds:
            if cache is not None and kind in cache:
                par, m = cache[kind]
            else:
                first = cache is not None and cache.get("_first") and kind in FIRST_KINDS
                par, m = self.fit_kind(kind, prep, first=bool(first), screen_all=screen_all)
            if par is None:
                continue
            ratio = self.ratio(n, shape, *m)
            if ratio <= 1.0 and sample is not full:
                m = self.measure(kind, par, *full)
                ratio = self.ratio(n, shape, *m)
            if small:
                ratio = min(ratio, 1.0)
            cand = (kind, par, m[0], m[1], m[2], ratio)
            if ratio <= 1.0:
                return cand
            if best is None or ratio < best[5]:
                best = cand
        if best is None:
            return ("freeform", {}, math.nan, math.nan, math.nan, math.inf)
        kind, par, rms_d, max_d, rms_a, ratio = best
        if sample is not full:
            rms_d, max_d, rms_a = self.measure(kind, par, *full)[:3]
        return ("freeform", {"closest": kind, **par}, rms_d, max_d, rms_a, ratio)


def _weighted_median(x, w):
    order = np.argsort(x, kind="stable")
    cw = np.cumsum(w[order])
    i = int(np.searchsorted(cw, 0.5 * cw[-1]))
    return float(x[order[min(i, x.shape[0] - 1)]])


def _paraboloid_residuals(p, w, tri, fn, fw):
    """RMS residual of the least-squares paraboloid height field over the
    best plane of `p`, and the RMS angle between the face normals `fn` and
    the normals of the triangles `tri` (local indices) moved onto it."""
    center = (w @ p) / w.sum()
    q = p - center
    _, vecs = np.linalg.eigh((q * w[:, None]).T @ q)
    u, v, h = q @ vecs[:, 2], q @ vecs[:, 1], q @ vecs[:, 0]
    a = np.stack([u * u, u * v, v * v, u, v, np.ones_like(u)], axis=1)
    sw = np.sqrt(w)
    coef = np.linalg.lstsq(a * sw[:, None], h * sw, rcond=None)[0]
    hf = a @ coef
    r = h - hf
    n = p.shape[0]
    rms_d = math.sqrt(float(w @ (r * r)) / float(w.sum()) * n / (n - 6))
    proj = np.stack([u, v, hf], axis=1) @ np.stack([vecs[:, 2], vecs[:, 1], vecs[:, 0]])
    t = proj[tri]
    cn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    cl = np.linalg.norm(cn, axis=1)
    cos = np.abs(np.einsum("ij,ij->i", cn, fn)) / np.where(cl > 0, cl, 1.0)
    ang = np.where(cl > 0, np.arccos(np.clip(cos, 0.0, 1.0)), 0.0)
    rms_n = math.sqrt(float(fw @ (ang * ang)) / max(float(fw.sum()), 1e-300))
    return rms_d, rms_n


def region_face_lists(labels, k):
    """The faces of each label 0..k-1 (ascending), as views into one array."""
    order, foff = region_order(labels, k)
    return [order[foff[r]:foff[r + 1]] for r in range(k)]


def region_order(labels, k):
    """Face ids sorted by label (stable) and the offsets of labels 0..k."""
    order = np.argsort(labels, kind="stable")
    return order, np.searchsorted(labels[order], np.arange(k + 1))


def measure_noise(mesh, labels, gathered=None):
    """Set `mesh.noise` from the regions of `labels` (the first pass of
    `fit_surfaces`); return the regions' face lists and first fits.

    Only regions of at least ``NOISE_MIN_VERTICES`` vertices count towards
    the noise, so only they are fitted here (the others get None).
    `gathered`: the regions' `surface_batch.gather_many`, when made already.
    """
    labels = np.asarray(labels, dtype=np.int64)
    k = int(labels.max()) + 1 if labels.size else 0
    if gathered is None:
        order, foff = region_order(labels, k)
        g = gather_many(mesh, order, foff)
    else:  # made from region_order's faces and offsets
        g = gathered
        order, foff = g.fidx, g.foff
    regions = [order[foff[r]:foff[r + 1]] for r in range(k)]
    counts = g.counts
    fits = [None] * k
    for r in np.flatnonzero(counts >= NOISE_MIN_VERTICES).tolist():
        fidx, vid, w, nrm, tri = g.region(r)
        fits[r] = mesh.first_fits(fidx, gathered=(vid, w, nrm, tri))
    mesh.set_noise(fits, regions, labels)
    return regions, fits


def small_planes(mesh, g, regions, force_small=True, first=True):
    """`SurfaceMesh.select` of the regions `regions` of `g` (at most
    ``MAX_FIT_POINTS`` vertices each) where it gives a plane, at once.

    Returns (done (q,) bool, normals, offsets, measures (6 arrays), ratios):
    ``done[i]`` where the plane of region ``regions[i]`` is within tolerance
    (or, with `force_small`, the region has one or two faces), which is then
    what `select` gives; the others need `select`. `first`: the planes are
    first fits (`SurfaceMesh.fit_kind`), as in `fit_surfaces`.
    """
    regions = np.asarray(regions, dtype=np.int64)
    sub = _subset(g, regions)
    normals, offsets, ok = fit_planes_many(mesh, sub, mesh.floor if first else mesh.floor + mesh.noise)
    pars = np.zeros((regions.shape[0], 8))
    pars[:, :3] = normals
    pars[:, 3] = offsets
    pars[~ok] = 0.0
    sums = measure_many(np.zeros(regions.shape[0], dtype=np.int64), pars, mesh.vertices, sub.vid, sub.w, sub.nrm,
                        sub.tri, sub.fidx, sub.voff, sub.foff, mesh.normals, mesh.areas, mesh.degenerate)
    m = finish_many(sums)
    shape = shapes_many(mesh, sub.fidx, sub.foff)[0]
    ratio = mesh.ratio_many(sub.counts, shape, *m)
    nfaces = np.diff(sub.foff)
    if force_small:
        ratio = np.where(nfaces <= 2, np.minimum(ratio, 1.0), ratio)
    done = ok & (ratio <= 1.0)
    return done, normals, offsets, m, ratio


def _subset(g, regions):
    """The records of some regions of `g`, renumbered 0..len(regions)-1."""
    vc = g.voff[regions + 1] - g.voff[regions]
    fc = g.foff[regions + 1] - g.foff[regions]
    voff = np.concatenate([[0], np.cumsum(vc)])
    foff = np.concatenate([[0], np.cumsum(fc)])
    vsel = np.repeat(g.voff[regions] - voff[:-1], vc) + np.arange(voff[-1])
    fsel = np.repeat(g.foff[regions] - foff[:-1], fc) + np.arange(foff[-1])
    # local vertex numbers stay local: each region's records keep their order
    return Gathered(g.vid[vsel], g.w[vsel], g.nrm[vsel], g.tri[fsel], voff, g.fidx[fsel], foff)


def fit_surfaces(vertices, faces, labels, *, _mesh=None, _exponent=0):
    """Fit a primitive surface to every region of a labelled mesh.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int, >= 0
        The region of every face (for example `Segmentation.labels` or a
        ground-truth ``.seg``); region ids are ``0..labels.max()``.

    Returns
    -------
    Surfaces
        One entry per region id: its kind (the first of plane, cylinder,
        sphere, cone, torus within the tolerance derived from the mesh's
        measured noise and tessellation, else freeform), its parameters, and
        how far the region lies from it. Regions of one or two triangles are
        planes. Deterministic.

    Raises
    ------
    ValueError, TypeError
        On a bad mesh or labels of the wrong length, dtype or sign.
    """
    if _mesh is None:
        vertices, faces = check_mesh(vertices, faces)
        labels = check_labels(labels, faces.shape[0])
        # fitted at a scale where squares cannot overflow or underflow, and
        # given back in the input's units (exact: a power of two)
        vertices, _exponent = normalise_scale(vertices)
        mesh = SurfaceMesh(vertices, faces)
    else:
        mesh = _mesh
    labels = np.asarray(labels, dtype=np.int64)
    if labels.size and labels.min() < 0:
        raise ValueError(f"labels must be >= 0, got {int(labels.min())}")
    k = int(labels.max()) + 1 if labels.size else 0
    order, foff = region_order(labels, k)
    g = gather_many(mesh, order, foff)
    regions, fits = measure_noise(mesh, labels, gathered=g)
    kind = np.empty(k, dtype="<U8")
    rms_d = np.full(k, np.nan)
    max_d = np.full(k, np.nan)
    rms_a = np.full(k, np.nan)
    ratio = np.full(k, np.nan)
    params = [{} for _ in range(k)]
    counts = g.counts
    # the small regions (no sample) that come out planes: at once
    small = np.flatnonzero((counts > 0) & (counts <= MAX_FIT_POINTS))
    done = np.zeros(k, dtype=bool)
    if small.size:
        ok, normals, offsets, m, q = small_planes(mesh, g, small)
        hit = small[ok]
        done[hit] = True
        kind[hit] = "plane"
        rms_d[hit], max_d[hit], rms_a[hit], ratio[hit] = m[0][ok], m[1][ok], np.degrees(m[2][ok]), q[ok]
        for r, nv, off in zip(hit.tolist(), normals[ok], offsets[ok].tolist()):
            params[r] = {"normal": nv, "offset": off}
    for r, fidx in enumerate(regions):
        if done[r]:
            continue
        if fidx.shape[0] == 0:
            kind[r] = "empty"
            continue
        cache = fits[r]
        if cache is None:
            f_, vid, w, nrm, tri = g.region(r)
            # the fits first_fits would have made, made when needed
            cache = {"_prep": mesh.prepare(fidx, (vid, w, nrm, tri)), "_first": True}
        kd, par, d1, d2, a1, q = mesh.select(fidx, cache=cache)
        fits[r] = None
        kind[r] = kd
        rms_d[r], max_d[r], rms_a[r], ratio[r] = d1, d2, math.degrees(a1), q
        params[r] = par
    diag = mesh.diagonal if mesh.diagonal > 0 else 1.0
    return Surfaces(
        kind=kind,
        rms_distance=rms_d,
        max_distance=max_d,
        rms_distance_rel=rms_d / diag,
        max_distance_rel=max_d / diag,
        rms_angle=rms_a,
        fit_ratio=ratio,
        noise=float(mesh.noise),
        normal_noise=math.degrees(mesh.normal_noise),
        diagonal=float(mesh.diagonal),
        _parameters=tuple(params),
    ).rescaled(int(_exponent))


_LENGTHS = ("offset", "point", "center", "apex", "radius", "major_radius", "minor_radius")


def _in_units(par, exponent):
    """Surface parameters of a mesh, for the mesh scaled by 2**exponent."""
    if not exponent:
        return par
    return {k: (np.ldexp(v, exponent) if isinstance(v, np.ndarray) else math.ldexp(v, exponent))
            if k in _LENGTHS else v for k, v in par.items()}


def _over(value, tolerance):
    """``value / tolerance``, where a zero tolerance (a mesh with no extent or
    no usable face) admits exactly zero and nothing more."""
    if tolerance > 0.0:
        return value / tolerance
    return 0.0 if value <= 0.0 else math.inf


def _over_many(value, tolerance):
    """`_over` of arrays."""
    value = np.asarray(value, dtype=np.float64)
    tolerance = np.asarray(tolerance, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = value / np.where(tolerance > 0.0, tolerance, 1.0)
    return np.where(tolerance > 0.0, out, np.where(value <= 0.0, 0.0, np.inf))
