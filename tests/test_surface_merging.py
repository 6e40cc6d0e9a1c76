"""Surface merging (segment(surfaces=True)) and PRESETS["cad"]."""

import math
import pathlib
import warnings

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshseg
from meshseg.cli import main
from meshseg.metrics import rand_index_error
from surface_meshes import cylinder, noisy, place

DATA = pathlib.Path(__file__).parent / "data"


def _same_partition(a, b):
    a, b = np.asarray(a), np.asarray(b)
    pairs = set(zip(a.tolist(), b.tolist()))
    return len(pairs) == len(set(a.tolist())) == len(set(b.tolist()))


def plane_then_cylinder(bend_deg=3.0, radius=3.0, arc_deg=60.0, width=4.0, n_plane=12, n_arc=24, n_y=8):
    """A flat strip z = 0 for x in [-4, 0], then a cylindrical strip of
    `radius` whose tangent at x = 0 is `bend_deg` off the plane (a crease of
    `bend_deg` degrees). Returns (vertices, faces, truth: 0 plane, 1 cylinder)."""
    b = math.radians(bend_deg)
    xs = np.linspace(-4.0, 0.0, n_plane + 1)
    prof = [(x, 0.0) for x in xs]
    # the circle tangent to direction (cos b, sin b) at the origin, bending up
    cx, cz = -radius * math.sin(b), radius * math.cos(b)
    for t in np.linspace(0.0, math.radians(arc_deg), n_arc + 1)[1:]:
        ang = -math.pi / 2 + b + t
        prof.append((cx + radius * math.cos(ang), cz + radius * math.sin(ang)))
    prof = np.array(prof)
    ys = np.linspace(0.0, width, n_y + 1)
    n_p = prof.shape[0]
    v = np.array([(x, y, z) for (x, z) in prof for y in ys])
    idx = np.arange(n_p * (n_y + 1)).reshape(n_p, n_y + 1)
    a, bb, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, bb, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    col = np.concatenate([np.arange(n_p - 1)[:, None].repeat(n_y, 1).ravel()] * 2)
    truth = (col >= n_plane).astype(np.int64)
    return v, f, truth


def test_plane_meeting_a_cylinder_at_3_degrees_is_split():
    v, f, truth = plane_then_cylinder(3.0)
    paper = meshseg.segment(v, f, lsc=False)
    assert paper.n_regions == 1  # normals alone cannot see a 3-degree crease
    seg = meshseg.segment(v, f, **meshseg.PRESETS["cad"])
    assert _same_partition(seg.labels, truth)
    kinds = {seg.surfaces.kind[seg.labels[truth == 0][0]], seg.surfaces.kind[seg.labels[truth == 1][0]]}
    assert kinds == {"plane", "cylinder"}
    r = seg.labels[truth == 1][0]
    assert seg.surfaces.parameters(r)["radius"] == pytest.approx(3.0, rel=1e-6)


def test_two_halves_of_a_cylinder_merge_and_the_record_replays():
    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24)
    c = m.triangles_center
    nz = m.face_normals[:, 2]
    start = np.where(nz > 0.99, 2, np.where(nz < -0.99, 3, np.where(c[:, 0] > 0, 0, 1)))
    seg = meshseg.segment(m.vertices, m.faces, region_angle=None, trim_angle=None, lsc=True, tri_angle=1.0,
                          surfaces=True)
    assert seg.n_regions == 3
    assert sorted(seg.surfaces.counts().items()) == [("cylinder", 1), ("plane", 2)]
    rec = seg.surface_merges
    assert np.array_equal(rec.labels_at(), seg.labels)
    assert np.array_equal(rec.labels_at(0), seg.stage_labels["triangle_merging"])
    assert rec.n_merges == seg.stage_region_counts["triangle_merging"] - 3
    assert np.all(rec.ratios <= 1.0) and set(rec.kinds) <= {"plane", "cylinder"}
    with pytest.raises(ValueError):
        rec.labels_at(rec.n_merges + 1)
    # the two halves as the starting regions merge too
    from meshseg.surface_merging import surface_merging
    from meshseg.surfaces import SurfaceMesh, measure_noise

    mesh = SurfaceMesh(np.asarray(m.vertices, float), np.asarray(m.faces, np.int64))
    measure_noise(mesh, start)
    out, rec = surface_merging(mesh, start, seg.topology.face_pairs)
    assert rec.merges.tolist() == [[0, 1]] and rec.kinds.tolist() == ["cylinder"]
    assert _same_partition(out, np.where(start == 1, 0, start))


def test_surfaces_false_is_the_paper_and_deterministic():
    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=16)
    a = meshseg.segment(m.vertices, m.faces)
    assert a.surface_merges is None and "surface_merging" not in a.stage_labels
    assert a.parameters["surfaces"] is False
    b = meshseg.segment(m.vertices, m.faces, **meshseg.PRESETS["cad"])
    c = meshseg.segment(m.vertices, m.faces, **meshseg.PRESETS["cad"])
    assert np.array_equal(b.labels, c.labels)
    assert dict(meshseg.PRESETS["paper"]) == {k: a.parameters[k] for k in meshseg.PRESETS["paper"]}
    with pytest.raises(TypeError):
        meshseg.segment(m.vertices, m.faces, surfaces="yes")


def test_noisy_cylinder_with_caps_comes_out_whole():
    v0, f0 = cylinder(radius=2.0, height=4.0, sections=24, rows=4)
    v, _ = place(v0, 3)
    v = noisy(v, f0, 2.0, 3)
    seg = meshseg.segment(v, f0, **meshseg.PRESETS["cad"])
    assert seg.n_regions == 1
    assert seg.surfaces.kind[0] == "cylinder"


# 1-7-11-11-14-23 is left out: two of its planes meeting at a shallow angle
# merge into a cylinder (exactly two facets of one; docs/ALGORITHM.md S7).
@pytest.mark.parametrize("name", ["0-0-1-2-4-23", "2-7-10-10-14-23"])
def test_mfcad_parts_with_the_cad_preset_equal_the_surface_truth(name):
    mesh = meshseg.read_mesh(DATA / f"{name}.off")
    truth = meshseg.read_labels(DATA / f"{name}.surface.seg", n_faces=mesh.n_faces)
    seg = meshseg.segment(mesh.vertices, mesh.faces, **meshseg.PRESETS["cad"])
    assert _same_partition(seg.labels, truth)
    assert rand_index_error(mesh.vertices, mesh.faces, seg.labels, truth) == 0.0
    assert set(seg.surfaces.kind) == {"plane"}


def test_cli_preset_and_explicit_options(capsys, tmp_path):
    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=20)
    path = tmp_path / "can.ply"
    m.export(path)
    code = main(["segment", str(path), "-o", str(tmp_path / "a"), "--preset", "cad", "--format", "seg"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "stage 4: 3" in out and "2 planes, 1 cylinder" not in out  # surfaces named only when written
    code = main(["segment", str(path), "-o", str(tmp_path / "b"), "--preset", "cad", "--tri-angle", "30",
                 "--format", "json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    import json

    rep = json.loads((tmp_path / "b" / "can.json").read_text())
    assert rep["parameters"]["tri_angle"] == 30.0 and rep["parameters"]["surfaces"] is True
    assert rep["parameters"]["normal_smoothing"] == 0 and rep["parameters"]["region_angle"] is None
    assert "2 planes, 1 cylinder" in out
    code = main(["segment", str(path), "-o", str(tmp_path / "c"), "--surfaces", "--format", "seg"])
    out, err = capsys.readouterr()
    assert code == 0 and "stage 4:" in out


def _sheet(n=16, amp=0.5):
    """A coarsely tessellated smooth height field (a freeform patch)."""
    xs = np.linspace(0.0, 3.0, n + 1)
    x, y = np.meshgrid(xs, xs, indexing="ij")
    z = amp * np.sin(1.3 * x + 0.4) * np.cos(0.9 * y) + 0.2 * x * y / 3.0
    v = np.c_[x.ravel(), y.ravel(), z.ravel()]
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return v, f


def test_unexplained_pieces_of_a_freeform_patch_are_united_and_recorded():
    from meshseg.surface_fitting import N_PARAMETERS
    from meshseg.surface_merging import SUPPORT, surface_merging
    from meshseg.surface_refinement import unite_unexplained
    from meshseg.surfaces import SurfaceMesh, measure_noise, region_face_lists

    v, f = _sheet()
    stage1 = meshseg.segment(v, f, tri_angle=10.0, lsc=True, region_angle=None, trim_angle=None)
    mesh = SurfaceMesh(np.asarray(v, float), np.asarray(f, np.int64))
    measure_noise(mesh, stage1.labels)
    pairs = stage1.topology.face_pairs
    mosaic, record = surface_merging(mesh, stage1.labels, pairs)
    out, rec, surfaces = unite_unexplained(mesh, mosaic, record, pairs, 10.0)
    assert len(surfaces) == out.max() + 1
    assert np.array_equal(rec.labels_at(), out)
    assert np.array_equal(rec.labels_at(record.n_merges), mosaic)
    added = rec.n_merges - record.n_merges
    assert added > 0 and out.max() + 1 == mosaic.max() + 1 - added
    assert set(rec.kinds[record.n_merges:]) == {"freeform"} and np.isnan(rec.ratios[record.n_merges:]).all()
    # only regions no surface explained were united ...
    lists = region_face_lists(mosaic, int(mosaic.max()) + 1)
    groups = {}
    for r, fidx in enumerate(lists):
        groups.setdefault(int(out[fidx[0]]), []).append(r)
    for group in groups.values():
        for r in group if len(group) > 1 else ():
            kind = mesh.select(lists[r], force_small=False)[0]
            assert kind == "freeform" or np.unique(f[lists[r]]).shape[0] < SUPPORT * N_PARAMETERS[kind]
    # ... across edges of at most 10 degrees
    a, b = pairs[:, 0], pairs[:, 1]
    joined = (mosaic[a] != mosaic[b]) & (out[a] == out[b])
    cos = np.einsum("ij,ij->i", mesh.normals[a[joined]], mesh.normals[b[joined]])
    assert joined.any() and np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).max() <= 10.0 + 1e-9
    # the preset does the same
    seg = meshseg.segment(v, f, **meshseg.PRESETS["cad"])
    assert seg.n_regions < mosaic.max() + 1
    assert np.array_equal(seg.surface_merges.labels_at(), seg.labels)


def test_faces_of_an_unexplained_region_move_to_the_surface_beside_them():
    from meshseg.surface_merging import SurfaceMerges
    from meshseg.surface_refinement import reassign_faces
    from meshseg.surfaces import SurfaceMesh, measure_noise

    m = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24)
    v, f = np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
    nz = m.face_normals[:, 2]
    side = np.flatnonzero(np.abs(nz) < 0.5)
    angle = np.arctan2(m.triangles_center[side, 1], m.triangles_center[side, 0])
    labels = np.where(nz > 0.5, 0, np.where(nz < -0.5, 1, 2))
    piece = side[np.argsort(angle)[:4]]  # four side faces: about as many vertices as a cylinder has parameters
    labels[piece] = 3
    mesh = SurfaceMesh(v, f)
    measure_noise(mesh, labels)
    pairs = meshseg.segment(v, f, region_angle=None, trim_angle=None).topology.face_pairs
    record = SurfaceMerges(labels, np.zeros((0, 2), np.int64), np.zeros(0, "<U8"), np.zeros(0), mesh.noise)
    out, rec = reassign_faces(mesh, labels, record, pairs)
    assert out.max() + 1 == 3
    assert _same_partition(out, np.where(labels == 3, 2, labels))
    assert sorted(rec.moves[:, 0].tolist()) == sorted(piece.tolist()) and set(rec.moves[:, 1].tolist()) == {2}
    assert np.array_equal(rec.labels_at(), out)
    assert np.array_equal(rec.labels_at(0), meshseg.labels.relabel_first_appearance(labels))
    # two triangles of a cap, split off too, go back to their plane and not to the side's cylinder
    top = np.flatnonzero(nz > 0.5)
    labels[top[:2]] = 4
    out2, rec2 = reassign_faces(mesh, labels, record.__class__(labels, record.merges, record.kinds, record.ratios,
                                                                 mesh.noise), pairs)
    assert _same_partition(out2, np.where(labels == 3, 2, np.where(labels == 4, 0, labels)))
    assert np.array_equal(rec2.labels_at(), out2)


@pytest.mark.parametrize("scale", [1.0, 1000.0, 1e-3])
def test_the_recorded_noise_is_in_the_input_units(scale):
    from meshseg.surfaces import SurfaceMesh, measure_noise

    v0, f0 = cylinder(radius=2.0, height=4.0, sections=24, rows=4)
    v = noisy(place(v0, 3)[0], f0, 2.0, 3) * scale
    seg = meshseg.segment(v, f0, **meshseg.PRESETS["cad"])
    mesh = SurfaceMesh(np.asarray(v, float), np.asarray(f0, np.int64))
    measure_noise(mesh, seg.stage_labels["triangle_merging"])
    assert mesh.noise > 0
    assert seg.surface_merges.noise == pytest.approx(mesh.noise, rel=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 7), k=st.integers(1, 12))
def test_tidying_keeps_the_record_and_never_adds_regions(seed, n, k):
    from meshseg.surface_merging import SurfaceMerges
    from meshseg.surface_refinement import reassign_faces, unite_unexplained
    from meshseg.surfaces import SurfaceMesh, measure_noise

    rng = np.random.default_rng(seed)
    v, f = _sheet(n, float(rng.uniform(0.0, 0.8)))
    v = v + rng.normal(scale=float(rng.choice([0.0, 1e-3])), size=v.shape)
    labels = meshseg.labels.relabel_first_appearance(rng.integers(0, k, f.shape[0]))
    mesh = SurfaceMesh(np.asarray(v, float), np.asarray(f, np.int64))
    measure_noise(mesh, labels)
    pairs = meshseg.segment(v, f, region_angle=None, trim_angle=None).topology.face_pairs
    record = SurfaceMerges(labels, np.zeros((0, 2), np.int64), np.zeros(0, "<U8"), np.zeros(0), mesh.noise)
    united, rec, surfaces = unite_unexplained(mesh, labels, record, pairs, float(rng.uniform(5, 30)))
    out, rec = reassign_faces(mesh, united, rec, pairs, surfaces)
    assert np.array_equal(rec.labels_at(), out)
    assert out.max() <= united.max() <= labels.max()
    # uniting only joins whole regions; moving only hands single faces to a region beside them
    assert len(set(zip(labels.tolist(), united.tolist()))) == labels.max() + 1
    if rec.moves is not None:
        moved = rec.moves[:, 0]
        assert np.unique(moved).shape[0] == moved.shape[0]
        stay = np.ones(f.shape[0], dtype=bool)
        stay[moved] = False
        assert _same_partition(out[stay], united[stay])


@pytest.mark.parametrize("scale", [1e-300, 3.7, 1e300])
def test_the_cad_preset_and_its_surfaces_are_scale_invariant(scale):
    m = meshseg.read_mesh(DATA / "featuretype.STL")
    v, f = np.asarray(m.vertices, float), m.faces
    base = meshseg.segment(v, f, **meshseg.PRESETS["cad"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow, underflow or invalid value on the way
        seg = meshseg.segment(v * scale, f, **meshseg.PRESETS["cad"])
        got, want = seg.surfaces, base.surfaces
        direct = meshseg.fit_surfaces(v * scale, f, base.labels)
    assert np.array_equal(seg.labels, base.labels)
    assert np.array_equal(got.kind, want.kind) and np.array_equal(direct.kind, want.kind)
    for s in (got, direct):
        np.testing.assert_allclose(s.rms_distance_rel, want.rms_distance_rel, rtol=1e-9, atol=1e-15)
        assert s.diagonal == pytest.approx(want.diagonal * scale, rel=1e-12)
        for r in np.flatnonzero(want.kind == "cylinder")[:5].tolist():
            assert s.parameters(r)["radius"] == pytest.approx(want.parameters(r)["radius"] * scale, rel=1e-9)
            np.testing.assert_allclose(s.parameters(r)["point"], want.parameters(r)["point"] * scale, rtol=1e-9,
                                       atol=1e-9 * want.diagonal * scale)
