"""Many regions at once: their vertex data and their planes.

`fit_surfaces` and surface merging handle thousands of small regions (a
noisy remesh leaves tens of thousands after stage 1, most of them one or
two triangles). Fitting them one by one costs a millisecond of Python each;
here the same arithmetic runs over all of them in a few array passes:

* `gather_many`: every region's vertices (ascending ids), their weights (a
  third of the area of the region's faces at them) and area-weighted mean
  normals, and the faces in local numbering: `SurfaceMesh.gather` for all
  regions, in one compiled pass (`_gather_kernel`: a scratch slot per mesh
  vertex, kept by the `SurfaceMesh` and left as it was found, marks the
  region's vertices, each region's few are sorted; the sums run in the
  order numpy's ``bincount`` would, face by face);
* `face_setup`: the centroids, mean squared edge lengths and longest edges
  of all faces, one compiled pass;
* `fit_planes_many`: `surface_fitting.fit("plane", ...)` for all regions:
  the unit frame, weighted PCA (stacked 3x3 ``eigh``) and the three
  Huber-reweighted passes with per-region medians;
* `shapes_many`: the face-shape factor of `SurfaceMesh.prepare`.

A set of regions is given as face ids ``fidx`` concatenated region by region
with offsets ``foff`` (region r has ``fidx[foff[r]:foff[r+1]]``).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .surface_fitting import HUBER_K

__all__ = ["Gathered", "gather_many", "face_setup", "fit_planes_many", "shapes_many", "segment_medians"]


class Gathered:
    """Vertex records of k regions: region r owns ``voff[r]:voff[r+1]``."""

    __slots__ = ("vid", "w", "nrm", "tri", "voff", "fidx", "foff")

    def __init__(self, vid, w, nrm, tri, voff, fidx, foff):
        self.vid, self.w, self.nrm, self.tri, self.voff, self.fidx, self.foff = vid, w, nrm, tri, voff, fidx, foff

    @property
    def counts(self):
        return np.diff(self.voff)

    def region(self, r):
        """(fidx, vid, w, nrm, tri) of region r, as `SurfaceMesh.gather` gives them."""
        v0, v1 = self.voff[r], self.voff[r + 1]
        f0, f1 = self.foff[r], self.foff[r + 1]
        return self.fidx[f0:f1], self.vid[v0:v1], self.w[v0:v1], self.nrm[v0:v1], self.tri[f0:f1]


def gather_many(mesh, fidx, foff):
    """`SurfaceMesh.gather` of every region of (fidx, foff) at once."""
    fidx = np.ascontiguousarray(fidx, dtype=np.int64)
    foff = np.ascontiguousarray(foff, dtype=np.int64)
    faces, areas, fw, normals, slot = mesh.gather_arrays()
    vid, w, nrm, tri, voff = _gather_kernel(faces, fidx, foff, areas, fw, normals, slot)
    return Gathered(vid, w, nrm, tri, voff, fidx, foff)


@njit(cache=True, nogil=True)
def _gather_kernel(faces, fidx, foff, areas, fw, normals, slot):  # pragma: no cover - compiled
    # slot: one int64 per mesh vertex, -1 on entry and again on return
    k = foff.shape[0] - 1
    t = fidx.shape[0]
    vid = np.empty(3 * t, dtype=np.int64)
    tri = np.empty((t, 3), dtype=np.int64)
    voff = np.zeros(k + 1, dtype=np.int64)
    n = 0
    for r in range(k):
        start = n
        for j in range(foff[r], foff[r + 1]):
            for c in range(3):
                v = faces[fidx[j], c]
                if slot[v] < 0:
                    slot[v] = 0
                    vid[n] = v
                    n += 1
        vid[start:n] = np.sort(vid[start:n])
        for i in range(start, n):
            slot[vid[i]] = i - start
        for j in range(foff[r], foff[r + 1]):
            for c in range(3):
                tri[j, c] = slot[faces[fidx[j], c]]
        for i in range(start, n):
            slot[vid[i]] = -1
        voff[r + 1] = n
    vid = vid[:n].copy()
    w = np.zeros(n)
    nrm = np.zeros((n, 3))
    for r in range(k):
        base = voff[r]
        for j in range(foff[r], foff[r + 1]):
            f = fidx[j]
            a3 = areas[f] / 3.0
            for c in range(3):
                i = base + tri[j, c]
                w[i] += a3
                for d in range(3):
                    nrm[i, d] += normals[f, d] * fw[f]
        # a region whose faces all lack area counts its vertices alike
        if voff[r + 1] > base:
            wmax = w[base]
            for i in range(base, voff[r + 1]):
                wmax = max(wmax, w[i])
            if not wmax > 0:
                for i in range(base, voff[r + 1]):
                    w[i] = 1.0
    for i in range(n):
        ln = math.sqrt(nrm[i, 0] * nrm[i, 0] + nrm[i, 1] * nrm[i, 1] + nrm[i, 2] * nrm[i, 2])
        if ln > 0:
            for d in range(3):
                nrm[i, d] /= ln
    return vid, w, nrm, tri, voff


@njit(cache=True, nogil=True)
def region_setup(fidx, areas, edge_sq, fw):  # pragma: no cover - compiled
    """(RMS edge length, shape factor) of the faces `fidx` (`SurfaceMesh.prepare`).

    The RMS edge length is area weighted (plain where no face has area);
    the shape factor is the RMS over faces with a normal of
    ``sqrt(sum_i 1 / h_i^2) = sqrt(3 edge_sq / (4 A^2))``, weighted as the
    normals are (h_i the heights of a face, A its area).
    """
    sa = 0.0
    sae = 0.0
    se = 0.0
    num = 0.0
    den = 0.0
    for j in range(fidx.shape[0]):
        f = fidx[j]
        a = areas[f]
        e = edge_sq[f]
        sa += a
        sae += a * e
        se += e
        if fw[f] > 0:
            num += fw[f] * (0.75 * e / (a * a))
            den += fw[f]
    n = fidx.shape[0]
    ebar = math.sqrt(sae / sa) if sa > 0 else (math.sqrt(se / n) if n else 0.0)
    shape = math.sqrt(num / den) if den > 0 else 0.0
    return ebar, shape


@njit(cache=True, nogil=True)
def sample_faces(tri, n_vertices, step):  # pragma: no cover - compiled
    """The sample of a large region (`SurfaceMesh.prepare`): every `step`-th
    of its `n_vertices` vertices (local ids, ascending by mesh id), the
    faces whose smallest local vertex is one of them, and the vertices those
    faces use. Returns (faces kept (t,) bool, vertices kept (n,) bool, the
    kept vertices' new numbers (n,) int64)."""
    t = tri.shape[0]
    fsel = np.zeros(t, dtype=np.bool_)
    used = np.zeros(n_vertices, dtype=np.bool_)
    for i in range(0, n_vertices, step):
        used[i] = True
    for j in range(t):
        low = min(tri[j, 0], min(tri[j, 1], tri[j, 2]))
        if low % step == 0:
            fsel[j] = True
    for j in range(t):
        if fsel[j]:
            for c in range(3):
                used[tri[j, c]] = True
    new = np.empty(n_vertices, dtype=np.int64)
    count = -1
    for i in range(n_vertices):
        if used[i]:
            count += 1
        new[i] = count
    return fsel, used, new


def face_setup(vertices, faces):
    """(centroids (m, 3), mean squared edge length (m,), longest edge (m,)) of every face."""
    return _face_setup(np.ascontiguousarray(vertices, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64))


@njit(cache=True, nogil=True)
def _face_setup(vertices, faces):  # pragma: no cover - compiled
    m = faces.shape[0]
    cen = np.empty((m, 3))
    esq = np.empty(m)
    emax = np.empty(m)
    for f in range(m):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e0 = e1 = e2 = 0.0
        for d in range(3):
            cen[f, d] = (vertices[a, d] + vertices[b, d] + vertices[c, d]) / 3.0
            d0 = vertices[b, d] - vertices[a, d]
            d1 = vertices[c, d] - vertices[b, d]
            d2 = vertices[a, d] - vertices[c, d]
            e0 += d0 * d0
            e1 += d1 * d1
            e2 += d2 * d2
        esq[f] = (e0 + e1 + e2) / 3.0
        emax[f] = math.sqrt(max(max(e0, e1), e2))
    return cen, esq, emax


def segment_medians(values, seg, k):
    """``np.median`` of `values` within each segment id 0..k-1 (seg sorted or not)."""
    order = np.lexsort((values, seg))
    sv = values[order]
    counts = np.bincount(seg, minlength=k)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    lo = start + (counts - 1) // 2
    hi = start + counts // 2
    lo = np.minimum(lo, max(sv.shape[0] - 1, 0))
    hi = np.minimum(hi, max(sv.shape[0] - 1, 0))
    if sv.shape[0] == 0:
        return np.zeros(k)
    return np.where(counts > 0, 0.5 * (sv[lo] + sv[hi]), 0.0)


def _sums(values, seg, k):
    return np.bincount(seg, weights=values, minlength=k)


def fit_planes_many(mesh, g, scale_floor):
    """The plane of every region of `g` (`surface_fitting.fit("plane")`).

    Returns (normals (k, 3), offsets (k,), ok (k,) bool): ``ok`` is False
    where `fit` gives None (no extent).
    """
    k = g.voff.shape[0] - 1
    seg = np.repeat(np.arange(k, dtype=np.int64), np.diff(g.voff))
    p = mesh.vertices[g.vid]
    w = g.w
    wsum = _sums(w, seg, k)
    safe = np.where(wsum > 0, wsum, 1.0)
    center = np.stack([_sums(w * p[:, j], seg, k) for j in range(3)], axis=1) / safe[:, None]
    q = p - center[seg]
    scale = np.sqrt(_sums(w * np.einsum("ij,ij->i", q, q), seg, k) / safe)
    ok = scale > 0
    s_safe = np.where(ok, scale, 1.0)
    q = q / s_safe[seg, None]
    floor = np.maximum(scale_floor / s_safe, 1e-12)
    wn = np.stack([_sums(w * g.nrm[:, j], seg, k) for j in range(3)], axis=1)
    wn_size = _sums(w * np.abs(g.nrm).sum(axis=1), seg, k)
    rw = w
    for _ in range(3):
        rws = _sums(rw, seg, k)
        rws_safe = np.where(rws > 0, rws, 1.0)
        c = np.stack([_sums(rw * q[:, j], seg, k) for j in range(3)], axis=1) / rws_safe[:, None]
        qq = q - c[seg]
        cov = np.empty((k, 3, 3))
        for i in range(3):
            for j in range(i, 3):
                cov[:, i, j] = cov[:, j, i] = _sums(rw * qq[:, i] * qq[:, j], seg, k)
        cov[~ok] = np.eye(3)
        _, vecs = np.linalg.eigh(cov)
        n = vecs[:, :, 0]
        side = np.einsum("ij,ij->i", wn, n)
        # where the normals do not decide (they cancel), the largest component is positive
        tie = np.abs(side) <= 1e-12 * wn_size
        side = np.where(tie, n[np.arange(k), np.argmax(np.abs(n), axis=1)], side)
        flip = side < 0
        n = np.where(flip[:, None], -n, n)
        r = np.einsum("ij,ij->i", qq, n[seg])
        s = np.maximum(1.4826 * segment_medians(np.abs(r), seg, k), floor)
        t = np.abs(r) / (HUBER_K * s[seg])
        rw = w * np.where(t > 1.0, 1.0 / np.maximum(t, 1e-300), 1.0)
    offset = np.einsum("ij,ij->i", c, n) * scale + np.einsum("ij,ij->i", center, n)
    ok &= np.all(np.isfinite(n), axis=1) & np.isfinite(offset)
    return n, offset, ok


def shapes_many(mesh, fidx, foff):
    """`SurfaceMesh.prepare`'s shape factor of every region of (fidx, foff)."""
    k = foff.shape[0] - 1
    seg = np.repeat(np.arange(k, dtype=np.int64), np.diff(foff))
    fa = mesh.areas[fidx]
    fw = mesh.fw[fidx]
    good = fw > 0
    g = np.zeros(fidx.shape[0])
    g[good] = 0.75 * mesh.edge_sq[fidx][good] / (fa[good] * fa[good])
    num = _sums(np.where(good, fw * g, 0.0), seg, k)
    den = _sums(np.where(good, fw, 0.0), seg, k)
    return np.where(den > 0, np.sqrt(num / np.where(den > 0, den, 1.0)), 0.0), num, den
