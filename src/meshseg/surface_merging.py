"""Surface merging: adjacent regions that one primitive fits become one.

Run after the paper's stages (``segment(..., surfaces=True)``). Starting
from the labels of the last stage that ran, every pair of adjacent regions
whose union one primitive (plane, cylinder, cone, sphere or torus, the
first within tolerance, `meshseg.surfaces`) fits is a candidate, scored by
its fit ratio (the largest of its three measures over their tolerances;
<= 1 is within tolerance). The best candidate merges first (ties: the
smaller region ids), the union's neighbours are scored again, and so on
until no candidate is left: greedy agglomeration, as stage 2 merges by
normals. The tolerances are derived once, from the noise measured on the
starting regions, so the result does not depend on the order of merges
beyond the greedy order itself.

Incremental (docs/ALGORITHM.md, S12-S13). Every live region keeps its
surface and the additive sums of its measures against it
(`meshseg.surface_measures.sums`). A pair is scored by extending the larger
region's surface over the smaller (the union's measures are the larger's
sums plus the smaller's against that surface: the cost of the smaller
alone); only when that is outside tolerance, the two are of comparable
size (the smaller at least ``GROWTH - 1`` of the larger's area) and the
same two fits have not failed together before is the union fitted
(`SurfaceMesh.select`). A merged region is fitted again once it has grown
by ``GROWTH`` since its last fit. With measured noise, a union takes a kind
of p parameters only with ``SUPPORT * p`` vertices or more (the plane
any), and closed-form cylinders and spheres are screened before iterating.

After merging, `meshseg.surface_refinement` unites the regions no surface
explains and moves their faces to the surfaces beside them (S16-S17).

Each merge is recorded (`SurfaceMerges`): the two regions, the new region
id (``k, k + 1, ...`` after the ``k`` starting regions), the kind and the
fit ratio, so that `SurfaceMerges.labels_at` replays any prefix.

A region that two primitives fit far better than one (a plane and a
cylinder meeting at a few degrees) is never merged here: it is split by
starting from finer regions (the CAD preset runs stage 1 alone with a small
`tri_angle`, so the plane's faces and the cylinder's are apart before this
stage) and never merging their union, which no single primitive fits.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, replace

import numpy as np

from . import surface_measures as sm
from .labels import region_pairs, relabel_first_appearance
from .surface_batch import gather_many, shapes_many
from .surface_fitting import KINDS, N_PARAMETERS
from .surfaces import MAX_FIT_POINTS, SurfaceMesh, _subset, region_order, small_planes

__all__ = ["SurfaceMerges", "surface_merging"]


@dataclass(frozen=True, eq=False)
class SurfaceMerges:
    """The recorded merge sequence of surface merging.

    Attributes
    ----------
    start_labels : (m,) int64
        The labels merging started from (``0..k-1``).
    merges : (s, 2) int64
        The two regions of each merge, in order; region ``k + i`` is the
        union made by merge ``i``.
    kinds : (s,) str
        The kind of each union (``"freeform"`` for the unions of
        unexplained regions, `unite_unexplained`).
    ratios : (s,) float64
        The fit ratio of each union (<= 1; NaN for those of
        `unite_unexplained`).
    noise : float
        The measured noise the tolerances were derived from.
    moves : (q, 2) int64
        Faces moved after the merges (`surface_refinement.reassign_faces`),
        in order: (face, the id of the region it joins).
    """

    start_labels: np.ndarray
    merges: np.ndarray
    kinds: np.ndarray
    ratios: np.ndarray
    noise: float
    moves: np.ndarray = None

    @property
    def n_merges(self) -> int:
        return int(self.merges.shape[0])

    def live_ids(self) -> np.ndarray:
        """The id (start region or union) each start region ends in."""
        k = int(self.start_labels.max()) + 1 if self.start_labels.size else 0
        s = self.n_merges
        parent = np.arange(k + s, dtype=np.int64)
        for i in range(s):
            a, b = self.merges[i]
            parent[a] = k + i
            parent[b] = k + i
        for r in range(k + s - 1, -1, -1):
            if parent[r] != r:
                parent[r] = parent[parent[r]]
        return parent[:k]

    def region_ids(self, labels) -> np.ndarray:
        """For labels ``0..`` of the faces as the record gives them
        (`labels_at` before the moves), the record's id of each region."""
        labels = np.asarray(labels, dtype=np.int64)
        ids = np.empty(int(labels.max()) + 1 if labels.size else 0, dtype=np.int64)
        ids[labels] = self.live_ids()[self.start_labels]
        return ids

    def labels_at(self, n_merges=None) -> np.ndarray:
        """The labels after the first `n_merges` merges (all by default,
        and then the face moves too), numbered ``0..`` by first appearance."""
        s = self.n_merges if n_merges is None else int(n_merges)
        if not 0 <= s <= self.n_merges:
            raise ValueError(f"`n_merges` must be in 0..{self.n_merges}, got {n_merges}")
        ids = _replace(self, s).live_ids()[self.start_labels]
        if n_merges is None and self.moves is not None and self.moves.shape[0]:
            ids = ids.copy()
            ids[self.moves[:, 0]] = self.moves[:, 1]
        return relabel_first_appearance(ids)


def _replace(record, s):
    """`record` cut to its first `s` merges."""
    if s == record.n_merges:
        return record
    return replace(record, merges=record.merges[:s], kinds=record.kinds[:s], ratios=record.ratios[:s], moves=None)


GROWTH = 1.25  # a region is fitted again once its area has grown this much since its last fit
SUPPORT = 3  # with noise, a union takes a kind of p parameters only with at least SUPPORT * p vertices


def surface_merging(mesh: SurfaceMesh, labels, face_pairs):
    """Merge adjacent regions by surfaces (see the module notes).

    Parameters
    ----------
    mesh : SurfaceMesh
        With `noise` already measured on `labels` (`fit_surfaces` does it).
    labels : (m,) int64, ``0..k-1``
    face_pairs : (p, 2) int
        Edge-adjacent face pairs (`meshseg.adjacency.Topology.face_pairs`).

    Returns
    -------
    labels : (m,) int64
    record : SurfaceMerges
    """
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    k = int(labels.max()) + 1 if labels.size else 0
    state = _State(mesh, labels, k)
    pairs = region_pairs(labels, face_pairs) if k else np.zeros((0, 2), dtype=np.int64)
    nbrs = {r: set() for r in range(k)}
    for a, b in pairs.tolist():
        nbrs[a].add(b)
        nbrs[b].add(a)
    heap = []
    payloads = []

    def push(ratio, a, b, kind, payload):
        payloads.append((kind, payload))
        heapq.heappush(heap, (ratio, a, b, len(payloads) - 1))

    for ratio, a, b, kind, payload in state.score_start(pairs):
        push(ratio, a, b, kind, payload)
    merges, kinds, ratios = [], [], []
    next_id = k
    while heap:
        ratio, a, b, idx = heapq.heappop(heap)
        if a not in state.faces or b not in state.faces:
            continue  # one side already merged: a stale candidate
        kind, payload = payloads[idx]
        payloads[idx] = None
        c = next_id
        next_id += 1
        state.merge(a, b, c, kind, payload)
        nc = (nbrs.pop(a) | nbrs.pop(b)) - {a, b}
        for r in nc:
            nbrs[r].discard(a)
            nbrs[r].discard(b)
            nbrs[r].add(c)
        nbrs[c] = nc
        merges.append((a, b))
        kinds.append(kind)
        ratios.append(ratio)
        for r in sorted(nc):
            got = state.score(r, c)
            if got is not None:
                push(got[0], r, c, got[1], got[2])
    record = SurfaceMerges(
        start_labels=labels.copy(),
        merges=np.array(merges, dtype=np.int64).reshape(-1, 2),
        kinds=np.array(kinds, dtype="<U8"),
        ratios=np.array(ratios, dtype=np.float64),
        noise=float(mesh.noise),
    )
    return record.labels_at(), record


class _State:
    """The live regions: faces, vertex data, surface, sums against it."""

    def __init__(self, mesh, labels, k):
        self.mesh = mesh
        order, foff = region_order(labels, k)
        g = gather_many(mesh, order, foff)
        self.g = g
        self.faces = {r: order[foff[r]:foff[r + 1]] for r in range(k)}
        self.gathered = {}  # region -> (fidx, vid, w, nrm, tri), made when needed
        self.area = dict(enumerate(np.bincount(labels, weights=mesh.areas, minlength=k).tolist()))
        self.nvert = dict(enumerate(g.counts.tolist()))
        _, num, den = shapes_many(mesh, order, foff)
        self.shape_sums = {r: (num[r], den[r]) for r in range(k)}
        self.surface = {}  # region -> (kind, par) or absent (no primitive fits it)
        self.sums = {}
        self.base_area = {}
        self.epoch = {}
        self.failed = set()  # (epoch, epoch) pairs whose union no primitive fits
        self._start_surfaces(k)

    # -- start ------------------------------------------------------------

    def _start_surfaces(self, k):
        mesh, g = self.mesh, self.g
        counts = g.counts
        small = np.flatnonzero(counts <= MAX_FIT_POINTS)
        done = np.zeros(k, dtype=bool)
        if small.size:
            ok, normals, offsets, _, _ = small_planes(mesh, g, small, force_small=False, first=False)
            for r, nv, off in zip(small[ok].tolist(), normals[ok], offsets[ok].tolist()):
                self.surface[r] = ("plane", {"normal": nv, "offset": off})
            done[small[ok]] = True
        for r in np.flatnonzero(~done).tolist():
            got = self._fit(r)
            if got is not None:
                self.surface[r] = got
        codes = np.zeros(k, dtype=np.int64)
        pars = np.zeros((k, 8))
        for r, (kind, par) in self.surface.items():
            codes[r], pars[r] = sm.pack(kind, par)
        allsums = sm.many(codes, pars, mesh.vertices, g.vid, g.w, g.nrm, g.tri, g.fidx, g.voff, g.foff,
                          mesh.normals, mesh.areas, mesh.degenerate)
        for r in range(k):
            self.base_area[r] = self.area[r]
            self.epoch[r] = r
            if r in self.surface:
                self.sums[r] = allsums[r]

    def score_start(self, pairs):
        """The candidates among the starting pairs, all at once."""
        out = []
        if pairs.shape[0] == 0:
            return out
        mesh, g = self.mesh, self.g
        a, b = pairs[:, 0], pairs[:, 1]
        area = np.array([self.area[r] for r in range(len(self.faces))])
        a_big = (area[a] > area[b]) | ((area[a] == area[b]) & (a < b))
        big = np.where(a_big, a, b)
        sml = np.where(a_big, b, a)
        has = np.array([r in self.surface for r in range(len(self.faces))])
        ext = np.flatnonzero(has[big])
        ratio = np.full(pairs.shape[0], np.inf)
        tot = None
        if ext.size:
            codes = np.zeros(ext.size, dtype=np.int64)
            pars = np.zeros((ext.size, 8))
            for i, r in enumerate(big[ext].tolist()):
                codes[i], pars[i] = sm.pack(*self.surface[r])
            sub = _subset(g, sml[ext])
            part = sm.many(codes, pars, mesh.vertices, sub.vid, sub.w, sub.nrm, sub.tri, sub.fidx, sub.voff,
                           sub.foff, mesh.normals, mesh.areas, mesh.degenerate)
            base = np.stack([self.sums[r] for r in big[ext].tolist()])
            tot = sm.combine(base, part)
            n = g.counts[big[ext]] + g.counts[sml[ext]]
            num = np.array([self.shape_sums[r][0] + self.shape_sums[s][0] for r, s in zip(big[ext], sml[ext])])
            den = np.array([self.shape_sums[r][1] + self.shape_sums[s][1] for r, s in zip(big[ext], sml[ext])])
            shape = np.where(den > 0, np.sqrt(num / np.where(den > 0, den, 1.0)), 0.0)
            ratio[ext] = mesh.ratio_many(n, shape, *sm.finish_many(tot))
        pos = np.full(pairs.shape[0], -1)
        pos[ext] = np.arange(ext.size)
        for i in np.flatnonzero(ratio <= 1.0).tolist():
            r = int(big[i])
            out.append((float(ratio[i]), int(min(a[i], b[i])), int(max(a[i], b[i])), self.surface[r][0],
                        ("extend", r, tot[pos[i]])))
        # the others: the union fitted, its plane first for all at once
        rest = [i for i in np.flatnonzero(~(ratio <= 1.0)).tolist()
                if self._worth_fitting(int(big[i]), int(sml[i]))]
        lo = np.minimum(a, b)
        hi = np.maximum(a, b)
        # small unions: their planes at once; the others one by one
        nsum = g.counts[a] + g.counts[b]
        batch = [i for i in rest if nsum[i] <= MAX_FIT_POINTS]
        single = [i for i in rest if nsum[i] > MAX_FIT_POINTS]
        if batch:
            fl = [np.concatenate([self.faces[int(lo[i])], self.faces[int(hi[i])]]) for i in batch]
            sizes = np.array([f.shape[0] for f in fl])
            foff = np.concatenate([[0], np.cumsum(sizes)])
            ug = gather_many(mesh, np.concatenate(fl), foff)
            hit, normals, offsets, _, q = small_planes(mesh, ug, np.arange(len(batch)), force_small=False,
                                                      first=False)
            for j, i in enumerate(batch):
                x, y = int(lo[i]), int(hi[i])
                if hit[j]:
                    par = {"normal": normals[j], "offset": float(offsets[j])}
                    out.append((float(q[j]), x, y, "plane", ("fit", par)))
                elif sizes[j] <= 2:
                    self.failed.add((x, y))  # two faces: only a plane could fit
                else:
                    single.append(i)
        for i in sorted(single):
            x, y = int(lo[i]), int(hi[i])
            got = self._fit_union(x, y)
            if got is not None:
                out.append((got[0], x, y, got[1], got[2]))
        return out

    # -- fitting ------------------------------------------------------------

    def _data(self, r):
        if r not in self.gathered:
            if r < self.g.voff.shape[0] - 1:
                self.gathered[r] = self.g.region(r)
            else:
                fidx = self.faces[r]
                self.gathered[r] = (fidx, *self.mesh.gather(fidx))
        return self.gathered[r]

    def kinds(self, n):
        """The kinds a union of `n` vertices may take: with measured noise, a
        kind of p parameters needs at least ``SUPPORT * p`` vertices (the
        plane any), since a fit with nearly as many parameters as points
        leaves residuals below the noise whatever the surface."""
        if not self.mesh.noise > 0:
            return KINDS
        return tuple(k for k in KINDS if k == "plane" or n >= SUPPORT * N_PARAMETERS[k])

    def _select(self, fidx, gathered):
        prep = self.mesh.prepare(fidx, gathered)
        kinds = self.kinds(prep[0][1].shape[0])
        kind, par, _, _, _, ratio = self.mesh.select(fidx, kinds=kinds, cache={"_prep": prep}, force_small=False,
                                                     screen_all=True)
        if kind == "freeform" or not ratio <= 1.0:
            return None
        return kind, par, float(ratio)

    def _fit(self, r):
        """The surface of region r by `SurfaceMesh.select`, or None."""
        fidx, vid, w, nrm, tri = self._data(r)
        got = self._select(fidx, (vid, w, nrm, tri))
        return None if got is None else got[:2]

    def _fit_union(self, x, y):
        """(ratio, kind, payload) of the union of x and y fitted, or None."""
        key = (min(self.epoch[x], self.epoch[y]), max(self.epoch[x], self.epoch[y]))
        if key in self.failed:
            return None
        union = np.concatenate([self.faces[x], self.faces[y]])
        got = self._select(union, None)
        if got is None:
            self.failed.add(key)
            return None
        return got[2], got[0], ("fit", got[1])

    def _region_sums(self, r, kind, par):
        fidx, vid, w, nrm, tri = self._data(r)
        mesh = self.mesh
        return sm.sums(kind, par, mesh.vertices, vid, w, nrm, tri, fidx, mesh.normals, mesh.areas, mesh.degenerate)

    def score(self, r, c):
        """The candidate merge of regions r and c: (ratio, kind, payload) or None.

        The larger region's surface (by area; ties: the smaller id) is
        extended over the smaller: the union's measures are the sums of the
        larger's and of the smaller's against that surface. When that is
        outside tolerance, the union is fitted (`SurfaceMesh.select`), unless
        the same two fits were found not to fit their union before.
        """
        x, y = min(r, c), max(r, c)
        big, sml = (x, y) if self.area[x] >= self.area[y] else (y, x)
        if big in self.surface:
            kind, par = self.surface[big]
            tot = sm.combine(self.sums[big], self._region_sums(sml, kind, par))
            n = self.nvert[big] + self.nvert[sml]
            num = self.shape_sums[big][0] + self.shape_sums[sml][0]
            den = self.shape_sums[big][1] + self.shape_sums[sml][1]
            shape = math.sqrt(num / den) if den > 0 else 0.0
            ratio = self.mesh.ratio(n, shape, *sm.finish(tot))
            if ratio <= 1.0:
                return float(ratio), kind, ("extend", big, tot)
        if not self._worth_fitting(big, sml):
            return None
        return self._fit_union(x, y)

    def _worth_fitting(self, big, sml):
        """Whether the union of `big` and the smaller `sml`, which does not
        lie on `big`'s surface, is fitted: when their sizes are comparable
        (the smaller at least ``GROWTH - 1`` of the larger's area). Otherwise
        the union's fit would be about the larger's own, which does not
        extend."""
        return self.area[sml] >= (GROWTH - 1.0) * self.area[big]

    def merge(self, a, b, c, kind, payload):
        """Region c = a + b, with the candidate's surface; fitted again when
        it has grown by `GROWTH` since the surface was fitted."""
        self.faces[c] = np.concatenate([self.faces.pop(a), self.faces.pop(b)])
        self.area[c] = self.area.pop(a) + self.area.pop(b)
        self.nvert[c] = self.nvert.pop(a) + self.nvert.pop(b)
        sa, sb = self.shape_sums.pop(a), self.shape_sums.pop(b)
        self.shape_sums[c] = (sa[0] + sb[0], sa[1] + sb[1])
        for r in (a, b):
            self.gathered.pop(r, None)
        if payload[0] == "extend":
            big = payload[1]
            self.surface[c] = (kind, self.surface[big][1])
            self.sums[c] = payload[2]
            self.base_area[c] = self.base_area[big]
            self.epoch[c] = self.epoch[big]
            if self.area[c] > GROWTH * self.base_area[c]:
                self.base_area[c] = self.area[c]
                got = self._fit(c)
                if got is not None:
                    self.surface[c] = got
                    self.sums[c] = self._region_sums(c, *got)
                    self.epoch[c] = c
        else:
            self.surface[c] = (kind, payload[1])
            self.sums[c] = self._region_sums(c, kind, payload[1])
            self.base_area[c] = self.area[c]
            self.epoch[c] = c
        for r in (a, b):
            self.surface.pop(r, None)
            self.sums.pop(r, None)
            self.base_area.pop(r, None)
            self.epoch.pop(r, None)

