"""The work of `meshseg.simplify`: plane fits, vertex moves, kept vertices,
region loops and their triangulation (rules 2-5 of `meshseg.simplify`)."""

from __future__ import annotations

import numpy as np
from ._jit import njit

from meshseg.boundary_network import boundary_network
from meshseg.geometry import face_geometry
from meshseg.polygon_triangulation import triangulate_polygon
from meshseg.simplify import (
    MIN_EIGEN,
    PLANAR_RMS,
    TOLERANCE_FLOOR,
    Simplification,
    default_tolerance,
    douglas_peucker,
    noise_of,
)

__all__ = ["simplify_regions", "fit_planes"]


def fit_planes(v, f, lab, k, areas, normals):
    """Area-weighted least-squares plane of every region.

    The fit weights each triangle's corners by a third of its area.
    Returns ``(normal (k, 3), offset (k,), area (k,), normal_sum (k,),
    max_distance (k,), rms_distance (k,))``: the unit normal (oriented along
    the area-weighted normal sum), ``normal . x = offset`` on the plane, the
    region's area, the length of its area-weighted normal sum, the largest
    distance of its vertices to the plane and the root-mean-square distance
    (corners weighted as in the fit).
    """
    origin = v.mean(axis=0) if v.shape[0] else np.zeros(3)
    area, s1, s2, ns = _region_moments(v, f, lab, areas, normals, origin, k)
    safe = np.where(area > 0, area, 1.0)
    c = s1 / safe[:, None]
    cov = s2 / safe[:, None, None] - c[:, :, None] * c[:, None, :]
    _, vec = np.linalg.eigh(cov)
    n = vec[:, :, 0].copy()
    flip = np.einsum("ij,ij->i", n, ns) < 0
    n[flip] *= -1
    d = np.einsum("ij,ij->i", n, c + origin)
    maxd, sq = _region_max_distance(v, f, lab, n, d, areas, k)
    rms = np.sqrt(sq / safe)
    return n, d, area, np.linalg.norm(ns, axis=1), maxd, rms


@njit(cache=True)
def _region_moments(v, f, lab, areas, normals, origin, k):
    """Per region: area, area-weighted corner sums (first and second moments
    about `origin`, corners weighted by a third of the area) and the
    area-weighted normal sum."""
    area = np.zeros(k)
    s1 = np.zeros((k, 3))
    s2 = np.zeros((k, 3, 3))
    ns = np.zeros((k, 3))
    for t in range(f.shape[0]):
        r = lab[t]
        a = areas[t]
        w = a / 3.0
        area[r] += a
        for i in range(3):
            ns[r, i] += a * normals[t, i]
        for c in range(3):
            x0 = v[f[t, c], 0] - origin[0]
            x1 = v[f[t, c], 1] - origin[1]
            x2 = v[f[t, c], 2] - origin[2]
            s1[r, 0] += w * x0
            s1[r, 1] += w * x1
            s1[r, 2] += w * x2
            s2[r, 0, 0] += w * x0 * x0
            s2[r, 0, 1] += w * x0 * x1
            s2[r, 0, 2] += w * x0 * x2
            s2[r, 1, 1] += w * x1 * x1
            s2[r, 1, 2] += w * x1 * x2
            s2[r, 2, 2] += w * x2 * x2
    for r in range(k):
        s2[r, 1, 0] = s2[r, 0, 1]
        s2[r, 2, 0] = s2[r, 0, 2]
        s2[r, 2, 1] = s2[r, 1, 2]
    return area, s1, s2, ns


@njit(cache=True)
def _region_max_distance(v, f, lab, n, d, areas, k):
    """Largest distance of a region's vertices to its plane ``n . x = d``,
    and the sum of squared corner distances weighted by a third of the
    triangle's area."""
    out = np.zeros(k)
    sq = np.zeros(k)
    for t in range(f.shape[0]):
        r = lab[t]
        w = areas[t] / 3.0
        for c in range(3):
            x = f[t, c]
            dist = abs(n[r, 0] * v[x, 0] + n[r, 1] * v[x, 1] + n[r, 2] * v[x, 2] - d[r])
            sq[r] += w * dist * dist
            if dist > out[r]:
                out[r] = dist
    return out, sq


def _diagonal(v):
    return float(np.linalg.norm(v.max(0) - v.min(0))) if v.shape[0] else 0.0


def _region_loops(f, lab, topo, k, n):
    """Boundary loops of every region as vertex cycles, and a (k,) flag of
    regions whose faces do not form an oriented manifold with simple
    boundary loops (a duplicate half-edge, a pinch vertex, a collapsed side)."""
    bad = np.zeros(k, dtype=bool)
    fe = topo.face_edges.astype(np.int64).ravel()
    u = f.ravel()
    vv = f[:, [1, 2, 0]].ravel()
    hl = np.repeat(lab, 3)
    collapsed = fe < 0
    bad[hl[collapsed]] = True
    ne = max(int(topo.edges.shape[0]), 1)
    # Edges with two faces of one region are inside it when the faces
    # traverse them in opposite directions (exactly one goes low -> high).
    off = topo.edge_face_offsets.astype(np.int64)
    cnt = np.diff(off)
    two = np.flatnonzero(cnt == 2)
    same = np.zeros(ne, dtype=bool)
    if two.size:
        la = lab[topo.edge_faces[off[two]]]
        same[two] = la == lab[topo.edge_faces[off[two] + 1]]
        up = np.bincount(fe[~collapsed], weights=(u > vv)[~collapsed], minlength=ne)
        wrong = same[two] & (up[two] != 1)
        bad[la[wrong]] = True
    ok = ~collapsed
    ok[ok] = ~same[fe[ok]]
    u, vv, hl, fe = u[ok], vv[ok], hl[ok], fe[ok]
    key = (hl * ne + fe) * 2 + (u > vv)
    order = np.argsort(key, kind="stable")
    sk = key[order]
    dup = np.zeros(sk.size, dtype=bool)
    dup[1:] = sk[1:] == sk[:-1]
    bad[hl[order[dup]]] = True
    twin = key ^ 1
    pos = np.searchsorted(sk, twin)
    pos = np.minimum(pos, max(sk.size - 1, 0))
    interior = (sk[pos] == twin) if sk.size else np.zeros(0, bool)
    b = np.flatnonzero(~interior)
    bu, bv, bl = u[b], vv[b], hl[b]
    out_key = bl * n + bu
    in_key = bl * n + bv
    for kk in (out_key, in_key):
        s = np.sort(kk)
        d = s[1:] == s[:-1]
        bad[(s[1:][d]) // n] = True
    oo = np.argsort(out_key, kind="stable")
    so = out_key[oo]
    p = np.searchsorted(so, in_key)
    p = np.minimum(p, max(so.size - 1, 0))
    found = so[p] == in_key if so.size else np.zeros(0, bool)
    bad[bl[~found]] = True
    succ = np.where(found, oo[p], -1)
    loops = [[] for _ in range(k)]
    seen = np.zeros(b.size, dtype=bool)
    succ_l = succ.tolist()
    bu_l = bu.tolist()
    for i0 in range(b.size):
        if seen[i0]:
            continue
        cyc = []
        i = i0
        while i >= 0 and not seen[i]:
            seen[i] = True
            cyc.append(bu_l[i])
            i = succ_l[i]
        if i != i0:
            bad[bl[i0]] = True
            continue
        loops[int(bl[i0])].append(np.asarray(cyc, dtype=np.int64))
    return loops, bad


def _lsq_points(base, ids, regions, normals, offsets, n_points):
    """Least-squares points nearest to `base` of the planes ``regions`` of each id.

    ``ids`` and ``regions`` are parallel (a point's planes); returns
    ``(delta (n_points, 3), rank3 (n_points,) bool)``.
    """
    nn = normals[regions]
    r = offsets[regions] - np.einsum("ij,ij->i", nn, base[ids])
    a = np.zeros((n_points, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            a[:, i, j] = a[:, j, i] = np.bincount(ids, weights=nn[:, i] * nn[:, j], minlength=n_points)
    bvec = np.stack([np.bincount(ids, weights=nn[:, i] * r, minlength=n_points) for i in range(3)], axis=1)
    lam, q = np.linalg.eigh(a)
    inv = np.where(lam >= MIN_EIGEN, 1.0 / np.where(lam >= MIN_EIGEN, lam, 1.0), 0.0)
    delta = np.einsum("nij,nj,nkj,nk->ni", q, inv, q, bvec)
    return delta, lam[:, 0] >= MIN_EIGEN


def simplify_regions(v, f, lab, topo, tolerance, curved="keep", surfaces=None):
    """`meshseg.simplify` on validated input (labels of every face, any ids;
    `tolerance` None for the default; `surfaces` the `meshseg.fit_surfaces`
    result for ``project="surfaces"``, else None)."""
    n = v.shape[0]
    m = f.shape[0]
    k = int(lab.max()) + 1 if m else 0
    normals, areas, _ = face_geometry(v, f)
    net = boundary_network(v, f, lab, topology=topo)
    noise = noise_of(v, f, topo, net.chain_vertices, normals, areas)
    tol = default_tolerance(v, noise) if tolerance is None else tolerance
    pn, pd, parea, nsum, maxd, rms = fit_planes(v, f, lab, k, areas, normals)
    present = np.bincount(lab, minlength=k) > 0
    rms_limit = tol if tolerance is not None else max(PLANAR_RMS * noise, TOLERANCE_FLOOR * _diagonal(v))
    planar = present & (parea > 0) & (nsum >= 0.5 * parea) & (maxd <= tol) & (rms <= rms_limit)
    loops, bad = _region_loops(f, lab, topo, k, n)
    prim = None
    projected = np.zeros(k, dtype=bool)
    if surfaces is not None:
        from meshseg.surface_projection import Primitives

        prim = Primitives(surfaces, k)
        planar &= prim.flat(rms, maxd, np.bincount(lab, minlength=k))
        projected = present & ~planar & ~bad & prim.fitted
    coff, cverts, cpair = net.chain_offsets, net.chain_vertices, net.chain_regions
    nc = cpair.shape[0]
    chain_of = np.repeat(np.arange(nc), np.diff(coff))
    bverts = np.unique(cverts)
    # (vertex, region) incidences of the boundary vertices
    isb = np.zeros(n, dtype=bool)
    isb[bverts] = True
    corner_v = f.ravel()
    corner_l = np.repeat(lab, 3)
    sel = isb[corner_v]
    pair = np.unique(corner_v[sel] * max(k, 1) + corner_l[sel])
    pv, pl = pair // max(k, 1), pair % max(k, 1)
    border_edge = np.diff(topo.edge_face_offsets) == 1
    on_border = np.zeros(n, dtype=bool)
    on_border[topo.edges[border_edge].ravel()] = True
    junction = np.zeros(n, dtype=bool)
    junction[net.junctions] = True
    closed = net.chain_closed

    simp = planar & ~bad
    level = np.zeros(k, dtype=np.int64)
    base = prim.interior(v, f, lab, projected, isb, tol) if projected.any() else v
    while True:
        result = _attempt(v, f, lab, k, simp, level, pn, pd, tol, loops, coff, cverts, cpair,
                          chain_of, closed, pv, pl, junction, on_border, base, prim, projected)
        newly = result[-1]
        if not newly.any():
            if result[-2] is not None and result[-2].any():
                # a projected region whose triangles turned: it keeps its vertices
                projected &= ~result[-2]
                base = prim.interior(v, f, lab, projected, isb, tol) if projected.any() else v
                continue
            break
        # a failed region retries with finer chains, then keeps its triangles
        last = newly & (level >= RETRY_LEVELS)
        level[newly & ~last] += 1
        simp &= ~last
    out_v, out_f, out_l, move = result[:4]
    decimated, curved_distance = np.zeros(0, dtype=np.int64), 0.0
    if curved == "decimate":
        from meshseg.curved_decimation import decimate_curved

        out_v, out_f, out_l, decimated, curved_distance = decimate_curved(
            out_v, out_f, out_l, np.flatnonzero(present & ~planar & ~bad), tol, v, f, lab)
    return Simplification(
        vertices=out_v,
        faces=out_f,
        labels=out_l,
        n_regions=int(np.count_nonzero(present)),
        planar=planar,
        untriangulable=np.flatnonzero(planar & ~simp).astype(np.int64),
        tolerance=float(tol),
        noise=float(noise),
        max_vertex_move=float(move),
        max_plane_distance=float(maxd[simp].max()) if simp.any() else 0.0,
        input_faces=int(m),
        decimated=decimated,
        projected=np.flatnonzero(projected).astype(np.int64),
        max_curved_distance=float(curved_distance),
    )


RETRY_LEVELS = 3
"""A region that fails is tried again with its chains simplified to a quarter of
the tolerance, then a sixteenth, then not at all (and its vertices unmoved),
before it keeps its triangles."""


def _attempt(v, f, lab, k, simp, level, pn, pd, tol, loops, coff, cverts, cpair, chain_of, closed,
             pv, pl, junction, on_border, base, prim, projected):
    """One round of rules 3-5 for the regions `simp` at their retry `level`
    (and the `projected` regions, `meshseg.surface_projection`); the last
    item flags the regions that failed (none when the output is final), the
    one before the projected regions whose triangles turned."""
    n = v.shape[0]
    # rule 3: movable boundary vertices (every region around them simplified)
    nonsimp = np.zeros(n, dtype=bool)
    nonsimp[pv[~(simp | projected)[pl] | (level[pl] >= RETRY_LEVELS)]] = True
    touched = np.zeros(n, dtype=bool)
    touched[pv] = True
    movable = touched & ~nonsimp
    near_proj = np.zeros(n, dtype=bool)
    near_proj[pv[projected[pl]]] = True
    pos = base.copy()
    sel = movable[pv]
    ids_v = pv[sel]
    uniq, ids = np.unique(ids_v, return_inverse=True)
    if uniq.size and prim is not None and near_proj[uniq].any():
        pos[uniq] = prim.move(v, uniq, ids.reshape(-1), pl[sel], pn, pd, ~near_proj[uniq], _lsq_points, tol)
    elif uniq.size:
        delta, _ = _lsq_points(v[uniq], ids.reshape(-1), pl[sel], pn, pd, uniq.size)
        ln = np.linalg.norm(delta, axis=1)
        scale = np.where(ln > tol, tol / np.where(ln > 0, ln, 1.0), 1.0)
        pos[uniq] = v[uniq] + delta * scale[:, None]
    if prim is not None and projected.any():
        pos = prim.untangle(v, pos, f, lab, projected)
    # rule 4: kept chain vertices
    both = np.ones(cpair.shape[0], dtype=bool)
    for side in range(2):
        r = cpair[:, side]
        both &= (r < 0) | simp[np.maximum(r, 0)]
    keep = ~both[chain_of] if chain_of.size else np.zeros(0, bool)
    keep = keep.copy()
    for c in np.flatnonzero(both & closed):
        s, e = coff[c], coff[c + 1]
        d = np.linalg.norm(pos[cverts[s:e]] - pos[cverts[s]], axis=1)
        keep[s + int(np.argmax(d))] = True
    lv = np.zeros(cpair.shape[0], dtype=np.int64)
    for side in range(2):
        r = cpair[:, side]
        lv = np.maximum(lv, np.where(r >= 0, level[np.maximum(r, 0)], 0))
    chain_tol = np.where(lv >= RETRY_LEVELS, 0.0, tol / 4.0 ** lv)
    keep = douglas_peucker(pos, coff, cverts, chain_tol, keep)
    kept = np.zeros(n, dtype=bool)
    kept[cverts[keep]] = True
    kept[junction] = True
    # a loop needs 3 kept vertices: keep its vertex farthest from the kept
    # ones until it has (the flag is the vertex's, so both regions beside
    # the chain see it)
    for r in np.flatnonzero(simp):
        for loop in loops[r]:
            while 0 < np.count_nonzero(kept[loop]) < 3 and not kept[loop].all():
                kp = pos[loop[kept[loop]]]
                d = np.linalg.norm(pos[loop][:, None] - kp[None], axis=2).min(axis=1)
                d[kept[loop]] = -1.0
                kept[loop[int(np.argmax(d))]] = True
    # junctions joined by a chain reduced to one segment become one vertex
    rep = np.arange(n)
    cand = []
    for c in np.flatnonzero(both & ~closed & (cpair[:, 0] >= 0)):
        s, e = coff[c], coff[c + 1]
        if np.count_nonzero(keep[s:e]) == 2:
            a, b = int(cverts[s]), int(cverts[e - 1])
            if (a != b and movable[a] and movable[b] and junction[a] and junction[b]
                    and not near_proj[a] and not near_proj[b]
                    and np.linalg.norm(v[a] - v[b]) <= 2 * tol):
                cand.append((a, b))
    move = float(np.linalg.norm(pos - v, axis=1).max()) if n else 0.0
    if cand:
        parent = {}

        def root(x):
            while parent.get(x, x) != x:
                x = parent[x]
            return x

        for a, b in cand:
            ra, rb = root(a), root(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
        members = {}
        for x in set(parent) | set(parent.values()):
            members.setdefault(root(x), []).append(x)
        groups = [sorted(g) for g in members.values() if len(g) > 1]
        if groups:
            gid = np.concatenate([[i] * len(g) for i, g in enumerate(groups)]).astype(np.int64)
            gv = np.concatenate(groups).astype(np.int64)
            base = np.stack([v[g].mean(axis=0) for g in groups])
            vi = np.full(n, -1)
            vi[gv] = gid
            s2 = vi[pv] >= 0
            pairs = np.unique(vi[pv[s2]] * max(k, 1) + pl[s2])
            delta, full = _lsq_points(base, pairs // max(k, 1), pairs % max(k, 1), pn, pd, len(groups))
            target = base + delta
            for i, g in enumerate(groups):
                if full[i] and np.all(np.linalg.norm(v[g] - target[i], axis=1) <= tol):
                    rep[g] = g[0]
                    pos[g[0]] = target[i]
                    move = max(move, float(np.linalg.norm(v[g] - target[i], axis=1).max()))
    # rule 5: triangulate
    failed = np.zeros(k, dtype=bool)
    tris, tlab = [], []
    for r in np.flatnonzero(simp):
        t = _triangulate_region(r, loops[r], kept, rep, pos, pn[r])
        if t is None:
            failed[r] = True
        else:
            tris.append(t)
            tlab.append(np.full(t.shape[0], r, dtype=np.int64))
    if failed.any():
        return None, None, None, None, None, failed
    keep_faces = ~simp[lab]
    kf = f[keep_faces]
    all_f = np.concatenate(tris + [kf]) if tris else kf
    all_l = np.concatenate(tlab + [lab[keep_faces]]) if tlab else lab[keep_faces]
    n_simp_tris = all_f.shape[0] - kf.shape[0]
    # closed and manifold where the input is: blame simplified triangles on bad edges
    bad_r = _bad_edge_regions(all_f, all_l, n_simp_tris, on_border, n)
    if bad_r.size:
        failed[bad_r] = True
        return None, None, None, None, None, failed
    turned = np.zeros(k, dtype=bool)
    for r in np.flatnonzero(projected):
        turned[r] = not prim.faces_ok(v, pos, f, lab, r)
    used = np.unique(all_f)
    remap = np.full(n, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    order = np.argsort(all_l, kind="stable")
    return (pos[used].copy(), remap[all_f[order]], all_l[order], move, turned, failed)


def _triangulate_region(r, region_loops, kept, rep, pos, normal):
    if not region_loops:
        return None
    rings = []
    for loop in region_loops:
        x = rep[loop[kept[loop]]]
        if x.size:
            same = x == np.roll(x, 1)
            x = x[~same] if not same.all() else x[:1]
        if x.size < 3:
            return None
        rings.append(x)
    e0 = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(normal, e0)
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    ids = np.concatenate(rings)
    origin = pos[ids].mean(axis=0)  # plane coordinates about the region, for precision
    p3 = pos[ids] - origin
    p2 = np.stack([p3 @ u, p3 @ w], axis=1)
    ends = np.cumsum([x.size for x in rings])
    areas = []
    s = 0
    for e in ends:
        q = p2[s:e]
        areas.append(0.5 * float(np.dot(q[:, 0], np.roll(q[:, 1], -1)) - np.dot(np.roll(q[:, 0], -1), q[:, 1])))
        s = e
    outer = int(np.argmax(areas))
    if outer != 0:
        order = [outer] + [i for i in range(len(rings)) if i != outer]
        rings = [rings[i] for i in order]
        ids = np.concatenate(rings)
        p3 = pos[ids] - origin
        p2 = np.stack([p3 @ u, p3 @ w], axis=1)
        ends = np.cumsum([x.size for x in rings])
    tri = triangulate_polygon(p2, ends)
    if tri is None:
        return None
    t = ids[tri]
    a, b, c = pos[t[:, 0]], pos[t[:, 1]], pos[t[:, 2]]
    nt = np.cross(b - a, c - a)
    if np.any(nt @ normal <= 0):
        return None
    return t


def _bad_edge_regions(faces, labels, n_simp, on_border, n):
    """Regions of simplified triangles (the first `n_simp`) on an edge that is
    non-manifold, wound the same way twice, or open off the input border."""
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    tri = np.repeat(np.arange(faces.shape[0]), 3)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * n + hi
    dkey = a * n + b
    uk, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    ud, dcnt = np.unique(dkey, return_counts=True)
    bad_dir = np.isin(dkey, ud[dcnt > 1])
    c = cnt[inv]
    bad = (c > 2) | bad_dir | ((c == 1) & ~(on_border[a] & on_border[b]))
    hit = tri[bad]
    hit = hit[hit < n_simp]
    return np.unique(labels[hit])
