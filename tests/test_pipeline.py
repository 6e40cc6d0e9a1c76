"""Tests for meshseg.pipeline: `segment` end to end.

Stage 3 (boundary trimming) is tested in its own module; here it is skipped
(``trim_angle=None``) so that these answers pin stages 1 and 2 only.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from conftest import (
    DATA,
    PROPERTY,
    SHARED_MESHES,
    cube,
    cylinder,
    fan_meshes,
    edge_map,
    face_sides,
    flat_icosahedron,
    is_first_appearance,
    neighbours,
    partition,
    random_rotation,
    regions_connected,
    small_meshes,
    subdivided_box,
    tet,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import naive
from meshseg import read_labels, read_mesh, segment
from meshseg.adjacency import build_topology
from meshseg.geometry import face_geometry
from meshseg.triangle_merging import merge_triangles

NO_TRIM = {"trim_angle": None}
angles = st.floats(5.0, 60.0)
maybe_region_angle = st.one_of(st.none(), st.floats(1.0, 60.0), st.sampled_from([30.0, 120.0]))


def check_segmentation(seg, vertices, faces):
    """The invariants of every `Segmentation` (see docs/ALGORITHM.md "After the stages")."""
    m = faces.shape[0]
    nb = neighbours(faces)
    labels = seg.labels
    assert labels.shape == (m,) and labels.dtype == np.int64
    assert labels.flags.writeable and labels.flags.c_contiguous
    assert seg.n_regions == int(labels.max()) + 1
    assert seg.n_faces == m
    for name, lab in seg.stage_labels.items():
        assert lab.shape == (m,) and lab.dtype == np.int64
        assert is_first_appearance(lab.tolist()), name
        assert regions_connected(lab.tolist(), faces, nb), name
        assert seg.stage_region_counts[name] == int(lab.max()) + 1
        assert seg.stage_seconds[name] >= 0.0
    last = list(seg.stage_labels)[-1]
    np.testing.assert_array_equal(labels, seg.stage_labels[last])
    counts = seg.stage_region_counts
    if "region_merging" in counts:  # stage 2 never adds regions (stage 3 may split one)
        assert counts["region_merging"] <= counts["triangle_merging"]
    k = seg.n_regions
    normals, areas, degenerate = face_geometry(vertices, faces)
    np.testing.assert_array_equal(seg.degenerate, degenerate)
    np.testing.assert_array_equal(seg.region_face_counts, np.bincount(labels, minlength=k))
    np.testing.assert_allclose(seg.region_areas, np.bincount(labels, weights=areas, minlength=k), rtol=1e-12, atol=1e-300)
    assert seg.region_normals.shape == (k, 3)
    length = np.linalg.norm(seg.region_normals, axis=1)
    assert np.all((np.abs(length - 1.0) < 1e-12) | (length == 0.0))
    for arr in (seg.region_areas, seg.region_face_counts, seg.region_normals, seg.region_max_deviation):
        assert arr.flags.writeable
    check_degenerate_assignment(seg.stage_labels["triangle_merging"], faces, degenerate, nb)


def check_degenerate_assignment(labels, faces, degenerate, nb):
    """A degenerate face takes the label its non-degenerate neighbours carry on the most edges."""
    emap = edge_map(faces)
    for d in np.flatnonzero(degenerate):
        if all(degenerate[g] for g in nb[d]):
            continue  # decided through a chain of degenerate faces (or isolated)
        votes = {}
        for e in face_sides(faces[d]):
            for lab in {int(labels[g]) for g in emap[e] if g != d and not degenerate[g]}:
                votes[lab] = votes.get(lab, 0) + 1
        assert int(labels[d]) in votes
        assert votes[int(labels[d])] == max(votes.values())
    # Degenerate groups with no other neighbour keep one region per face.
    reach = [-1] * len(faces)
    for d in np.flatnonzero(degenerate):
        if reach[d] >= 0:
            continue
        group, stack, touches = [d], [d], False
        reach[d] = d
        while stack:
            x = stack.pop()
            for y in nb[x]:
                if not degenerate[y]:
                    touches = True
                elif reach[y] < 0:
                    reach[y] = d
                    group.append(y)
                    stack.append(y)
        if not touches:
            for g in group:
                assert (labels == labels[g]).sum() == 1


def run(v, f, **kw):
    kw = {**NO_TRIM, **kw}
    return segment(v, f, **kw)


# --------------------------------------------------------------------------
# Invariants on random meshes.


@PROPERTY
@given(small_meshes(), angles, st.booleans(), maybe_region_angle, st.booleans())
def test_invariants(mesh, tri_angle, lsc, region_angle, unoriented):
    v, f = mesh
    v0, f0 = v.copy(), f.copy()
    v.setflags(write=False)
    f.setflags(write=False)
    seg = run(v, f, tri_angle=tri_angle, lsc=lsc, region_angle=region_angle, unoriented=unoriented)
    np.testing.assert_array_equal(v, v0)
    np.testing.assert_array_equal(f, f0)
    assert not v.flags.writeable and not f.flags.writeable
    check_segmentation(seg, v0, f0)
    stages = ["triangle_merging"] + (["region_merging"] if region_angle is not None else [])
    assert list(seg.stage_labels) == stages
    assert (seg.hierarchy is None) == (region_angle is None)
    # Stage 1 is merge_triangles plus the degenerate-face assignment.
    alone = merge_triangles(v, f, tri_angle=tri_angle, lsc=lsc, unoriented=unoriented)
    ok = ~seg.degenerate
    assert partition(alone[ok], np.flatnonzero(ok)) == partition(seg.stage_labels["triangle_merging"][ok], np.flatnonzero(ok))


@PROPERTY
@given(small_meshes(), angles, st.booleans(), st.booleans(), st.floats(1.0, 90.0), st.floats(1.0, 90.0))
def test_at_region_angle_equals_segment(mesh, tri_angle, lsc, unoriented, t0, t):
    v, f = mesh
    seg = run(v, f, tri_angle=tri_angle, lsc=lsc, region_angle=t0, unoriented=unoriented)
    replayed = seg.at_region_angle(t)
    direct = run(v, f, tri_angle=tri_angle, lsc=lsc, region_angle=t, unoriented=unoriented)
    assert replayed.n_regions == direct.n_regions
    for name in direct.stage_labels:
        np.testing.assert_array_equal(replayed.stage_labels[name], direct.stage_labels[name])
    np.testing.assert_array_equal(replayed.region_face_counts, direct.region_face_counts)
    np.testing.assert_array_equal(replayed.region_normals, direct.region_normals)
    np.testing.assert_array_equal(direct.hierarchy.merges, seg.hierarchy.merges)
    assert replayed.parameters["region_angle"] == t
    check_segmentation(replayed, v, f)


@PROPERTY
@given(small_meshes(generic=True), angles, st.booleans(), st.booleans(), st.integers(0, 2**32 - 1))
def test_permuting_faces_and_vertices_permutes_labels(mesh, tri_angle, lsc, unoriented, seed):
    # Generic meshes: no two pair angles tie, so the face order (the D2 tie
    # rule and the first-appearance numbering) is the only thing that moves.
    v, f = mesh
    rng = np.random.default_rng(seed)
    P = rng.permutation(f.shape[0])  # new face i is old face P[i]
    Q = rng.permutation(v.shape[0])  # old vertex j is new vertex Q[j]
    v2 = np.empty_like(v)
    v2[Q] = v
    f2 = Q[f[P]]
    kw = {"tri_angle": tri_angle, "lsc": lsc, "unoriented": unoriented}
    a, b = run(v, f, **kw), run(v2, f2, **kw)
    for name in a.stage_labels:
        assert partition(a.stage_labels[name]) == partition(b.stage_labels[name], P), name
    inv = np.argsort(P)
    # Per-region results follow their region.
    for r in range(a.n_regions):
        r2 = b.labels[inv[np.flatnonzero(a.labels == r)[0]]]
        assert a.region_face_counts[r] == b.region_face_counts[r2]
        np.testing.assert_allclose(a.region_areas[r], b.region_areas[r2], rtol=1e-12)
        n1, n2 = a.region_normals[r], b.region_normals[r2]
        if unoriented and n1 @ n2 < 0:
            n2 = -n2  # a line: its sign is set by an area vote that can tie (closed pieces)
        np.testing.assert_allclose(n1, n2, atol=1e-12)


@PROPERTY
@given(small_meshes(generic=True), angles, st.booleans(), st.booleans(), st.integers(0, 2**32 - 1))
def test_rigid_motion_changes_nothing(mesh, tri_angle, lsc, unoriented, seed):
    v, f = mesh
    rng = np.random.default_rng(seed)
    R = random_rotation(rng)
    v2 = v @ R.T + rng.normal(size=3) * 10.0
    kw = {"tri_angle": tri_angle, "lsc": lsc, "unoriented": unoriented}
    a, b = run(v, f, **kw), run(v2, f, **kw)
    for name in a.stage_labels:
        np.testing.assert_array_equal(a.stage_labels[name], b.stage_labels[name])


@PROPERTY
@given(small_meshes(), st.floats(1.0, 170.0), st.floats(1.0, 170.0), st.booleans(), st.floats(1.0, 90.0))
def test_lsc_off_larger_tri_angle_never_adds_regions_end_to_end(mesh, t1, t2, unoriented, region_angle):
    v, f = mesh
    lo, hi = sorted((t1, t2))
    fine = run(v, f, tri_angle=lo, lsc=False, unoriented=unoriented, region_angle=region_angle)
    coarse = run(v, f, tri_angle=hi, lsc=False, unoriented=unoriented, region_angle=region_angle)
    assert fine.stage_region_counts["triangle_merging"] >= coarse.stage_region_counts["triangle_merging"]


# --------------------------------------------------------------------------
# Exact answers.


@pytest.mark.parametrize("lsc", [True, False])
def test_tet_and_cube(lsc):
    for (v, f), k in ((tet(), 4), (cube(), 6)):
        seg = run(v, f, lsc=lsc)
        assert seg.n_regions == k
        check_segmentation(seg, v, f)


@pytest.mark.parametrize("levels", [0, 1, 2, 3, 4])
@pytest.mark.parametrize("lsc", [True, False])
def test_subdivided_box_gives_6(levels, lsc):
    v, f = subdivided_box(levels)
    assert f.shape[0] == 12 * 4**levels
    seg = run(v, f, lsc=lsc)
    assert dict(seg.stage_region_counts) == {"triangle_merging": 6, "region_merging": 6}
    # The six regions are the six sides.
    normals, _, _ = face_geometry(v, f)
    sides = np.round(normals).astype(int) @ np.array([1, 3, 9])
    assert partition(seg.labels) == partition(sides)
    check_segmentation(seg, v, f)


@pytest.mark.parametrize("lsc", [True, False])
def test_flat_icosahedron_gives_20(icosahedron_5120, lsc):
    v, f = icosahedron_5120
    assert f.shape == (5120, 3)
    seg = run(v, f, lsc=lsc)
    assert dict(seg.stage_region_counts) == {"triangle_merging": 20, "region_merging": 20}
    assert (seg.region_face_counts == 256).all()
    ref = trimesh.creation.icosahedron()
    assert np.allclose(np.sort(seg.region_normals, axis=0), np.sort(ref.face_normals, axis=0))


def test_cylinder_lsc_off_gives_3():
    v, f = cylinder(64)
    seg = run(v, f, lsc=False)
    assert dict(seg.stage_region_counts) == {"triangle_merging": 3, "region_merging": 3}
    normals, _, _ = face_geometry(v, f)
    caps = np.round(normals[:, 2]).astype(int)
    assert partition(seg.labels) == partition(caps)
    check_segmentation(seg, v, f)


MFCAD = ["1-7-11-11-14-23", "2-7-10-10-14-23", "0-0-1-2-4-23"]


def mfcad(name):
    mesh = read_mesh(DATA / f"{name}.off")
    truth = read_labels(DATA / f"{name}.patch.seg", mesh.faces.shape[0])
    return mesh.vertices, mesh.faces, truth


def patch_pairs(v, f, truth):
    """``{(p, q): angle}`` for adjacent patches, from their (planar) face normals."""
    normals, areas, _ = face_geometry(v, f)
    k = int(truth.max()) + 1
    pn = np.stack([np.bincount(truth, weights=areas * normals[:, i], minlength=k) for i in range(3)], axis=1)
    pn /= np.linalg.norm(pn, axis=1)[:, None]
    out = {}
    for fs in edge_map(f).values():
        for a in fs:
            for b in fs:
                p, q = int(truth[a]), int(truth[b])
                if p < q:
                    out[(p, q)] = math.degrees(math.acos(np.clip(pn[p] @ pn[q], -1, 1)))
    return out


def merged(truth, p, q):
    return partition(np.where(truth == q, p, truth))


@pytest.mark.parametrize("name", MFCAD)
@pytest.mark.parametrize("lsc", [True, False])
@pytest.mark.parametrize("region_angle", [None, 20.0, 30.0])
def test_mfcad_patch_partition_oriented(name, lsc, region_angle):
    v, f, truth = mfcad(name)
    seg = run(v, f, lsc=lsc, region_angle=region_angle)
    check_segmentation(seg, v, f)
    assert partition(seg.stage_labels["triangle_merging"]) == partition(truth)
    if name == "1-7-11-11-14-23" and region_angle == 30.0:
        # Two adjacent patches only 22.1 degrees apart: stage 2 with 30
        # degrees merges them, by definition, and nothing else changes.
        pairs = patch_pairs(v, f, truth)
        (p, q), angle = min(pairs.items(), key=lambda kv: kv[1])
        assert angle == pytest.approx(22.1, abs=0.05)
        assert sorted(pairs.values())[1] > 30.0
        assert partition(seg.labels) == merged(truth, p, q)
    else:
        assert partition(seg.labels) == partition(truth)


@pytest.mark.parametrize("name", ["1-7-11-11-14-23", "2-7-10-10-14-23"])
@pytest.mark.parametrize("lsc", [True, False])
@pytest.mark.parametrize("region_angle", [None, 20.0])
def test_mfcad_patch_partition_unoriented(name, lsc, region_angle):
    v, f, truth = mfcad(name)
    seg = run(v, f, lsc=lsc, region_angle=region_angle, unoriented=True)
    check_segmentation(seg, v, f)
    assert partition(seg.labels) == partition(truth)


@pytest.mark.parametrize("lsc", [True, False])
def test_mfcad_unoriented_merges_the_14_degree_fold(lsc):
    # Model 0-0-1-2-4-23 has adjacent patches 165.6 degrees apart: as lines
    # they are 14.4 degrees apart, within tri_angle, so unoriented stage 1
    # merges them (by definition) and nothing else changes.
    v, f, truth = mfcad("0-0-1-2-4-23")
    pairs = patch_pairs(v, f, truth)
    (p, q), angle = max(pairs.items(), key=lambda kv: kv[1])
    assert angle == pytest.approx(165.6, abs=0.05)
    assert all(a < 150.0 for pq, a in pairs.items() if pq != (p, q))
    for region_angle in (None, 20.0, 30.0):
        seg = run(v, f, lsc=lsc, region_angle=region_angle, unoriented=True)
        check_segmentation(seg, v, f)
        assert partition(seg.labels) == merged(truth, p, q)


# --------------------------------------------------------------------------
# Awkward meshes.


@pytest.mark.parametrize(
    "name, n_faces, n_regions",
    [
        ("soup.stl", 100, 100),  # no two triangles touch
        ("wallhole.obj", 66, None),
        ("joined_tetrahedra.obj", 8, None),
        ("nut.ply", None, None),
        ("featuretype.STL", None, None),
    ],
)
@pytest.mark.parametrize("lsc", [True, False])
def test_awkward_meshes(name, n_faces, n_regions, lsc):
    mesh = read_mesh(DATA / name)
    v, f = mesh.vertices, mesh.faces
    if n_faces is not None:
        assert f.shape[0] == n_faces
    for unoriented in (False, True):
        seg = run(v, f, lsc=lsc, unoriented=unoriented)
        check_segmentation(seg, v, f)
        assert 1 <= seg.n_regions <= f.shape[0]
        if n_regions is not None:
            assert seg.n_regions == n_regions


def test_wallhole_zero_area_triangles_join_a_neighbour():
    mesh = read_mesh(DATA / "wallhole.obj")
    seg = run(mesh.vertices, mesh.faces)
    assert seg.degenerate.sum() > 0
    nb = neighbours(mesh.faces)
    for d in np.flatnonzero(seg.degenerate):
        assert any(not seg.degenerate[g] for g in nb[d])
        assert seg.labels[d] in {int(seg.labels[g]) for g in nb[d] if not seg.degenerate[g]}
    assert np.isnan(seg.region_max_deviation).sum() == 0


def test_joined_tetrahedra_non_manifold_and_duplicate():
    mesh = read_mesh(DATA / "joined_tetrahedra.obj")
    f = mesh.faces
    keys = [tuple(sorted(x)) for x in f.tolist()]
    assert len(set(keys)) < len(keys)  # a face appears twice
    assert max(len(set(fs)) for fs in edge_map(f).values()) >= 3  # non-manifold edges
    seg = run(mesh.vertices, f)
    check_segmentation(seg, mesh.vertices, f)


SHARED_AWKWARD = [
    "truck.obj",
    "halftunnel.off",
    "non_manifold_face_graph.off",
    "all_degen.off",
    "degtri_four.off",
    "fused_vertices.off",
]


@pytest.mark.skipif(not SHARED_MESHES.is_dir(), reason=f"{SHARED_MESHES} (non-permissive test meshes) is not on this machine")
@pytest.mark.parametrize("name", SHARED_AWKWARD)
def test_shared_awkward_meshes(name):
    mesh = read_mesh(SHARED_MESHES / name)
    v, f = mesh.vertices, mesh.faces
    for lsc in (True, False):
        for unoriented in (False, True):
            seg = run(v, f, lsc=lsc, unoriented=unoriented)
            check_segmentation(seg, v, f)
    if name == "all_degen.off":
        # No face has a normal and none has a non-degenerate neighbour.
        assert seg.degenerate.all()
        assert seg.n_regions == f.shape[0]
        assert np.isnan(seg.region_max_deviation).all()


# --------------------------------------------------------------------------
# Input handling.


def test_inputs_of_other_dtypes_and_layouts_give_the_same_result():
    v, f = subdivided_box(1)
    want = run(v, f).labels
    big = np.zeros((2 * v.shape[0], 3))
    big[::2] = v
    for v2, f2 in [
        (v.astype(np.float32), f),
        (v, f.astype(np.int32)),
        (v, f.astype(np.uint16)),
        (np.asfortranarray(v), np.asfortranarray(f)),
        (big[::2], f),
        (v.tolist(), f.tolist()),
    ]:
        np.testing.assert_array_equal(run(v2, f2).labels, want)


V, F = tet()


@pytest.mark.parametrize(
    "vertices, faces, exc, match",
    [
        (np.zeros((0, 3)), F, ValueError, "`vertices`"),
        (V, np.zeros((0, 3), dtype=np.int64), ValueError, "`faces`"),
        (V, [], ValueError, "`faces`"),
        (np.where(np.arange(12).reshape(4, 3) == 4, np.nan, V), F, ValueError, "`vertices`"),
        (np.where(np.arange(12).reshape(4, 3) == 4, np.inf, V), F, ValueError, "`vertices`"),
        (V[:, :2], F, ValueError, "`vertices`"),
        (V[:, :, None], F, ValueError, "`vertices`"),
        (V.ravel(), F, ValueError, "`vertices`"),
        (V, F[:, :2], ValueError, "`faces`"),
        (V, np.concatenate([F, F[:, :1]], axis=1), ValueError, "`faces`"),
        (V, F.ravel(), ValueError, "`faces`"),
        (V, F.astype(np.float64), TypeError, "`faces`"),
        (V, F.astype(bool), TypeError, "`faces`"),
        (V.astype(str), F, TypeError, "`vertices`"),
        (V > 0, F, TypeError, "`vertices`"),
        (V.astype(complex), F, TypeError, "`vertices`"),
        (V, np.where(F == 3, 4, F), ValueError, "`faces`"),
        (V, np.where(F == 3, -1, F), ValueError, "`faces`"),
        (V, [[0, 1, 2], [0, 1]], ValueError, "`faces`"),
    ],
)
def test_invalid_arrays(vertices, faces, exc, match):
    with pytest.raises(exc, match=match):
        segment(vertices, faces)
    with pytest.raises(exc, match=match):
        merge_triangles(vertices, faces)


@pytest.mark.parametrize("name", ["tri_angle", "region_angle", "trim_angle"])
@pytest.mark.parametrize(
    "value, exc",
    [
        (0, ValueError),
        (0.0, ValueError),
        (180, ValueError),
        (180.0, ValueError),
        (-5, ValueError),
        (200.0, ValueError),
        (float("nan"), ValueError),
        (float("inf"), ValueError),
        ("20", TypeError),
        (True, TypeError),
        ([20.0], TypeError),
    ],
)
def test_invalid_angles(name, value, exc):
    kw = {**NO_TRIM, name: value}
    with pytest.raises(exc, match=f"`{name}`"):
        segment(V, F, **kw)


def test_tri_angle_none_is_rejected():
    with pytest.raises(TypeError, match="`tri_angle`"):
        segment(V, F, tri_angle=None, trim_angle=None)


@pytest.mark.parametrize("value, exc", [(0, ValueError), (-1, ValueError), (1.5, TypeError), (True, TypeError), ("3", TypeError), (None, TypeError)])
def test_invalid_trim_order(value, exc):
    with pytest.raises(exc, match="`trim_order`"):
        segment(V, F, trim_order=value, trim_angle=None)


@pytest.mark.parametrize("name", ["lsc", "unoriented"])
@pytest.mark.parametrize("value", [1, 0, "yes", None, 1.0])
def test_invalid_flags(name, value):
    with pytest.raises(TypeError, match=f"`{name}`"):
        segment(V, F, trim_angle=None, **{name: value})


def test_numpy_scalars_are_accepted():
    seg = segment(V, F, tri_angle=np.float32(20.0), lsc=np.bool_(True), region_angle=np.int64(30), trim_angle=None, trim_order=np.int32(2))
    assert seg.n_regions == 4


def test_at_region_angle_errors():
    seg = run(V, F)
    for bad in (0.0, 180.0, float("nan")):
        with pytest.raises(ValueError, match="`region_angle`"):
            seg.at_region_angle(bad)
    with pytest.raises(TypeError, match="`region_angle`"):
        seg.at_region_angle("30")
    with pytest.raises(ValueError, match="region_angle=None"):
        run(V, F, region_angle=None).at_region_angle(30.0)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_meshes(), angles, st.booleans(), st.booleans(), st.floats(5.0, 30.0), st.integers(1, 4))
def test_invariants_with_trimming(mesh, tri_angle, lsc, unoriented, trim_angle, trim_order):
    # The whole pipeline: stage 3 keeps every face labelled, first-appearance
    # numbering and edge-connected regions.
    v, f = mesh
    seg = segment(v, f, tri_angle=tri_angle, lsc=lsc, unoriented=unoriented, trim_angle=trim_angle, trim_order=trim_order)
    assert list(seg.stage_labels) == ["triangle_merging", "region_merging", "boundary_trimming"]
    check_segmentation(seg, v, f)
    seg2 = seg.at_region_angle(20.0)
    direct = segment(v, f, tri_angle=tri_angle, lsc=lsc, unoriented=unoriented, region_angle=20.0, trim_angle=trim_angle, trim_order=trim_order)
    np.testing.assert_array_equal(seg2.labels, direct.labels)


@PROPERTY
@given(fan_meshes(), st.integers(0, 2**32 - 1))
def test_degenerate_spreading_equals_reference_with_fans(mesh, seed):
    # The round-by-round spreading (D1/D1b adjacency) against its reference,
    # on meshes with fans and random degenerate faces and labels.
    from meshseg.pipeline import _spread_degenerate

    v, f = mesh
    rng = np.random.default_rng(seed)
    degenerate = rng.random(f.shape[0]) < rng.choice([0.2, 0.6, 0.95])
    labels = rng.integers(0, 5, f.shape[0])
    topo = build_topology(f, v.shape[0])
    got = _spread_degenerate(labels, degenerate, topo.face_edges, topo.edge_face_offsets, topo.edge_faces)
    np.testing.assert_array_equal(got, naive.assign_degenerate(labels, f, degenerate))


def test_long_fan_of_degenerate_faces_is_not_quadratic():
    # 100,000 degenerate faces on one edge, one good face: every degenerate
    # face joins it through the ring (D1b), one round per ring step from it.
    # (A round over every pending face each time took minutes.)
    k = 100_000
    v = np.vstack([[0, 0, 0], [0, 0, 1], np.c_[np.zeros(k), np.zeros(k), np.linspace(0.1, 0.9, k)], [[1, 0, 0]]])
    f = np.vstack([np.c_[np.zeros(k, int), np.ones(k, int), np.arange(2, k + 2)], [[0, 1, k + 2]]])
    seg = segment(v, f, region_angle=None, trim_angle=None)
    assert seg.degenerate.sum() == k
    assert seg.n_regions == 1
