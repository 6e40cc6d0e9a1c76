"""Writers of meshseg.export, each re-read with trimesh or parsed here."""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np
import pytest
import trimesh

import meshseg
from meshseg.adjacency import build_topology
from meshseg.export import (
    OUTPUT_SUFFIXES,
    region_colors,
    write_json,
    write_segmentation,
)
from meshseg.labels import region_pairs

DATA = pathlib.Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def part():
    mesh = meshseg.read_mesh(DATA / "featuretype.STL")
    return mesh, meshseg.segment(mesh.vertices, mesh.faces)


def adjacent_pairs(mesh, labels):
    return region_pairs(labels, build_topology(mesh.faces, mesh.n_vertices).face_pairs)


def strict_json(path):
    def no_constants(name):
        raise AssertionError(f"{path} holds {name}, which is not JSON")

    with open(path, encoding="utf-8") as fh:
        return json.load(fh, parse_constant=no_constants)


def parse_obj(path):
    """(vertices, groups {name: [faces]}, lines [[ids]]) with 0-based ids."""
    verts, groups, lines, current = [], {}, [], None
    for raw in pathlib.Path(path).read_text().splitlines():
        tok = raw.split()
        if not tok or tok[0].startswith("#"):
            continue
        if tok[0] == "v":
            verts.append([float(x) for x in tok[1:4]])
        elif tok[0] == "g":
            current = tok[1]
            assert current not in groups, f"group {current} opened twice"
            groups[current] = []
        elif tok[0] == "f":
            groups[current].append([int(x) - 1 for x in tok[1:]])
        elif tok[0] == "l":
            lines.append((current, [int(x) - 1 for x in tok[1:]]))
    return np.array(verts), groups, lines


def face_colors_by_region(colors, labels, k):
    """Assert one colour per region; return the (k, 4) colours."""
    out = np.zeros((k, 4), dtype=np.uint8)
    for r in range(k):
        c = np.unique(colors[labels == r], axis=0)
        assert c.shape[0] == 1, f"region {r} has {c.shape[0]} colours"
        out[r] = c[0]
    return out


# ----------------------------------------------------------------------------
# colours


def test_region_colors_depend_only_on_the_id_without_adjacency():
    a = region_colors(10)
    assert a.dtype == np.uint8 and a.shape == (10, 4)
    assert (a[:, 3] == 255).all()
    np.testing.assert_array_equal(region_colors(25)[:10], a)
    assert np.unique(region_colors(500)[:, :3], axis=0).shape[0] == 500


def test_adjacent_regions_get_distinct_colours_even_where_hues_are_close():
    # ids a Fibonacci number apart get nearly the same golden-ratio hue
    k = 3000
    ids = np.arange(k)
    pairs = np.concatenate(
        [np.stack([ids[:-d], ids[d:]], 1) for d in (1, 3, 21, 55, 144, 377, 987)]
    )
    colors = region_colors(k, pairs).astype(float)
    dist = np.linalg.norm(colors[pairs[:, 0], :3] - colors[pairs[:, 1], :3], axis=1)
    assert dist.min() >= 60.0
    np.testing.assert_array_equal(region_colors(k, pairs), region_colors(k, pairs))


# ----------------------------------------------------------------------------
# each format


def test_seg_has_one_label_per_face_line(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.seg"
    write_segmentation(path, mesh.vertices, mesh.faces, seg)
    lines = path.read_text().splitlines()
    assert [int(x) for x in lines] == seg.labels.tolist()


def test_ply_face_colours_are_regions_and_adjacent_regions_differ(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.ply"
    write_segmentation(path, mesh.vertices, mesh.faces, seg)
    tm = trimesh.load(path, process=False)
    np.testing.assert_array_equal(tm.faces, mesh.faces)
    np.testing.assert_array_equal(tm.vertices, mesh.vertices)
    per_region = face_colors_by_region(tm.visual.face_colors, seg.labels, seg.n_regions)
    pairs = adjacent_pairs(mesh, seg.labels)
    assert pairs.shape[0] > 0
    assert (per_region[pairs[:, 0]] != per_region[pairs[:, 1]]).any(axis=1).all()
    region = tm.metadata["_ply_raw"]["face"]["data"]["region"]
    np.testing.assert_array_equal(np.asarray(region).reshape(-1), seg.labels)
    # meshseg reads its own output back face for face
    np.testing.assert_array_equal(meshseg.read_mesh(path).faces, mesh.faces)


def test_obj_groups_partition_the_faces(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.obj"
    write_segmentation(path, mesh.vertices, mesh.faces, seg)
    verts, groups, _ = parse_obj(path)
    np.testing.assert_array_equal(verts, mesh.vertices)
    assert list(groups) == [f"region_{r}" for r in range(seg.n_regions)]
    written = np.array([f for r in range(seg.n_regions) for f in groups[f"region_{r}"]])
    order = np.argsort(seg.labels, kind="stable")
    np.testing.assert_array_equal(written, mesh.faces[order])
    counts = [len(groups[f"region_{r}"]) for r in range(seg.n_regions)]
    assert counts == seg.region_face_counts.tolist()
    assert sum(counts) == seg.n_faces


def test_glb_colours_each_face_by_region(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.glb"
    write_segmentation(path, mesh.vertices, mesh.faces, seg)
    scene = trimesh.load(path, process=False)
    (tm,) = scene.geometry.values()
    assert tm.faces.shape[0] == seg.n_faces
    corner = tm.visual.vertex_colors[tm.faces]
    assert (corner == corner[:, :1]).all(), "a face has corners of different colours"
    per_region = face_colors_by_region(corner[:, 0], seg.labels, seg.n_regions)
    ply = tmp_path / "p.ply"
    write_segmentation(ply, mesh.vertices, mesh.faces, seg)
    ply_colors = trimesh.load(ply, process=False).visual.face_colors
    np.testing.assert_array_equal(per_region[seg.labels], ply_colors)
    np.testing.assert_allclose(tm.vertices[tm.faces], mesh.vertices[mesh.faces])


def test_json_is_valid_and_matches_the_segmentation(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.json"
    stats = {"triangles": mesh.n_faces, "nan_here": float("nan")}
    write_segmentation(path, mesh.vertices, mesh.faces, seg, mesh_stats=stats)
    rep = strict_json(path)
    assert rep["meshseg_version"] == meshseg.__version__
    assert rep["input"] == {"triangles": mesh.n_faces, "nan_here": None}
    assert rep["parameters"] == dict(seg.parameters)
    assert [s["name"] for s in rep["stages"]] == list(seg.stage_labels)
    assert [s["regions"] for s in rep["stages"]] == list(seg.stage_region_counts.values())
    assert rep["n_regions"] == seg.n_regions == len(rep["regions"])
    assert [r["faces"] for r in rep["regions"]] == seg.region_face_counts.tolist()
    np.testing.assert_allclose([r["area"] for r in rep["regions"]], seg.region_areas)
    pairs = {tuple(p) for p in adjacent_pairs(mesh, seg.labels).tolist()}
    for r in rep["regions"]:
        assert r["neighbours"] == sorted(r["neighbours"])
        assert len(r["boundary_lengths"]) == len(r["neighbours"])
        for n in r["neighbours"]:
            assert (min(r["id"], n), max(r["id"], n)) in pairs
        if r["normal"] is not None:
            assert abs(np.linalg.norm(r["normal"]) - 1.0) < 1e-9
    assert sum(len(r["neighbours"]) for r in rep["regions"]) == 2 * len(pairs)


def test_json_turns_nan_deviation_into_null(tmp_path):
    # a closed sphere-like region whose normals cancel has no normal: NaN deviation
    ico = trimesh.creation.icosphere(subdivisions=1)
    seg = meshseg.segment(ico.vertices, ico.faces, tri_angle=179.0, lsc=False)
    assert seg.n_regions == 1 and np.isnan(seg.region_max_deviation[0])
    path = tmp_path / "s.json"
    write_json(path, seg)
    region = strict_json(path)["regions"][0]
    assert region["normal"] is None and region["max_deviation_deg"] is None


def test_npz_holds_every_stage(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.npz"
    write_segmentation(path, mesh.vertices, mesh.faces, seg)
    with np.load(path, allow_pickle=False) as z:
        np.testing.assert_array_equal(z["labels"], seg.labels)
        for name, lab in seg.stage_labels.items():
            np.testing.assert_array_equal(z[name], lab)
        np.testing.assert_array_equal(z["region_normals"], seg.region_normals)


def test_edges_obj_and_ply_are_the_boundary_chains(part, tmp_path):
    mesh, seg = part
    net = seg.boundaries
    path = tmp_path / "p.edges.obj"
    write_segmentation(path, mesh.vertices, mesh.faces, seg)
    verts, _, lines = parse_obj(path)
    assert len(lines) == net.n_chains
    index = {tuple(p): i for i, p in enumerate(mesh.vertices.tolist())}
    topo = build_topology(mesh.faces, mesh.n_vertices)
    edge_set = {tuple(e) for e in topo.edges.tolist()}
    written = sorted(tuple(index[tuple(verts[i])] for i in ids) for _, ids in lines)
    expected = sorted(tuple(net.chain(i).tolist()) for i in range(net.n_chains))
    assert written == expected
    for group, ids in lines:
        assert group.startswith(("boundary_", "border_"))
        mesh_ids = [index[tuple(verts[i])] for i in ids]
        for a, b in zip(mesh_ids[:-1], mesh_ids[1:]):
            assert (min(a, b), max(a, b)) in edge_set
    ply = tmp_path / "p.edges.ply"
    write_segmentation(ply, mesh.vertices, mesh.faces, seg)
    path3d = trimesh.load(ply)
    n_segments = int(np.diff(net.chain_offsets).sum() - net.n_chains)
    assert len(path3d.vertices) == len(verts)
    assert sum(len(e.points) - 1 for e in path3d.entities) == n_segments


def test_stage_labels_can_be_written(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.stage1.seg"
    write_segmentation(path, mesh.vertices, mesh.faces, seg, stage="triangle_merging")
    assert [int(x) for x in path.read_text().split()] == seg.stage_labels["triangle_merging"].tolist()
    with pytest.raises(ValueError, match="`stage` must be one of"):
        write_segmentation(tmp_path / "x.seg", mesh.vertices, mesh.faces, seg, stage="nope")
    with pytest.raises(ValueError, match="not supported for .json"):
        write_segmentation(tmp_path / "x.json", mesh.vertices, mesh.faces, seg, stage="region_merging")


def test_unknown_suffix_is_refused(part, tmp_path):
    mesh, seg = part
    with pytest.raises(ValueError, match=r"unsupported output format '\.stl'"):
        write_segmentation(tmp_path / "x.stl", mesh.vertices, mesh.faces, seg)
    assert set(OUTPUT_SUFFIXES) >= {".seg", ".ply", ".json", ".obj", ".glb", ".npz"}


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(part, tmp_path):
    mesh, seg = part
    path = tmp_path / "p.json"
    write_json(path, seg)
    before = path.read_bytes()
    # json.dump streams the report and meets the unencodable value midway
    with pytest.raises(TypeError, match="not JSON serializable"):
        write_json(path, seg, mesh_stats={"triangles": 1, "oops": object()})
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["p.json"]
    fresh = tmp_path / "new.json"
    with pytest.raises(TypeError):
        write_json(fresh, seg, mesh_stats={"oops": object()})
    assert not fresh.exists()
    assert sorted(os.listdir(tmp_path)) == ["p.json"]


@pytest.mark.parametrize("scale", [1e300, 1e-300])
@pytest.mark.parametrize("suffix", [".glb", ".stl"])
def test_single_precision_formats_refuse_coordinates_they_cannot_hold(tmp_path, scale, suffix):
    import warnings

    from meshseg.export import FormatError, write_glb, write_stl

    box = trimesh.creation.box()
    v, f = np.asarray(box.vertices) * scale, np.asarray(box.faces)
    labels = np.arange(f.shape[0]) // 2
    write = write_glb if suffix == ".glb" else (lambda p, *a: write_stl(p, *a))
    with pytest.raises(FormatError, match="single"):
        write(tmp_path / f"a{suffix}", v, f, labels)
    assert list(tmp_path.iterdir()) == []
    # within single precision, written without a warning, normals and all
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write(tmp_path / f"b{suffix}", np.asarray(box.vertices) * 1e30, f, labels)
    assert (tmp_path / f"b{suffix}").stat().st_size > 0


def test_cli_names_the_format_that_cannot_hold_the_coordinates(tmp_path, capsys):
    from meshseg.cli import main
    from meshseg.export import write_ply

    box = trimesh.creation.box()
    write_ply(tmp_path / "big.ply", np.asarray(box.vertices) * 1e300, np.asarray(box.faces),
              np.zeros(len(box.faces), dtype=np.int64))
    out = tmp_path / "out"
    assert main(["segment", str(tmp_path / "big.ply"), "-o", str(out), "--format", "glb"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and ".glb file cannot hold coordinates" in err and "internal" not in err
    assert not out.exists() or list(out.iterdir()) == []
