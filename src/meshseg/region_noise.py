"""Stage 3's noise judgement: which regions are noisy or clean, and which
pairs of regions trimming may trade triangles between.

Trimming's two rules (small regions, noisy parts) move triangles between
two regions only where `_may_trim` allows it: when their normals agree
within ``SAME_ANGLE`` (1 degree), or when neither is clean and at least one
is noisy. A D8 island next to a clean surface, and a crease between clean
surfaces, stay.

**Noisy regions (D9, a project decision beyond the paper).** Whether a
surface is noisy is judged per triangle, on the mesh's own face normals
(not the filtered ones of `normal_smoothing`: noise is a property of the
surface, and the filter hides it while leaving the stage-1 fragments). A
non-degenerate triangle with at least two own neighbours (across a
manifold edge, same region, not degenerate) is *noisy* when both

(a) every own neighbour's normal is at least ``NOISE_ANGLE`` (1 degree)
    from its own, and
(b) its normal is at least ``NOISE_ANGLE`` from the linear interpolation
    of its own neighbours' normals at its centroid (on the line through
    the two neighbours' centroids, or by barycentric coordinates in the
    triangle of the three, the centroid projected into its plane).

(b) is a second difference of the normal field: a smooth surface's normals
are locally linear in position (exactly so on a cylinder or a sphere), so
it is ~0 on a finely meshed curved surface and about the noise itself on a
noisy one. (a) covers CAD tessellations, whose normals are piecewise
constant: on a faceted cylinder (b) sees the facet steps, but every
triangle there has a neighbour in its own plane (the other half of its
facet). A region with at least ``MIN_FACES`` (10) judged triangles is
noisy when at least half of them are (their median disagreement is at
least 1 degree), *clean* otherwise; with fewer it is too small to tell.
The counts are integers, so the verdict does not depend on any summation
order. Measured per region (30 triangles or more) after stage 2 on the CAD
parts of `benchmarks/quality.py`, the median is 0-0.9 degrees on every
clean CAD tessellation (flat, cylindrical, conical, strip and fan
tessellations), 1.2-9 degrees at noise X = 5-10 % of the edge length
(most regions 0.5-0.9 at X = 2, where stage 1 makes almost no
fragments). A curved surface meshed so coarsely that one triangle spans a
large part of its radius looks noisy too (small holes of the remeshed
`featuretype` part: 2-6 degrees without noise). The earlier test, a mean
dihedral angle of at least 1 degree, called every curved region rough,
clean or not, and let trimming absorb the small features around it: on
the clean Fusion 360 part 24013 (stage 2: 65 regions, the truth) it left
35, now 65. Ten judged triangles are needed for a verdict because a clean
verdict vetoes trimming: with three, as the earlier test had, a 5-triangle
noise fragment is sometimes called clean and stays (6 of them on the
1.31M-triangle noisy sphere of `benchmarks/bench_engine.py`).

Every kernel is jitted (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from ._jit import njit


NOISE_ANGLE = 1.0
"""Per-triangle disagreement, in degrees, at which a triangle counts as noisy (`_face_noise`)."""
COS_NOISE = math.cos(math.radians(NOISE_ANGLE))
MIN_FACES = 10
"""A region with fewer judged triangles is too small to tell (`_noise_flag`)."""
SAME_ANGLE = 1.0
"""Regions whose normals agree within this many degrees may always trade triangles."""
COS_SAME = math.cos(math.radians(SAME_ANGLE))


def _region_normals(labels, normals, areas, k):
    """(k, 3) area-weighted unit normals of the regions (zero where they cancel).

    Sums of ``area * normal`` in face order, as ``np.bincount`` adds.
    """
    return _region_normals_kernel(labels, normals, areas, k)


@njit(cache=True)
def _region_normals_kernel(labels, normals, areas, k):
    s = np.zeros((k, 3))
    for f in range(labels.shape[0]):
        r = labels[f]
        a = areas[f]
        s[r, 0] += a * normals[f, 0]
        s[r, 1] += a * normals[f, 1]
        s[r, 2] += a * normals[f, 2]
    out = np.zeros((k, 3))
    for r in range(k):
        ln = math.sqrt(s[r, 0] * s[r, 0] + s[r, 1] * s[r, 1] + s[r, 2] * s[r, 2])
        if ln > 0:
            for i in range(3):
                out[r, i] = s[r, i] / ln
    return out


@njit(cache=True, helper=True)
def _may_trim(noisy, rn, r, s):
    """Whether trimming may move triangles between regions r and s.

    Yes between regions whose normals agree within `SAME_ANGLE` (nothing
    there to keep); otherwise no when either side is a clean surface (its
    boundary is a feature), yes when at least one side is noisy and the
    other noisy or too small to tell.
    """
    d = rn[r, 0] * rn[s, 0] + rn[r, 1] * rn[s, 1] + rn[r, 2] * rn[s, 2]
    if d >= COS_SAME:
        return True
    if noisy[r] == 0 or noisy[s] == 0:
        return False  # a clean surface on either side
    return noisy[r] == 1 or noisy[s] == 1


@njit(cache=True, helper=True)
def _face_noise(f, labels, csum, face_edges, e_off, e_faces, normals, degenerate, cos_noise):
    """Whether face `f` looks noisy within its region: 0 not judged, 1 no, 2 yes.

    Judged are non-degenerate faces with at least two *own* neighbours
    (across a manifold edge, same label, not degenerate). The face is noisy
    when both (a) every own neighbour's normal is at least ``NOISE_ANGLE``
    from its own (no neighbour continues its plane: on a CAD tessellation
    of a curved surface the other half of the facet does) and (b) its
    normal is at least ``NOISE_ANGLE`` from the linear interpolation of the
    own neighbours' normals at its centroid (along the line through two
    neighbours' centroids, or by barycentric coordinates in the triangle of
    three; a smooth surface's normals are locally linear, so this second
    difference is ~0 on a fine curved mesh and about the noise on a noisy
    one). A face whose neighbours' centroids coincide or are collinear is
    not judged. ``ang >= NOISE_ANGLE`` is evaluated as ``dot <= cos``.
    """
    if degenerate[f]:
        return 0
    r = labels[f]
    g0 = -1
    g1 = -1
    g2 = -1
    cnt = 0
    for j in range(3):
        e = face_edges[f, j]
        if e < 0 or e_off[e + 1] - e_off[e] != 2:
            continue
        g = e_faces[e_off[e]]
        if g == f:
            g = e_faces[e_off[e] + 1]
        if labels[g] != r or degenerate[g]:
            continue
        if cnt == 0:
            g0 = g
        elif cnt == 1:
            g1 = g
        else:
            g2 = g
        cnt += 1
    if cnt < 2:
        return 0
    n0 = normals[f, 0]
    n1 = normals[f, 1]
    n2 = normals[f, 2]
    # (a) no own neighbour within NOISE_ANGLE
    for g in (g0, g1, g2):
        if g >= 0 and n0 * normals[g, 0] + n1 * normals[g, 1] + n2 * normals[g, 2] > cos_noise:
            return 1  # a neighbour continues its plane: not noisy, whatever (b) says
    # Centroids times 3 (the factor cancels in the interpolation weights).
    p0, p1, p2 = csum[f, 0], csum[f, 1], csum[f, 2]
    a0, a1, a2 = csum[g0, 0], csum[g0, 1], csum[g0, 2]
    b0, b1, b2 = csum[g1, 0], csum[g1, 1], csum[g1, 2]
    if cnt == 2:
        d0 = b0 - a0
        d1 = b1 - a1
        d2 = b2 - a2
        ll = d0 * d0 + d1 * d1 + d2 * d2
        if ll == 0.0:
            return 0
        t = ((p0 - a0) * d0 + (p1 - a1) * d1 + (p2 - a2) * d2) / ll
        w0 = 1.0 - t
        s0 = w0 * normals[g0, 0] + t * normals[g1, 0]
        s1 = w0 * normals[g0, 1] + t * normals[g1, 1]
        s2 = w0 * normals[g0, 2] + t * normals[g1, 2]
    else:
        # Barycentric coordinates of p (projected) in the triangle a b c.
        c0, c1, c2 = csum[g2, 0], csum[g2, 1], csum[g2, 2]
        m0, m1, m2 = _cross(b0 - a0, b1 - a1, b2 - a2, c0 - a0, c1 - a1, c2 - a2)
        mm = m0 * m0 + m1 * m1 + m2 * m2
        if mm == 0.0:
            return 0
        x0, x1, x2 = _cross(b0 - p0, b1 - p1, b2 - p2, c0 - p0, c1 - p1, c2 - p2)
        wa = (x0 * m0 + x1 * m1 + x2 * m2) / mm
        x0, x1, x2 = _cross(c0 - p0, c1 - p1, c2 - p2, a0 - p0, a1 - p1, a2 - p2)
        wb = (x0 * m0 + x1 * m1 + x2 * m2) / mm
        wc = 1.0 - wa - wb
        s0 = wa * normals[g0, 0] + wb * normals[g1, 0] + wc * normals[g2, 0]
        s1 = wa * normals[g0, 1] + wb * normals[g1, 1] + wc * normals[g2, 1]
        s2 = wa * normals[g0, 2] + wb * normals[g1, 2] + wc * normals[g2, 2]
    # (b) angle(n, s) >= NOISE_ANGLE, as n . s <= cos * |s| (a vanishing s counts).
    ls = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    off = n0 * s0 + n1 * s1 + n2 * s2 <= cos_noise * ls
    return 2 if off else 1


@njit(cache=True)
def _corner_sums(vertices, faces):
    """(m, 3) sums of each face's corners (three times its centroid)."""
    out = np.empty((faces.shape[0], 3))
    for f in range(faces.shape[0]):
        for i in range(3):
            out[f, i] = vertices[faces[f, 0], i] + vertices[faces[f, 1], i] + vertices[faces[f, 2], i]
    return out


@njit(cache=True, helper=True)
def _cross(x0, x1, x2, y0, y1, y2):
    return x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0


@njit(cache=True, helper=True)
def _noise_flag(judged, noisy):
    """-1: fewer than `MIN_FACES` judged faces; 1: at least half of them noisy; else 0."""
    if judged < MIN_FACES:
        return -1
    return 1 if 2 * noisy >= judged else 0


@njit(cache=True)
def _face_states(labels, csum, face_edges, e_off, e_faces, normals, degenerate, cos_noise):
    """(m,) int8 `_face_noise` of every face."""
    out = np.empty(labels.shape[0], dtype=np.int8)
    for f in range(labels.shape[0]):
        out[f] = _face_noise(f, labels, csum, face_edges, e_off, e_faces, normals, degenerate,
                             cos_noise)
    return out


@njit(cache=True)
def _refresh_states(dirty, vf_off, vf, states, labels, csum, face_edges, e_off, e_faces, normals,
                    degenerate, cos_noise):
    """Recompute the states of the faces at `dirty` vertices: every face that
    changed label or has a neighbour that did (it shares two vertices with it)."""
    for v in range(dirty.shape[0]):
        if dirty[v]:
            for i in range(vf_off[v], vf_off[v + 1]):
                f = vf[i]
                states[f] = _face_noise(f, labels, csum, face_edges, e_off, e_faces, normals,
                                        degenerate, cos_noise)


@njit(cache=True)
def _noise_kernel(labels, states, k):
    """(k,) int8 noise flags of the regions (`_noise_flag` of their faces' states)."""
    judged = np.zeros(k, dtype=np.int64)
    hits = np.zeros(k, dtype=np.int64)
    for f in range(labels.shape[0]):
        x = states[f]
        if x > 0:
            judged[labels[f]] += 1
            if x == 2:
                hits[labels[f]] += 1
    out = np.empty(k, dtype=np.int8)
    for r in range(k):
        out[r] = _noise_flag(judged[r], hits[r])
    return out


@njit(cache=True)
def _stale_regions(dirty, vf_off, vf, labels, k):
    """(k,) bool: regions with a face at a `dirty` vertex (all that gained or lost faces)."""
    out = np.zeros(k, dtype=np.bool_)
    for v in range(dirty.shape[0]):
        if dirty[v]:
            for i in range(vf_off[v], vf_off[v + 1]):
                out[labels[vf[i]]] = True
    return out


@njit(cache=True)
def _update_region_stats(stale, reg_off, reg_faces, labels, normals, areas, states, noisy, rn):
    """Recompute `noisy` and `rn` of the `stale` regions in place.

    A region's faces ascending visit its faces in face order: the normal
    sums are those of `_region_normals_kernel` bit for bit, and the noise
    counts (integers) those of `_noise_kernel`.
    """
    for r in range(noisy.shape[0]):
        if not stale[r]:
            continue
        judged = 0
        hits = 0
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for i in range(reg_off[r], reg_off[r + 1]):
            f = reg_faces[i]
            a = areas[f]
            s0 += a * normals[f, 0]
            s1 += a * normals[f, 1]
            s2 += a * normals[f, 2]
            x = states[f]
            if x > 0:
                judged += 1
                if x == 2:
                    hits += 1
        noisy[r] = _noise_flag(judged, hits)
        ln = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        if ln > 0:
            rn[r, 0] = s0 / ln
            rn[r, 1] = s1 / ln
            rn[r, 2] = s2 / ln
        else:
            rn[r, 0] = 0.0
            rn[r, 1] = 0.0
            rn[r, 2] = 0.0
