"""Slow, obviously-correct reference implementations of the stages.

Each follows the definition in docs/ALGORITHM.md literally, with no speed-ups,
and shares only the pair dot product (`meshseg.geometry.pair_dots`, which
defines the angle) with the library.
"""

from __future__ import annotations

import math

import numpy as np

from meshseg.geometry import face_geometry, pair_dots


def _sides_and_edges(faces):
    """Each face's set of sides (vertex pairs, a repeated index's side left
    out) and, for each side, the faces on it in ascending order."""
    sides = []
    on_edge = {}
    for i, f in enumerate(faces):
        s = set()
        for k in range(3):
            a, b = int(f[k]), int(f[(k + 1) % 3])
            if a != b:
                s.add((min(a, b), max(a, b)))
        sides.append(s)
        for e in s:
            on_edge.setdefault(e, []).append(i)
    return sides, on_edge


def adjacent_pairs(faces, fan_limit=None):
    """Face pairs sharing an edge, by comparing every pair of faces (O(m^2)).

    D1: every two faces on an edge are adjacent, unless the edge has more
    than `fan_limit` faces (`meshseg.adjacency.FAN_LIMIT`); then (D1b) only
    faces next to each other in the edge's ascending face list are, the last
    next to the first.
    """
    if fan_limit is None:
        from meshseg.adjacency import FAN_LIMIT as fan_limit
    sides, on_edge = _sides_and_edges(faces)

    def adjacent_on(e, i, j):
        fs = on_edge[e]
        if len(fs) <= fan_limit:
            return True
        p, q = fs.index(i), fs.index(j)
        return abs(p - q) in (1, len(fs) - 1)

    out = [(i, j) for i in range(len(faces)) for j in range(i + 1, len(faces))
           if any(adjacent_on(e, i, j) for e in sides[i] & sides[j])]
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def canonical(labels):
    """Renumber by first appearance."""
    seen = {}
    return np.array([seen.setdefault(int(x), len(seen)) for x in labels], dtype=np.int64)


def triangle_merging(vertices, faces, tri_angle, lsc, unoriented):
    """Stage 1 by the definition: sorted pairs, max over all triangle pairs."""
    normals, _, degenerate = face_geometry(np.asarray(vertices, float), np.asarray(faces))
    pairs = adjacent_pairs(faces)
    pairs = np.array([p for p in pairs if not degenerate[p[0]] and not degenerate[p[1]]], dtype=np.int64).reshape(-1, 2)
    cos_t = math.cos(math.radians(tri_angle))
    dots = pair_dots(normals, pairs, unoriented=unoriented)
    order = sorted(range(len(pairs)), key=lambda i: (-dots[i], pairs[i][0], pairs[i][1]))
    region = list(range(len(faces)))
    members = {f: [f] for f in range(len(faces))}
    allpairs_dot = None
    if lsc:
        allpairs_dot = normals @ normals.T
        # Same rounding as pair_dots: evaluate term by term.
        allpairs_dot = (
            normals[:, None, 0] * normals[None, :, 0]
            + normals[:, None, 1] * normals[None, :, 1]
            + normals[:, None, 2] * normals[None, :, 2]
        )
        if unoriented:
            allpairs_dot = np.abs(allpairs_dot)
    for i in order:
        if dots[i] < cos_t:
            break
        a, b = region[pairs[i][0]], region[pairs[i][1]]
        if a == b:
            continue
        if lsc:
            ma, mb = members[a], members[b]
            if allpairs_dot[np.ix_(ma, mb)].min() < cos_t:
                continue
        for f in members[b]:
            region[f] = a
        members[a].extend(members.pop(b))
    return canonical(region)


def region_merging(labels, faces, normals, areas, flip, unoriented, region_angle=None):
    """Stage 2 by the definition: rescore every adjacent pair after each merge.

    Uses the conventions of `meshseg.region_merging` (sums in face order,
    merged sum ``S[a] + s * S[b]`` kept under the smaller id ``a``, ties by
    ``(min id, max id)``, no normal when ``|S| <= cos(30 deg) * area``).
    Returns the merge list ``[(a, b, dot), ...]`` run to the end, or up to
    `region_angle` when given.
    """
    labels = np.asarray(labels)
    k = int(labels.max()) + 1
    S = np.zeros((k, 3))
    A = np.zeros(k)
    for f in range(len(labels)):
        w = areas[f] * (-1.0 if (unoriented and flip[f]) else 1.0)
        S[labels[f]] += w * normals[f]
        A[labels[f]] += areas[f]
    pairs = adjacent_pairs(faces)
    adj = set()
    for i, j in pairs:
        a, b = int(labels[i]), int(labels[j])
        if a != b:
            adj.add((min(a, b), max(a, b)))
    alive = set(range(k))

    def normal(r):
        ln = math.sqrt(S[r, 0] * S[r, 0] + S[r, 1] * S[r, 1] + S[r, 2] * S[r, 2])
        if ln > math.cos(math.radians(30.0)) * A[r] and ln > 0.0:
            return S[r] / ln
        return None

    out = []
    cos_t = -2.0 if region_angle is None else math.cos(math.radians(region_angle))
    while True:
        best = None
        for a, b in adj:
            na, nb = normal(a), normal(b)
            if na is None or nb is None:
                continue
            d = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2]
            if unoriented:
                d = abs(d)
            key = (-d, a, b)
            if best is None or key < best:
                best = key
        if best is None or -best[0] < cos_t:
            return out
        d, a, b = -best[0], best[1], best[2]
        out.append((a, b, d))
        sab = S[a, 0] * S[b, 0] + S[a, 1] * S[b, 1] + S[a, 2] * S[b, 2]
        s = -1.0 if (unoriented and sab < 0) else 1.0
        S[a] = S[a] + s * S[b]
        A[a] += A[b]
        alive.discard(b)
        new = set()
        for x, y in adj:
            x2 = a if x == b else x
            y2 = a if y == b else y
            if x2 != y2:
                new.add((min(x2, y2), max(x2, y2)))
        adj = new


def bilateral_normals(vertices, faces, iterations, sigma_r, sigma_s, neighborhood, unoriented,
                      method="bilateral"):
    """Bilateral normal filtering by its formula (docs/ALGORITHM.md, "Normal filtering").

    Neighbours by comparing the vertex sets of every pair of faces, the
    weights written as the paper writes them (``|n_i - n_j|`` as a vector
    difference), Jacobi passes. ``method="guided"`` takes the range term
    from `guidance_normals` of each pass's normals.
    """
    vertices = np.asarray(vertices, float)
    faces = np.asarray(faces)
    normals, areas, degenerate = face_geometry(vertices, faces)
    m = len(faces)
    centroids = vertices[faces].sum(axis=1) / 3.0
    if iterations == 0:
        return normals.copy()
    if sigma_s is None:
        pairs = adjacent_pairs(faces)
        if len(pairs) == 0:
            return normals.copy()
        sigma_s = float(np.mean([np.linalg.norm(centroids[i] - centroids[j]) for i, j in pairs]))
        if sigma_s == 0.0:
            return normals.copy()
    if neighborhood is None:
        neighborhood = "vertex" if method == "guided" else "edge"
    shared = 1 if neighborhood == "vertex" else 2
    corner_sets = [set(int(x) for x in f) for f in faces]
    nbrs = [
        [j for j in range(m) if j != i and not degenerate[j] and len(corner_sets[i] & corner_sets[j]) >= shared]
        for i in range(m)
    ]
    chord_r = 2.0 * math.sin(math.radians(sigma_r) / 2.0)
    cur = normals.copy()
    for _ in range(iterations):
        guide = guidance_normals(faces, cur, areas, degenerate, unoriented) if method == "guided" else cur
        nxt = cur.copy()
        for i in range(m):
            if degenerate[i]:
                continue
            total = areas[i] * cur[i]
            weight = areas[i]
            for j in nbrs[i]:
                nj = cur[j]
                # The sign test rounds as the kernel's dot does (term by
                # term): at 90 degrees either side is right, so both must
                # pick the same.
                if unoriented and cur[i, 0] * nj[0] + cur[i, 1] * nj[1] + cur[i, 2] * nj[2] < 0.0:
                    nj = -nj
                ws = math.exp(-float(np.sum((centroids[i] - centroids[j]) ** 2)) / (2.0 * sigma_s**2))
                gi, gj = guide[i], guide[j]
                if unoriented and gi[0] * gj[0] + gi[1] * gj[1] + gi[2] * gj[2] < 0.0:
                    gj = -gj
                wr = math.exp(-float(np.sum((gi - gj) ** 2)) / (2.0 * chord_r**2))
                total = total + areas[j] * ws * wr * nj
                weight += areas[j] * ws * wr
            # A sum shorter than 1e-12 of its weight has cancelled: keep.
            length = float(np.linalg.norm(total))
            if length > 1e-12 * weight:
                nxt[i] = total / length
        cur = nxt
    return cur


def guidance_normals(faces, normals, areas, degenerate, unoriented, eps=1e-3):
    """Guided normal filtering's guidance by its formula (Zhang et al. 2015,
    docs/ALGORITHM.md NF8).

    A patch is a face and every non-degenerate face sharing a vertex with
    it; its consistency ``H = max |n_a - n_b| * max phi / (eps + sum phi)``
    over its member pairs and over its edges (two members sharing two
    corners). Each face's guidance is the area-weighted mean normal of the
    patch with the smallest H among those holding it, scanned in ascending
    face order, a later patch winning only by more than 1e-12. Unoriented,
    members are flipped to agree with the patch's face, and the guidance to
    agree with the face's normal.
    """
    m = len(faces)
    corner_sets = [set(int(x) for x in f) for f in faces]
    patches = [
        sorted(j for j in range(m) if not degenerate[j] and corner_sets[i] & corner_sets[j])
        if not degenerate[i] else []
        for i in range(m)
    ]

    def oriented(j, a):
        n = normals[a]
        return -n if unoriented and float(np.dot(normals[j], n)) < 0.0 else n

    score = np.full(m, np.inf)
    mean = np.zeros((m, 3))
    for j in range(m):
        if degenerate[j]:
            continue
        members = {a: oriented(j, a) for a in patches[j]}
        d = max(float(np.linalg.norm(members[a] - members[b])) for a in members for b in members)
        phis = [float(np.linalg.norm(members[a] - members[b]))
                for a in members for b in members if a < b and len(corner_sets[a] & corner_sets[b]) >= 2]
        score[j] = d * (max(phis) if phis else 0.0) / (eps + sum(phis))
        total = sum(areas[a] * members[a] for a in members)
        length = float(np.linalg.norm(total))
        mean[j] = total / length if length > 1e-12 * sum(areas[a] for a in members) else normals[j]
    guide = np.zeros((m, 3))
    for i in range(m):
        if degenerate[i]:
            continue
        k = patches[i][0]
        for j in patches[i][1:]:
            if score[j] < score[k] - 1e-12:
                k = j
        g = mean[k]
        guide[i] = -g if unoriented and float(np.dot(normals[i], g)) < 0.0 else g
    return guide


def noisy_regions(vertices, faces, labels, normals, degenerate, noise_angle=1.0, min_faces=10):
    """Stage 3's noise verdict per region by its definition (docs/ALGORITHM.md, stage 3).

    Own neighbours by comparing the sides of every pair of faces (an edge
    with exactly two faces), tested in the order of the face's sides
    (corners ``k``, ``k + 1``), as the definition's interpolation is
    written. Returns (k,) int: 1 noisy, 0 clean, -1 too small to tell.
    """
    vertices = np.asarray(vertices, float)
    faces = np.asarray(faces)
    labels = np.asarray(labels)
    cos_t = math.cos(math.radians(noise_angle))
    on_edge = {}
    for i, f in enumerate(faces.tolist()):
        for k in range(3):
            a, b = f[k], f[(k + 1) % 3]
            on_edge.setdefault((min(a, b), max(a, b)), []).append(i)
    csum = [[float(vertices[f[0], i] + vertices[f[1], i] + vertices[f[2], i]) for i in range(3)] for f in faces]

    def dot(x, y):
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

    def cross(x, y):
        return [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]

    def sub(x, y):
        return [x[0] - y[0], x[1] - y[1], x[2] - y[2]]

    judged, hits = {}, {}
    for i, f in enumerate(faces.tolist()):
        if degenerate[i]:
            continue
        own = []
        for k in range(3):
            a, b = f[k], f[(k + 1) % 3]
            fs = on_edge[(min(a, b), max(a, b))]
            if len(fs) != 2:
                continue
            g = fs[0] if fs[1] == i else fs[1]
            if labels[g] == labels[i] and not degenerate[g]:
                own.append(g)
        if len(own) < 2:
            continue
        n = list(normals[i])
        far = all(dot(n, list(normals[g])) <= cos_t for g in own)
        p = csum[i]
        q = [csum[g] for g in own]
        if len(own) == 2:
            d = sub(q[1], q[0])
            ll = dot(d, d)
            if ll == 0.0:
                continue
            t = dot(sub(p, q[0]), d) / ll
            w = [1.0 - t, t]
        else:
            m = cross(sub(q[1], q[0]), sub(q[2], q[0]))
            mm = dot(m, m)
            if mm == 0.0:
                continue
            wa = dot(cross(sub(q[1], p), sub(q[2], p)), m) / mm
            wb = dot(cross(sub(q[2], p), sub(q[0], p)), m) / mm
            w = [wa, wb, 1.0 - wa - wb]
        s = [sum(w[j] * normals[own[j], c] for j in range(len(own))) for c in range(3)]
        off = dot(n, s) <= cos_t * math.sqrt(dot(s, s))
        r = int(labels[i])
        judged[r] = judged.get(r, 0) + 1
        hits[r] = hits.get(r, 0) + int(far and off)
    k = int(labels.max()) + 1
    out = np.full(k, -1, dtype=np.int64)
    for r in range(k):
        if judged.get(r, 0) >= min_faces:
            out[r] = 1 if 2 * hits[r] >= judged[r] else 0
    return out


def assign_degenerate(labels, faces, degenerate, fan_limit=None):
    """Degenerate faces take the label of the adjacent labelled face's region
    they share the most edges with (ties: the smaller label), round after
    round from the previous round's state, until nothing changes; adjacency
    by D1/D1b as in `adjacent_pairs`. Returns the labels (not renumbered)."""
    if fan_limit is None:
        from meshseg.adjacency import FAN_LIMIT as fan_limit
    sides, on_edge = _sides_and_edges(faces)

    def through(e, f):
        fs = on_edge[e]
        if len(fs) <= fan_limit:
            return [g for g in fs if g != f]
        p = fs.index(f)
        return [fs[p - 1], fs[(p + 1) % len(fs)]]

    out = [int(x) for x in labels]
    done = [not d for d in degenerate]
    while True:
        decided = {}
        for f in range(len(faces)):
            if done[f]:
                continue
            votes = {}
            for e in sides[f]:
                for lab in {out[g] for g in through(e, f) if done[g]}:
                    votes[lab] = votes.get(lab, 0) + 1
            if votes:
                decided[f] = min(votes, key=lambda lab: (-votes[lab], lab))
        if not decided:
            return np.array(out, dtype=np.int64)
        for f, lab in decided.items():
            out[f] = lab
            done[f] = True


def segment_vertices(points, fixed, trim_angle):
    """`meshseg.boundary_network.segment_vertices` with `heapq`: the greedy
    removal of the flattest vertex of a closed loop (ties by position),
    ``180 - ABV`` from the kernel `_turn` (the rule, not the angle, is checked)."""
    import heapq

    from meshseg.boundary_network import _turn

    p = np.ascontiguousarray(points, dtype=np.float64)
    k = p.shape[0]
    keep = [True] * k
    if k <= 3:
        return np.array(keep)
    prv = [(i - 1) % k for i in range(k)]
    nxt = [(i + 1) % k for i in range(k)]
    cur = {}
    heap = []
    for i in range(k):
        if not fixed[i]:
            cur[i] = _turn(p, prv[i], i, nxt[i])
            if cur[i] <= trim_angle:
                heapq.heappush(heap, (cur[i], i))
    remaining = k
    while heap:
        d, i = heapq.heappop(heap)
        if not keep[i] or d != cur[i] or remaining <= 3:
            continue
        keep[i] = False
        remaining -= 1
        a, b = prv[i], nxt[i]
        nxt[a], prv[b] = b, a
        for q in (a, b):
            if not fixed[q] and keep[q]:
                cur[q] = _turn(p, prv[q], q, nxt[q])
                if cur[q] <= trim_angle:
                    heapq.heappush(heap, (cur[q], q))
    return np.array(keep)
