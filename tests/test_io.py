"""Tests for meshseg.io: reading meshes, welding, .seg label files."""

from __future__ import annotations

import io
import os
import pathlib
import re
import struct

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import SHARED_MESHES

from meshseg.adjacency import build_topology
from meshseg.io import (
    WELD_TOLERANCE,
    Mesh,
    ReadError,
    read_labels,
    read_mesh,
    weld_vertices,
    write_labels,
)

DATA = pathlib.Path(__file__).parent / "data"
SHARED = SHARED_MESHES

# A cube with a duplicated face and a degenerate (collinear) face appended:
# both must survive reading, in place.
CUBE_V = np.array(
    [
        [0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
        [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],
        [0.5, 0, 0],
    ],
    dtype=np.float64,
)
CUBE_F = np.array(
    [
        [0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7],
        [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5],
        [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7],
        [4, 5, 6],  # duplicate of face 2
        [0, 8, 1],  # collinear
    ],
    dtype=np.int64,
)


def boundary_edges(mesh):
    topo = build_topology(mesh.faces, mesh.n_vertices)
    return int((topo.edge_valence == 1).sum())


def assert_same_triangles(mesh, vertices, faces):
    """Same triangles (as positions, corner order included), same order."""
    assert mesh.faces.shape == faces.shape
    np.testing.assert_allclose(mesh.vertices[mesh.faces], vertices[faces], atol=1e-6)


def assert_arrays_ok(mesh):
    assert isinstance(mesh, Mesh)
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.shape[1] == 3
    assert mesh.faces.dtype == np.int64 and mesh.faces.shape[1] == 3
    assert mesh.vertices.flags.writeable and mesh.faces.flags.writeable
    assert mesh.faces.min() >= 0 and mesh.faces.max() < mesh.n_vertices
    # every vertex is used
    assert np.unique(mesh.faces).size == mesh.n_vertices


def write_obj(path, vertices, polygons, extra=""):
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices).tolist()]
    lines += ["f " + " ".join(str(int(i) + 1) for i in p) for p in polygons]
    path.write_text("\n".join(lines) + "\n" + extra)


def write_off(path, vertices, polygons):
    lines = ["OFF", f"{len(vertices)} {len(polygons)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices).tolist()]
    lines += [f"{len(p)} " + " ".join(str(int(i)) for i in p) for p in polygons]
    path.write_text("\n".join(lines) + "\n")


def write_ply_ascii(path, vertices, polygons):
    lines = [
        "ply",
        "format ascii 1.0",
        f"element vertex {len(vertices)}",
        "property double x",
        "property double y",
        "property double z",
        f"element face {len(polygons)}",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices).tolist()]
    lines += [f"{len(p)} " + " ".join(str(int(i)) for i in p) for p in polygons]
    path.write_text("\n".join(lines) + "\n")


def export_trimesh(path, vertices, faces, file_type):
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    data = mesh.export(file_type=file_type)
    mode = "wb" if isinstance(data, bytes) else "w"
    with open(path, mode) as fh:
        fh.write(data)


# ----------------------------------------------------------------------------
# every format, triangles in file order


@pytest.mark.parametrize("suffix", ["obj", "off", "ply"])
def test_indexed_text_formats_keep_faces_exactly(tmp_path, suffix):
    path = tmp_path / f"cube.{suffix}"
    {"obj": write_obj, "off": write_off, "ply": write_ply_ascii}[suffix](path, CUBE_V, CUBE_F)
    mesh = read_mesh(path)
    assert_arrays_ok(mesh)
    # distinct positions, all used: the very same indices come back
    np.testing.assert_array_equal(mesh.faces, CUBE_F)
    np.testing.assert_array_equal(mesh.vertices, CUBE_V)
    assert mesh.n_stored_vertices == 9
    assert mesh.n_source_faces == 14
    assert (mesh.n_welded, mesh.n_unreferenced, mesh.n_parts) == (0, 0, 1)
    assert mesh.path == str(path)


@pytest.mark.parametrize("file_type", ["stl", "stl_ascii"])
def test_stl_binary_and_ascii_welded(tmp_path, file_type):
    path = tmp_path / "cube.stl"
    export_trimesh(path, CUBE_V, CUBE_F, file_type)
    if file_type == "stl":
        assert path.stat().st_size == 84 + 50 * len(CUBE_F)
    else:
        assert path.read_bytes().startswith(b"solid")
    mesh = read_mesh(path)
    assert_arrays_ok(mesh)
    assert_same_triangles(mesh, CUBE_V, CUBE_F)
    assert mesh.n_stored_vertices == 3 * len(CUBE_F)
    assert mesh.n_source_faces == len(CUBE_F)
    assert mesh.n_vertices == 9
    assert mesh.n_welded == 3 * len(CUBE_F) - 9


def test_ply_binary_from_trimesh(tmp_path):
    path = tmp_path / "cube.ply"
    export_trimesh(path, CUBE_V, CUBE_F, "ply")
    assert b"binary_little_endian" in path.read_bytes()[:200]
    mesh = read_mesh(path)
    np.testing.assert_array_equal(mesh.faces, CUBE_F)
    np.testing.assert_allclose(mesh.vertices, CUBE_V)


@pytest.mark.parametrize("suffix", ["glb", "gltf"])
def test_gltf_single_mesh(tmp_path, suffix):
    path = tmp_path / f"cube.{suffix}"
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(CUBE_V, CUBE_F, process=False), node_name="cube")
    if suffix == "glb":
        path.write_bytes(scene.export(file_type="glb"))
    else:
        # a .gltf keeps its buffers in separate files next to it
        for name, data in scene.export(file_type="gltf").items():
            target = path if name.endswith(".gltf") else tmp_path / name
            target.write_bytes(data)
    mesh = read_mesh(path)
    np.testing.assert_array_equal(mesh.faces, CUBE_F)
    np.testing.assert_allclose(mesh.vertices, CUBE_V)
    assert mesh.n_parts == 1


def test_glb_scene_concatenated_by_node_name_with_transforms(tmp_path):
    box = trimesh.creation.box()
    ico = trimesh.creation.icosahedron()
    shift = trimesh.transformations.translation_matrix([10.0, 0.0, 0.0])
    turn = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])
    scene = trimesh.Scene()
    # added in the opposite order of their names: the names decide
    scene.add_geometry(ico, node_name="b_ico", geom_name="ico", transform=shift)
    scene.add_geometry(box, node_name="a_box", geom_name="box", transform=turn)
    path = tmp_path / "two.glb"
    path.write_bytes(scene.export(file_type="glb"))

    mesh = read_mesh(path)
    assert mesh.n_parts == 2
    assert mesh.n_faces == len(box.faces) + len(ico.faces)
    assert mesh.n_stored_vertices == len(box.vertices) + len(ico.vertices)
    expected_v = np.concatenate(
        (
            trimesh.transform_points(box.vertices, turn),
            trimesh.transform_points(ico.vertices, shift),
        )
    )
    expected_f = np.concatenate((box.faces, ico.faces + len(box.vertices)))
    assert_same_triangles(mesh, expected_v, expected_f)
    assert boundary_edges(mesh) == 0


# ----------------------------------------------------------------------------
# polygons: fans in place


POLYGONS = [[0, 1, 2, 3], [1, 4, 2], [0, 3, 5, 6, 7]]
FANNED = [[0, 1, 2], [0, 2, 3], [1, 4, 2], [0, 3, 5], [0, 5, 6], [0, 6, 7]]
POLY_V = np.array(
    [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0.5, 0], [-1, 1, 0], [-2, 0.5, 0], [-1, 0, 0]],
    dtype=np.float64,
)


@pytest.mark.parametrize("suffix", ["obj", "off", "ply"])
def test_polygons_fanned_in_place(tmp_path, suffix):
    path = tmp_path / f"poly.{suffix}"
    {"obj": write_obj, "off": write_off, "ply": write_ply_ascii}[suffix](path, POLY_V, POLYGONS)
    mesh = read_mesh(path)
    assert mesh.faces.tolist() == FANNED
    assert mesh.n_source_faces == 3
    assert mesh.n_faces == 6


def test_ply_binary_mixed_polygons(tmp_path):
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(POLY_V)}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {len(POLYGONS)}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode()
    body = POLY_V.astype("<f4").tobytes()
    for p in POLYGONS:
        body += struct.pack(f"<B{len(p)}i", len(p), *p)
    path = tmp_path / "poly.ply"
    path.write_bytes(header + body)
    assert read_mesh(path).faces.tolist() == FANNED


def test_obj_negative_indices_continuations_and_directives(tmp_path):
    path = tmp_path / "poly.obj"
    vs = "\n".join(f"v {x} {y} {z}" for x, y, z in POLY_V[:4])
    text = (
        "# comment\nmtllib missing.mtl\no first\n" + vs + "\n"
        "vt 0 0\nvn 0 0 1\nusemtl a\n"
        "f 1/1/1 2/1/1 3/1/1 4/1/1\n"  # slashes
        "usemtl b\ng grp\n"
        f"v {POLY_V[4][0]} {POLY_V[4][1]} {POLY_V[4][2]}\n"
        "f -4 -1 \\\n -3\n"  # negative indices, continuation: (1, 4, 2)
        "o second\nf 3//1 2//1 1//1\n"
    )
    path.write_text(text)
    mesh = read_mesh(path)
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 2], [2, 1, 0]]
    assert mesh.n_source_faces == 3
    assert mesh.n_parts == 1


def test_off_variants_comments_and_colours(tmp_path):
    path = tmp_path / "c.off"
    path.write_text(
        "COFF # header comment\n# full-line comment\n\n4 2 0\n"
        "0 0 0 255 0 0 255\n1 0 0 255 0 0 255\n1 1 0 0 0 0 0\n0 1 0 1 1 1 1\n"
        "3 0 1 2 0.5 0.5 0.5\n3 0 2 3 1 1 1\n"
    )
    assert read_mesh(path).faces.tolist() == [[0, 1, 2], [0, 2, 3]]
    # counts on the header line
    path2 = tmp_path / "d.off"
    path2.write_text("OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert read_mesh(path2).faces.tolist() == [[0, 1, 2]]


def test_suffix_is_case_insensitive(tmp_path):
    path = tmp_path / "poly.OFF"
    write_off(path, POLY_V, POLYGONS)
    assert read_mesh(path).n_faces == 6


# ----------------------------------------------------------------------------
# welding


def test_stl_soup_is_welded_and_closed(tmp_path):
    box = trimesh.creation.box()
    soup_v = box.vertices[box.faces].reshape(-1, 3)
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    path = tmp_path / "soup.stl"
    export_trimesh(path, soup_v, soup_f, "stl")
    mesh = read_mesh(path)
    assert mesh.n_stored_vertices == 36
    assert mesh.n_vertices == 8
    assert mesh.n_welded == 28
    assert boundary_edges(mesh) == 0
    assert_same_triangles(mesh, soup_v, soup_f)


def test_featuretype_welds_closed():
    path = DATA / "featuretype.STL"
    mesh = read_mesh(path)
    assert mesh.n_stored_vertices == 10428
    assert mesh.n_faces == mesh.n_source_faces == 3476
    assert mesh.n_vertices == 1722
    assert boundary_edges(mesh) == 0
    # exact equality leaves cracks: that is why the tolerance exists
    exact = read_mesh(path, tolerance=0)
    assert exact.n_vertices == 2010
    assert boundary_edges(exact) > 0


def test_weld_first_occurrence_order_and_collapsed_faces_kept():
    v = np.array([[5, 5, 5], [0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 0, 1e-12], [2, 2, 2]], float)
    f = np.array([[1, 2, 3], [3, 4, 1], [2, 1, 5]])
    v_in, f_in = v.copy(), f.copy()
    wv, wf = weld_vertices(v, f)
    # vertex 0 is unused and dropped; 3 -> 1 and 4 -> 2 (kept: first occurrence)
    np.testing.assert_array_equal(wv, v[[1, 2, 5]])
    assert wf.tolist() == [[0, 1, 0], [0, 1, 0], [1, 0, 2]]
    np.testing.assert_array_equal(v, v_in)
    np.testing.assert_array_equal(f, f_in)
    assert wv.flags.writeable and wf.flags.writeable


@pytest.mark.parametrize("edge", [0.0, 0.25, 0.5, 0.75])
def test_weld_points_straddling_grid_cells_merge(edge):
    tol = 1e-3
    cell = 2 * tol
    # a pair 0.9 * tol apart around every kind of position relative to the
    # grid lines, on every axis
    base = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    centre = (np.round(0.5 / cell) + edge) * cell
    a = np.full(3, centre) - 0.45 * tol
    b = np.full(3, centre) + 0.45 * tol
    v = np.vstack((base, a, b))
    f = np.array([[0, 1, 2], [0, 1, 3]])
    wv, wf = weld_vertices(v, f, tolerance=tol)
    assert len(wv) == 3
    assert wf[0, 2] == wf[1, 2]


def test_weld_tolerance_zero_is_exact_and_bad_tolerance_raises():
    v = np.array([[0, 0, 0], [1e-15, 0, 0], [0, 0, 0], [1, 1, 1]], float)
    f = np.array([[0, 1, 2], [1, 2, 3]])
    wv, wf = weld_vertices(v, f, tolerance=0)
    assert len(wv) == 3 and wf.tolist() == [[0, 1, 0], [1, 0, 2]]
    with pytest.raises(ValueError, match="`tolerance` must be"):
        weld_vertices(v, f, tolerance=-1.0)
    with pytest.raises(ValueError, match="`tolerance` must be"):
        weld_vertices(v, f, tolerance=float("nan"))


def test_weld_default_tolerance_is_relative_to_diagonal():
    scale = 1e-3  # a part in metres
    v = scale * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    near = v[1] + 0.5 * WELD_TOLERANCE * scale
    far = v[1] + 50 * WELD_TOLERANCE * scale
    vv = np.vstack((v, near, far))
    f = np.array([[0, 1, 2], [0, 4, 3], [0, 5, 3]])
    wv, wf = weld_vertices(vv, f)
    assert wf[1, 1] == wf[0, 1]
    assert wf[2, 1] != wf[0, 1]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_base=st.integers(1, 40),
    n_copies=st.integers(0, 100),
    tol=st.sampled_from([1e-6, 1e-3, 0.5]),
)
def test_weld_property_jittered_copies_merge_distant_points_do_not(seed, n_base, n_copies, tol):
    rng = np.random.default_rng(seed)
    # distinct lattice points 6 tolerances apart, at an arbitrary offset
    lattice = rng.choice(20**3, size=n_base, replace=False)
    ijk = np.stack(np.unravel_index(lattice, (20, 20, 20)), axis=1)
    base = ijk * 6.0 * tol + rng.uniform(-100, 100, size=3) * tol
    owner = np.concatenate((np.arange(n_base), rng.integers(0, n_base, n_copies)))
    jitter = rng.uniform(-0.45, 0.45, size=(owner.size, 3)) * tol
    jitter[:n_base] = 0.0
    order = rng.permutation(owner.size)
    owner = owner[order]
    points = base[owner] + jitter[order]
    faces = np.repeat(np.arange(owner.size)[:, None], 3, axis=1)

    wv, wf = weld_vertices(points, faces, tolerance=tol)
    assert len(wv) == n_base
    cluster = wf[:, 0]
    # same cluster exactly when same original point
    same_cluster = cluster[:, None] == cluster[None, :]
    same_owner = owner[:, None] == owner[None, :]
    np.testing.assert_array_equal(same_cluster, same_owner)
    # kept vertex = first occurrence; clusters numbered by first occurrence
    _, first = np.unique(owner, return_index=True)
    np.testing.assert_array_equal(wv, points[np.sort(first)])
    np.testing.assert_array_equal(cluster[np.sort(first)], np.arange(n_base))


# ----------------------------------------------------------------------------
# shipped data files (counts as in tests/data/README.md)


@pytest.mark.parametrize(
    ("name", "n_faces", "n_vertices"),
    [
        ("featuretype.STL", 3476, 1722),
        ("soup.stl", 100, 300),
        ("wallhole.obj", 66, 35),
        ("joined_tetrahedra.obj", 8, 5),
        ("nut.ply", 1046, 523),
        ("0-0-1-2-4-23.off", 72, 34),
        ("1-7-11-11-14-23.off", 100, 50),
        ("2-7-10-10-14-23.off", 88, 44),
    ],
)
def test_data_files_counts_and_unchanged(name, n_faces, n_vertices):
    path = DATA / name
    before = (path.read_bytes(), path.stat().st_mtime_ns)
    mesh = read_mesh(path)
    assert (path.read_bytes(), path.stat().st_mtime_ns) == before
    assert_arrays_ok(mesh)
    assert mesh.n_faces == n_faces
    assert mesh.n_vertices == n_vertices


def test_wallhole_polygons_and_zero_area_fans():
    mesh = read_mesh(DATA / "wallhole.obj")
    assert mesh.n_source_faces == 13
    assert mesh.n_stored_vertices == 92
    twice_area = np.linalg.norm(
        np.cross(
            mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]],
            mesh.vertices[mesh.faces[:, 2]] - mesh.vertices[mesh.faces[:, 0]],
        ),
        axis=1,
    )
    assert (twice_area <= 1e-12 * twice_area.max()).sum() == 11


def test_joined_tetrahedra_non_manifold_and_duplicate_face_kept():
    mesh = read_mesh(DATA / "joined_tetrahedra.obj")
    topo = build_topology(mesh.faces, mesh.n_vertices)
    assert (topo.edge_valence > 2).sum() == 3
    assert (topo.edge_valence == 1).sum() == 0
    keys = {tuple(sorted(f)) for f in mesh.faces.tolist()}
    assert len(keys) == 7  # one face appears twice, both kept


@pytest.mark.parametrize("model", ["0-0-1-2-4-23", "1-7-11-11-14-23", "2-7-10-10-14-23"])
def test_mfcad_labels_match_faces(model):
    mesh = read_mesh(DATA / f"{model}.off")
    assert boundary_edges(mesh) == 0
    for kind in ("patch", "sharp"):
        labels = read_labels(DATA / f"{model}.{kind}.seg", n_faces=mesh.n_faces)
        assert labels.dtype == np.int64 and labels.shape == (mesh.n_faces,)
        assert labels.min() == 0


@pytest.mark.skipif(not SHARED.is_dir(), reason=f"shared (non-redistributable) meshes not at {SHARED}")
@pytest.mark.parametrize(
    ("name", "n_faces", "n_vertices"),
    [
        ("truck.obj", 4770, 2956),
        ("halftunnel.off", 1568, 831),
        ("non_manifold_face_graph.off", 21, 21),
        ("all_degen.off", 7, 4),
        ("degtri_four.off", 4, 5),
        ("fused_vertices.off", 45, 34),
    ],
)
def test_shared_awkward_meshes(name, n_faces, n_vertices):
    mesh = read_mesh(SHARED / name)
    assert mesh.n_faces == n_faces
    assert mesh.n_vertices == n_vertices


# ----------------------------------------------------------------------------
# errors


def test_missing_file(tmp_path):
    with pytest.raises(ReadError, match=r"nope\.stl: file not found"):
        read_mesh(tmp_path / "nope.stl")


def test_directory(tmp_path):
    d = tmp_path / "dir.obj"
    d.mkdir()
    with pytest.raises(ReadError, match=r"dir\.obj: is a directory"):
        read_mesh(d)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb", ".gltf"])
def test_empty_file(tmp_path, suffix):
    path = tmp_path / f"empty{suffix}"
    path.write_bytes(b"")
    with pytest.raises(ReadError, match=rf"empty\{suffix}: file is empty"):
        read_mesh(path)
    path.write_text("  \n\n")
    with pytest.raises(ReadError, match="file is empty"):
        read_mesh(path)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb", ".gltf"])
def test_garbage_bytes(tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 1000, dtype=np.uint8).tobytes())
    with pytest.raises(ReadError) as info:
        read_mesh(path)
    assert str(info.value).startswith(f"{path}: ")
    assert "\n" not in str(info.value)


def test_garbage_message_is_one_line_naming_file(tmp_path):
    path = tmp_path / "junk.ply"
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n"
                     b"end_header\nnot numbers at all\n")
    with pytest.raises(ReadError) as info:
        read_mesh(path)
    message = str(info.value)
    assert message.startswith(str(path) + ": ")
    assert "\n" not in message


def test_truncated_binary_stl(tmp_path):
    full = tmp_path / "full.stl"
    export_trimesh(full, CUBE_V, CUBE_F, "stl")
    data = full.read_bytes()
    path = tmp_path / "part.stl"
    path.write_bytes(data[: 84 + 50 * 5 + 20])
    with pytest.raises(ReadError, match=r"part\.stl: file is truncated \(expected 14 triangles, found 5\)"):
        read_mesh(path)
    path.write_bytes(data[:40])
    with pytest.raises(ReadError, match=r"part\.stl: file is truncated"):
        read_mesh(path)


def test_truncated_binary_ply(tmp_path):
    full = tmp_path / "full.ply"
    export_trimesh(full, CUBE_V, CUBE_F, "ply")
    path = tmp_path / "cut.ply"
    path.write_bytes(full.read_bytes()[:-30])
    with pytest.raises(ReadError, match=r"cut\.ply: file is truncated \(expected 14 face records"):
        read_mesh(path)


def test_ascii_stl_solids_in_order_and_truncated(tmp_path):
    one = (
        "solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
        "vertex 0 1 0\nendloop\nendfacet\nendsolid a\n"
    )
    two = one.replace(" a\n", " b\n").replace("vertex 0 0 0", "vertex 0 0 5")
    path = tmp_path / "two.stl"
    path.write_text(one + two)
    mesh = read_mesh(path)
    assert mesh.n_parts == 2
    np.testing.assert_array_equal(mesh.vertices[mesh.faces][:, 0], [[0, 0, 0], [0, 0, 5]])
    path.write_text((one + two)[:-40])
    with pytest.raises(ReadError, match=r"two\.stl: file is truncated \(ASCII STL has 2 'solid' but 1"):
        read_mesh(path)


def test_truncated_off(tmp_path):
    path = tmp_path / "short.off"
    path.write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n")
    with pytest.raises(ReadError, match=r"short\.off: file is truncated \(expected 2 faces, found 1\)"):
        read_mesh(path)


def test_unsupported_suffix(tmp_path):
    path = tmp_path / "x.foo"
    path.write_text("hello")
    with pytest.raises(
        ReadError,
        match=r"x\.foo: unsupported format '\.foo' \(supported: \.obj, \.ply, \.stl, \.off, \.glb, \.gltf\)",
    ):
        read_mesh(path)
    with pytest.raises(ReadError, match=r"unsupported format \(no suffix\)"):
        read_mesh(tmp_path / "noext")


def test_obj_without_faces(tmp_path):
    path = tmp_path / "points.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(ReadError, match=r"points\.obj: no triangles found"):
        read_mesh(path)


def test_obj_bad_lines_name_the_line(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0\nf 1 2 3\n")
    with pytest.raises(ReadError, match=r"bad\.obj: line 2: vertex needs 3 numbers"):
        read_mesh(path)
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n")
    with pytest.raises(ReadError, match=r"bad\.obj: line 4: bad face index"):
        read_mesh(path)
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n")
    with pytest.raises(ReadError, match=r"bad\.obj: face index 6 is out of range for 3 vertices"):
        read_mesh(path)


def test_off_bad_header(tmp_path):
    path = tmp_path / "bad.off"
    path.write_text("PLY\n3 1 0\n")
    with pytest.raises(ReadError, match=r"bad\.off: not an OFF file"):
        read_mesh(path)


def test_error_is_a_value_error_with_cause(tmp_path):
    path = tmp_path / "bad.glb"
    path.write_bytes(b"glTF" + b"\x00" * 40)
    with pytest.raises(ValueError) as info:
        read_mesh(path)
    assert isinstance(info.value, ReadError)
    assert str(info.value).startswith(str(path))


# ----------------------------------------------------------------------------
# label files


def test_labels_round_trip(tmp_path):
    path = tmp_path / "part.seg"
    labels = np.array([0, 3, 3, 1, 2], dtype=np.int32)
    write_labels(path, labels)
    assert path.read_text() == "0\n3\n3\n1\n2\n"
    back = read_labels(path, n_faces=5)
    assert back.dtype == np.int64
    np.testing.assert_array_equal(back, labels)
    assert [p.name for p in tmp_path.iterdir()] == ["part.seg"]


@settings(max_examples=100, deadline=None)
@given(st.lists(st.one_of(st.integers(0, 40), st.integers(-(2**62), 2**62)), max_size=300),
       st.sampled_from([np.int64, np.int32, np.uint16]))
def test_label_file_text_is_one_decimal_per_line(tmp_path_factory, values, dtype):
    info = np.iinfo(dtype)
    labels = np.array([min(max(x, info.min), info.max) for x in values], dtype=dtype)
    path = tmp_path_factory.mktemp("seg") / "x.seg"
    write_labels(path, labels)
    assert path.read_text() == "".join(f"{int(x)}\n" for x in labels.tolist())
    np.testing.assert_array_equal(read_labels(path), labels.astype(np.int64))


def test_write_labels_replaces_atomically_and_leaves_nothing_on_failure(tmp_path):
    path = tmp_path / "part.seg"
    write_labels(path, [1, 2, 3])
    write_labels(path, [4])
    assert path.read_text() == "4\n"
    with pytest.raises(TypeError, match="`labels` must be integers"):
        write_labels(path, [0.5, 1.5])
    with pytest.raises(ValueError, match=r"`labels` must be \(m,\)"):
        write_labels(path, [[1, 2]])
    assert path.read_text() == "4\n"
    with pytest.raises(OSError):
        write_labels(tmp_path / "missing_dir" / "x.seg", [1])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part.seg"]


def test_read_labels_errors_name_file_and_line(tmp_path):
    path = tmp_path / "bad.seg"
    path.write_text("0\n1\nx2\n3\n")
    with pytest.raises(ReadError, match=r"bad\.seg: line 3: expected an integer label, got 'x2'"):
        read_labels(path)
    path.write_text("0\n\n1\n")
    with pytest.raises(ReadError, match=r"bad\.seg: line 2"):
        read_labels(path)
    path.write_text("0\n1\n2\n\n\n")
    assert read_labels(path, n_faces=3).tolist() == [0, 1, 2]
    with pytest.raises(ReadError, match=r"bad\.seg: has 3 labels but the mesh has 4 faces"):
        read_labels(path, n_faces=4)
    with pytest.raises(ReadError, match=r"none\.seg: file not found"):
        read_labels(tmp_path / "none.seg")


def test_read_mesh_accepts_str_and_pathlike(tmp_path):
    path = tmp_path / "cube.off"
    write_off(path, CUBE_V, CUBE_F)
    a = read_mesh(str(path))
    b = read_mesh(path)
    np.testing.assert_array_equal(a.faces, b.faces)
    assert a.path == b.path == os.fspath(path)


# ----------------------------------------------------------------------------
# PLY: our own header and body parser (no trimesh)

_PLY_CODES = {
    "char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I",
    "float": "f", "double": "d", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H",
    "int32": "i", "uint32": "I", "float32": "f", "float64": "d",
}


def write_ply(path, fmt, elements, comments=("comment made by a test", "obj_info nothing")):
    """Write a PLY file: `elements` is ``[(name, [(prop, type), ...], rows)]``.

    A type is a scalar type name or ``("list", count_type, item_type)``; a
    row holds one value per property (a sequence for a list).
    """
    head = ["ply", f"format {fmt} 1.0", *comments]
    for name, props, rows in elements:
        head.append(f"element {name} {len(rows)}")
        for prop, t in props:
            head.append(f"property list {t[1]} {t[2]} {prop}" if isinstance(t, tuple) else f"property {t} {prop}")
    head.append("end_header")
    out = ("\n".join(head) + "\n").encode()
    endian = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    for _, props, rows in elements:
        for row in rows:
            if endian is None:
                words = []
                for (_, t), value in zip(props, row):
                    if isinstance(t, tuple):
                        words += [str(len(value))] + [str(x) for x in value]
                    else:
                        words.append(repr(float(value)) if t in ("float", "double", "float32", "float64") else str(value))
                out += (" ".join(words) + "\n").encode()
                continue
            for (_, t), value in zip(props, row):
                if isinstance(t, tuple):
                    out += struct.pack(f"{endian}{_PLY_CODES[t[1]]}{len(value)}{_PLY_CODES[t[2]]}", len(value), *value)
                else:
                    out += struct.pack(endian + _PLY_CODES[t], value)
    path.write_bytes(out)


PLY_FORMATS = ["ascii", "binary_little_endian", "binary_big_endian"]
XYZ = [("x", "float"), ("y", "float"), ("z", "float")]


def vertex_rows(extra=()):
    return [tuple(v) + tuple(e(i) for _, e in extra) for i, v in enumerate(POLY_V.tolist())]


@pytest.mark.parametrize("fmt", PLY_FORMATS)
def test_ply_extra_vertex_properties_and_elements_are_skipped(tmp_path, fmt):
    # properties before, between and after x/y/z, like the Stanford bunny's
    # confidence/intensity, and elements before and after the faces
    vprops = [("flags", "uchar"), ("x", "double"), ("confidence", "float32"), ("y", "double"),
              ("z", "double"), ("intensity", "float"), ("nx", "short")]
    vrows = [(i % 200, x, 0.25 * i, y, z, -1.5, -i) for i, (x, y, z) in enumerate(POLY_V.tolist())]
    fprops = [("vertex_indices", ("list", "uchar", "int")), ("red", "uchar"), ("quality", "double")]
    frows = [(p, 7, 0.5) for p in POLYGONS]
    elements = [
        ("camera", [("view_px", "float"), ("view_py", "int")], [(1.0, 2), (3.0, 4)]),
        ("vertex", vprops, vrows),
        ("face", fprops, frows),
        ("edge", [("vertex1", "int"), ("vertex2", "int"), ("uv", ("list", "uchar", "float"))],
         [(0, 1, [0.5, 0.25]), (1, 2, [])]),
    ]
    path = tmp_path / "extra.ply"
    write_ply(path, fmt, elements)
    mesh = read_mesh(path)
    assert mesh.faces.tolist() == FANNED
    np.testing.assert_array_equal(mesh.vertices, POLY_V)
    assert mesh.n_source_faces == 3


@pytest.mark.parametrize("fmt", PLY_FORMATS)
@pytest.mark.parametrize(
    ("count_type", "item_type"),
    [("uchar", "int"), ("uint8", "int32"), ("int", "int"), ("ushort", "uint"), ("uint", "uint32"),
     ("char", "short"), ("int32", "ushort")],
)
def test_ply_list_count_and_item_types(tmp_path, fmt, count_type, item_type):
    elements = [
        ("vertex", XYZ, vertex_rows()),
        ("face", [("vertex_index", ("list", count_type, item_type))], [(p,) for p in POLYGONS]),
    ]
    path = tmp_path / "types.ply"
    write_ply(path, fmt, elements)
    mesh = read_mesh(path)
    assert mesh.faces.tolist() == FANNED
    np.testing.assert_array_equal(mesh.vertices, POLY_V.astype(np.float32))


@pytest.mark.parametrize("fmt", PLY_FORMATS)
@pytest.mark.parametrize("polygons", [[[0, 1, 2, 3], [1, 4, 2, 3]], POLYGONS, [[0, 1], [0, 1, 2]]])
def test_ply_quads_and_mixed_polygons(tmp_path, fmt, polygons):
    elements = [
        ("vertex", XYZ, vertex_rows()),
        ("face", [("vertex_indices", ("list", "uchar", "int"))], [(p,) for p in polygons]),
    ]
    path = tmp_path / "poly.ply"
    write_ply(path, fmt, elements)
    expected = [[p[0], p[k], p[k + 1]] for p in polygons for k in range(1, len(p) - 1)]
    mesh = read_mesh(path)
    assert mesh.n_source_faces == len(polygons)
    assert (mesh.vertices[mesh.faces] == POLY_V.astype(np.float32)[expected]).all()


def test_ply_ascii_values_take_the_declared_type(tmp_path):
    # float properties are single precision (as trimesh read them), doubles
    # are kept exactly; CRLF line ends and blank lines are fine
    path = tmp_path / "prec.ply"
    text = (
        "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\nproperty double y\r\n"
        "property float z\r\nelement face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
        "0.1 0.1 0\r\n1 0.2 0\r\n\r\n0 1.3 0.7\r\n3 0 1 2\r\n"
    )
    path.write_bytes(text.encode())
    mesh = read_mesh(path)
    assert mesh.vertices[:, 0].tolist() == [float(np.float32(0.1)), 1.0, 0.0]
    assert mesh.vertices[:, 1].tolist() == [0.1, 0.2, 1.3]
    assert mesh.vertices[2, 2] == float(np.float32(0.7))


def test_ply_big_endian_matches_little_endian(tmp_path):
    elements = [
        ("vertex", [("x", "double"), ("y", "float"), ("z", "int16"), ("c", "uint16")],
         [(x, y, int(10 * z), 65535) for x, y, z in POLY_V.tolist()]),
        ("face", [("vertex_indices", ("list", "uint16", "uint32"))], [(p,) for p in POLYGONS]),
    ]
    meshes = []
    for fmt in PLY_FORMATS:
        path = tmp_path / f"{fmt}.ply"
        write_ply(path, fmt, elements)
        meshes.append(read_mesh(path))
    for mesh in meshes:
        assert mesh.faces.tolist() == FANNED
        np.testing.assert_array_equal(mesh.vertices, meshes[0].vertices)


def test_reading_ply_and_stl_does_not_import_trimesh(tmp_path):
    import subprocess
    import sys

    ply = tmp_path / "a.ply"
    write_ply_ascii(ply, POLY_V, POLYGONS)
    stl = tmp_path / "a.stl"
    stl.write_text(
        "solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
        "vertex 0 1 0\nendloop\nendfacet\nendsolid a\n"
    )
    code = (
        "import sys, meshseg.cli, meshseg\n"
        f"meshseg.read_mesh({str(ply)!r}); meshseg.read_mesh({str(stl)!r})\n"
        f"meshseg.read_mesh({str(DATA / 'nut.ply')!r}); meshseg.read_mesh({str(DATA / 'featuretype.STL')!r})\n"
        "print('trimesh' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_ascii_stl_matches_trimesh(tmp_path):
    path = tmp_path / "cube.stl"
    export_trimesh(path, CUBE_V, CUBE_F, "stl_ascii")
    loaded = trimesh.exchange.stl.load_stl_ascii(io.BytesIO(path.read_bytes()))
    mesh = read_mesh(path, tolerance=0)
    np.testing.assert_array_equal(mesh.vertices[mesh.faces].reshape(-1, 3), loaded["vertices"])


def test_ascii_stl_malformed_vertex(tmp_path):
    path = tmp_path / "bad.stl"
    path.write_text(
        "solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n"
        "vertex 0 1 0\nendloop\nendfacet\nendsolid a\n"
    )
    with pytest.raises(ReadError, match=r"bad\.stl: malformed ASCII STL \(a vertex needs 3 numbers, got '1 0'\)"):
        read_mesh(path)
    path.write_text(path.read_text().replace("vertex 1 0\n", "vertex 1 0 x\n"))
    with pytest.raises(ReadError, match=r"bad\.stl: malformed ASCII STL \(a vertex needs 3 numbers, got '1 0 x'\)"):
        read_mesh(path)


GOOD_HEADER = [
    "ply", "format ascii 1.0", "element vertex 3", "property float x", "property float y",
    "property float z", "element face 1", "property list uchar int vertex_indices", "end_header",
]
GOOD_BODY = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"


@pytest.mark.parametrize(
    ("line", "replacement", "message"),
    [
        (0, "plyx", r"not a PLY file \(first line is 'plyx', expected 'ply'\)"),
        (1, "format ascii 2.0", r"line 2: unsupported PLY version '2.0'"),
        (1, "format binary 1.0", r"line 2: bad PLY format line 'format binary 1.0'"),
        (1, "comment no format", r"line 3: PLY element before the format line"),
        (2, "element vertex -3", r"line 3: bad PLY element line 'element vertex -3'"),
        (2, "element vertex three", r"line 3: bad PLY element line"),
        (2, "element vertex", r"line 3: bad PLY element line"),
        (3, "property float", r"line 4: bad PLY property line 'property float'"),
        (3, "property real x", r"line 4: unknown PLY property type 'real'"),
        (7, "property list float int vertex_indices", r"line 8: PLY list count type 'float' is not an integer type"),
        (7, "property list uchar vertex_indices", r"line 8: bad PLY property line"),
        (7, "property list uchar int64 vertex_indices", r"line 8: unknown PLY property type 'int64'"),
        (4, "property float x", r"line 5: PLY property 'x' declared twice"),
        (4, "bogus y", r"line 5: unknown PLY header line 'bogus y'"),
        (8, "end header", r"PLY header is not terminated \(no 'end_header' line\)"),
        (3, "property float w", r"PLY vertex element has no scalar property 'x'"),
    ],
)
def test_ply_malformed_header(tmp_path, line, replacement, message):
    lines = list(GOOD_HEADER)
    lines[line] = replacement
    path = tmp_path / "bad.ply"
    path.write_text("\n".join(lines) + "\n" + GOOD_BODY)
    with pytest.raises(ReadError) as info:
        read_mesh(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and "\n" not in text
    assert re.search(message, text), text


def test_ply_property_before_element_and_no_vertex(tmp_path):
    path = tmp_path / "bad.ply"
    path.write_text("ply\nformat ascii 1.0\nproperty float x\nend_header\n")
    with pytest.raises(ReadError, match=r"bad\.ply: line 3: PLY property before any element"):
        read_mesh(path)
    path.write_text("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n3 0 1 2\n")
    with pytest.raises(ReadError, match=r"bad\.ply: PLY file has no vertex element"):
        read_mesh(path)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("0 0 0\n1 0 0\n", r"file is truncated \(expected 3 vertex records, found 2\)"),
        ("0 0 0\n1 0 0\n0 1 0\n", r"file is truncated \(expected 1 face records, found 0\)"),
        ("0 0 0\n1 0 0 5\n0 1 0\n3 0 1 2\n", r"line 11: vertex record has 4 values, expected 3"),
        ("0 0 0\n1 0 0\n0 1 0\n3 0 1\n", r"line 13: face record has 3 values, expected 4"),
        ("0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", r"line 13: face record has 4 values, expected 5"),
        ("0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n", r"line 11: expected a number, got 'x'"),
        ("0 0 0\n1 0 0\n0 1 0\n-3 0 1 2\n", r"line 13: bad list length -3.0 in face record"),
        ("0 0 0\n1 0 0\n0 1 0\n2.5 0 1 2\n", r"line 13: bad list length 2.5 in face record"),
    ],
)
def test_ply_ascii_malformed_body(tmp_path, body, message):
    path = tmp_path / "bad.ply"
    path.write_text("\n".join(GOOD_HEADER) + "\n" + body)
    with pytest.raises(ReadError) as info:
        read_mesh(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and "\n" not in text
    assert re.search(message, text), text


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian"])
def test_ply_binary_truncated_in_mixed_lists_and_vertices(tmp_path, fmt):
    elements = [
        ("vertex", XYZ, vertex_rows()),
        ("face", [("vertex_indices", ("list", "uchar", "int"))], [(p,) for p in POLYGONS]),
    ]
    path = tmp_path / "cut.ply"
    write_ply(path, fmt, elements)
    data = path.read_bytes()
    path.write_bytes(data[:-5])
    with pytest.raises(ReadError, match=r"cut\.ply: file is truncated \(expected 3 face records, found 2\)"):
        read_mesh(path)
    body = data.index(b"end_header\n") + len(b"end_header\n")
    path.write_bytes(data[: body + 12 * 5])
    with pytest.raises(ReadError, match=r"cut\.ply: file is truncated \(expected 8 vertex records, found 5\)"):
        read_mesh(path)


def test_ply_several_lists_in_one_ascii_element(tmp_path):
    elements = [
        ("vertex", XYZ, vertex_rows()),
        ("face", [("texcoord", ("list", "uchar", "float")), ("vertex_indices", ("list", "int", "int")),
                  ("flag", "uchar")],
         [([0.5] * (2 * len(p)), p, 1) for p in POLYGONS]),
    ]
    for fmt in PLY_FORMATS:
        path = tmp_path / f"{fmt}.ply"
        write_ply(path, fmt, elements)
        assert read_mesh(path).faces.tolist() == FANNED
