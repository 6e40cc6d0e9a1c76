"""Decimation of the curved regions of a planar simplification
(``meshseg.simplify(..., curved="decimate")``).

After the planar regions are triangulated (`meshseg.planar_regions`), every
non-planar region still has its input triangles, and every vertex of its
boundary is in the output, unmoved. Each such region's own submesh is
decimated by pyfqmr (Fast-Quadric-Mesh-Simplification) with its border
locked (``preserve_border``), so the region boundary, and hence the
stitching to its neighbours, is unchanged. The triangle count is bisected
(on a log scale, `TRIES` runs at most) for the smallest result that passes
every check below; a region none of whose results pass keeps its triangles.

A result is accepted only if

* every locked vertex comes back at exactly its position, once;
* its faces are an oriented edge-manifold whose boundary half-edges are
  exactly the region's, with the region's Euler characteristic (same
  topology) and no zero-area or repeated-vertex triangle;
* every triangle faces along the region's normal (the normalised
  area-weighted normal sum of the input triangles: positive dot product)
  when every input triangle of the region does, and always along the
  normal of the input triangle nearest to its centroid;
* it is within ``tolerance`` of the input region both ways: every input
  vertex and triangle centroid is within ``tolerance`` of the result, and
  every point of a barycentric grid on every result triangle (vertices,
  edge points, interior points; `SAMPLE_LEVEL`) is within ``tolerance`` of
  the input triangles (`meshseg.surface_distance`, exact distances).

Last, the whole output is checked: a region one of whose new triangles is
on an edge with more than two faces or traversed the same way twice (a new
interior edge that already exists elsewhere) keeps its triangles, until no
such edge is left.
"""

from __future__ import annotations

import numpy as np

from meshseg.surface_distance import nearest_triangles

__all__ = ["decimate_curved", "TRIES", "SAMPLE_LEVEL"]

TRIES = 8
"""pyfqmr runs per region at most (bisection of the triangle count)."""
SAMPLE_LEVEL = 4
"""Barycentric grid on each result triangle for its distance to the input: (L+1)(L+2)/2 points."""


def _import_pyfqmr():
    try:
        import pyfqmr
    except ImportError:  # pragma: no cover - a runtime dependency
        raise ImportError("curved='decimate' needs the pyfqmr package (pip install pyfqmr)") from None
    return pyfqmr


def _bary(level):
    out = [(i / level, j / level) for i in range(level + 1) for j in range(level + 1 - i)]
    b = np.array(out)
    return np.column_stack([1.0 - b.sum(axis=1), b])


def _unit_normals(tri):
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1)
    return n, ln


def _edges(faces):
    """Directed half-edges, their undirected keys' counts and the boundary half-edges."""
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    und = np.sort(he, axis=1)
    _, inv, cnt = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    c = cnt[inv.reshape(-1)]
    ok = c.max(initial=0) <= 2 and np.unique(he, axis=0).shape[0] == he.shape[0]
    n_edges = cnt.shape[0]
    return ok, he[c == 1], n_edges


def _rows(a):
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.view(np.dtype((np.void, 24))).reshape(-1)


class _Region:
    """One curved region's submesh, its locked border and its checks."""

    def __init__(self, v, faces, other_used, ref_tri, tol):
        self.used, inv = np.unique(faces, return_inverse=True)
        self.lf = inv.reshape(-1, 3).astype(np.int64)
        self.lv = v[self.used]
        self.tol = tol
        self.ref_tri = ref_tri
        ok, border, n_edges = _edges(self.lf)
        self.valid = ok
        if not ok:
            return
        self.border = {tuple(e) for e in border.tolist()}
        self.locked = np.unique(border)
        free = np.ones(self.used.size, dtype=bool)
        free[self.locked] = False
        # a vertex of another region's faces must be on the border (no pinch)
        self.valid = bool(free.any()) and not np.any(other_used[self.used] & free)
        self.chi = self.used.size - n_edges + self.lf.shape[0]
        rn, ra = _unit_normals(ref_tri)
        s = rn.sum(axis=0)
        self.normal = s / np.linalg.norm(s) if np.linalg.norm(s) > 0 else s
        self.all_along = bool(np.all(rn @ self.normal > 0))
        self.ref_normals = rn
        self.ref_points = np.concatenate([ref_tri.reshape(-1, 3), ref_tri.mean(axis=1)])
        order = np.argsort(_rows(self.lv[self.locked]))
        self.locked_sorted = self.locked[order]
        self.locked_keys = _rows(self.lv[self.locked])[order]

    def check(self, ov, of):
        """(local ids of the result's vertices, -1 for new ones; distance) or None."""
        ov = np.asarray(ov, dtype=np.float64)
        of = np.asarray(of, dtype=np.int64)
        if of.shape[0] == 0 or ov.shape[0] == 0:
            return None
        keys = _rows(ov)
        if self.locked.size:
            pos = np.minimum(np.searchsorted(self.locked_keys, keys), self.locked_keys.size - 1)
            hit = self.locked_keys[pos] == keys
            local = np.where(hit, self.locked_sorted[pos], -1)
        else:  # a closed region: nothing is locked
            hit = np.zeros(keys.size, dtype=bool)
            local = np.full(keys.size, -1, dtype=np.int64)
        if np.count_nonzero(hit) != self.locked.size or np.unique(local[hit]).size != self.locked.size:
            return None
        if np.any(of[:, 0] == of[:, 1]) or np.any(of[:, 1] == of[:, 2]) or np.any(of[:, 0] == of[:, 2]):
            return None
        ok, border, n_edges = _edges(of)
        if not ok or ov.shape[0] - n_edges + of.shape[0] != self.chi:
            return None
        if np.any(local[border] < 0) or {tuple(e) for e in local[border].tolist()} != self.border:
            return None
        tri = ov[of]
        n, ln = _unit_normals(tri)
        if np.any(ln <= 0):
            return None
        if self.all_along and np.any(n @ self.normal <= 0):
            return None
        samples = np.einsum("pk,tkj->tpj", _bary(SAMPLE_LEVEL), tri).reshape(-1, 3)
        d_out, _ = nearest_triangles(samples, self.ref_tri, self.tol)
        if not np.all(d_out <= self.tol):
            return None
        _, near = nearest_triangles(tri.mean(axis=1), self.ref_tri, self.tol)
        if np.any(near < 0) or np.any(np.einsum("ij,ij->i", n, self.ref_normals[near]) <= 0):
            return None
        d_in, _ = nearest_triangles(self.ref_points, tri, self.tol)
        if not np.all(d_in <= self.tol):
            return None
        return local, max(float(d_out.max()), float(d_in.max()))


def _decimate(pyfqmr, region, target):
    s = pyfqmr.Simplify()
    s.setMesh(region.lv, region.lf.astype(np.int32))
    s.simplify_mesh(target_count=int(target), preserve_border=True, verbose=False)
    ov, of, _ = s.getMesh()
    return ov, of


def decimate_curved(v, f, lab, regions, tol, ref_v, ref_f, ref_lab):
    """Decimate `regions` of the simplified mesh ``(v, f, lab)``.

    ``(ref_v, ref_f, ref_lab)`` is the input mesh: the distances are to the
    region's input triangles. Returns ``(vertices, faces, labels, decimated
    region ids, largest distance of a decimated region)``; faces are
    ordered by label (stable), unreferenced vertices dropped.
    """
    if len(regions) == 0 or tol <= 0:
        return v, f, lab, np.zeros(0, dtype=np.int64), 0.0
    pyfqmr = _import_pyfqmr()
    n = v.shape[0]
    results = {}
    for r in regions:
        sel = lab == r
        other_used = np.zeros(n, dtype=bool)
        other_used[f[~sel]] = True
        region = _Region(v, f[sel], other_used, ref_v[ref_f[ref_lab == r]], tol)
        if not region.valid:
            continue
        lo, hi = 1, region.lf.shape[0]
        best = None
        for _ in range(TRIES):
            mid = int(round(np.sqrt(lo * hi)))
            if mid >= hi or mid <= 0:
                break
            ov, of = _decimate(pyfqmr, region, mid)
            got = region.check(ov, of) if len(of) < hi else None
            if got is None:
                lo = mid
                if len(of) >= hi:
                    break
            else:
                hi = len(of)
                best = (np.asarray(ov, dtype=np.float64), np.asarray(of, dtype=np.int64)) + got
            if hi - lo <= max(1, lo // 20):
                break
        if best is not None:
            results[int(r)] = (region, best)
    while True:
        out_v, out_f, out_l, new_count = _assemble(v, f, lab, results)
        bad = _bad_new_edges(out_f, out_l, new_count, out_v.shape[0])
        if bad.size == 0:
            break
        for r in bad:
            results.pop(int(r), None)
    used = np.unique(out_f)
    remap = np.full(out_v.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    order = np.argsort(out_l, kind="stable")
    done = np.array(sorted(results), dtype=np.int64)
    dist = max((b[3] for _, b in results.values()), default=0.0)
    return out_v[used], remap[out_f[order]], out_l[order], done, float(dist)


def _assemble(v, f, lab, results):
    """The output with the accepted regions replaced: new triangles first."""
    extra_v, new_f, new_l = [], [], []
    base = v.shape[0]
    replaced = np.zeros(lab.shape[0], dtype=bool)
    for r, (region, (ov, of, local, _)) in results.items():
        ids = np.empty(ov.shape[0], dtype=np.int64)
        old = local >= 0
        ids[old] = region.used[local[old]]
        ids[~old] = base + np.arange(np.count_nonzero(~old))
        base += np.count_nonzero(~old)
        extra_v.append(ov[~old])
        new_f.append(ids[of])
        new_l.append(np.full(of.shape[0], r, dtype=np.int64))
        replaced |= lab == r
    out_v = np.concatenate([v] + extra_v) if extra_v else v
    out_f = np.concatenate(new_f + [f[~replaced]]) if new_f else f
    out_l = np.concatenate(new_l + [lab[~replaced]]) if new_l else lab
    return out_v, out_f, out_l, sum(x.shape[0] for x in new_f)


def _bad_new_edges(faces, labels, n_new, n):
    """Regions of the first `n_new` triangles on an edge with more than two
    faces or traversed the same way twice."""
    if n_new == 0:
        return np.zeros(0, dtype=np.int64)
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    tri = np.repeat(np.arange(faces.shape[0]), 3)
    key = np.minimum(a, b) * n + np.maximum(a, b)
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    dkey = a * n + b
    _, dinv, dcnt = np.unique(dkey, return_inverse=True, return_counts=True)
    bad = (cnt[inv.reshape(-1)] > 2) | (dcnt[dinv.reshape(-1)] > 1)
    hit = tri[bad]
    return np.unique(labels[hit[hit < n_new]])
