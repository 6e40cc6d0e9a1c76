"""Hostile and odd input: bounded work, clear errors, no recompilation,
scale invariance, and a reader that only reads regular files."""

from __future__ import annotations

import math
import os
import struct
import threading
import warnings

import numpy as np
import pytest
import trimesh

import meshseg
from meshseg import ReadError, filter_normals, read_mesh, segment
from meshseg.adjacency import FAN_LIMIT
from meshseg.boundary_trimming import trim_boundaries


def box(subdivisions=1):
    b = trimesh.creation.box()
    for _ in range(subdivisions):
        b = b.subdivide()
    return np.asarray(b.vertices, dtype=np.float64), np.asarray(b.faces, dtype=np.int64)


def fan(k):
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    v = np.vstack([[0, 0, 0], [0, 0, 1], np.c_[np.cos(t), np.sin(t), np.full(k, 0.5)]])
    f = np.c_[np.zeros(k, int), np.ones(k, int), np.arange(2, k + 2)]
    return v, f


# --------------------------------------------------------------------------
# Unbounded work


def test_fan_of_20000_faces_on_one_edge_segments_with_a_ring_of_pairs():
    v, f = fan(20_000)
    seg = segment(v, f)
    assert seg.topology.face_pairs.shape[0] == 20_000  # D1b: one pair a face, not 2e8
    assert seg.n_regions >= 1
    # Around a full turn, neighbours in the ring are 0.018 degrees apart:
    # stage 1 without LSC joins the whole fan.
    assert segment(v, f, lsc=False, region_angle=None, trim_angle=None).n_regions == 1


def test_12000_copies_of_one_triangle():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    seg = segment(v, np.tile([[0, 1, 2]], (12_000, 1)))
    assert seg.n_regions == 1
    assert seg.topology.face_pairs.shape[0] == 12_000


def test_obj_polygon_repeating_its_corners(tmp_path):
    # `f 1 2 3 4 1 2 3 4 ...`, 40 KB: thousands of copies of four triangles
    # (two of them degenerate) on six edges.
    path = tmp_path / "poly.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf " + " ".join(["1 2 3 4"] * 5000) + "\n")
    assert path.stat().st_size > 40_000
    mesh = read_mesh(path)
    assert mesh.faces.shape == (19_998, 3)
    seg = segment(mesh.vertices, mesh.faces)
    assert seg.n_regions == 1


@pytest.mark.parametrize("name, value, error", [
    ("trim_order", 3000, ValueError), ("trim_order", 2**62, ValueError), ("trim_order", 2**63, ValueError),
    ("trim_order", 0, ValueError), ("trim_order", True, TypeError), ("trim_order", 3.0, TypeError),
    ("trim_order", "3", TypeError), ("trim_order", np.float64(3), TypeError),
    ("normal_smoothing", 10**9, ValueError), ("normal_smoothing", 2**63, ValueError),
    ("normal_smoothing", -1, ValueError), ("normal_smoothing", np.bool_(True), TypeError),
    ("normal_smoothing", 1.5, TypeError),
    ("tri_angle", 10**400, ValueError), ("tri_angle", -(10**400), ValueError), ("tri_angle", True, TypeError),
    ("tri_angle", "20", TypeError), ("tri_angle", float("nan"), ValueError), ("tri_angle", 1j, TypeError),
    ("region_angle", 2**1024, ValueError), ("trim_angle", np.bool_(False), TypeError),
    ("lsc", 1, TypeError), ("unoriented", "yes", TypeError),
])
def test_parameters_out_of_range_or_of_the_wrong_type(name, value, error):
    v, f = box(0)
    with pytest.raises(error, match=f"`{name}`"):
        segment(v, f, **{name: value})


def test_numpy_scalars_are_numbers():
    v, f = box(0)
    seg = segment(v, f, tri_angle=np.float32(20), trim_order=np.int16(3), normal_smoothing=np.uint8(1))
    assert seg.n_regions == 6 and seg.parameters["trim_order"] == 3
    assert type(seg.parameters["trim_order"]) is int


def test_bounds_in_the_other_entry_points():
    v, f = box(0)
    seg = segment(v, f)
    with pytest.raises(ValueError, match="`region_angle`"):
        seg.at_region_angle(10**400)
    with pytest.raises(TypeError, match="`region_angle`"):
        seg.at_region_angle("30")
    with pytest.raises(ValueError, match="`iterations`"):
        filter_normals(v, f, iterations=2**63)
    with pytest.raises(ValueError, match="`sigma_s`"):
        filter_normals(v, f, sigma_s=10**400)
    with pytest.raises(TypeError, match="`sigma_s`"):
        filter_normals(v, f, sigma_s=True)
    with pytest.raises(ValueError, match="`trim_order`"):
        trim_boundaries(v, f, np.zeros(len(f), int), trim_order=2**63)
    with pytest.raises(TypeError, match="`tolerance`"):
        meshseg.weld_vertices(v, f, tolerance=True)
    with pytest.raises(TypeError, match="`tolerance`"):
        meshseg.weld_vertices(v, f, tolerance="0.1")
    with pytest.raises(ValueError, match="`tolerance`"):
        meshseg.weld_vertices(v, f, tolerance=10**400)


def test_progress_of_the_wrong_signature_is_refused_up_front():
    v, f = box(0)
    calls = []
    with pytest.raises(TypeError, match="`progress`"):
        segment(v, f, progress=lambda stage: calls.append(stage))
    with pytest.raises(TypeError, match="`progress`"):
        segment(v, f, progress=lambda a, b, c: None)
    assert calls == []
    segment(v, f, progress=lambda stage, seconds, *rest: calls.append(stage))
    segment(v, f, progress=print)  # a builtin without a signature is trusted
    assert calls[0] == "triangle_merging"


@pytest.mark.parametrize("dtype", ["m8[s]", "M8[s]", object, complex, bool])
def test_arrays_of_non_numbers_are_refused(dtype):
    v, f = box(0)
    with pytest.raises(TypeError, match="`vertices`"):
        segment(v.astype(dtype), f)
    with pytest.raises(TypeError, match="`faces`"):
        segment(v, f.astype(dtype))


def test_cli_turns_bad_parameters_into_usage_errors(tmp_path):
    from meshseg.cli import main

    path = tmp_path / "box.obj"
    v, f = box(0)
    trimesh.Trimesh(v, f, process=False).export(path)
    for args in (["--trim-order", str(2**63)], ["--trim-order", "3000"], ["--normal-smoothing", str(10**9)],
                 ["--normal-smoothing", "2.5"], ["--tri-angle", "1" + "0" * 400]):
        assert main(["segment", str(path), "-o", str(tmp_path / "out"), *args]) == 2, args
    assert not (tmp_path / "out").exists()
    from meshseg import _validate, cli

    assert (cli.TRIM_ORDER_MAX, cli.SMOOTHING_MAX) == (_validate.TRIM_ORDER_MAX, _validate.SMOOTHING_MAX)


# --------------------------------------------------------------------------
# Arrays of any layout: canonicalised once, never a new compilation


def _dispatchers():
    import numba

    from meshseg import (adjacency, boundary_trimming, geometry, io, labels, metrics, normal_filter, pipeline,
                         region_merging, shape_constraint, stats, triangle_merging)

    out = {}
    for mod in (adjacency, boundary_trimming, geometry, io, labels, metrics, normal_filter, pipeline,
                region_merging, shape_constraint, stats, triangle_merging):
        for name, obj in vars(mod).items():
            if isinstance(obj, numba.core.registry.CPUDispatcher):
                out[f"{mod.__name__}.{name}"] = obj
    return out


def _layouts(tmp_path, v, f):
    """The same mesh as arrays of many layouts, byte orders and types."""
    np.save(tmp_path / "v.npy", v)
    np.save(tmp_path / "f.npy", f)
    ro_v, ro_f = v.copy(), f.copy()
    ro_v.setflags(write=False)
    ro_f.setflags(write=False)
    wide = np.zeros((v.shape[0], 6))
    wide[:, ::2] = v
    yield np.load(tmp_path / "v.npy", mmap_mode="r"), np.load(tmp_path / "f.npy", mmap_mode="r")
    yield ro_v, ro_f
    yield wide[:, ::2], np.asfortranarray(f)
    yield v.astype(">f8"), f.astype(">i8")
    yield v.astype(np.float32), f.astype(np.int16)
    yield v.astype(np.float16).astype(np.float64), f.astype(np.uint64)
    yield v.tolist(), f.tolist()


def test_any_array_layout_gives_the_same_result_without_compiling(tmp_path):
    v, f = box(1)
    ref = segment(v, f, normal_smoothing=1)
    filter_normals(v, f)
    trim_boundaries(v, f, ref.labels)
    meshseg.weld_vertices(v, f)
    before = {k: list(d.signatures) for k, d in _dispatchers().items()}
    for lv, lf in _layouts(tmp_path, v, f):
        seg = segment(lv, lf, normal_smoothing=1)
        if np.asarray(lv).dtype == np.float64:
            np.testing.assert_array_equal(seg.labels, ref.labels)
        filter_normals(lv, lf)
        trim_boundaries(lv, lf, ref.labels)
        meshseg.weld_vertices(lv, lf)
        seg.at_region_angle(40.0)
    after = {k: list(d.signatures) for k, d in _dispatchers().items()}
    new = {k: after[k][len(before.get(k, [])):] for k in after if after[k] != before.get(k, [])}
    assert new == {}, f"kernels compiled again for a new array type: {new}"
    assert len(before) > 50  # the test does see the kernels


def test_inputs_are_not_modified_and_results_are_writeable(tmp_path):
    v, f = box(1)
    np.save(tmp_path / "v.npy", v)
    mv = np.load(tmp_path / "v.npy", mmap_mode="r")
    seg = segment(mv, f)
    assert seg.labels.flags.writeable
    np.testing.assert_array_equal(np.load(tmp_path / "v.npy"), v)


# --------------------------------------------------------------------------
# Scale invariance


@pytest.mark.parametrize("scale", [1e-300, 2.0**-260, 1e-150, 1e-20, 1e20, 1e100, 2.0**256, 1e300])
def test_uniform_scale_gives_the_same_labels_without_warnings(scale):
    v, f = box(2)
    rng = np.random.default_rng(1)
    v = v + rng.normal(scale=0.01, size=v.shape)
    ref = segment(v, f)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seg = segment(v * scale, f)
        fl = filter_normals(v * scale, f)
    np.testing.assert_array_equal(seg.labels, ref.labels)
    assert not seg.degenerate.any()
    np.testing.assert_allclose(fl, filter_normals(v, f), atol=1e-12)
    with np.errstate(over="ignore", under="ignore"):
        want = ref.region_areas * scale * scale
    np.testing.assert_allclose(seg.region_areas, want, rtol=1e-9)


@pytest.mark.parametrize("k", [-1000, -300, -1, 7, 300, 1000])
def test_power_of_two_scale_is_bit_identical(k):
    v, f = box(2)
    v = v + np.random.default_rng(2).normal(scale=0.01, size=v.shape)
    ref = segment(v, f, normal_smoothing=2)
    seg = segment(np.ldexp(v, k), f, normal_smoothing=2)
    for name in ref.stage_labels:
        np.testing.assert_array_equal(seg.stage_labels[name], ref.stage_labels[name])
    np.testing.assert_array_equal(seg.region_normals, ref.region_normals)


@pytest.mark.parametrize("axes", [(200, 202, 199), (-300, -297, -301), (600, 0, 601)])
def test_anisotropic_scaling_equals_the_same_shape_at_unit_scale(axes):
    # Per-axis scaling changes the normals: the claim is that x * 2**a etc.
    # gives what the same anisotropic shape gives at a representable scale.
    v, f = box(2)
    v = v + np.random.default_rng(3).normal(scale=0.01, size=v.shape)
    lo = min(axes)
    shape = np.ldexp(v, np.array(axes) - lo)
    if np.abs(shape).max() > 1e300:  # the shape itself is not representable at unit scale
        shape = np.ldexp(v, np.array(axes) - max(axes))
    scaled = np.ldexp(v, np.array(axes))
    np.testing.assert_array_equal(segment(scaled, f).labels, segment(shape, f).labels)


def test_box_at_1e100_has_six_regions():
    v, f = box(0)
    for s in (1e100, 1e-100, 2.0**256, 2.0**-260):
        seg = segment(v * s, f)
        assert seg.n_regions == 6
        assert np.isfinite(seg.region_areas).all()


# --------------------------------------------------------------------------
# read_mesh: regular files only


def _times_out(fn, seconds=10.0):
    out = {}

    def run():
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            out["exc"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), "read_mesh blocked"
    return out.get("exc")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_fifo_is_refused_without_blocking(tmp_path):
    path = tmp_path / "pipe.obj"
    os.mkfifo(path)
    exc = _times_out(lambda: read_mesh(path))
    assert isinstance(exc, ReadError) and "FIFO" in str(exc) and "not a regular file" in str(exc)


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_devices_are_refused_without_reading(tmp_path, device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    path = tmp_path / "dev.ply"
    path.symlink_to(device)
    exc = _times_out(lambda: read_mesh(path))
    assert isinstance(exc, ReadError) and "character device" in str(exc), exc


def test_directory_is_refused(tmp_path):
    (tmp_path / "d.stl").mkdir()
    with pytest.raises(ReadError, match="is a directory"):
        read_mesh(tmp_path / "d.stl")


# --------------------------------------------------------------------------
# Declared sizes against the file


def _ply(header_lines, body=b""):
    return ("\n".join(["ply", "format binary_little_endian 1.0", *header_lines, "end_header"]) + "\n").encode() + body


@pytest.mark.parametrize("data", [
    _ply(["element vertex 4000000000000", "property float x", "property float y", "property float z"]),
    _ply(["element vertex 3", "property float x", "property float y", "property float z",
          "element face 99999999999", "property list uchar int vertex_indices"], b"\0" * 36),
    b"ply\nformat ascii 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\n"
    b"property float z\nend_header\n0 0 0\n",
])
def test_ply_declared_counts_beyond_the_file(tmp_path, data):
    path = tmp_path / "big.ply"
    path.write_bytes(data)
    with pytest.raises(ReadError, match="truncated"):
        read_mesh(path)


def test_off_and_stl_counts_beyond_the_file(tmp_path):
    (tmp_path / "a.off").write_text("OFF\n1000000000000 1 0\n0 0 0\n")
    with pytest.raises(ReadError, match="truncated"):
        read_mesh(tmp_path / "a.off")
    (tmp_path / "a.stl").write_bytes(b"\0" * 80 + struct.pack("<I", 2**32 - 1) + b"\0" * 50)
    with pytest.raises(ReadError, match="truncated"):
        read_mesh(tmp_path / "a.stl")


def _glb(doc, binary=b""):
    js = __import__("json").dumps(doc).encode() if isinstance(doc, dict) else doc
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
    if binary:
        chunks += struct.pack("<II", len(binary), 0x004E4942) + binary
    return b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks


def _triangle_doc(count=3, view_length=36, buffer_length=36):
    return {
        "asset": {"version": "2.0"}, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": buffer_length}],
        "bufferViews": [{"buffer": 0, "byteLength": view_length}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": count, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 0]}],
    }


def test_glb_good_triangle_reads(tmp_path):
    path = tmp_path / "t.glb"
    path.write_bytes(_glb(_triangle_doc(), np.array([0, 0, 0, 1, 0, 0, 0, 1, 0], "<f4").tobytes()))
    assert read_mesh(path).faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("doc, binary, message", [
    (_triangle_doc(count=10**12), b"\0" * 36, "accessor 0 needs"),
    (_triangle_doc(view_length=10**12), b"\0" * 36, "runs past its buffer"),
    (_triangle_doc(buffer_length=10**12), b"\0" * 36, "declares 1,000,000,000,000 bytes"),
    (b'{"asset": "\xff\xfe not utf-8"}', b"", "not UTF-8"),
    (b"\xff" * 40, b"", "not UTF-8"),
    (b"[1, 2]", b"", "not an object"),
])
def test_glb_declared_sizes_and_bad_json(tmp_path, doc, binary, message):
    path = tmp_path / "bad.glb"
    path.write_bytes(_glb(doc, binary))
    with pytest.raises(ReadError, match=message) as info:
        read_mesh(path)
    assert "ModuleNotFound" not in str(info.value) and "charset" not in str(info.value)


def test_gltf_external_buffer_must_be_a_regular_file(tmp_path):
    doc = _triangle_doc()
    doc["buffers"][0]["uri"] = "zero.bin"
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    (tmp_path / "zero.bin").symlink_to("/dev/zero")
    path = tmp_path / "t.gltf"
    path.write_text(__import__("json").dumps(doc))
    exc = _times_out(lambda: read_mesh(path))
    assert isinstance(exc, ReadError) and "not a regular file" in str(exc)


# --------------------------------------------------------------------------
# Parsing


@pytest.mark.parametrize("sep", ["\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"])
def test_obj_and_off_split_records_at_newlines_only(tmp_path, sep):
    obj = f"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\n# note{sep}f 1 2 4\n"
    (tmp_path / "a.obj").write_text(obj, encoding="utf-8")
    assert read_mesh(tmp_path / "a.obj").faces.shape == (1, 3)
    off = f"OFF\n# comment{sep}with 7 8 9\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    (tmp_path / "a.off").write_text(off, encoding="utf-8")
    assert read_mesh(tmp_path / "a.off").faces.shape == (1, 3)


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_obj_and_off_accept_every_newline_convention(tmp_path, newline):
    obj = newline.join(["v 0 0 0", "v 1 0 0", "v 0 1 0", "v 1 1 0", "f 1 2 3", "f 2 4 3", ""])
    (tmp_path / "a.obj").write_bytes(obj.encode())
    assert read_mesh(tmp_path / "a.obj").faces.shape == (2, 3)
    off = newline.join(["OFF", "3 1 0", "0 0 0", "1 0 0", "0 1 0", "3 0 1 2", ""])
    (tmp_path / "a.off").write_bytes(off.encode())
    assert read_mesh(tmp_path / "a.off").faces.shape == (1, 3)


def test_ply_float_indices_whole_accepted_fractional_refused(tmp_path):
    head = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 1\nproperty list uchar float vertex_indices\nend_header\n"
            "0 0 0\n1 0 0\n0 1 0\n1 1 0\n")
    (tmp_path / "a.ply").write_text(head + "3 0 1 3\n")
    assert read_mesh(tmp_path / "a.ply").faces.tolist() == [[0, 1, 2]]
    (tmp_path / "a.ply").write_text(head + "3 0 1.7 3\n")
    with pytest.raises(ReadError, match="not a whole number"):
        read_mesh(tmp_path / "a.ply")


@pytest.mark.parametrize("suffix", [".ply", ".off", ".obj"])
def test_utf8_bom_is_accepted(tmp_path, suffix):
    text = {
        ".ply": "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        ".off": "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        ".obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    }[suffix]
    path = tmp_path / f"bom{suffix}"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert read_mesh(path).faces.tolist() == [[0, 1, 2]]


def test_ply_header_over_a_megabyte(tmp_path):
    comments = "".join(f"comment {'x' * 100} {i}\n" for i in range(20_000))
    text = ("ply\nformat ascii 1.0\n" + comments + "element vertex 3\nproperty float x\nproperty float y\n"
            "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
            "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    assert len(text) > 2 << 20
    (tmp_path / "long.ply").write_text(text)
    assert read_mesh(tmp_path / "long.ply").faces.tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("suffix, text", [
    (".obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 {2**63}\n"),
    (".obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -{2**64}\n"),
    (".off", f"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 {2**63 + 5}\n"),
    (".off", f"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 {10**400}\n"),
])
def test_indices_beyond_64_bits_are_out_of_range(tmp_path, suffix, text):
    path = tmp_path / f"big{suffix}"
    path.write_text(text)
    with pytest.raises(ReadError, match="out of range") as info:
        read_mesh(path)
    assert "OverflowError" not in str(info.value)


def test_label_file_split_at_newlines_only(tmp_path):
    path = tmp_path / "a.seg"
    path.write_text("1\n2\x0c\n3\n")
    assert meshseg.read_labels(path).tolist() == [1, 2, 3]
    path.write_text("1\n2\x0c3\n")
    with pytest.raises(ReadError, match="line 2"):
        meshseg.read_labels(path)
    assert math.isfinite(1.0)
