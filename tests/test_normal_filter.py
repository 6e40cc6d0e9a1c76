"""Bilateral normal filtering (`meshseg.filter_normals`) and `segment(normal_smoothing=k)`."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    PROPERTY,
    as_arrays,
    bfs_components,
    grid,
    neighbours,
    partition,
    random_rotation,
    small_meshes,
    subdivided_box,
)
from hypothesis import assume, given
from hypothesis import strategies as st
from naive import bilateral_normals

import meshseg
from meshseg.geometry import face_geometry, pair_dots
from meshseg.pipeline import region_statistics

filter_settings = st.fixed_dictionaries(
    {
        "iterations": st.integers(0, 4),
        "sigma_r": st.one_of(st.floats(3.0, 90.0), st.sampled_from([20.0, 179.0])),
        "sigma_s": st.one_of(st.none(), st.floats(0.05, 5.0)),
        "neighborhood": st.sampled_from(["vertex", "edge", None]),
        "unoriented": st.booleans(),
        "method": st.sampled_from(["bilateral", "guided"]),
    }
)


def _reference_check(mesh, kw):
    v, f = mesh
    got = meshseg.filter_normals(v, f, **kw)
    want = bilateral_normals(v, f, kw["iterations"], kw["sigma_r"], kw["sigma_s"], kw["neighborhood"],
                             kw["unoriented"], kw["method"])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@PROPERTY
@given(mesh=small_meshes(), kw=filter_settings)
def test_kernel_matches_the_reference(mesh, kw):
    _reference_check(mesh, dict(kw, unoriented=False))


# Unoriented, a neighbour at exactly 90 degrees may be added either way up,
# decided by the rounding of its dot product; generic meshes have none.
@PROPERTY
@given(mesh=small_meshes(generic=True), kw=filter_settings)
def test_kernel_matches_the_reference_unoriented(mesh, kw):
    _reference_check(mesh, dict(kw, unoriented=True))


@PROPERTY
@given(mesh=small_meshes(), kw=filter_settings)
def test_unit_normals_and_zero_rows_for_degenerate_faces(mesh, kw):
    v, f = mesh
    n = meshseg.filter_normals(v, f, **kw)
    _, _, degenerate = face_geometry(v, f)
    assert n.shape == f.shape and n.dtype == np.float64
    assert np.all(n[degenerate] == 0.0)
    np.testing.assert_allclose(np.linalg.norm(n[~degenerate], axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("tilt", [False, True])
@pytest.mark.parametrize("neighborhood", ["vertex", "edge"])
def test_a_flat_plane_stays_flat(tilt, neighborhood):
    rng = np.random.default_rng(7)
    v, f = grid(np.zeros((9, 7)), jitter=rng.uniform(-0.3, 0.3, size=(9, 7, 2)),
                diagonals=rng.random((8, 6)) < 0.5)
    if not tilt:
        # Normals exactly (0, 0, 1): every weighted sum is (0, 0, s).
        n = meshseg.filter_normals(v, f, iterations=10, sigma_r=5.0, neighborhood=neighborhood)
        assert np.array_equal(n, np.tile([0.0, 0.0, 1.0], (len(f), 1)))
        return
    r = random_rotation(rng)
    n = meshseg.filter_normals(v @ r.T, f, iterations=10, sigma_r=5.0, neighborhood=neighborhood)
    np.testing.assert_allclose(n, np.tile(r[:, 2], (len(f), 1)), rtol=0, atol=1e-13)


@PROPERTY
@given(mesh=small_meshes(generic=True), kw=filter_settings, seed=st.integers(0, 2**32 - 1))
def test_a_rigid_motion_commutes(mesh, kw, seed):
    v, f = mesh
    rng = np.random.default_rng(seed)
    r = random_rotation(rng)
    if np.linalg.det(r) < 0:
        r[:, 0] *= -1.0  # a rotation, not a reflection (which flips every normal)
    shift = rng.normal(scale=10.0, size=3)
    n = meshseg.filter_normals(v, f, **kw)
    moved = meshseg.filter_normals(v @ r.T + shift, f, **kw)
    np.testing.assert_allclose(moved, n @ r.T, rtol=0, atol=1e-9)


@PROPERTY
@given(mesh=small_meshes(generic=True), kw=filter_settings, seed=st.integers(0, 2**32 - 1))
def test_permuting_the_faces_permutes_the_normals(mesh, kw, seed):
    v, f = mesh
    perm = np.random.default_rng(seed).permutation(len(f))
    n = meshseg.filter_normals(v, f, **kw)
    np.testing.assert_allclose(meshseg.filter_normals(v, f[perm], **kw), n[perm], rtol=0, atol=1e-12)


@PROPERTY
@given(mesh=small_meshes(generic=True), kw=filter_settings, seed=st.integers(0, 2**32 - 1))
def test_unoriented_ignores_the_winding(mesh, kw, seed):
    v, f = mesh
    kw = dict(kw, unoriented=True)
    flip = np.random.default_rng(seed).random(len(f)) < 0.5
    g = f.copy()
    g[flip] = g[flip][:, ::-1]
    n = meshseg.filter_normals(v, f, **kw)
    sign = np.where(flip, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(meshseg.filter_normals(v, g, **kw), sign * n, rtol=0, atol=1e-12)


@PROPERTY
@given(mesh=small_meshes())
def test_zero_iterations_is_the_identity(mesh):
    v, f = mesh
    n = meshseg.filter_normals(v, f, iterations=0)
    assert np.array_equal(n, face_geometry(v, f)[0])


def test_inputs_are_not_modified_and_the_output_is_writeable():
    v, f = subdivided_box(1)
    v = v + np.random.default_rng(0).normal(scale=0.01, size=v.shape)
    v0, f0 = v.copy(), f.copy()
    n = meshseg.filter_normals(v, f, iterations=2)
    assert np.array_equal(v, v0) and np.array_equal(f, f0)
    assert n.flags.writeable and n.flags.c_contiguous
    n[:] = 0.0


def test_a_crease_survives_and_noise_goes():
    # A noisy cube: filtering shrinks the spread of the normals within each
    # side and keeps the sides apart.
    v, f = subdivided_box(3, extents=(1.0, 1.0, 1.0))
    rng = np.random.default_rng(3)
    noisy = v + rng.normal(scale=0.10 * _mean_edge(v, f), size=v.shape)
    plain = face_geometry(v, f)[0]
    before = face_geometry(noisy, f)[0]
    after = meshseg.filter_normals(noisy, f, iterations=5)

    def spread(n):
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n, plain), -1, 1)))

    assert np.median(spread(after)) < 0.7 * np.median(spread(before))
    # Every filtered normal is still nearer its own side than the sides at 90 degrees.
    assert spread(after).max() < 45.0


@pytest.mark.parametrize(
    "kw, exc, message",
    [
        (dict(iterations=-1), ValueError, "`iterations` must be in \\[0, 10000\\], got -1"),
        (dict(iterations=2.0), TypeError, "`iterations` must be an integer"),
        (dict(iterations=True), TypeError, "`iterations` must be an integer"),
        (dict(sigma_r=0.0), ValueError, "`sigma_r` must be in \\(0, 180\\) degrees"),
        (dict(sigma_r=180.0), ValueError, "`sigma_r` must be in \\(0, 180\\) degrees"),
        (dict(sigma_r="20"), TypeError, "`sigma_r` must be a real number of degrees"),
        (dict(sigma_s=0.0), ValueError, "`sigma_s` must be a finite length > 0, got 0.0"),
        (dict(sigma_s=float("nan")), ValueError, "`sigma_s` must be a finite length > 0"),
        (dict(sigma_s=-1), ValueError, "`sigma_s` must be a finite length > 0, got -1"),
        (dict(sigma_s="1"), TypeError, "`sigma_s` must be a real length or None"),
        (dict(neighborhood="face"), ValueError, "`neighborhood` must be one of \\('vertex', 'edge'\\), got 'face'"),
        (dict(neighborhood=2), TypeError, "`neighborhood` must be one of"),
        (dict(unoriented=1), TypeError, "`unoriented` must be True or False"),
        (dict(method="median"), ValueError, "`method` must be one of \\('bilateral', 'guided'\\), got 'median'"),
        (dict(method=None), TypeError, "`method` must be one of"),
    ],
)
def test_bad_parameters_name_the_argument(kw, exc, message):
    v, f = as_arrays_cube()
    with pytest.raises(exc, match=message):
        meshseg.filter_normals(v, f, **kw)


def test_bad_meshes_name_the_argument():
    v, f = as_arrays_cube()
    with pytest.raises(ValueError, match="`vertices` must be \\(n, 3\\)"):
        meshseg.filter_normals(v[:, :2], f)
    with pytest.raises(ValueError, match="`faces` index 8 \\(face 0\\) is out of range"):
        meshseg.filter_normals(v, np.array([[0, 1, 8]]))
    with pytest.raises(TypeError, match="`faces` must be integer vertex indices"):
        meshseg.filter_normals(v, f.astype(float))


def test_segment_rejects_bad_normal_smoothing():
    v, f = as_arrays_cube()
    with pytest.raises(ValueError, match=r"`normal_smoothing` must be in \[0, 10000\], got -1"):
        meshseg.segment(v, f, normal_smoothing=-1)
    with pytest.raises(TypeError, match="`normal_smoothing` must be an integer"):
        meshseg.segment(v, f, normal_smoothing=1.5)
    with pytest.raises(ValueError, match="`normal_filter` must be one of \\('bilateral', 'guided'\\), got 'x'"):
        meshseg.segment(v, f, normal_smoothing=1, normal_filter="x")
    with pytest.raises(ValueError, match="`normal_filter='guided'` filters nothing with `normal_smoothing=0`"):
        meshseg.segment(v, f, normal_filter="guided")


# --------------------------------------------------------------------------
# segment(normal_smoothing=k)


@PROPERTY
@given(mesh=small_meshes(), k=st.integers(0, 3), lsc=st.booleans(), unoriented=st.booleans(),
       method=st.sampled_from(["bilateral", "guided"]))
def test_segment_runs_the_stages_on_the_filtered_normals(mesh, k, lsc, unoriented, method):
    assume(k > 0 or method == "bilateral")  # guided filtering needs passes
    v, f = mesh
    seg = meshseg.segment(v, f, normal_smoothing=k, lsc=lsc, unoriented=unoriented, region_angle=None,
                          trim_angle=None, normal_filter=method)
    assert seg.parameters["normal_smoothing"] == k
    assert seg.parameters["normal_filter"] == method
    # Stage 1 with LSC off is the components of the pairs within δTri (D4),
    # here of the filtered normals (degenerate faces join a neighbour later).
    if not lsc:
        n = meshseg.filter_normals(v, f, iterations=k, unoriented=unoriented, method=method)
        degenerate = face_geometry(v, f)[2]
        cos_t = np.cos(np.radians(20.0))

        def keep(a, b):
            if degenerate[a] or degenerate[b]:
                return False
            d = pair_dots(n, np.array([[a, b]]), unoriented=unoriented)[0]
            return d >= cos_t

        comp = np.array(bfs_components(len(f), neighbours(f), keep))
        ids = np.flatnonzero(~degenerate)
        assert partition(seg.labels[ids], ids) == partition(comp[ids], ids)
    # Region statistics describe the mesh as given: the plain face normals.
    normals, areas, degenerate = face_geometry(v, f)
    stats = region_statistics(normals, areas, degenerate, seg.labels, unoriented=unoriented)
    np.testing.assert_array_equal(seg.region_normals, stats[2])


def test_zero_smoothing_is_the_paper():
    v, f = subdivided_box(3)
    v = v + np.random.default_rng(1).normal(scale=0.02, size=v.shape)
    a = meshseg.segment(v, f)
    b = meshseg.segment(v, f, normal_smoothing=0)
    for stage in meshseg.STAGES:
        assert np.array_equal(a.stage_labels[stage], b.stage_labels[stage])


def _mean_edge(v, f):
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def as_arrays_cube():
    import trimesh

    return as_arrays(trimesh.creation.box())


def test_cli_normal_smoothing_reaches_segment(capsys, tmp_path):
    import json
    import pathlib

    from meshseg.cli import main

    part = pathlib.Path(__file__).parent / "data" / "nut.ply"
    mesh = meshseg.read_mesh(part)
    seg = meshseg.segment(mesh.vertices, mesh.faces, normal_smoothing=2, lsc=False)
    code = main(["segment", str(part), "-o", str(tmp_path), "--normal-smoothing", "2", "--no-lsc",
                 "--format", "seg,json", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert [int(x) for x in (tmp_path / "nut.seg").read_text().split()] == seg.labels.tolist()
    assert json.loads((tmp_path / "nut.json").read_text())["parameters"]["normal_smoothing"] == 2
    guided = meshseg.segment(mesh.vertices, mesh.faces, normal_smoothing=2, normal_filter="guided")
    code = main(["segment", str(part), "-o", str(tmp_path / "g"), "--normal-smoothing", "2",
                 "--normal-filter", "guided", "--format", "seg,json", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert [int(x) for x in (tmp_path / "g" / "nut.seg").read_text().split()] == guided.labels.tolist()
    assert json.loads((tmp_path / "g" / "nut.json").read_text())["parameters"]["normal_filter"] == "guided"
    code = main(["segment", str(part), "-o", str(tmp_path / "h"), "--normal-filter", "guided"])
    _, err = capsys.readouterr()
    assert code == 2 and "argument --normal-filter: guided filtering needs --normal-smoothing K" in err
    assert not (tmp_path / "h").exists()
    code = main(["segment", str(part), "-o", str(tmp_path / "b"), "--normal-smoothing", "-1"])
    _, err = capsys.readouterr()
    assert code == 2 and "argument --normal-smoothing: must be in [0, 10000], got -1" in err


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_cube_fewer_noise_fragments_same_six_sides(seed):
    # X = 10 on a cube of 3,072 triangles: the paper's pipeline already finds
    # the 6 sides; filtering first leaves fewer than half the stage-1
    # fragments and the same 6 sides, exactly.
    v, f = subdivided_box(4, extents=(1.0, 1.0, 1.0))
    sides = _box_sides(v, f)
    noisy = v + np.random.default_rng(seed).normal(scale=0.10 * _mean_edge(v, f), size=v.shape)
    plain = meshseg.segment(noisy, f)
    smoothed = meshseg.segment(noisy, f, normal_smoothing=5)
    assert smoothed.stage_region_counts["triangle_merging"] < 0.6 * plain.stage_region_counts["triangle_merging"]
    assert partition(smoothed.labels) == partition(sides) == partition(plain.labels)


@pytest.mark.parametrize("method", ["bilateral", "guided"])
def test_a_sum_that_cancels_keeps_the_normal(method):
    # A triangle and its reversed duplicate, with every other neighbour far
    # out in the spatial scale (weights about 1e-40): the pair's terms cancel
    # (guided: the same guidance, so range weight 1 each way) and what is
    # left is far below rounding; both keep their own normals instead of
    # taking that remainder's direction (NF7).
    v, f = grid(np.zeros((4, 4)))
    f = np.vstack([f, f[:1, ::-1]])
    n = meshseg.filter_normals(v, f, iterations=1, sigma_s=0.05, method=method)
    plain = face_geometry(v, f)[0]
    np.testing.assert_allclose(n, plain, rtol=0, atol=1e-12)


def test_cli_filter_names_match_the_library():
    from meshseg.cli import NORMAL_FILTERS
    from meshseg.normal_filter import METHODS

    assert NORMAL_FILTERS == METHODS


def _chamfered_slab(n, seed, x):
    """A flat slab whose top meets a 45-degree chamfer along y = 0 (the
    chamfer rises for y < 0), as a grid of n x n squares each way with
    Gaussian noise of x times the edge length; returns the mesh and each
    face's true side (0 top, 1 chamfer)."""
    ys = np.linspace(-1.0, 1.0, 2 * n + 1)
    xs = np.linspace(0.0, 1.0, n + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    gz = np.where(gy < 0.0, -gy, 0.0)  # 45 degrees: dz/dy = -1
    v = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    idx = np.arange(v.shape[0]).reshape(gx.shape)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    side = (v[f, 1].mean(axis=1) < 0.0).astype(int)
    v = v + np.random.default_rng(seed).normal(scale=x * (1.0 / n), size=v.shape)
    return v, f, side


def test_guided_filtering_keeps_a_chamfer_that_bilateral_loses():
    # Noise of 10% of the edge on a 45-degree chamfer, stage 1 with LSC off
    # and δTri = 25: after guided filtering the two sides come out exactly
    # for every seed; after bilateral filtering (the README's noisy-CAD
    # setting) a chain of faces bridges them for some seeds.
    exact = {"bilateral": 0, "guided": 0}
    for seed in range(8):
        v, f, side = _chamfered_slab(24, seed, 0.10)
        for method, k in (("bilateral", 5), ("guided", 3)):
            seg = meshseg.segment(v, f, lsc=False, tri_angle=25.0, normal_smoothing=k, normal_filter=method)
            exact[method] += partition(seg.labels) == partition(side)
    assert exact["guided"] == 8
    assert exact["bilateral"] < 8


def _box_sides(v, f):
    """The side (0..5) of every triangle of an axis-aligned box, from its exact normal."""
    n = face_geometry(v, f)[0]
    axis = np.argmax(np.abs(n), axis=1)
    return axis * 2 + (n[np.arange(len(f)), axis] > 0)
