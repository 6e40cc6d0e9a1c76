"""The HTML viewer's page, without a browser: data encoding, escaping, errors."""

from __future__ import annotations

import base64
import json
import re
import zlib

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import meshseg
import meshseg.demo
import meshseg.export
from meshseg import html_viewer


def _reference_encode(flat, n):
    newid, order, codes = {}, [], []
    for v in flat:
        v = int(v)
        if v not in newid:
            newid[v] = len(order)
            order.append(v)
            code = 0
        else:
            code = len(order) - newid[v]
        while True:  # unsigned LEB128
            byte = code & 127
            code >>= 7
            codes.append(byte | (128 if code else 0))
            if not code:
                break
    return order, codes


def _decode(codes, count):
    out, nxt, o = [], 0, 0
    for _ in range(count):
        code, shift = 0, 0
        while True:
            b = codes[o]
            o += 1
            code |= (b & 127) << shift
            shift += 7
            if not b & 128:
                break
        if code == 0:
            out.append(nxt)
            nxt += 1
        else:
            out.append(nxt - code)
    assert o == len(codes)
    return out


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 400).flatmap(lambda n: st.tuples(
    st.just(n), st.lists(st.integers(0, n - 1), min_size=0, max_size=600))))
def test_triangle_stream_matches_the_reference_and_decodes(case):
    n, corners = case
    flat = np.array(corners, dtype=np.int64)
    order, newid, codes = html_viewer.encode_triangles(flat, n)
    ref_order, ref_codes = _reference_encode(corners, n)
    assert order.tolist() == ref_order
    assert codes.tolist() == ref_codes
    assert all(newid[old] == new for new, old in enumerate(ref_order))
    assert (newid[np.setdiff1d(np.arange(n), order)] == -1).all()
    # the page's decoding gives back the faces through `order`
    assert order[np.array(_decode(codes.tolist(), len(corners)), dtype=np.int64)].tolist() == corners


def test_large_gaps_take_several_bytes():
    flat = np.concatenate([np.arange(20000), [0]])
    order, _, codes = html_viewer.encode_triangles(flat, 20000)
    assert codes[-3:].tolist() == [20000 & 127 | 128, (20000 >> 7) & 127 | 128, 20000 >> 14]


def _parts(doc):
    meta = json.loads(re.search(r'<script type="application/json" id="meshseg-meta">(.*?)</script>', doc, re.S)[1])
    blobs = dict(re.findall(r'<script type="application/octet-stream" id="meshseg-([a-z_0-9]+)">([^<]*)</script>', doc))
    arrays = {}
    for name, info in meta["arrays"].items():
        raw = zlib.decompress(base64.b64decode(blobs[name]))
        arrays[name] = np.frombuffer(raw, dtype=np.dtype(info["dtype"]).newbyteorder("<"))
        assert arrays[name].size == info["length"]
    return meta, arrays


def test_page_data_round_trip():
    v, f = meshseg.demo.noisy_icosahedron(subdivisions=2)
    seg = meshseg.segment(v, f)
    meta, a = _parts(html_viewer.html_document(v, f, seg, title="ico"))
    assert meta["title"] == "ico" and meta["n_faces"] == f.shape[0]
    assert [s["name"] for s in meta["stages"]] == list(seg.stage_labels)
    assert [s["regions"] for s in meta["stages"]] == list(seg.stage_region_counts.values())
    order, _, _ = html_viewer.encode_triangles(f.reshape(-1), v.shape[0])
    idx = np.array(_decode(a["index_codes"].tolist(), 3 * f.shape[0])).reshape(-1, 3)
    shown = a["positions"].reshape(-1, 3)[idx]
    # an exact power-of-two scaling of the vertices, into [-1, 1)
    e = int(np.frexp(np.abs(v).max())[1])
    assert 0.5 <= np.abs(np.ldexp(v, -e)).max() < 1.0 and meta["position_exponent"] == e
    np.testing.assert_array_equal(shown, np.ldexp(v[f], -e).astype(np.float32))
    np.testing.assert_array_equal(a["labels_triangle_merging"], seg.stage_labels["triangle_merging"])
    np.testing.assert_array_equal(a["labels_boundary_trimming"], seg.labels)
    np.testing.assert_array_equal(a["merges"].reshape(-1, 2), seg.hierarchy.merges)
    np.testing.assert_array_equal(a["merge_dots"], seg.hierarchy.merge_dots)
    net = seg.boundaries
    segs = order[a["boundary_segments"].reshape(-1, 2)]
    n_expected = sum(net.chain(i).size - 1 for i in range(net.n_chains))
    assert segs.shape[0] == n_expected
    np.testing.assert_array_equal(np.sort(order[a["junctions"]]), net.junctions)


def test_only_stage_one_gives_a_page_without_merges():
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces, region_angle=None, trim_angle=None)
    meta, a = _parts(html_viewer.html_document(box.vertices, box.faces, seg))
    assert "merges" not in a and [s["name"] for s in meta["stages"]] == ["triangle_merging"]


def test_input_text_cannot_close_the_script_or_start_markup():
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces)
    title = "</script><script>alert(1)</script><!-- & \u2028\u2029 <img src=x onerror=alert(2)>"
    doc = html_viewer.html_document(box.vertices, box.faces, seg, title=title)
    head, rest = doc.split('<script type="application/json" id="meshseg-meta">', 1)
    meta_text = rest.split("</script>", 1)[0]
    for bad in ("<", ">", "&", "\u2028", "\u2029"):
        assert bad not in meta_text
    assert json.loads(meta_text)["title"] == title
    assert "<img" not in head and "&lt;img src=x" in head
    assert doc.count("<script") == doc.count("</script>")


def test_mismatched_faces_are_refused(tmp_path):
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces)
    with pytest.raises(ValueError, match="triangles"):
        html_viewer.write_html(tmp_path / "x.html", box.vertices, box.faces[:5], seg)
    with pytest.raises(ValueError, match="triangles the segmentation"):
        html_viewer.write_html(tmp_path / "x.html", box.vertices, box.faces[::-1], seg)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="not supported"):
        meshseg.export.write_segmentation(tmp_path / "x.html", box.vertices, box.faces, seg, stage="region_merging")


def test_show_writes_the_page_and_checks_its_argument():
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces)
    path = meshseg.show(seg, open_browser=False)
    try:
        with open(path, encoding="utf-8") as fh:
            assert "window.meshsegViewer" in fh.read()
    finally:
        import os

        os.unlink(path)
    with pytest.raises(TypeError, match="Segmentation"):
        meshseg.show("seg.html")


def test_repr_html_is_an_escaped_iframe():
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces)
    out = seg._repr_html_()
    assert out.startswith("<iframe srcdoc=\"") and out.endswith("</iframe>")
    inner = out[len("<iframe srcdoc=\""):].split("\"", 1)[0]
    assert "<" not in inner and "&lt;!DOCTYPE html&gt;" in inner


def test_surfaces_go_in_the_page_data_only_when_the_segmentation_has_them():
    m = trimesh.creation.cylinder(radius=1.5, height=2.0, sections=24)
    seg = meshseg.segment(m.vertices, m.faces, **meshseg.PRESETS["cad"])
    meta, a = _parts(html_viewer.html_document(m.vertices, m.faces, seg))
    surf = meta["surfaces"]
    assert surf["stage"] == "surface_merging" == meta["stages"][-1]["name"]
    assert surf["kinds"] == seg.surfaces.kind.tolist()
    r = seg.surfaces.kind.tolist().index("cylinder")
    assert surf["parameters"][r]["radius"] == pytest.approx(1.5, rel=1e-6)
    np.testing.assert_array_equal(a["labels_surface_merging"], seg.labels)
    paper = meshseg.segment(m.vertices, m.faces)
    assert "surfaces" not in _parts(html_viewer.html_document(m.vertices, m.faces, paper))[0]
    paper.surfaces  # computed: now it has them
    assert _parts(html_viewer.html_document(m.vertices, m.faces, paper))[0]["surfaces"]["stage"] == "boundary_trimming"


def test_the_page_of_a_mesh_at_1e300_shows_it_as_at_1():
    import warnings

    v, f = meshseg.demo.noisy_icosahedron(subdivisions=2)
    seg = meshseg.segment(v, f)
    _, a = _parts(html_viewer.html_document(v, f, seg))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        big = meshseg.segment(v * 2.0**1000, f)
        _, b = _parts(html_viewer.html_document(v * 2.0**1000, f, big))
    assert np.all(np.isfinite(b["positions"]))
    np.testing.assert_array_equal(a["positions"], b["positions"])
