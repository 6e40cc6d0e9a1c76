"""Slow, obviously-correct reference implementations of the stages.

Each follows the definition in ALGORITHM.md literally, with no speed-ups,
and shares only the pair dot product (`meshseg.geometry.pair_dots`, which
defines the angle) with the library.
"""

from __future__ import annotations

import math

import numpy as np

from meshseg.geometry import face_geometry, pair_dots


def adjacent_pairs(faces):
    """Face pairs sharing an edge, by comparing every pair of faces (O(m^2))."""
    sides = []
    for f in faces:
        s = set()
        for k in range(3):
            a, b = int(f[k]), int(f[(k + 1) % 3])
            if a != b:
                s.add((min(a, b), max(a, b)))
        sides.append(s)
    out = [(i, j) for i in range(len(faces)) for j in range(i + 1, len(faces)) if sides[i] & sides[j]]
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
