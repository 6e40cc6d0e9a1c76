"""PNG pictures: the rasteriser against its definition, colours, lines, bytes."""

from __future__ import annotations

import io

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

import meshseg
import meshseg.demo
from meshseg import render
from meshseg.cli import main
from meshseg.export import region_colors


def _reference_face_buffer(v, f, size, view):
    """Each pixel shows the nearest triangle covering its centre (brute force).

    A triangle covers a centre lying inside it or on an edge; nearest means
    the largest depth along the view, interpolated at the centre; the
    lowest face id wins an exact tie.
    """
    sx, sy, depth, _ = render._camera(np.asarray(v, dtype=np.float64), view, size)
    w, h = size
    out = np.full((h, w), -1)
    for j in range(h):
        py = j + 0.5
        for i in range(w):
            px = i + 0.5
            best, best_z = -1, -np.inf
            for t, (a, b, c) in enumerate(f.tolist()):
                ax, ay, bx, by, cx, cy = sx[a], sy[a], sx[b], sy[b], sx[c], sy[c]
                area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
                if area == 0:
                    continue
                w0 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
                w1 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
                w2 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                if area < 0:
                    w0, w1, w2 = -w0, -w1, -w2
                if min(w0, w1, w2) < 0:
                    continue
                z = (w0 * depth[a] + w1 * depth[b] + w2 * depth[c]) / (w0 + w1 + w2)
                if z > best_z:
                    best, best_z = t, z
            out[j, i] = best
    return out


@st.composite
def random_triangles(draw):
    n = draw(st.integers(3, 9))
    m = draw(st.integers(1, 8))
    grid = draw(st.booleans())  # coarse coordinates: shared edges, ties and on-edge centres
    coord = st.integers(-4, 4).map(float) if grid else st.floats(-1, 1, allow_nan=False)
    v = np.array(draw(st.lists(st.tuples(coord, coord, coord), min_size=n, max_size=n)), dtype=np.float64)
    f = np.array(draw(st.lists(st.tuples(*[st.integers(0, n - 1)] * 3), min_size=m, max_size=m)), dtype=np.int64)
    view = draw(st.sampled_from(["iso", "top", "front", (0.3, -1.0, 0.7), (-1.0, 0.2, -0.4)]))
    size = (draw(st.integers(1, 14)), draw(st.integers(1, 11)))
    return v, f, view, size


@settings(max_examples=150, deadline=None)
@given(random_triangles())
def test_face_buffer_is_the_nearest_triangle_at_every_pixel(case):
    v, f, view, size = case
    got = render.face_buffer(v, f, size=size, view=view)
    np.testing.assert_array_equal(got, _reference_face_buffer(v, f, size, view))


def test_face_buffer_of_a_sphere_against_the_reference():
    s = trimesh.creation.icosphere(subdivisions=1)
    v, f = np.asarray(s.vertices), np.asarray(s.faces)
    got = render.face_buffer(v, f, size=(40, 30), view=(1, 2, 3))
    np.testing.assert_array_equal(got, _reference_face_buffer(v, f, (40, 30), (1, 2, 3)))
    assert (got >= 0).mean() > 0.12  # the disk inside the fitted bounding box


def _read_png(data):
    from PIL import Image

    img = Image.open(io.BytesIO(data))
    assert img.mode == "RGB"
    return np.asarray(img)


@pytest.fixture(scope="module")
def box():
    b = trimesh.creation.box(extents=(2.0, 1.5, 1.0))
    v, f = np.asarray(b.vertices), np.asarray(b.faces)
    return v, f, meshseg.segment(v, f)


def test_a_box_shows_its_six_face_colours_from_two_sides(box, tmp_path):
    v, f, seg = box
    colors = region_colors(6, seg.boundaries.region_pairs)[:, :3].astype(float)
    found = set()
    for view in ("iso", (-1, -1, -1)):
        path = tmp_path / "box.png"
        seg.to_png(path, size=(320, 240), view=view)
        img = _read_png(path.read_bytes()).reshape(-1, 3).astype(float)
        for r in range(6):
            # flat shading: the colour times one brightness in [0.45, 1]
            s = (img @ colors[r]) / (colors[r] @ colors[r])
            close = np.abs(img - s[:, None] * colors[r]).max(axis=1) <= 1.0
            if (close & (s >= 0.45) & (s <= 1.0)).sum() > 2000:
                found.add(r)
    assert found == set(range(6))


def test_boundary_lines_are_drawn_over_the_surface(box):
    v, f, seg = box
    size = (320, 240)
    with_lines = render.render_labels(v, f, seg.labels, size=size)
    without = render.render_labels(v, f, seg.labels, size=size, lines=False)
    dark = np.all(with_lines == render.LINE_COLOR, axis=2)
    assert not np.all(without == render.LINE_COLOR, axis=2).any()
    # the three visible edges meeting at the corner nearest the eye, (1, 1, 1)
    sx, sy, _, _ = render._camera(v, "iso", size)
    corner = int(np.argmax(v.sum(axis=1)))
    for other in np.flatnonzero(np.sum(v == v[corner], axis=1) == 2):
        for t in (0.25, 0.5, 0.75):
            x = sx[corner] + t * (sx[other] - sx[corner])
            y = sy[corner] + t * (sy[other] - sy[corner])
            i, j = int(np.floor(x)), int(np.floor(y))
            assert dark[j - 1 : j + 2, i - 1 : i + 2].any()
    # hidden edges are not drawn: the corner farthest from the eye is behind the box
    far = int(np.argmin(v.sum(axis=1)))
    i, j = int(np.floor(sx[far])), int(np.floor(sy[far]))
    assert not dark[j - 3 : j + 4, i - 3 : i + 4].any()
    assert (dark.sum() < 0.05 * dark.size) and dark.sum() > 300


def test_the_same_input_gives_the_same_bytes(tmp_path):
    mesh = meshseg.read_mesh(meshseg.demo.bundled_model_path())
    seg = meshseg.segment(mesh.vertices, mesh.faces)
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    seg.to_png(a, size=(400, 300))
    seg.to_png(b, size=(400, 300))
    assert a.read_bytes() == b.read_bytes()
    img = _read_png(a.read_bytes())
    assert img.shape == (300, 400, 3)
    np.testing.assert_array_equal(img, render.render_labels(mesh.vertices, mesh.faces, seg.labels, size=(400, 300)))
    # a stage's picture is that stage's labels
    lab = seg.stage_labels["triangle_merging"]
    seg.to_png(a, size=(400, 300), stage="triangle_merging")
    want = render.render_labels(mesh.vertices, mesh.faces, lab, size=(400, 300))
    np.testing.assert_array_equal(_read_png(a.read_bytes()), want)
    assert not np.array_equal(want, img)


def test_cli_png_outputs_size_and_view(tmp_path):
    part = meshseg.demo.bundled_model_path()
    out = tmp_path / "o"
    assert main(["segment", part, "-o", str(out), "--format", "png", "--stages", "--png-size", "200x150",
                 "--view", "top", "--quiet"]) == 0
    names = sorted(p.name for p in out.iterdir() if p.suffix == ".png")
    assert names == ["featuretype.png", "featuretype.stage1.png", "featuretype.stage2.png", "featuretype.stage3.png"]
    img = _read_png((out / "featuretype.png").read_bytes())
    assert img.shape == (150, 200, 3)
    mesh = meshseg.read_mesh(part)
    seg = meshseg.segment(mesh.vertices, mesh.faces)
    want = render.render_labels(mesh.vertices, mesh.faces, seg.labels, size=(200, 150), view="top")
    np.testing.assert_array_equal(img, want)


@pytest.mark.parametrize("bad", ["12", "0x10", "axb", "100x20000"])
def test_bad_sizes_are_refused(bad):
    with pytest.raises(ValueError, match="1600x1200|1..16384"):
        render.parse_size(bad)


@pytest.mark.parametrize("bad", ["sideways", "1,2", "0,0,0", "nan,1,1"])
def test_bad_views_are_refused(bad):
    with pytest.raises(ValueError, match="view"):
        render.parse_view(bad)


def test_cli_refuses_a_bad_png_size(capsys, tmp_path):
    part = meshseg.demo.bundled_model_path()
    assert main(["segment", part, "-o", str(tmp_path), "--format", "png", "--png-size", "big"]) == 2
    assert "1600x1200" in capsys.readouterr().err


def test_cli_view_with_a_leading_minus():
    from meshseg.cli import build_parser

    args = build_parser().parse_args(["segment", "part.stl", "--view=-1,-1,1", "--png-size", "64x48"])
    assert (args.view, args.png_size) == ("-1,-1,1", (64, 48))
    np.testing.assert_allclose(render.parse_view(args.view), np.array([-1.0, -1.0, 1.0]) / np.sqrt(3))
