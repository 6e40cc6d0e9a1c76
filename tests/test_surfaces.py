"""fit_surfaces: kinds and parameters of analytic primitives, determinism,
permutation, small regions, bad input, Segmentation.surfaces."""

import math

import numpy as np
import pytest
import trimesh

import meshseg
from meshseg.surfaces import fit_surfaces
from surface_meshes import cone, cylinder, noisy, place, plane_grid, sphere_zone, torus


def _one(v, f):
    return fit_surfaces(v, f, np.zeros(len(f), dtype=np.int64))


def _angle(a, b):
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(a, b)) / np.linalg.norm(a) / np.linalg.norm(b)))))


CASES = [
    ("plane", lambda: plane_grid(8)),
    ("cylinder", lambda: cylinder(sections=32, rows=6)),
    ("cylinder", lambda: cylinder(sections=16, rows=2)),
    ("sphere", lambda: sphere_zone(rows=12, sections=32)),
    ("sphere", lambda: sphere_zone(rows=8, sections=16)),
    ("cone", lambda: cone(sections=32, rows=6)),
    ("cone", lambda: cone(sections=16, rows=3)),
    ("torus", lambda: torus(sections=48, rows=24)),
    ("torus", lambda: torus(sections=36, rows=10, v0=0.2, v1=2.5)),
]


@pytest.mark.parametrize("x", [0.0, 2.0])
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("kind,make", CASES)
def test_analytic_primitive_kind_and_parameters(kind, make, seed, x):
    v0, f = make()
    v, rot = place(v0, seed)
    v = noisy(v, f, x, seed)
    s = _one(v, f)
    assert s.kind[0] == kind
    p = s.parameters(0)
    z = rot @ np.array([0.0, 0.0, 1.0])
    shift = np.array([1.0, -2.0, 3.0])
    rtol = 1e-6 if x == 0 else 0.02
    atol_deg = 1e-4 if x == 0 else 1.5
    if kind == "plane":
        assert _angle(p["normal"], z) < atol_deg
        assert abs(p["offset"] - float(np.dot(p["normal"], shift))) < 1e-6 + 0.02 * x
    elif kind == "cylinder":
        assert _angle(p["axis"], z) < atol_deg
        assert p["radius"] == pytest.approx(2.0, rel=rtol)
        off = p["point"] - shift
        assert np.linalg.norm(off - np.dot(off, z) * z) < 1e-6 + 0.02 * x
    elif kind == "sphere":
        assert p["radius"] == pytest.approx(2.0, rel=rtol)
        assert np.linalg.norm(p["center"] - shift) < 1e-6 + 0.02 * x
    elif kind == "cone":
        # rho = 1 + 0.5 z: half-angle atan(0.5), apex at z = -2 on the axis
        assert _angle(p["axis"], z) < atol_deg
        assert float(np.dot(p["axis"], z)) > 0
        assert p["half_angle"] == pytest.approx(math.atan(0.5), rel=rtol)
        assert np.linalg.norm(p["apex"] - (shift - 2.0 * z)) < 1e-5 + 0.05 * x
    else:
        assert _angle(p["axis"], z) < atol_deg
        assert p["major_radius"] == pytest.approx(3.0, rel=rtol)
        assert p["minor_radius"] == pytest.approx(1.0, rel=rtol)
        assert np.linalg.norm(p["center"] - shift) < 1e-6 + 0.02 * x
    if x == 0:
        assert s.rms_distance_rel[0] < 1e-9
        assert s.max_distance_rel[0] < 1e-9
        assert s.rms_angle[0] < 1e-4


def test_noise_makes_the_measured_noise_and_keeps_the_kind():
    v0, f = cylinder(sections=40, rows=10)
    clean = _one(v0, f)
    s = _one(noisy(v0, f, 5.0, 3), f)
    assert clean.noise < 1e-9 < s.noise
    assert s.kind[0] == "cylinder"
    assert s.rms_distance[0] > 0
    assert s.parameters(0)["radius"] == pytest.approx(2.0, rel=0.02)


def test_plane_is_not_mistaken_for_a_curved_region_and_back():
    # a cylinder region is not a plane, a plane grid is not a cylinder
    v, f = cylinder(sections=24, rows=3)
    assert _one(v, f).kind[0] == "cylinder"
    v, f = plane_grid(24)
    v = v.copy()
    v[:, 2] += 0.5 * (v[:, 0] - 2.0) ** 2  # a parabolic cylinder: not a circular one
    assert _one(v, f).kind[0] in ("freeform", "torus", "cone")


def test_trimesh_solids_labelled_by_face():
    m = trimesh.creation.cylinder(radius=1.5, height=3.0, sections=40)
    nz = m.face_normals[:, 2]
    lab = np.where(nz > 0.99, 1, np.where(nz < -0.99, 2, 0))
    s = fit_surfaces(m.vertices, m.faces, lab)
    assert list(s.kind) == ["cylinder", "plane", "plane"]
    assert s.parameters(0)["radius"] == pytest.approx(1.5, rel=1e-9)
    assert s.summary() == "2 planes, 1 cylinder"
    ico = trimesh.creation.icosphere(subdivisions=3, radius=0.7)
    s = fit_surfaces(ico.vertices, ico.faces, np.zeros(len(ico.faces), dtype=np.int64))
    assert s.kind[0] == "sphere" and s.parameters(0)["radius"] == pytest.approx(0.7, rel=1e-9)
    ann = trimesh.creation.annulus(r_min=1.0, r_max=2.0, height=1.0, sections=48)
    c = ann.triangles_center
    rho = np.hypot(c[:, 0], c[:, 1])
    nz = ann.face_normals[:, 2]
    lab = np.where(nz > 0.99, 2, np.where(nz < -0.99, 3, np.where(rho < 1.5, 0, 1)))
    s = fit_surfaces(ann.vertices, ann.faces, lab)
    assert list(s.kind) == ["cylinder", "cylinder", "plane", "plane"]
    assert s.parameters(0)["radius"] == pytest.approx(1.0, rel=1e-9)
    assert s.parameters(1)["radius"] == pytest.approx(2.0, rel=1e-9)


def test_small_regions_are_planes_and_empty_labels_are_marked():
    v, f = sphere_zone(rows=4, sections=8)
    lab = np.zeros(len(f), dtype=np.int64)
    lab[0] = 1
    lab[1:3] = 3  # two triangles
    s = fit_surfaces(v, f, lab)
    assert s.kind[1] == "plane" and s.kind[3] == "plane" and s.kind[2] == "empty"
    assert s.parameters(2) == {}
    assert np.isnan(s.rms_distance[2])


def test_deterministic_and_face_permutation_permutes_results():
    v0, f0 = cylinder(sections=20, rows=4)
    v1, f1 = sphere_zone(rows=5, sections=20)
    v = np.vstack([v0, v1 + [10.0, 0, 0]])
    f = np.vstack([f0, f1 + len(v0)])
    v = noisy(v, f, 2.0, 5)
    lab = np.r_[np.zeros(len(f0), int), np.ones(len(f1), int)]
    a = fit_surfaces(v, f, lab)
    b = fit_surfaces(v, f, lab)
    assert list(a.kind) == list(b.kind) == ["cylinder", "sphere"]
    assert np.array_equal(a.rms_distance, b.rms_distance)
    perm = np.random.default_rng(0).permutation(len(f))
    # the regions swap ids too: label 1 first
    c = fit_surfaces(v, f[perm], 1 - lab[perm])
    assert list(c.kind) == ["sphere", "cylinder"]
    assert np.allclose(c.rms_distance[::-1], a.rms_distance, rtol=1e-9)
    assert c.parameters(1)["radius"] == pytest.approx(a.parameters(0)["radius"], rel=1e-9)


def test_bad_input_is_refused_clearly():
    v, f = plane_grid(2)
    with pytest.raises(ValueError, match="labels"):
        fit_surfaces(v, f, np.zeros(len(f) + 1, dtype=np.int64))
    with pytest.raises(ValueError, match=">= 0"):
        fit_surfaces(v, f, -np.ones(len(f), dtype=np.int64))
    with pytest.raises(TypeError, match="integer"):
        fit_surfaces(v, f, np.zeros(len(f)))
    s = fit_surfaces(v, f, np.zeros(len(f), dtype=np.int64))
    with pytest.raises(IndexError):
        s.parameters(5)


def test_segmentation_surfaces_of_a_box_and_a_cylinder():
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces)
    assert seg.surfaces is seg.surfaces  # cached
    assert list(seg.surfaces.kind) == ["plane"] * 6
    for r in range(6):
        n = seg.surfaces.parameters(r)["normal"]
        assert np.allclose(n, seg.region_normals[r], atol=1e-12)
    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=64)
    seg = meshseg.segment(m.vertices, m.faces, lsc=False)
    assert sorted(seg.surfaces.counts().items()) == [("cylinder", 1), ("plane", 2)]
