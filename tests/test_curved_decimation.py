"""simplify(curved="decimate"): guarantees on generated curved parts, the
distance kernel against a brute-force reference, the command line."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import small_meshes
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_simplify import (
    _is_closed_oriented_manifold,
    assert_closed_oriented_manifold,
    face_normals,
    hausdorff,
    self_intersections,
)

from meshseg import read_mesh, segment
from meshseg.simplify import simplify
from meshseg.surface_distance import nearest_triangles

# ---------------------------------------------------------------------------
# Generated curved parts


def capped_cylinder():
    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24)
    return trimesh.remesh.subdivide_to_size(cyl.vertices, cyl.faces, max_edge=0.4)


def sphere():
    s = trimesh.creation.icosphere(3)
    return s.vertices, s.faces


def rounded_box():
    """A 2 x 2 x 2 box whose edge along z at (1, 1) is a fillet of radius 0.6."""
    r, c = 0.6, 0.4
    arc = [(c + r * np.cos(t), c + r * np.sin(t)) for t in np.linspace(0, np.pi / 2, 13)]
    profile = np.array([(-1.0, -1.0), (1.0, -1.0)] + arc + [(-1.0, 1.0)])
    tri = np.array([[0, i, i + 1] for i in range(1, len(profile) - 1)])
    m = trimesh.creation.extrude_triangulation(profile, tri, height=2.0)
    return trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=0.4)


PARTS = {"capped cylinder": (capped_cylinder, 0.01), "sphere": (sphere, 0.02),
         "rounded box": (rounded_box, 0.01)}


@pytest.fixture(scope="module", params=sorted(PARTS))
def decimated(request):
    make, tol = PARTS[request.param]
    v, f = make()
    seg = segment(v, f)
    keep = simplify(v, f, seg, tolerance=tol)
    res = simplify(v, f, seg, tolerance=tol, curved="decimate")
    return request.param, v, f, seg, keep, res


def test_decimated_parts_keep_the_guarantees(decimated):
    name, v, f, seg, keep, res = decimated
    curved = np.flatnonzero(~res.planar)
    assert res.decimated.size > 0 and set(res.decimated) <= set(curved)
    assert res.faces.shape[0] < keep.faces.shape[0] <= f.shape[0]
    assert res.n_regions == seg.n_regions
    assert set(np.unique(res.labels)) == set(np.unique(seg.labels))
    assert_closed_oriented_manifold(res.faces)
    # planar regions are those of the "keep" result, triangle for triangle
    flat = np.isin(keep.labels, np.flatnonzero(keep.planar))
    a = np.sort(np.sort(keep.vertices[keep.faces[flat]], axis=1).reshape(-1, 9), axis=0)
    flat2 = np.isin(res.labels, np.flatnonzero(res.planar))
    b = np.sort(np.sort(res.vertices[res.faces[flat2]], axis=1).reshape(-1, 9), axis=0)
    np.testing.assert_array_equal(a, b)
    # every decimated triangle faces along its region's normal (area-weighted
    # normal sum of the input triangles)
    n_in = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    region_n = np.stack([n_in[seg.labels == r].sum(axis=0) for r in range(seg.n_regions)])
    dec = np.isin(res.labels, res.decimated)
    n_out = face_normals(res.vertices, res.faces)
    assert np.all(np.einsum("ij,ij->i", n_out[dec], region_n[res.labels[dec]]) > 0)
    # the boundary vertices of every decimated region are in the output, unmoved
    for r in res.decimated:
        e = np.concatenate([f[seg.labels == r][:, [0, 1]], f[seg.labels == r][:, [1, 2]],
                            f[seg.labels == r][:, [2, 0]]])
        und, cnt = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
        border = np.unique(und[cnt == 1])
        out = {tuple(x) for x in res.vertices[np.unique(res.faces[res.labels == r])].tolist()}
        assert {tuple(x) for x in v[border].tolist()} <= out
    # within the tolerance of the input, measured independently of the kernel
    assert res.max_curved_distance <= res.tolerance
    assert res.max_distance <= res.tolerance
    assert hausdorff(v, f, res.vertices, res.faces, n_samples=300) <= res.tolerance * (1 + 1e-9)
    assert self_intersections(res.vertices, res.faces) == 0


def test_decimate_is_a_choice_and_checked():
    v, f = sphere()
    lab = segment(v, f).labels
    res = simplify(v, f, lab, tolerance=0.0, curved="decimate")
    assert res.decimated.size == 0 and res.faces.shape[0] == f.shape[0]
    with pytest.raises(ValueError, match="`curved` must be one of keep, decimate"):
        simplify(v, f, lab, curved="smooth")
    with pytest.raises(ValueError, match="`curved`"):
        simplify(v, f, lab, curved=None)


def test_a_closed_region_without_border_is_decimated_alone():
    v, f = sphere()
    res = simplify(v, f, np.zeros(len(f), dtype=np.int64), tolerance=0.02, curved="decimate")
    assert res.decimated.tolist() == [0] and res.faces.shape[0] < len(f)
    assert_closed_oriented_manifold(res.faces)
    assert np.abs(np.linalg.norm(res.vertices, axis=1) - 1).max() <= 0.02
    assert res.max_curved_distance <= 0.02


def test_a_region_that_cannot_stay_within_tolerance_keeps_its_triangles():
    # a coarse sphere: every vertex is needed to stay within 1e-4 of it
    s = trimesh.creation.icosphere(2)
    seg = segment(s.vertices, s.faces)
    res = simplify(s.vertices, s.faces, seg, tolerance=1e-4, curved="decimate")
    assert res.decimated.size == 0
    assert res.faces.shape[0] == s.faces.shape[0]
    assert res.max_curved_distance == 0.0


# ---------------------------------------------------------------------------
# The distance kernel


def _segment_distance(p, a, b):
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", p - a, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


def _reference(points, tris):
    """Brute force: trimesh's closest point for proper triangles, the nearest
    edge for degenerate ones (trimesh's closest point assumes area)."""
    P = np.repeat(points, len(tris), axis=0)
    T = np.tile(tris, (len(points), 1, 1))
    area = np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    d = np.empty(len(P))
    ok = area > 1e-9
    d[ok] = np.linalg.norm(trimesh.triangles.closest_point(T[ok], P[ok]) - P[ok], axis=1)
    bad = ~ok
    d[bad] = np.min([_segment_distance(P[bad], T[bad, i], T[bad, (i + 1) % 3]) for i in range(3)], axis=0)
    return d.reshape(len(points), len(tris))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 25), st.integers(1, 30), st.floats(0.0, 2.0),
       st.booleans())
def test_nearest_triangles_equals_brute_force(seed, nt, npts, cap, degenerate):
    rng = np.random.default_rng(seed)
    tris = rng.normal(size=(nt, 3, 3))
    if degenerate:
        tris[::2, 2] = tris[::2, 0] + rng.uniform(-1, 2) * (tris[::2, 1] - tris[::2, 0])
    pts = rng.normal(size=(npts, 3)) * 1.5
    pts[: npts // 3] = tris[rng.integers(0, nt, npts // 3), rng.integers(0, 3)]  # on corners
    d, idx = nearest_triangles(pts, tris, cap)
    ref = _reference(pts, tris)
    best = ref.min(axis=1)
    near = best <= cap
    np.testing.assert_allclose(d[near], best[near], atol=1e-9)
    np.testing.assert_allclose(ref[np.flatnonzero(near), idx[near]], best[near], atol=1e-9)
    assert np.all(d[~near] > cap)
    with pytest.raises(ValueError, match="`cap`"):
        nearest_triangles(pts, tris, -1.0)


# ---------------------------------------------------------------------------
# Command line


def test_cli_curved_decimate_writes_files_that_read_back(capsys, tmp_path):
    from meshseg.cli import main

    v, f = capped_cylinder()
    src = tmp_path / "cyl.ply"
    trimesh.Trimesh(v, f, process=False).export(src)
    m = read_mesh(src)
    ref = simplify(m.vertices, m.faces, segment(m.vertices, m.faces), tolerance=0.01, curved="decimate")
    out = tmp_path / "cyl.light.obj"
    code = main(["simplify", str(src), "-o", str(out), "--tolerance", "0.01", "--curved", "decimate"])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert f"-> {ref.faces.shape[0]:,} triangles" in text and f"{ref.decimated.size} decimated" in text
    back = read_mesh(out)
    assert back.n_faces == ref.faces.shape[0] < m.n_faces
    assert_closed_oriented_manifold(back.faces)
    code = main(["simplify", str(src), "-o", str(out), "--force", "--curved", "melt"])
    _, err = capsys.readouterr()
    assert code == 2 and "--curved" in err
    # meshseg segment --format simplified --curved decimate
    code = main(["segment", str(src), "-o", str(tmp_path / "seg"), "--format", "simplified",
                 "--curved", "decimate"])
    _, err = capsys.readouterr()
    assert code == 0, err
    light = read_mesh(tmp_path / "seg" / "cyl.simplified.ply")
    kept = simplify(m.vertices, m.faces, segment(m.vertices, m.faces))
    dec = simplify(m.vertices, m.faces, segment(m.vertices, m.faces), curved="decimate")
    assert light.n_faces == dec.faces.shape[0] <= kept.faces.shape[0]
    assert_closed_oriented_manifold(light.faces)


def test_cli_project_surfaces(capsys, tmp_path):
    from meshseg.cli import main

    v, f, _ = _noisy_cylinder()
    src = tmp_path / "noisy.ply"
    trimesh.Trimesh(v, f, process=False).export(src)
    m = read_mesh(src)
    ref = simplify(m.vertices, m.faces, segment(m.vertices, m.faces), project="surfaces")
    out = tmp_path / "noisy.light.ply"
    code = main(["simplify", str(src), "-o", str(out), "--project", "surfaces"])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert f"{ref.projected.size} projected" in text and ref.projected.size > 0
    back = read_mesh(out)
    assert back.n_faces == ref.faces.shape[0]
    np.testing.assert_allclose(back.vertices, ref.vertices, atol=1e-6)
    code = main(["segment", str(src), "-o", str(tmp_path / "seg"), "--format", "simplified",
                 "--project", "surfaces"])
    _, err = capsys.readouterr()
    assert code == 0, err
    light = read_mesh(tmp_path / "seg" / "noisy.simplified.ply")
    np.testing.assert_allclose(light.vertices, ref.vertices, atol=1e-6)


# ---------------------------------------------------------------------------
# Any input


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_meshes(), st.integers(0, 2**32 - 1), st.sampled_from([None, 0.01, 0.3]),
       st.sampled_from(["planes", "surfaces"]))
def test_decimate_any_mesh_keeps_every_region_and_closedness(mesh, seed, tol, project):
    v, f = mesh
    rng = np.random.default_rng(seed)
    lab = segment(v, f).labels if rng.random() < 0.5 else rng.integers(0, 4, len(f))
    res = simplify(v, f, lab, tolerance=tol, curved="decimate", project=project)
    keep = simplify(v, f, lab, tolerance=tol, project=project)
    assert res.max_vertex_move <= res.tolerance * (1 + 1e-9) + 1e-15
    assert set(np.unique(res.labels)) == set(np.unique(lab))
    assert res.faces.min() >= 0 and res.faces.max() < len(res.vertices)
    assert res.max_curved_distance <= res.tolerance
    if _is_closed_oriented_manifold(f):
        assert _is_closed_oriented_manifold(res.faces)
    # what was not decimated is the "keep" result's, triangle for triangle
    same = ~np.isin(keep.labels, res.decimated)
    a = np.sort(np.sort(keep.vertices[keep.faces[same]], axis=1).reshape(-1, 9), axis=0)
    same2 = ~np.isin(res.labels, res.decimated)
    b = np.sort(np.sort(res.vertices[res.faces[same2]], axis=1).reshape(-1, 9), axis=0)
    np.testing.assert_array_equal(a, b)
    for r in res.decimated:
        assert np.count_nonzero(res.labels == r) < np.count_nonzero(keep.labels == r)


# ---------------------------------------------------------------------------
# project="surfaces": curved regions onto their fitted primitives


def _noisy_cylinder(seed=1):
    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=48)
    v, f = trimesh.remesh.subdivide_to_size(cyl.vertices, cyl.faces, max_edge=0.2)
    rho = np.hypot(v[:, 0], v[:, 1])
    side = np.abs(np.abs(v[:, 2]) - 1) > 1e-9
    v[side, :2] /= rho[side, None]  # side vertices on the true cylinder
    sigma = 0.05 * np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean()
    return v + np.random.default_rng(seed).normal(0, sigma, v.shape), f, sigma


def _cylinder_distance(p):
    """Distance to the closed cylinder of radius 1 and height 2 about the z axis."""
    rho, z = np.hypot(p[:, 0], p[:, 1]), np.abs(p[:, 2])
    side = np.where(z <= 1, np.abs(rho - 1), np.hypot(rho - 1, z - 1))
    cap = np.where(rho <= 1, np.abs(z - 1), np.hypot(rho - 1, z - 1))
    return np.minimum(side, cap)


def test_project_surfaces_removes_the_noise_of_fitted_regions():
    v, f, sigma = _noisy_cylinder()
    seg = segment(v, f)
    planes = simplify(v, f, seg)
    res = simplify(v, f, seg, project="surfaces")
    kind = seg.surfaces.kind
    assert res.projected.size > 0 and all(kind[r] == "cylinder" for r in res.projected)
    assert not np.any(res.planar[res.projected])
    assert np.all(kind[np.flatnonzero(res.planar)] == "plane")
    assert res.n_regions == seg.n_regions
    assert_closed_oriented_manifold(res.faces)
    assert res.max_vertex_move <= res.tolerance
    # projected regions keep their triangles, none turned against its input
    n_in = face_normals(v, f)
    for r in res.projected:
        assert np.count_nonzero(res.labels == r) == np.count_nonzero(seg.labels == r)
        tri_out = face_normals(res.vertices, res.faces[res.labels == r])
        # the output keeps each region's faces in input order
        assert np.all(np.einsum("ij,ij->i", tri_out, n_in[seg.labels == r]) > 0)
    # the interior vertices of the projected regions lie on the true
    # cylinder (the fit's error, far below the noise); overall, closer than
    # with the planes only
    inner = np.setdiff1d(np.unique(res.faces[np.isin(res.labels, res.projected)]),
                         np.unique(res.faces[~np.isin(res.labels, res.projected)]))
    d = _cylinder_distance(res.vertices[inner])
    assert np.median(d) < 0.2 * sigma
    assert np.quantile(d, 0.95) < 0.5 * sigma
    assert _cylinder_distance(res.vertices).max() < _cylinder_distance(planes.vertices).max()
    with pytest.raises(ValueError, match="`project` must be one of planes, surfaces"):
        simplify(v, f, seg, project="primitives")


def test_project_surfaces_with_decimation_and_labels_only():
    v, f, sigma = _noisy_cylinder(seed=2)
    lab = segment(v, f).labels
    res = simplify(v, f, lab, project="surfaces", curved="decimate", tolerance=10 * sigma)
    assert res.projected.size > 0
    assert_closed_oriented_manifold(res.faces)
    assert res.max_distance <= res.tolerance
    assert set(np.unique(res.labels)) == set(np.unique(lab))


def test_project_surfaces_still_moves_the_corners_of_planes():
    # a noisy box and, apart, a noisy sphere labelled as one region: the
    # sphere is projected, the box's corners follow the planar rule
    from conftest import subdivided_box

    v, f = subdivided_box(4)
    s = trimesh.creation.icosphere(3)
    big_v = np.vstack([v, s.vertices * 0.8 + [4.0, 0.0, 0.0]])
    big_f = np.vstack([f, s.faces + len(v)])
    sigma = 0.05 * np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean()
    noisy = big_v + np.random.default_rng(3).normal(0, sigma, big_v.shape)
    box_labels = segment(noisy[: len(v)], f).labels
    lab = np.concatenate([box_labels, np.full(len(s.faces), box_labels.max() + 1)])
    res = simplify(noisy, big_f, lab, project="surfaces")
    assert res.projected.tolist() == [box_labels.max() + 1]
    assert_closed_oriented_manifold(res.faces)
    box = res.vertices[res.vertices[:, 0] < 2]
    truth = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-1, 1) for z in (-1.5, 1.5)])
    assert len(box) == 8
    assert np.linalg.norm(box[:, None] - truth[None], axis=2).min(axis=1).max() <= sigma
    ball = res.vertices[res.vertices[:, 0] >= 2]
    assert np.abs(np.linalg.norm(ball - [4.0, 0.0, 0.0], axis=1) - 0.8).max() < 0.5 * sigma
