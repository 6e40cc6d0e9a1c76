"""Tests for meshseg.metrics: hand-computed values, slow references, properties."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from conftest import SHARED_DATA

from meshseg import metrics as M

PSB = SHARED_DATA / "groundtruth" / "psb"


# --------------------------------------------------------------------------
# Meshes built in code
# --------------------------------------------------------------------------


def square():
    """Unit square in z=0 split along the diagonal (0, 2): two faces of area 1/2."""
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=np.float64)
    f = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    return v, f


def strip():
    """Two unit squares side by side in z=0, four faces of area 1/2.

    3---4---5
    | \\ | \\ |      f0 = (0,1,4)  f1 = (0,4,3)  f2 = (1,2,5)  f3 = (1,5,4)
    0---1---2
    """
    v = np.array(
        [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], dtype=np.float64
    )
    f = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]], dtype=np.int64)
    return v, f


def cube():
    """Unit cube [0, 1]^3, 12 outward-facing triangles; face k // 2 is one side."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    v = np.asarray(box.vertices, dtype=np.float64) + 0.5
    f = np.asarray(box.faces, dtype=np.int64)
    n = np.asarray(box.face_normals)
    # Order the faces side by side so that labels can be given per side.
    side = np.argmax(np.abs(n), axis=1) * 2 + (n[np.arange(len(n)), np.argmax(np.abs(n), axis=1)] > 0)
    order = np.argsort(side, kind="stable")
    return v, f[order], side[order]


def sphere():
    m = trimesh.creation.icosphere(subdivisions=1)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


SPHERE_V, SPHERE_F = sphere()
M_SPHERE = SPHERE_F.shape[0]


def random_rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


# --------------------------------------------------------------------------
# Slow, independent references
# --------------------------------------------------------------------------


def brute_rand_error(a, b):
    a, b = np.asarray(a), np.asarray(b)
    m = len(a)
    bad = sum((a[i] == a[j]) != (b[i] == b[j]) for i, j in itertools.combinations(range(m), 2))
    return bad / (m * (m - 1) / 2)


def brute_consistency(a, b):
    a, b = np.asarray(a), np.asarray(b)
    m = len(a)
    e_ab, e_ba = [], []
    for f in range(m):
        ra = set(np.flatnonzero(a == a[f]))
        rb = set(np.flatnonzero(b == b[f]))
        e_ab.append(len(ra - rb) / len(ra))
        e_ba.append(len(rb - ra) / len(rb))
    return min(sum(e_ab), sum(e_ba)) / m, sum(map(min, e_ab, e_ba)) / m


def brute_hamming(v, f, a, b):
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    ia, ib = np.unique(a), np.unique(b)
    inter = np.array([[area[(a == i) & (b == j)].sum() for j in ib] for i in ia])
    s = area.sum()
    rm = 1 - inter.max(axis=0).sum() / s
    rf = 1 - inter.max(axis=1).sum() / s
    return (rm + rf) / 2, rm, rf


def brute_cut_vertices(f, labels):
    faces_of = {}
    for k, tri in enumerate(f):
        for p, q in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            faces_of.setdefault((min(p, q), max(p, q)), set()).add(k)
    cut = set()
    for edge, fs in faces_of.items():
        if len({labels[k] for k in fs}) > 1:
            cut.update(edge)
    return sorted(cut), list(faces_of)


def brute_cut_discrepancy(v, f, a, b):
    ca, edges = brute_cut_vertices(f, a)
    cb, _ = brute_cut_vertices(f, b)
    e = np.array(edges)
    w = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    g = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(len(v), len(v))).tocsr()
    d_to_b = dijkstra(g, directed=False, indices=cb, min_only=True)
    d_to_a = dijkstra(g, directed=False, indices=ca, min_only=True)
    total = d_to_b[ca].sum() + d_to_a[cb].sum()
    # GAPS AverageRadius: area-weighted face centroids about their area-weighted mean.
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    cent = v[f].mean(axis=1)
    c = (area[:, None] * cent).sum(axis=0) / area.sum()
    radius = (area * np.linalg.norm(cent - c, axis=1)).sum() / area.sum()
    return total / (len(ca) + len(cb)) / radius


def midpoint_moments(v, f):
    """Area, first and second moments of a triangle set by the edge-midpoint
    rule (weights 1/3 at the three edge midpoints), exact for quadratics."""
    p = v[f]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    mids = np.stack([(p[:, 0] + p[:, 1]) / 2, (p[:, 1] + p[:, 2]) / 2, (p[:, 2] + p[:, 0]) / 2], 1)
    first = (area[:, None, None] / 3 * mids).sum(axis=(0, 1))
    second = np.einsum("f,fki,fkj->ij", area / 3, mids, mids)
    return area.sum(), first, second


def plane_integral(v, f, normal, offset):
    """Exact integral of (n . x - offset)^2 over the triangles (midpoint rule)."""
    area, first, second = midpoint_moments(v, f)
    return normal @ second @ normal - 2 * offset * normal @ first + offset**2 * area


# --------------------------------------------------------------------------
# Hand-computed values
# --------------------------------------------------------------------------


def test_square_values():
    v, f = square()
    a, b = [0, 1], [4, 4]
    # One pair, together in b and apart in a.
    assert M.rand_index_error(v, f, a, b) == pytest.approx(1.0)
    # I = [[1/2], [1/2]]: Rm = 1 - 1/2, Rf = 1 - (1/2 + 1/2).
    hd = M.hamming_distance(v, f, a, b)
    assert (hd.distance, hd.rm, hd.rf) == pytest.approx((0.25, 0.5, 0.0))
    swapped = M.hamming_distance(v, f, b, a)
    assert (swapped.rm, swapped.rf) == pytest.approx((0.0, 0.5))
    # a refines b: E(a, b, f) = 0 on both faces.
    assert M.consistency_errors(v, f, a, b) == (0.0, 0.0)
    # b has no cut, a has one: undefined, as segEval (no score written).
    assert math.isnan(M.cut_discrepancy(v, f, a, b))
    assert M.cut_discrepancy(v, f, b, b) == 0.0
    assert M.cut_discrepancy(v, f, a, [1, 0]) == 0.0


def test_strip_values():
    v, f = strip()
    a = [0, 0, 1, 1]  # left square | right square
    b = [0, 0, 0, 1]  # f3 alone
    # Pairs (6): a-sizes (2, 2), b-sizes (3, 1), cells (2, 1, 1).
    assert M.rand_index_error(v, f, a, b) == pytest.approx((1 + 1 + 3 + 0 - 2 * 1) / 6)
    # I = [[1, 0], [1/2, 1/2]], S = 2.
    hd = M.hamming_distance(v, f, a, b)
    rm = 1 - (1 + 0.5) / 2
    rf = 1 - (1 + 0.5) / 2
    assert (hd.distance, hd.rm, hd.rf) == pytest.approx(((rm + rf) / 2, rm, rf))
    # E(a,b,f) = 0, 0, 1/2, 1/2 and E(b,a,f) = 1/3, 1/3, 2/3, 0.
    ce = M.consistency_errors(v, f, a, b)
    assert ce.gce == pytest.approx(min(1.0, 4 / 3) / 4)
    assert ce.lce == pytest.approx((0 + 0 + 0.5 + 0) / 4)
    # C_a = {1, 4}; C_b = {1, 4, 5}; only vertex 5 is off the other cut, at
    # distance 1 (edge 5-4). Face centroids (2/3,1/3), (1/3,2/3), (5/3,1/3),
    # (4/3,2/3) about (1, 1/2): radii sqrt5/6, sqrt17/6, sqrt17/6, sqrt5/6.
    radius = (math.sqrt(5) + math.sqrt(17)) / 12
    assert M.cut_discrepancy(v, f, a, b) == pytest.approx(1 / 5 / radius)
    assert M.cut_discrepancy(v, f, b, a) == pytest.approx(1 / 5 / radius)
    # Planar: no normal or plane distortion.
    assert M.l21_distortion(v, f, a) == pytest.approx(0.0, abs=1e-15)
    assert M.l2_distortion(v, f, [0, 0, 0, 0]) == pytest.approx(0.0, abs=1e-15)


def test_cube_distortions():
    v, f, side = cube()
    one = np.zeros(12, dtype=np.int64)
    # One region: the area-weighted normals cancel, every unit N is optimal
    # and each face adds a_f (2 - 2 n_f . N): 2 * area = 12.
    assert M.l21_distortion(v, f, one) == pytest.approx(12.0)
    assert M.l21_distortion(v, f, side) == pytest.approx(0.0, abs=1e-12)
    # Top (+z) alone: the other five sides have N = -z; the bottom scores 0
    # and the four walls |n - N|^2 = 2 each over area 1: 8.
    top = (side == 2 * 2 + 1).astype(np.int64)
    assert M.l21_distortion(v, f, top) == pytest.approx(8.0)
    # By symmetry C = c I; with the plane z = 1/2: top and bottom give
    # 1 * (1/2)^2 each, each wall int_0^1 (z - 1/2)^2 dz = 1/12.
    assert M.l2_distortion(v, f, one) == pytest.approx(0.25 + 0.25 + 4 / 12)
    assert M.l2_distortion(v, f, side) == pytest.approx(0.0, abs=1e-15)


def test_l2_of_a_fold():
    # Square z=0 plus square y=0 (x, z in [0, 1]): centroid (1/2, 1/4, 1/4),
    # C = diag(1/6) + [[5/24, -1/8], [-1/8, 5/24]] in (y, z): eigenvalues
    # 1/6, 1/3, 1/12, so the best plane has normal (0, 1, 1)/sqrt2 and L2 = 1/12.
    v = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1, 0, 1], [0, 0, 1]], dtype=np.float64
    )
    f = np.array([[0, 1, 2], [0, 2, 3], [0, 5, 4], [0, 4, 1]], dtype=np.int64)
    assert M.l2_distortion(v, f, [0, 0, 0, 0]) == pytest.approx(1 / 12)
    assert M.l2_distortion(v, f, [0, 0, 1, 1]) == pytest.approx(0.0, abs=1e-15)


# --------------------------------------------------------------------------
# Against slow references
# --------------------------------------------------------------------------

labellings = st.lists(st.integers(0, 4), min_size=M_SPHERE, max_size=M_SPHERE).map(np.array)


@settings(max_examples=40, deadline=None)
@given(labellings, labellings)
def test_matches_brute_force(a, b):
    v, f = SPHERE_V, SPHERE_F
    assert M.rand_index_error(v, f, a, b) == pytest.approx(brute_rand_error(a, b), abs=1e-12)
    assert tuple(M.consistency_errors(v, f, a, b)) == pytest.approx(brute_consistency(a, b), abs=1e-12)
    assert tuple(M.hamming_distance(v, f, a, b)) == pytest.approx(brute_hamming(v, f, a, b), abs=1e-12)
    cd = M.cut_discrepancy(v, f, a, b)
    has_a, has_b = len(np.unique(a)) > 1, len(np.unique(b)) > 1
    if has_a and has_b:
        assert cd == pytest.approx(brute_cut_discrepancy(v, f, a, b), rel=1e-12)
    elif has_a or has_b:
        assert math.isnan(cd)
    else:
        assert cd == 0.0


def test_l2_is_the_least_squares_plane():
    rng = np.random.default_rng(3)
    v = SPHERE_V + 0.05 * rng.normal(size=SPHERE_V.shape)
    f = SPHERE_F[:20]
    got = M.l2_distortion(v, f, np.zeros(len(f), dtype=np.int64))
    # The midpoint-rule covariance is an independent exact quadrature.
    area, first, second = midpoint_moments(v, f)
    c = first / area
    lam, vec = np.linalg.eigh(second - area * np.outer(c, c))
    assert got == pytest.approx(lam[0], rel=1e-9)
    assert got == pytest.approx(plane_integral(v, f, vec[:, 0], vec[:, 0] @ c), rel=1e-9)
    for _ in range(50):  # no other plane does better
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        assert plane_integral(v, f, n, n @ c + rng.normal(scale=0.1)) >= got * (1 - 1e-12)


# --------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------


def _all(v, f, a, b):
    hd = M.hamming_distance(v, f, a, b)
    ce = M.consistency_errors(v, f, a, b)
    return {
        "cd": M.cut_discrepancy(v, f, a, b),
        "hd": hd.distance,
        "rm": hd.rm,
        "rf": hd.rf,
        "ri": M.rand_index_error(v, f, a, b),
        "gce": ce.gce,
        "lce": ce.lce,
    }


def _same(x, y):
    return all((math.isnan(x[k]) and math.isnan(y[k])) or x[k] == pytest.approx(y[k], abs=1e-12) for k in x)


@settings(max_examples=40, deadline=None)
@given(labellings)
def test_identical_labelling_scores_zero(a):
    scores = _all(SPHERE_V, SPHERE_F, a, a)
    assert all(val == pytest.approx(0.0, abs=1e-15) for val in scores.values()), scores


@settings(max_examples=40, deadline=None)
@given(labellings, labellings, st.permutations(range(5)), st.integers(0, 10**9))
def test_relabelling_changes_nothing(a, b, perm, shift):
    v, f = SPHERE_V, SPHERE_F
    a2 = np.asarray(perm)[a] * 7 + shift  # any ids: permuted, spread, shifted
    assert _same(_all(v, f, a, b), _all(v, f, a2, b))
    assert _same(_all(v, f, a, b), _all(v, f, a, np.asarray(perm)[b] + shift))


@settings(max_examples=40, deadline=None)
@given(labellings, labellings)
def test_symmetry_bounds_and_order(a, b):
    v, f = SPHERE_V, SPHERE_F
    ab, ba = _all(v, f, a, b), _all(v, f, b, a)
    for k in ("cd", "hd", "ri", "gce", "lce"):
        assert (math.isnan(ab[k]) and math.isnan(ba[k])) or ab[k] == pytest.approx(ba[k], abs=1e-12)
    assert (ab["rm"], ab["rf"]) == pytest.approx((ba["rf"], ba["rm"]), abs=1e-12)
    for k in ("hd", "rm", "rf", "ri", "gce", "lce"):
        assert 0.0 <= ab[k] <= 1.0
    assert ab["lce"] <= ab["gce"] + 1e-15
    assert math.isnan(ab["cd"]) or ab["cd"] >= 0.0


@settings(max_examples=30, deadline=None)
@given(labellings)
def test_trivial_labelling_has_no_consistency_error(a):
    v, f = SPHERE_V, SPHERE_F
    one = np.full(M_SPHERE, 3)
    singletons = np.arange(M_SPHERE)
    for t in (one, singletons):
        assert M.consistency_errors(v, f, a, t) == (0.0, 0.0)
        assert M.consistency_errors(v, f, t, a) == (0.0, 0.0)


@settings(max_examples=20, deadline=None)
@given(labellings, labellings, st.integers(0, 2**32 - 1))
def test_rigid_motion_invariance(a, b, seed):
    rng = np.random.default_rng(seed)
    moved = SPHERE_V @ random_rotation(rng).T + rng.normal(scale=100.0, size=3)
    f = SPHERE_F
    assert _same(_all(SPHERE_V, f, a, b), _all(moved, f, a, b))
    # 100 units away the squared coordinates are 1e4 larger; centring keeps L2 accurate.
    assert M.l2_distortion(moved, f, a) == pytest.approx(M.l2_distortion(SPHERE_V, f, a), rel=1e-7, abs=1e-12)
    assert M.l21_distortion(moved, f, a) == pytest.approx(M.l21_distortion(SPHERE_V, f, a), rel=1e-9, abs=1e-12)


def test_planar_labelling_is_rigidly_zero():
    rng = np.random.default_rng(7)
    v, f = strip()
    moved = v @ random_rotation(rng).T + [1e3, -2e3, 5e2]
    for lab in ([0, 0, 0, 0], [0, 1, 1, 0]):
        assert M.l2_distortion(moved, f, lab) == pytest.approx(0.0, abs=1e-9)
        assert M.l21_distortion(moved, f, lab) == pytest.approx(0.0, abs=1e-12)


def test_merging_regions_never_lowers_distortion_below_zero():
    # The distortions are sums of non-negative terms, and splitting a region
    # never increases them (each part may choose its own normal / plane).
    rng = np.random.default_rng(11)
    v, f = SPHERE_V, SPHERE_F
    fine = rng.integers(0, 8, size=M_SPHERE)
    coarse = fine // 2
    assert 0.0 <= M.l21_distortion(v, f, fine) <= M.l21_distortion(v, f, coarse) + 1e-12
    assert 0.0 <= M.l2_distortion(v, f, fine) <= M.l2_distortion(v, f, coarse) + 1e-12


def test_zero_area_faces_give_no_nan():
    v, f = strip()
    # Add a collinear face (1, 6, 4), 6 the midpoint of 1-4, in a region of its own.
    v = np.vstack([v, [[1.0, 0.5, 0.0]]])
    f = np.vstack([f, [[1, 6, 4]]])
    a = np.array([0, 0, 1, 1, 2])
    b = np.array([0, 0, 0, 1, 1])
    scores = _all(v, f, a, b)
    assert all(np.isfinite(list(scores.values()))), scores
    assert np.isfinite(M.l21_distortion(v, f, a))
    assert np.isfinite(M.l2_distortion(v, f, a))
    out = M.evaluate(v, f, a, [b, a])
    assert all(np.isfinite(x) for x in out.values())


def test_evaluate_averages_references():
    v, f = strip()
    a = [0, 0, 1, 1]
    refs = [np.array([0, 0, 0, 1]), np.array([5, 5, 9, 9]), np.array([1, 1, 1, 1])]
    out = M.evaluate(v, f, a, refs)
    each = [_all(v, f, a, r) for r in refs]
    assert out["rand_index_error"] == pytest.approx(np.mean([e["ri"] for e in each]))
    assert out["hamming"] == pytest.approx(np.mean([e["hd"] for e in each]))
    assert out["hamming_rm"] == pytest.approx(np.mean([e["rm"] for e in each]))
    assert out["hamming_rf"] == pytest.approx(np.mean([e["rf"] for e in each]))
    assert out["gce"] == pytest.approx(np.mean([e["gce"] for e in each]))
    assert out["lce"] == pytest.approx(np.mean([e["lce"] for e in each]))
    # The cut-free reference has no cut discrepancy; segEval writes none and it is skipped.
    assert math.isnan(each[2]["cd"])
    assert out["cut_discrepancy"] == pytest.approx(np.mean([each[0]["cd"], each[1]["cd"]]))
    assert out["n_regions"] == 2
    assert out["n_regions_ground_truth"] == pytest.approx((2 + 2 + 1) / 3)
    assert out["n_ground_truths"] == 3
    # Distortions: of the labelling itself, and the references' mean beside it.
    assert out["l21_distortion"] == M.l21_distortion(v, f, a)
    assert out["l2_distortion"] == M.l2_distortion(v, f, a)
    assert out["l21_distortion_ground_truth"] == pytest.approx(np.mean([M.l21_distortion(v, f, r) for r in refs]))
    assert out["l2_distortion_ground_truth"] == pytest.approx(np.mean([M.l2_distortion(v, f, r) for r in refs]))
    # A single labelling, as an array or a flat list, is one reference.
    single = M.evaluate(v, f, a, refs[0])
    assert single == M.evaluate(v, f, a, [0, 0, 0, 1])
    assert single["n_ground_truths"] == 1
    assert single["rand_index_error"] == pytest.approx(each[0]["ri"])


def test_inputs_are_not_modified():
    v, f = strip()
    a = np.array([0, 0, 1, 1])
    b = np.array([3, 3, 3, 8])
    copies = [x.copy() for x in (v, f, a, b)]
    M.evaluate(v, f, a, [b])
    M.l21_distortion(v, f, a)
    M.l2_distortion(v, f, a)
    for x, c in zip((v, f, a, b), copies):
        assert np.array_equal(x, c)


def test_errors():
    v, f = strip()
    with pytest.raises(ValueError, match="`labels_b` must have shape"):
        M.rand_index_error(v, f, [0, 0, 1, 1], [0, 1])
    with pytest.raises(TypeError, match="`labels_a` must be integer"):
        M.cut_discrepancy(v, f, [0.0, 0.0, 1.0, 1.0], [0, 0, 1, 1])
    with pytest.raises(ValueError, match="`labels` must be >= 0"):
        M.l2_distortion(v, f, [0, -1, 1, 1])
    with pytest.raises(ValueError, match="`ground_truths` is empty"):
        M.evaluate(v, f, [0, 0, 1, 1], [])
    with pytest.raises(ValueError, match=r"`ground_truths\[1\]` must have shape"):
        M.evaluate(v, f, [0, 0, 1, 1], [[0, 0, 1, 1], [0, 1]])
    with pytest.raises(ValueError, match="`faces` index"):
        M.hamming_distance(v, f + 10, [0, 0, 1, 1], [0, 0, 1, 1])


# --------------------------------------------------------------------------
# Cross-check on the Princeton benchmark's own human segmentations
# --------------------------------------------------------------------------


@pytest.mark.skipif(
    not (PSB / "21.off").is_file(),
    reason="PSB data (no licence, not shipped) is read from shared/data/groundtruth/psb beside the repository",
)
def test_psb_human_segmentations_agree():
    mesh = trimesh.load(PSB / "21.off", process=False)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    seg0 = np.loadtxt(PSB / "21" / "21_0.seg", dtype=np.int64)
    seg1 = np.loadtxt(PSB / "21" / "21_1.seg", dtype=np.int64)
    s = _all(v, f, seg0, seg1)
    # The paper reports human-vs-human errors around 0.1 on every measure.
    assert 0.0 < s["ri"] < 0.2
    assert 0.0 < s["lce"] <= s["gce"] < 0.2
    assert 0.0 < s["hd"] < 0.2 and s["rm"] < 0.2 and s["rf"] < 0.2
    assert 0.0 < s["cd"] < 0.5
    # Against all the other humans, averaged as PSB does.
    others = [np.loadtxt(p, dtype=np.int64) for p in sorted((PSB / "21").glob("21_*.seg"))]
    out = M.evaluate(v, f, seg0, others[1:])
    assert out["rand_index_error"] < 0.2 and out["gce"] < 0.2 and out["lce"] < 0.2
    assert out["hamming"] < 0.2 and out["cut_discrepancy"] < 0.5


def test_cut_vertices_without_a_path_are_left_out():
    # Two squares that share nothing. segEval would add FLT_MAX for a cut
    # vertex with no path to the other cut; such vertices are skipped.
    v1, f1 = square()
    v = np.vstack([v1, v1 + [5.0, 0.0, 0.0]])
    f = np.vstack([f1, f1 + 4])
    a = [0, 1, 2, 2]  # cut {0, 2} in the first square
    b = [0, 1, 2, 3]  # cuts {0, 2} and {4, 6}; 4 and 6 cannot reach a's cut
    assert M.cut_discrepancy(v, f, a, b) == 0.0
    assert math.isnan(M.cut_discrepancy(v, f, a, [0, 0, 2, 3]))  # no finite distance at all
