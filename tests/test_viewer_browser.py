"""The HTML viewer in a real browser: Debian's chromium, headless, via playwright.

Every page is opened from a file with every other request intercepted
(and counted: none may happen), and checked against what Python computes:
region counts per stage and per region angle, colours, the region under a
pixel (against a ray cast here in numpy), the covered screen area, and the
escaping of hostile input text.
"""

from __future__ import annotations

import io
import os
import pathlib
import time

import numpy as np
import pytest
import trimesh

import meshseg
import meshseg.demo
import meshseg.html_viewer
from meshseg.export import region_colors
from meshseg.labels import region_pairs

from conftest import DATA

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader", "--disable-background-networking",
    "--disable-component-update", "--no-first-run", "--disable-extensions",
]
VIEWPORT = {"width": 720, "height": 560}
BACKGROUND = np.array([244, 244, 244])


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    assert os.path.exists(CHROMIUM), "chromium is needed: apt-get install chromium (.ci/run does)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()



def wait_until(target, expression, timeout_ms):
    """Poll `expression` in a page or frame from here until it is truthy.

    Playwright's own ``wait_for_function`` polls with ``eval`` inside the
    page, which the viewer's Content-Security-Policy (no 'unsafe-eval')
    forbids once the page has to be polled; ``evaluate`` is not affected.
    """
    deadline = time.monotonic() + timeout_ms / 1000.0
    while True:
        if target.evaluate(expression):
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"not true after {timeout_ms / 1000:.0f} s: {expression}")
        time.sleep(0.1)

class Page:
    """A viewer page with its console errors, page errors, dialogs and requests."""

    def __init__(self, browser, path, timeout=60000):
        self.page = browser.new_page(viewport=VIEWPORT)
        self.errors, self.requests, self.dialogs = [], [], []
        url = pathlib.Path(path).resolve().as_uri()
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("dialog", lambda d: (self.dialogs.append(d.message), d.dismiss()))

        def route(r):
            if r.request.url == url and not self.requests_allowed_done:
                self.requests_allowed_done = True
                return r.continue_()
            self.requests.append(r.request.url)
            return r.abort()

        self.requests_allowed_done = False
        self.page.route("**/*", route)
        self.page.goto(url)
        wait_until(self.page, "(window.meshsegViewer && window.meshsegViewer.ready) || "
                   "document.querySelector('.ms-error') !== null", timeout)
        assert self.page.query_selector(".ms-error") is None, self.page.inner_text(".ms-error")

    def js(self, expr, arg=None):
        return self.page.evaluate(expr, arg)

    def canvas_pixels(self):
        from PIL import Image

        self.js("meshsegViewer.drawn()")
        data = self.page.locator("canvas").screenshot()
        return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)

    def close(self):
        self.page.close()


def _write(tmp_path, name, v, f, seg, title=None):
    path = tmp_path / name
    meshseg.html_viewer.write_html(path, v, f, seg, title=title)
    return path


def _ray_faces(v, f, origin, direction):
    """Nearest triangle hit by each ray (rows of origin, direction), -1 for none."""
    a = v[f[:, 0]]
    e1 = v[f[:, 1]] - a
    e2 = v[f[:, 2]] - a
    out = []
    for o, d in zip(np.atleast_2d(origin), np.atleast_2d(direction)):
        q = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, q)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - a
            u = np.einsum("ij,ij->i", s, q) * inv
            r = np.cross(s, e1)
            w = (r @ d) * inv
            t = np.einsum("ij,ij->i", e2, r) * inv
        hit = (det != 0) & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0)
        out.append(int(np.flatnonzero(hit)[np.argmin(t[hit])]) if hit.any() else -1)
    return np.array(out)


def _check_picking(pg, v, f, labels, step=24, min_checked=40):
    """regionAt at grid pixels equals the label of the triangle a numpy ray cast finds.

    Only pixels whose neighbours 3 px away hit the same region are compared
    (float32 in the page against float64 here may differ on an edge).
    """
    w, h = pg.js("[document.querySelector('canvas').clientWidth, document.querySelector('canvas').clientHeight]")
    pts = [[x, y] for y in range(step // 2, h, step) for x in range(step // 2, w, step)]
    got = pg.js("pts => pts.map(([x, y]) => [meshsegViewer.regionAt(x, y), meshsegViewer.ray(x, y),"
                " meshsegViewer.ray(x - 3, y), meshsegViewer.ray(x + 3, y),"
                " meshsegViewer.ray(x, y - 3), meshsegViewer.ray(x, y + 3)])", pts)
    checked, regions, background = 0, set(), 0
    for region, *rays in got:
        origin = np.array([r["origin"] for r in rays])
        direction = np.array([r["direction"] for r in rays])
        hits = _ray_faces(v, f, origin, direction)
        labs = {int(labels[x]) if x >= 0 else -1 for x in hits}
        if len(labs) != 1:
            continue
        expect = labs.pop()
        assert region == expect
        checked += 1
        if expect >= 0:
            regions.add(expect)
        else:
            background += 1
    assert checked >= min_checked and background > 0
    return regions


@pytest.fixture(scope="module")
def mfcad():
    mesh = meshseg.read_mesh(DATA / "1-7-11-11-14-23.off")
    return mesh.vertices, mesh.faces, meshseg.segment(mesh.vertices, mesh.faces)


@pytest.fixture(scope="module")
def icosahedron():
    v, f = meshseg.demo.noisy_icosahedron()
    return v, f, meshseg.segment(v, f)


def test_box_page_counts_picking_and_coverage(browser, tmp_path):
    box = trimesh.creation.box(extents=(2.0, 1.5, 1.0))
    v, f = np.asarray(box.vertices), np.asarray(box.faces)
    seg = meshseg.segment(v, f)
    pg = Page(browser, _write(tmp_path, "box.html", v, f, seg, title="box"))
    try:
        assert pg.js("meshsegViewer.stages") == ["input", *seg.stage_labels]
        for name, count in seg.stage_region_counts.items():
            assert pg.js(f"meshsegViewer.setStage('{name}')") == count == 6
        assert pg.js("meshsegViewer.setStage('input')") == 12
        pg.js("meshsegViewer.setStage('boundary_trimming')")
        seen = set()
        for view in ([1, 1, 1], [-1, -1, -1]):
            pg.js(f"meshsegViewer.setView({view})")
            seen |= _check_picking(pg, v, f, seg.labels, min_checked=60)
        assert seen == set(range(6))  # the six faces, three from each side

        # the screenshot: mesh colours inside the projected hull, background outside
        from scipy.spatial import Delaunay

        pg.js("meshsegViewer.setView([1, 1, 1])")
        img = pg.canvas_pixels()
        hull = Delaunay(np.array([pg.js("p => meshsegViewer.project(p)", p) for p in v.tolist()]))
        h, w, _ = img.shape
        yy, xx = np.mgrid[0:h, 0:w]
        centres = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], axis=1)
        inside = hull.find_simplex(centres) >= 0
        inside = inside.reshape(h, w)
        from scipy.ndimage import binary_dilation, binary_erosion

        core = binary_erosion(inside, iterations=2)
        outside = ~binary_dilation(inside, structure=np.ones((3, 3)), iterations=6)  # points: 5 px squares
        not_bg = np.abs(img - BACKGROUND).sum(axis=2) > 12
        assert core.sum() > 0.1 * h * w
        assert not_bg[core].all()
        assert not not_bg[outside].any()
        assert pg.errors == [] and pg.requests == [] and pg.dialogs == []
    finally:
        pg.close()


def test_mfcad_part_picking_angles_and_colours(browser, tmp_path, mfcad):
    v, f, seg = mfcad
    pg = Page(browser, _write(tmp_path, "part.html", v, f, seg))
    try:
        for name, count in seg.stage_region_counts.items():
            assert pg.js(f"meshsegViewer.setStage('{name}')") == count
            pairs = region_pairs(seg.stage_labels[name], seg.topology.face_pairs)
            assert pg.js("meshsegViewer.regionColors()") == region_colors(count, pairs)[:, :3].tolist()
        pg.js("meshsegViewer.setStage('boundary_trimming')")
        regions = _check_picking(pg, v, f, seg.labels, step=16)
        assert len(regions) >= 5
        for angle in (0.0, 5.0, 12.5, 30.0, 44.0, 60.0, 90.0, 120.0, 179.5, 180.0):
            got = pg.js(f"meshsegViewer.setRegionAngle({angle})")
            labels = seg.hierarchy.labels_at(angle)
            assert got == int(labels.max()) + 1
            if 0 < angle < 180:
                assert got == seg.at_region_angle(angle).stage_region_counts["region_merging"]
        pg.js("meshsegViewer.setRegionAngle(60)")
        _check_picking(pg, v, f, seg.hierarchy.labels_at(60.0), step=16)

        # the controls: stage selector, slider, toggles, reset, hover and click
        page = pg.page
        page.select_option("select", "triangle_merging")
        assert pg.js("meshsegViewer.regionCount()") == seg.stage_region_counts["triangle_merging"]
        assert page.inner_text(".ms-count") == f"{seg.stage_region_counts['triangle_merging']} regions"
        page.locator("input[type=range]").fill("90")
        assert pg.js("[meshsegViewer.stage(), meshsegViewer.regionAngle(), meshsegViewer.regionCount()]") == [
            "region_merging", 90, int(seg.hierarchy.labels_at(90.0).max()) + 1]
        for box in page.locator("input[type=checkbox]").all():
            box.click()
            box.click()
        page.click("text=reset view")
        page.select_option("select", "boundary_trimming")
        pg.js("meshsegViewer.drawn()")
        box_ = page.locator("canvas").bounding_box()
        c = pg.js("p => meshsegViewer.project(p)", v[f[int(np.argmax(seg.region_areas[seg.labels]))]].mean(axis=0).tolist())
        region = pg.js(f"meshsegViewer.regionAt({c[0]}, {c[1]})")
        assert region >= 0
        page.mouse.move(box_["x"] + c[0], box_["y"] + c[1])
        wait_until(page, f"document.querySelector('.ms-info').textContent.startsWith('region{region}')", 30000)
        text = page.inner_text(".ms-info")
        assert f"triangles\t{int(seg.region_face_counts[region])}" in text
        page.mouse.click(box_["x"] + c[0], box_["y"] + c[1])
        assert "(clicked)" in page.inner_text(".ms-info")
        assert pg.errors == [] and pg.requests == []
    finally:
        pg.close()


def test_region_angle_replay_on_the_noisy_icosahedron(browser, tmp_path, icosahedron):
    v, f, seg = icosahedron
    pg = Page(browser, _write(tmp_path, "ico.html", v, f, seg))
    try:
        angles = [0.0, 1.0, 7.5, 15.0, 20.0, 29.9, 30.0, 41.8, 45.0, 70.0, 100.0, 150.0, 180.0]
        got = pg.js("a => a.map((x) => meshsegViewer.setRegionAngle(x))", angles)
        want = [int(seg.hierarchy.labels_at(a).max()) + 1 for a in angles]
        assert got == want
        assert len(set(want)) > 5
        # at the recorded angle, stage 2 and its colours are those of the stage-2 PLY
        assert pg.js("meshsegViewer.setRegionAngle(30)") == seg.stage_region_counts["region_merging"]
        lab = seg.stage_labels["region_merging"]
        pairs = region_pairs(lab, seg.topology.face_pairs)
        assert pg.js("meshsegViewer.regionColors()") == region_colors(int(lab.max()) + 1, pairs)[:, :3].tolist()
        # stage 1's 900 regions step through many candidate colours
        lab1 = seg.stage_labels["triangle_merging"]
        pg.js("meshsegViewer.setStage('triangle_merging')")
        pairs = region_pairs(lab1, seg.topology.face_pairs)
        assert pg.js("meshsegViewer.regionColors()") == region_colors(int(lab1.max()) + 1, pairs)[:, :3].tolist()
        lab45 = seg.hierarchy.labels_at(45.0)
        pg.js("meshsegViewer.setRegionAngle(45)")
        pairs = region_pairs(lab45, seg.topology.face_pairs)
        assert pg.js("meshsegViewer.regionColors()") == region_colors(int(lab45.max()) + 1, pairs)[:, :3].tolist()
        assert pg.errors == [] and pg.requests == []
    finally:
        pg.close()


HOSTILE = "</script><script>window.__pwned = 1; alert(1)</script><img src=y onerror=alert(2)>"


def test_hostile_file_name_and_contents_show_as_text(browser, tmp_path):
    from meshseg.cli import main

    name = "x<img src=y onerror=alert(1)>.obj"
    src = tmp_path / name
    box = trimesh.creation.box()
    lines = [f"# {HOSTILE}", f"o {HOSTILE}", f"g {HOSTILE}"]
    lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in box.vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces.tolist()]
    src.write_text("\n".join(lines) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["segment", str(src), "-o", str(out), "--format", "html", "--quiet"]) == 0
    page_path = out / "x<img src=y onerror=alert(1)>.html"
    text = page_path.read_text(encoding="utf-8")
    assert "<img" not in text.split("<script>\n", 1)[0]
    assert "</script><script>window" not in text
    pg = Page(browser, page_path)
    try:
        assert pg.js("document.querySelector('header h1').textContent") == f"meshseg: {name}"
        assert pg.js("document.title") == f"meshseg: {name}"
        assert pg.js("document.querySelectorAll('img').length") == 0
        assert pg.js("window.__pwned === undefined")
        pg.js("meshsegViewer.drawn()")
        assert pg.dialogs == [] and pg.requests == [] and pg.errors == []
        assert pg.js("meshsegViewer.regionCount()") == 6
    finally:
        pg.close()


def test_hostile_title_in_python(browser, tmp_path):
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces)
    title = HOSTILE + " \u2028\u2029 & <!-- -->"
    pg = Page(browser, _write(tmp_path, "t.html", box.vertices, box.faces, seg, title=title))
    try:
        assert pg.js("document.querySelector('header h1').textContent") == f"meshseg: {title}"
        assert pg.js("window.__pwned === undefined")
        assert pg.dialogs == [] and pg.requests == [] and pg.errors == []
    finally:
        pg.close()


def test_notebook_iframe_runs_the_viewer(browser, tmp_path):
    box = trimesh.creation.box()
    seg = meshseg.segment(box.vertices, box.faces, trim_angle=None)
    path = tmp_path / "nb.html"
    path.write_text("<!DOCTYPE html><html><body>" + seg._repr_html_() + "</body></html>", encoding="utf-8")
    page = browser.new_page(viewport=VIEWPORT)
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.resolve().as_uri())
    frame = page.frames[1]
    wait_until(frame, "!!(window.meshsegViewer && window.meshsegViewer.ready)", 60000)
    assert frame.evaluate("meshsegViewer.stages") == ["input", "triangle_merging", "region_merging"]
    assert frame.evaluate("meshsegViewer.regionCount()") == 6
    assert errors == []
    page.close()


def test_a_million_triangles_load(browser, tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=8)  # 1,310,720 triangles
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    rng = np.random.default_rng(0)
    v = v + rng.normal(scale=2e-4, size=v.shape)
    seg = meshseg.segment(v, f, trim_angle=None)
    path = _write(tmp_path, "big.html", v, f, seg)
    assert os.path.getsize(path) - len(meshseg.html_viewer._asset("three.min.js")) <= 40 * f.shape[0]
    pg = Page(browser, path, timeout=120000)
    try:
        assert pg.js("meshsegViewer.regionCount()") == seg.stage_region_counts["region_merging"]
        centre = pg.js("meshsegViewer.project([0, 0, 0])")
        x, y = int(centre[0]), int(centre[1])
        face = pg.js(f"meshsegViewer.faceAt({x}, {y})")
        assert face >= 0
        assert pg.js(f"meshsegViewer.regionAt({x}, {y})") == seg.labels[face]
        assert pg.js("meshsegViewer.setStage('triangle_merging')") == seg.stage_region_counts["triangle_merging"]
        img = pg.canvas_pixels()
        assert (np.abs(img[y - 20 : y + 20, x - 20 : x + 20] - BACKGROUND).sum(axis=2) > 12).all()
        assert pg.errors == [] and pg.requests == []
    finally:
        pg.close()


@pytest.mark.parametrize("name, params", [
    ("wallhole.obj", {}),  # degenerate faces
    ("joined_tetrahedra.obj", {"region_angle": None}),  # non-manifold edges; no stage 2
    ("soup.stl", {"trim_angle": None}),
    ("nut.ply", {"lsc": False, "region_angle": 60.0}),
])
def test_awkward_meshes_load_with_their_counts(browser, tmp_path, name, params):
    mesh = meshseg.read_mesh(DATA / name)
    seg = meshseg.segment(mesh.vertices, mesh.faces, **params)
    pg = Page(browser, _write(tmp_path, "m.html", mesh.vertices, mesh.faces, seg, title=name))
    try:
        assert pg.js("meshsegViewer.stages") == ["input", *seg.stage_labels]
        for stage, count in seg.stage_region_counts.items():
            assert pg.js(f"meshsegViewer.setStage('{stage}')") == count
        if seg.hierarchy is not None:
            for angle in (10.0, 60.0, 150.0):
                assert pg.js(f"meshsegViewer.setRegionAngle({angle})") == int(seg.hierarchy.labels_at(angle).max()) + 1
        else:
            assert pg.page.locator("input[type=range]").is_disabled()
        pg.js("meshsegViewer.drawn()")
        assert pg.errors == [] and pg.requests == []
    finally:
        pg.close()


def test_a_single_triangle(browser, tmp_path):
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [5.0, 5.0, 5.0]])  # one vertex unused
    f = np.array([[0, 1, 2]])
    seg = meshseg.segment(v, f)
    pg = Page(browser, _write(tmp_path, "one.html", v, f, seg))
    try:
        assert pg.js("meshsegViewer.regionCount()") == 1
        c = pg.js("meshsegViewer.project([0.25, 0.25, 0])")
        assert pg.js(f"meshsegViewer.regionAt({c[0]}, {c[1]})") == 0
        assert pg.js("meshsegViewer.regionAt(-5, 3)") == -1
        assert pg.errors == [] and pg.requests == []
    finally:
        pg.close()


def test_hover_shows_the_surface_kind(browser, tmp_path):
    m = trimesh.creation.cylinder(radius=1.5, height=2.0, sections=24)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    seg = meshseg.segment(v, f, **meshseg.PRESETS["cad"])
    kinds = seg.surfaces.kind.tolist()
    assert sorted(kinds) == ["cylinder", "plane", "plane"]
    pg = Page(browser, _write(tmp_path, "can.html", v, f, seg))
    try:
        assert pg.js("meshsegViewer.stage()") == "surface_merging"
        got = [pg.js(f"meshsegViewer.surfaceOf({r})") for r in range(len(kinds))]
        side = kinds.index("cylinder")
        assert got[side] == "cylinder (radius 1.5000)"
        assert [g for r, g in enumerate(got) if r != side] == ["plane", "plane"]
        assert pg.js("meshsegViewer.setStage('triangle_merging')") == seg.stage_region_counts["triangle_merging"]
        assert pg.js("meshsegViewer.surfaceOf(0)") is None  # the surfaces are the final regions'
        pg.js("meshsegViewer.setStage('surface_merging')")
        pg.js("meshsegViewer.setView([1, 0, 0.2])")
        pg.js("meshsegViewer.drawn()")
        # hover a point of the side and of a cap: the information names their kinds
        box_ = pg.page.locator("canvas").bounding_box()
        for point in ([1.5, 0.0, 0.0], [0.8, 0.0, 1.0]):
            c = pg.js("p => meshsegViewer.project(p)", point)
            region = pg.js(f"meshsegViewer.regionAt({c[0]}, {c[1]})")
            assert region >= 0
            pg.page.mouse.move(box_["x"] + c[0], box_["y"] + c[1])
            wait_until(pg.page, f"document.querySelector('.ms-info').textContent.startsWith('region{region}')", 30000)
            text = pg.page.inner_text(".ms-info")
            assert f"surface\t{got[region]}" in text
        assert pg.errors == [] and pg.requests == []
    finally:
        pg.close()
    # without surfaces the page has no surface row
    paper = meshseg.segment(v, f)
    pg = Page(browser, _write(tmp_path, "paper.html", v, f, paper))
    try:
        assert pg.js("meshsegViewer.surfaceOf(0)") is None
        assert "surface" not in pg.js("JSON.stringify(meshsegViewer.describe(0))")
    finally:
        pg.close()
