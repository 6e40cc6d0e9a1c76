"""After surface merging: what no surface explains (docs/ALGORITHM.md, S16-S17).

Pairwise merging (`meshseg.surface_merging`) leaves two kinds of small
regions behind on clean CAD tessellations: the pieces of a smooth freeform
patch (a mosaic of small cylinders and planes, each through about as many
vertices as it has parameters) and a few faces where two surfaces meet
tangentially (two fillets, two chamfers), which stage 1 joined and no one
surface fits. A region *explains* its faces when its kind of p parameters
(`SurfaceMesh.select`) rests on at least ``SUPPORT * p`` vertices, the
rule of S13. Then:

* `unite_unexplained` (S16): adjacent unexplained regions that meet
  smoothly (every shared edge within stage 1's angle) become one freeform
  region;
* `reassign_faces` (S17): a face of an unexplained region moves to an
  adjacent explained region when that region's surface, extended over the
  face, stays within tolerance; best fit first, and a moved face's
  neighbours become candidates in turn.

Both are recorded in the `SurfaceMerges` record (unions as merges of kind
``"freeform"``, moves as `SurfaceMerges.moves`), so that
``record.labels_at()`` gives the final labels.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import replace

import numpy as np

from . import surface_measures as sm
from .surface_fitting import N_PARAMETERS
from .surface_batch import shapes_many
from .surface_merging import SUPPORT
from .surfaces import region_face_lists

__all__ = ["region_surface", "region_surfaces", "unite_unexplained", "reassign_faces"]


def region_surface(mesh, fidx):
    """(kind, parameters, explained) of the region made of the faces `fidx`."""
    if fidx.shape[0] == 0:
        return "freeform", {}, False
    prep = mesh.prepare(fidx)
    kind, par = mesh.select(fidx, cache={"_prep": prep}, force_small=False)[:2]
    n = prep[0][1].shape[0]  # the region's vertices
    return kind, par, kind != "freeform" and n >= SUPPORT * N_PARAMETERS[kind]


def region_surfaces(mesh, labels, k, known=None):
    """`region_surface` of every region ``0..k-1`` of `labels`; `known`
    maps regions to theirs when found already."""
    known = {} if known is None else known
    return [known[r] if r in known else region_surface(mesh, fidx)
            for r, fidx in enumerate(region_face_lists(labels, k))]


def unite_unexplained(mesh, labels, record, face_pairs, angle, surfaces=None):
    """Unite adjacent regions that no surface explains, where they meet smoothly.

    After merging (docs/ALGORITHM.md, S16), a region *explains* its faces
    when its kind of p parameters (`SurfaceMesh.select`) rests on at least
    ``SUPPORT * p`` vertices, the rule of S13 (a fit with about as many
    parameters as points passes through them whatever the surface). A
    smooth freeform patch comes out of pairwise merging as a mosaic of
    such unexplained pieces (small cylinders and planes of four to six
    vertices): two adjacent unexplained or freeform regions whose every
    shared edge has a dihedral angle of at most `angle` (stage 1's angle:
    faces that close are one surface to stage 1) become one freeform
    region. The unions are appended to the record (kind ``"freeform"``,
    ratio NaN), so that ``record.labels_at()`` gives the new labels.
    `surfaces`: `region_surfaces` of `labels`, when made already.

    Returns
    -------
    labels : (m,) int64
    record : SurfaceMerges
    surfaces : list
        `region_surfaces` of the new labels (a united region is freeform).
    """
    labels = np.asarray(labels, dtype=np.int64)
    if labels.size == 0:
        return labels, record, []
    k = int(labels.max()) + 1
    if surfaces is None:
        surfaces = region_surfaces(mesh, labels, k)
    loose = np.array([not explained for _, _, explained in surfaces], dtype=bool)
    pairs = np.asarray(face_pairs, dtype=np.int64).reshape(-1, 2)
    a, b = labels[pairs[:, 0]], labels[pairs[:, 1]]
    cross = a != b
    if not cross.any() or not loose.any():
        return labels, record, surfaces
    na, nb = mesh.normals[pairs[cross, 0]], mesh.normals[pairs[cross, 1]]
    cos = np.clip(np.einsum("ij,ij->i", na, nb), -1.0, 1.0)
    dihedral = np.degrees(np.arccos(cos))
    dihedral[mesh.degenerate[pairs[cross, 0]] | mesh.degenerate[pairs[cross, 1]]] = 180.0
    lo, hi = np.minimum(a, b)[cross], np.maximum(a, b)[cross]
    key, inv = np.unique(lo * k + hi, return_inverse=True)
    worst = np.zeros(key.shape[0])
    np.maximum.at(worst, inv.ravel(), dihedral)
    pa, pb = key // k, key % k
    join = loose[pa] & loose[pb] & (worst <= angle)
    if not join.any():
        return labels, record, surfaces
    parent = np.arange(k)

    def root(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for x, y in zip(pa[join].tolist(), pb[join].tolist()):
        rx, ry = root(x), root(y)
        if rx != ry:
            parent[max(rx, ry)] = min(rx, ry)
    groups = {}
    for r in range(k):
        groups.setdefault(root(r), []).append(r)
    # the record's id of each current region, then its unions in order
    current = record.region_ids(labels)
    k0 = int(record.start_labels.max()) + 1
    merges, kinds, ratios = [record.merges], [record.kinds], [record.ratios]
    next_id = k0 + record.n_merges
    added = []
    for members in sorted(g for g in groups.values() if len(g) > 1):
        cur = int(current[members[0]])
        for r in members[1:]:
            added.append((cur, int(current[r])))
            cur = next_id
            next_id += 1
    if added:
        merges.append(np.array(added, dtype=np.int64))
        kinds.append(np.full(len(added), "freeform", dtype="<U8"))
        ratios.append(np.full(len(added), np.nan))
    record = replace(record, merges=np.concatenate(merges).reshape(-1, 2), kinds=np.concatenate(kinds),
                     ratios=np.concatenate(ratios))
    out = record.labels_at()
    # the surfaces of the new regions: a united one is freeform
    first = np.full(k, -1, dtype=np.int64)
    first[labels[::-1]] = np.arange(labels.shape[0])[::-1]
    new = [None] * (int(out.max()) + 1)
    for members in groups.values():
        r = int(out[first[members[0]]])
        new[r] = surfaces[members[0]] if len(members) == 1 else ("freeform", {}, False)
    return out, record, new


def reassign_faces(mesh, labels, record, face_pairs, surfaces=None):
    """Move the faces of unexplained regions to the explained surfaces beside them (S17).

    A candidate is a face f of an unexplained region next (across an edge)
    to a face of an explained region R: R's surface extended over f, R's
    measure sums plus f's (S12), scored by the fit ratio. The best
    candidate within tolerance (ratio <= 1; ties: the smaller face, then
    region) moves first; R's sums grow by f's, the candidates into R are
    scored again when they come up, and f's other neighbours in
    unexplained regions become candidates. A region whose faces all move
    away is gone. The moves are appended to the record. `surfaces`:
    `region_surfaces` of `labels`, when made already.

    Returns
    -------
    labels : (m,) int64
    record : SurfaceMerges
    """
    labels = np.asarray(labels, dtype=np.int64)
    if labels.size == 0:
        return labels, record
    k = int(labels.max()) + 1
    if surfaces is None:
        surfaces = region_surfaces(mesh, labels, k)
    explained = np.array([e for _, _, e in surfaces], dtype=bool)
    if explained.all() or not explained.any():
        return labels, record
    faces = mesh.faces
    lists = region_face_lists(labels, k)
    pairs = np.asarray(face_pairs, dtype=np.int64).reshape(-1, 2)
    # the faces across each face's edges, as offsets into one array
    ends = np.concatenate([pairs[:, 0], pairs[:, 1]])
    other = np.concatenate([pairs[:, 1], pairs[:, 0]])
    by = np.argsort(ends, kind="stable")
    nbr_of = other[by]
    nbr_off = np.searchsorted(ends[by], np.arange(labels.shape[0] + 1))

    def nbrs(f):
        return nbr_of[nbr_off[f]:nbr_off[f + 1]].tolist()
    region = labels.copy()
    state = {}  # explained region -> [sums, sorted vertex ids, shape numerator, shape denominator]

    def shape_sums(fidx):  # the shape factor's numerator and denominator (`shapes_many`)
        _, num, den = shapes_many(mesh, fidx, np.array([0, fidx.shape[0]]))
        return float(num[0]), float(den[0])

    def sums_of(kind, par, fidx):  # the measure sums of the faces `fidx` against a surface
        vid, w, nrm, tri = mesh.gather(fidx)
        return sm.sums(kind, par, mesh.vertices, vid, w, nrm, tri, fidx, mesh.normals, mesh.areas,
                       mesh.degenerate), vid

    def region_state(r):
        if r not in state:
            kind, par, _ = surfaces[r]
            sums, vid = sums_of(kind, par, lists[r])
            state[r] = [sums, vid, *shape_sums(lists[r])]
        return state[r]

    def score(f, r):
        kind, par, _ = surfaces[r]
        sums, vid, num, den = region_state(r)
        one = np.array([f], dtype=np.int64)
        add = sums_of(kind, par, one)[0]
        a, b = shape_sums(one)
        new = np.setdiff1d(faces[f], vid, assume_unique=False).shape[0]
        shape = math.sqrt((num + a) / (den + b)) if den + b > 0 else 0.0
        tot = sm.combine(sums, add)
        return mesh.ratio(vid.shape[0] + new, shape, *sm.finish(tot)), tot, a, b

    heap = []
    version = {}  # explained region -> times it grew (a candidate scored before is scored again)

    def push(f):
        for g in nbrs(f):
            r = int(region[g])
            if explained[r] and not explained[region[f]]:
                q = score(f, r)[0]
                if q <= 1.0:
                    heapq.heappush(heap, (q, f, r, version.get(r, 0)))

    for f in np.flatnonzero(~explained[labels]).tolist():
        push(f)
    ids = record.region_ids(labels)
    moves = []
    while heap:
        q, f, r, ver = heapq.heappop(heap)
        if explained[region[f]]:
            continue  # moved already
        if ver != version.get(r, 0):  # r grew since: score again
            q = score(f, r)[0]
            if q <= 1.0:
                heapq.heappush(heap, (q, f, r, version.get(r, 0)))
            continue
        _, tot, a, b = score(f, r)
        st = state[r]
        st[0] = tot
        st[1] = np.union1d(st[1], faces[f])
        st[2] += a
        st[3] += b
        version[r] = version.get(r, 0) + 1
        region[f] = r
        moves.append((f, int(ids[r])))
        for g in nbrs(f):
            if not explained[region[g]]:
                push(g)
    if not moves:
        return labels, record
    old = record.moves if record.moves is not None else np.zeros((0, 2), dtype=np.int64)
    record = replace(record, moves=np.concatenate([old, np.array(moves, dtype=np.int64)]))
    return record.labels_at(), record
