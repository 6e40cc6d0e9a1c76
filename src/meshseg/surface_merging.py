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
from dataclasses import dataclass

import numpy as np

from .labels import region_pairs, relabel_first_appearance
from .surfaces import SurfaceMesh, region_face_lists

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
        The kind of each union.
    ratios : (s,) float64
        The fit ratio of each union (<= 1).
    noise : float
        The measured noise the tolerances were derived from.
    """

    start_labels: np.ndarray
    merges: np.ndarray
    kinds: np.ndarray
    ratios: np.ndarray
    noise: float

    @property
    def n_merges(self) -> int:
        return int(self.merges.shape[0])

    def labels_at(self, n_merges=None) -> np.ndarray:
        """The labels after the first `n_merges` merges (all by default),
        numbered ``0..`` by first appearance."""
        s = self.n_merges if n_merges is None else int(n_merges)
        if not 0 <= s <= self.n_merges:
            raise ValueError(f"`n_merges` must be in 0..{self.n_merges}, got {n_merges}")
        k = int(self.start_labels.max()) + 1 if self.start_labels.size else 0
        parent = np.arange(k + s, dtype=np.int64)
        for i in range(s):
            a, b = self.merges[i]
            parent[a] = k + i
            parent[b] = k + i
        # follow each start region to its last union (parents have larger ids)
        for r in range(k + s - 1, -1, -1):
            if parent[r] != r:
                parent[r] = parent[parent[r]]
        return relabel_first_appearance(parent[self.start_labels])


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
    faces_of = dict(enumerate(region_face_lists(labels, k)))
    nbrs = {r: set() for r in range(k)}
    for a, b in region_pairs(labels, face_pairs).tolist():
        nbrs[a].add(b)
        nbrs[b].add(a)
    heap = []

    def push(a, b):
        a, b = min(a, b), max(a, b)
        union = np.concatenate([faces_of[a], faces_of[b]])
        kind, _, _, _, _, ratio = mesh.select(union, force_small=False)
        if kind != "freeform" and ratio <= 1.0:
            heapq.heappush(heap, (ratio, a, b, kind))

    for a in range(k):
        for b in sorted(nbrs[a]):
            if b > a:
                push(a, b)
    merges, kinds, ratios = [], [], []
    next_id = k
    while heap:
        ratio, a, b, kind = heapq.heappop(heap)
        if a not in faces_of or b not in faces_of:
            continue  # one side already merged: a stale candidate
        c = next_id
        next_id += 1
        faces_of[c] = np.concatenate([faces_of.pop(a), faces_of.pop(b)])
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
            push(r, c)
    record = SurfaceMerges(
        start_labels=labels.copy(),
        merges=np.array(merges, dtype=np.int64).reshape(-1, 2),
        kinds=np.array(kinds, dtype="<U8"),
        ratios=np.array(ratios, dtype=np.float64),
        noise=float(mesh.noise),
    )
    return record.labels_at(), record

