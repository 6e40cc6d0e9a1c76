"""Planar simplification: guarantees, exact cases, the triangulator and its kernel."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from conftest import DATA, flat_icosahedron, grid, small_meshes, subdivided_box
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshseg import read_labels, read_mesh, segment
from meshseg.demo import noisy_icosahedron
from meshseg.polygon_triangulation import loop_area, triangulate_polygon
from meshseg.simplify import douglas_peucker, mesh_noise, simplify

MFCAD = ["0-0-1-2-4-23", "1-7-11-11-14-23", "2-7-10-10-14-23"]

# ---------------------------------------------------------------------------
# Checks


def assert_closed_oriented_manifold(faces):
    """Every undirected edge has exactly two faces, which traverse it in opposite directions."""
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    directed = np.stack([a, b], axis=1)
    assert np.unique(directed, axis=0).shape[0] == directed.shape[0], "a directed edge twice"
    und, cnt = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert np.all(cnt == 2), f"{np.count_nonzero(cnt != 2)} edges without exactly two faces"


def edge_counts_ok_or_border(faces, border_vertices):
    """Edges with one face lie on the border; none has more than two."""
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    und, inv, cnt = np.unique(np.sort(np.stack([a, b], 1), axis=1), axis=0, return_inverse=True,
                              return_counts=True)
    assert cnt.max() <= 2
    one = und[cnt == 1]
    assert np.all(border_vertices[one[:, 0]] & border_vertices[one[:, 1]])


def face_normals(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def assert_normals_agree(res, seg_normals):
    """Every output triangle of a triangulated region faces along the region's normal."""
    n = face_normals(res.vertices, res.faces)
    flat = np.isin(res.labels, np.flatnonzero(res.planar & ~np.isin(np.arange(res.planar.size),
                                                                     res.untriangulable)))
    dots = np.einsum("ij,ij->i", n[flat], seg_normals[res.labels[flat]])
    assert np.all(dots > 0)


def point_triangle_distance(points, tris):
    """(p,) distance of every point to the nearest of the triangles (brute force)."""
    out = np.full(len(points), np.inf)
    for i in range(0, len(points), 64):
        p = points[i:i + 64]
        P = np.repeat(p, len(tris), axis=0)
        T = np.tile(tris, (len(p), 1, 1))
        c = trimesh.triangles.closest_point(T, P)
        d = np.linalg.norm(c - P, axis=1).reshape(len(p), len(tris))
        out[i:i + 64] = d.min(axis=1)
    return out


def hausdorff(v1, f1, v2, f2, n_samples=400, seed=0):
    """Symmetric Hausdorff distance from vertices and surface samples of each mesh."""
    rng = np.random.default_rng(seed)

    def samples(v, f):
        tri = v[f]
        a = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        pick = rng.choice(len(f), size=n_samples, p=a / a.sum())
        r = rng.random((n_samples, 2))
        flip = r.sum(1) > 1
        r[flip] = 1 - r[flip]
        t = tri[pick]
        pts = t[:, 0] + r[:, :1] * (t[:, 1] - t[:, 0]) + r[:, 1:] * (t[:, 2] - t[:, 0])
        return np.vstack([v[np.unique(f)], pts])

    d1 = point_triangle_distance(samples(v1, f1), v2[f2]).max()
    d2 = point_triangle_distance(samples(v2, f2), v1[f1]).max()
    return max(d1, d2)


def self_intersections(v, f):
    """Pairs of triangles sharing no vertex where an edge of one crosses the other."""
    tri = v[f]
    e0 = tri[:, [0, 1, 2]]
    e1 = tri[:, [1, 2, 0]]
    hits = 0
    for i in range(len(f)):
        others = np.flatnonzero(~np.isin(f, f[i]).any(axis=1))
        if others.size == 0:
            continue
        # edges of triangle i against the other triangles, and theirs against i
        for (o, d, t) in ((e0[i][None].repeat(others.size, 0), e1[i][None].repeat(others.size, 0),
                           tri[others]), (e0[others], e1[others], np.repeat(tri[i][None], others.size, 0))):
            for j in range(3):
                if np.any(_segment_hits_triangle(o[:, j], d[:, j], t)):
                    hits += 1
    return hits


def _segment_hits_triangle(p, q, t, eps=1e-12):
    d = q - p
    e1 = t[:, 1] - t[:, 0]
    e2 = t[:, 2] - t[:, 0]
    h = np.cross(d, e2)
    a = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(a) > eps
    a = np.where(ok, a, 1.0)
    s = p - t[:, 0]
    u = np.einsum("ij,ij->i", s, h) / a
    qv = np.cross(s, e1)
    w = np.einsum("ij,ij->i", d, qv) / a
    tt = np.einsum("ij,ij->i", e2, qv) / a
    return ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (tt > eps) & (tt < 1 - eps)


# ---------------------------------------------------------------------------
# Exact cases


def test_subdivided_box_gives_12_triangles_on_8_vertices():
    v, f = subdivided_box(3)
    seg = segment(v, f)
    res = simplify(v, f, seg)
    assert res.faces.shape == (12, 3) and res.vertices.shape == (8, 3)
    assert_closed_oriented_manifold(res.faces)
    assert res.n_regions == 6 and np.unique(res.labels).size == 6
    assert_normals_agree(res, seg.region_normals)
    # the corners are the box's
    np.testing.assert_allclose(np.sort(np.abs(res.vertices), axis=0), np.full((8, 3), [0.5, 1.0, 1.5]),
                               atol=1e-12)
    assert res.max_distance < 1e-12 and res.n_untriangulable == 0


def test_flat_subdivided_icosahedron_gives_20_triangles_on_12_vertices():
    v, f = flat_icosahedron(3)
    res = simplify(v, f)
    assert res.faces.shape == (20, 3) and res.vertices.shape == (12, 3)
    assert_closed_oriented_manifold(res.faces)
    ico = trimesh.creation.icosahedron()
    d = np.linalg.norm(res.vertices[:, None] - ico.vertices[None], axis=2).min(axis=1)
    assert d.max() < 1e-12
    assert self_intersections(res.vertices, res.faces) == 0


def test_noisy_icosahedron_corners_within_sigma():
    # the paper's model, X = 10, seeds 0-19
    clean_v, clean_f = flat_icosahedron(4)
    edges = np.unique(np.sort(np.concatenate([clean_f[:, [0, 1]], clean_f[:, [1, 2]], clean_f[:, [2, 0]]]), 1), axis=0)
    sigma = 0.10 * np.linalg.norm(clean_v[edges[:, 0]] - clean_v[edges[:, 1]], axis=1).mean()
    corners = trimesh.creation.icosahedron().vertices
    for seed in range(20):
        v, f = noisy_icosahedron(seed=seed)
        seg = segment(v, f)
        res = simplify(v, f, seg)
        assert res.faces.shape == (20, 3), seed
        assert res.vertices.shape == (12, 3), seed
        assert_closed_oriented_manifold(res.faces)
        assert_normals_agree(res, seg.region_normals)
        d = np.linalg.norm(res.vertices[:, None] - corners[None], axis=2).min(axis=1)
        assert d.max() <= sigma, (seed, d.max() / sigma)
        assert res.max_vertex_move <= res.tolerance * (1 + 1e-9)


@pytest.mark.parametrize("name", MFCAD)
def test_mfcad_parts_keep_every_planar_face_within_1e6_of_the_diagonal(name):
    m = read_mesh(DATA / f"{name}.off")
    patches = read_labels(DATA / f"{name}.patch.seg")
    res = simplify(m.vertices, m.faces, patches)
    # every B-rep face of these parts is a plane
    assert np.count_nonzero(res.planar) == np.unique(patches).size
    assert res.n_regions == np.unique(patches).size
    assert np.array_equal(np.unique(res.labels), np.unique(patches))
    assert_closed_oriented_manifold(res.faces)
    assert res.faces.shape[0] <= m.faces.shape[0]
    diag = np.linalg.norm(m.vertices.max(0) - m.vertices.min(0))
    assert hausdorff(m.vertices, m.faces, res.vertices, res.faces) <= 1e-6 * diag
    assert self_intersections(res.vertices, res.faces) == 0
    # the segmentation's own regions work as well
    seg = segment(m.vertices, m.faces)
    res2 = simplify(m.vertices, m.faces, seg)
    assert res2.n_regions == seg.n_regions
    assert_closed_oriented_manifold(res2.faces)
    assert_normals_agree(res2, seg.region_normals)


def test_curved_regions_keep_their_triangles_stitched_to_the_planar_ones():
    # a cylinder: the caps are planar, the side is not; a subdivided cap
    # becomes a polygon through the rim vertices the side keeps
    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=48)
    v, f = trimesh.remesh.subdivide(cyl.vertices, cyl.faces)
    seg = segment(v, f, lsc=False)
    res = simplify(v, f, seg)
    assert np.count_nonzero(res.planar) == 2
    assert res.n_regions == seg.n_regions
    assert_closed_oriented_manifold(res.faces)
    assert_normals_agree(res, seg.region_normals)
    side = [r for r in range(seg.n_regions) if not res.planar[r]]
    kept = np.isin(res.labels, side)
    assert np.count_nonzero(kept) == np.count_nonzero(np.isin(seg.labels, side))
    assert res.faces.shape[0] < f.shape[0]
    diag = np.linalg.norm(v.max(0) - v.min(0))
    assert hausdorff(v, f, res.vertices, res.faces, n_samples=200) <= 1e-9 * diag
    assert self_intersections(res.vertices, res.faces) == 0


def test_noisy_box_gives_a_closed_manifold_with_crisp_corners():
    v, f = subdivided_box(4)
    rng = np.random.default_rng(3)
    edge = np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1).mean()
    sigma = 0.05 * edge
    vn = v + rng.normal(0, sigma, v.shape)
    seg = segment(vn, f)
    res = simplify(vn, f, seg)
    assert res.n_regions == seg.n_regions == 6
    assert_closed_oriented_manifold(res.faces)
    assert_normals_agree(res, seg.region_normals)
    assert res.faces.shape == (12, 3)
    truth = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-1, 1) for z in (-1.5, 1.5)])
    d = np.linalg.norm(res.vertices[:, None] - truth[None], axis=2).min(axis=1)
    assert d.max() <= sigma
    assert 0.5 * sigma < res.noise < 2 * sigma


def test_untriangulable_region_keeps_its_triangles_and_is_counted():
    # a flat grid; regions 1 and 2 are two cells each, touching at one
    # vertex (their loops touch themselves there), region 0 the rest
    v, f = grid(np.zeros((6, 6)))
    lab = np.zeros(len(f), dtype=np.int64)
    cell = lambda i, j: [2 * (i * 5 + j), 2 * (i * 5 + j) + 1]  # noqa: E731
    lab[cell(1, 1) + cell(2, 2)] = 1
    lab[cell(1, 2) + cell(2, 1)] = 2
    res = simplify(v, f, lab)
    assert res.planar.tolist() == [True, True, True]
    assert res.untriangulable.tolist() == [1, 2]
    assert res.n_regions == 3
    for r in (1, 2):
        kept = res.labels == r
        assert np.count_nonzero(kept) == 4
        got = sorted(map(tuple, res.vertices[res.faces[kept]].reshape(-1, 3).tolist()))
        assert got == sorted(map(tuple, v[f[lab == r]].reshape(-1, 3).tolist()))
    border = np.zeros(len(res.vertices), dtype=bool)
    border[(res.vertices[:, 0] % 5 == 0) | (res.vertices[:, 1] % 5 == 0)] = True
    edge_counts_ok_or_border(res.faces, border)
    area = lambda vv, ff: 0.5 * np.linalg.norm(np.cross(vv[ff[:, 1]] - vv[ff[:, 0]], vv[ff[:, 2]] - vv[ff[:, 0]]), axis=1).sum()  # noqa: E731,E501
    assert area(res.vertices, res.faces) == pytest.approx(25.0)
    assert res.faces.shape[0] < f.shape[0]


def test_arguments_are_checked():
    v, f = subdivided_box(1)
    with pytest.raises(ValueError, match="tolerance"):
        simplify(v, f, tolerance=-1.0)
    with pytest.raises(TypeError, match="tolerance"):
        simplify(v, f, tolerance="1")
    with pytest.raises(TypeError, match="labels=None"):
        simplify(v, f, np.zeros(len(f), int), region_angle=20.0)
    with pytest.raises(ValueError):
        simplify(v, f, np.zeros(len(f) + 1, int))


def test_input_is_not_modified():
    v, f = subdivided_box(2)
    v0, f0 = v.copy(), f.copy()
    simplify(v, f)
    assert np.array_equal(v, v0) and np.array_equal(f, f0)


def test_mesh_noise_measures_the_noise_of_a_plane():
    v, f = grid(np.zeros((40, 40)))
    rng = np.random.default_rng(0)
    v = v + rng.normal(0, 0.03, v.shape)
    est = mesh_noise(v, f, np.zeros(len(f), int))
    assert 0.8 * 0.03 < est < 1.25 * 0.03
    assert mesh_noise(*grid(np.zeros((10, 10))), np.zeros(162, int)) == 0.0


# ---------------------------------------------------------------------------
# The triangulator


@st.composite
def polygons_with_holes(draw):
    """A star-shaped outer loop (counter-clockwise) around the origin, with
    0-3 clockwise convex holes inside the unit disc and now and then collinear extra
    points on edges (which earcut drops and the module puts back)."""
    k = draw(st.integers(3, 24))
    ang = np.sort(np.array(draw(st.lists(st.floats(0, 2 * math.pi, allow_nan=False), min_size=k, max_size=k,
                                         unique=True))))
    if np.any(np.diff(np.concatenate([ang, [ang[0] + 2 * math.pi]])) < 1e-3) or k < 3:
        ang = np.linspace(0, 2 * math.pi, k, endpoint=False)
    rad = np.array(draw(st.lists(st.floats(2.0, 3.0), min_size=k, max_size=k)))
    # gaps of at most 120 degrees keep the disc of radius 1 inside the loop
    if np.any(np.diff(np.concatenate([ang, [ang[0] + 2 * math.pi]])) > 2 * math.pi / 3):
        ang = np.linspace(0, 2 * math.pi, k, endpoint=False)
    outer = np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)
    loops = [outer]
    n_holes = draw(st.integers(0, 3))
    for h in range(n_holes):
        # jittered centres: exactly collinear vertices of different loops make
        # earcut return a zero-area triangle, which the module refuses
        t0 = 2 * math.pi * h / 3 + draw(st.floats(0.0, 0.3))
        c = (0.55 + 0.05 * h) * np.array([math.cos(t0), math.sin(t0)])
        m = draw(st.integers(3, 7))
        r = draw(st.floats(0.05, 0.25))
        a0 = draw(st.floats(0, 2 * math.pi))
        t = a0 - 2 * math.pi * np.arange(m) / m  # clockwise
        loops.append(c + r * np.stack([np.cos(t), np.sin(t)], 1))
    out = []
    for lp in loops:
        if draw(st.booleans()):
            i = draw(st.integers(0, len(lp) - 1))
            mid = 0.5 * (lp[i] + lp[(i + 1) % len(lp)])
            lp = np.insert(lp, i + 1, mid, axis=0)
        out.append(lp)
    return out


def _inside(pt, loop):
    x, y = pt
    inside = False
    n = len(loop)
    for i in range(n):
        (x1, y1), (x2, y2) = loop[i], loop[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(polygons_with_holes())
def test_polygon_triangulation_covers_the_polygon_exactly(loops):
    pts = np.vstack(loops)
    ends = np.cumsum([len(lp) for lp in loops])
    tri = triangulate_polygon(pts, ends)
    assert tri is not None
    area = sum(loop_area(lp) for lp in loops)
    u, w = pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]
    ta = 0.5 * (u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])
    assert np.all(ta > 0)
    assert ta.sum() == pytest.approx(area, rel=1e-9)
    assert set(tri.ravel().tolist()) == set(range(len(pts)))
    for c in pts[tri].mean(axis=1):
        assert _inside(c, loops[0]) and not any(_inside(c, h) for h in loops[1:])
    # every loop edge is a triangle edge in the loop's direction (no T-junction)
    directed = {(int(a), int(b)) for t in tri for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    s = 0
    for e in ends:
        for i in range(s, e):
            assert (i, s + (i - s + 1) % (e - s)) in directed
        s = e


def test_polygon_triangulation_refuses_bad_loops():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert triangulate_polygon(sq[::-1], [4]) is None  # clockwise outer loop
    bow = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float)
    assert triangulate_polygon(bow, [4]) is None  # crossing edges
    touch = np.array([[0, 0], [2, 0], [2, 2], [1, 0], [0, 2]], float)
    assert triangulate_polygon(touch, [5]) is None  # a vertex on another edge
    rep = np.array([[0, 0], [2, 0], [1, 1], [2, 2], [0, 2], [1, 1]], float)
    assert triangulate_polygon(rep, [6]) is None  # a repeated vertex
    assert triangulate_polygon(sq[:2], [2]) is None
    out_hole = np.vstack([sq * 4, [[5, 5], [5, 6], [6, 6], [6, 5]]])
    assert triangulate_polygon(out_hole, [4, 8]) is None  # a hole outside the area


# ---------------------------------------------------------------------------
# The Douglas-Peucker kernel against a plain recursive one


def _dp_reference(points, ids, tol, forced):
    keep = set(forced) | {0, len(ids) - 1}

    def rec(i, j):
        if j - i < 2:
            return
        a, b = points[ids[i]], points[ids[j]]
        d = b - a
        best, bp = -1.0, -1
        for p in range(i + 1, j):
            x = points[ids[p]] - a
            t = 0.0 if d @ d == 0 else min(1.0, max(0.0, (x @ d) / (d @ d)))
            dist = float(np.sum((x - t * d) ** 2))
            if dist > best:
                best, bp = dist, p
        if best > tol * tol:
            keep.add(bp)
            rec(i, bp)
            rec(bp, j)

    cuts = sorted(keep)
    for i, j in zip(cuts[:-1], cuts[1:]):
        rec(i, j)
    return keep


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.floats(0.0, 0.5))
def test_douglas_peucker_kernel_equals_the_recursive_rule(seed, nseq, tol):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(60, 3)).round(1)  # ties and repeated points
    lens = rng.integers(1, 12, nseq)
    off = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    verts = rng.integers(0, 60, off[-1]).astype(np.int64)
    forced = rng.random(off[-1]) < 0.1
    tols = np.full(nseq, tol) * rng.integers(0, 3, nseq)
    got = douglas_peucker(pts, off, verts, tols, forced.copy())
    for c in range(nseq):
        s, e = off[c], off[c + 1]
        if e - s < 2:
            assert got[s:e].tolist() == forced[s:e].tolist()
            continue
        ref = _dp_reference(pts, verts[s:e], tols[c], np.flatnonzero(forced[s:e]).tolist())
        assert set(np.flatnonzero(got[s:e]).tolist()) == ref


# ---------------------------------------------------------------------------
# The plane-fit kernels against plain numpy


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_region_moment_kernels_equal_numpy(seed, k):
    from meshseg.geometry import face_geometry
    from meshseg.planar_regions import _region_max_distance, _region_moments

    rng = np.random.default_rng(seed)
    v = rng.normal(size=(30, 3))
    f = rng.integers(0, 30, (40, 3)).astype(np.int64)
    lab = rng.integers(0, k, 40).astype(np.int64)
    normals, areas, _ = face_geometry(v, f)
    origin = v.mean(0)
    area, s1, s2, ns = _region_moments(v, f, lab, areas, normals, origin, k)
    for r in range(k):
        sel = lab == r
        x = v[f[sel]] - origin  # (t, 3, 3)
        w = np.repeat(areas[sel] / 3, 3)
        pts = x.reshape(-1, 3)
        np.testing.assert_allclose(area[r], areas[sel].sum(), atol=1e-12)
        np.testing.assert_allclose(s1[r], (w[:, None] * pts).sum(0), atol=1e-12)
        np.testing.assert_allclose(s2[r], (w[:, None, None] * pts[:, :, None] * pts[:, None, :]).sum(0),
                                   atol=1e-12)
        np.testing.assert_allclose(ns[r], (areas[sel, None] * normals[sel]).sum(0), atol=1e-12)
    n = rng.normal(size=(k, 3))
    d = rng.normal(size=k)
    got, sq = _region_max_distance(v, f, lab, n, d, areas, k)
    for r in range(k):
        sel = f[lab == r].ravel()
        dist = np.abs(v[sel] @ n[r] - d[r])
        assert got[r] == pytest.approx(dist.max() if sel.size else 0.0, abs=1e-12)
        w = np.repeat(areas[lab == r] / 3, 3)
        assert sq[r] == pytest.approx(float((w * dist**2).sum()), abs=1e-12)


# ---------------------------------------------------------------------------
# Command line and files, read back


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".stl", ".glb"])
def test_cli_simplify_writes_a_mesh_that_reads_back(capsys, tmp_path, suffix):
    from meshseg.cli import main

    src = DATA / "1-7-11-11-14-23.off"
    m = read_mesh(src)
    seg = segment(m.vertices, m.faces)
    ref = simplify(m.vertices, m.faces, seg)
    out = tmp_path / f"part{suffix}"
    code = main(["simplify", str(src), "-o", str(out)])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert f"{m.n_faces:,} -> {ref.faces.shape[0]:,} triangles" in text
    assert f"{ref.n_regions:,} regions" in text and f"wrote {out}" in text
    back = read_mesh(out)
    assert back.n_faces == ref.faces.shape[0]
    assert_closed_oriented_manifold(back.faces)
    np.testing.assert_allclose(np.sort(back.vertices, axis=0), np.sort(ref.vertices, axis=0), atol=1e-6)
    if suffix == ".ply":
        ply = trimesh.load(out, process=False)
        colors = ply.visual.face_colors
        for r in np.unique(ref.labels):
            assert np.unique(colors[ref.labels == r], axis=0).shape[0] == 1
    # existing output is kept without --force
    code = main(["simplify", str(src), "-o", str(out)])
    _, err = capsys.readouterr()
    assert code == 1 and "already exists" in err


def test_cli_simplify_options_and_errors(capsys, tmp_path):
    from meshseg.cli import main

    v, f = subdivided_box(2)
    src = tmp_path / "box.ply"
    trimesh.Trimesh(v, f, process=False).export(src)
    out = tmp_path / "box.simple.obj"
    code = main(["simplify", str(src), "-o", str(out), "--tolerance", "0.001", "--region-angle", "20"])
    text, err = capsys.readouterr()
    assert code == 0, err
    assert "192 -> 12 triangles (8 vertices), 6 regions (6 planar)" in text
    assert "tolerance 0.001" in text
    code = main(["simplify", str(src), "-o", str(tmp_path / "x.xyz")])
    _, err = capsys.readouterr()
    assert code == 1 and "unsupported output format '.xyz'" in err
    code = main(["simplify", str(src), "-o", str(out), "--force", "--tolerance", "-1"])
    _, err = capsys.readouterr()
    assert code == 2 and "--tolerance" in err


def test_segment_format_simplified_writes_stem_simplified_ply(capsys, tmp_path):
    from meshseg.cli import main

    src = DATA / "nut.ply"
    m = read_mesh(src)
    ref = simplify(m.vertices, m.faces, segment(m.vertices, m.faces))
    code = main(["segment", str(src), "-o", str(tmp_path), "--format", "simplified"])
    _, err = capsys.readouterr()
    assert code == 0, err
    back = read_mesh(tmp_path / "nut.simplified.ply")
    assert back.n_faces == ref.faces.shape[0] < m.n_faces
    assert_closed_oriented_manifold(back.faces)
    np.testing.assert_allclose(back.vertices, ref.vertices)


# ---------------------------------------------------------------------------
# Any input


def _is_closed_oriented_manifold(f):
    if len(f) == 0 or np.any(f[:, 0] == f[:, 1]) or np.any(f[:, 1] == f[:, 2]) or np.any(f[:, 0] == f[:, 2]):
        return False
    d = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    if np.unique(d, axis=0).shape[0] != d.shape[0]:
        return False
    _, cnt = np.unique(np.sort(d, axis=1), axis=0, return_counts=True)
    return bool(np.all(cnt == 2))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_meshes(), st.integers(0, 2**32 - 1), st.sampled_from([None, 0.0, 0.01, 0.3]))
def test_simplify_any_mesh_keeps_every_region_and_closedness(mesh, seed, tol):
    v, f = mesh
    rng = np.random.default_rng(seed)
    lab = segment(v, f).labels if rng.random() < 0.5 else rng.integers(0, 4, len(f))
    res = simplify(v, f, lab, tolerance=tol)
    assert set(np.unique(res.labels)) == set(np.unique(lab))
    assert res.faces.min() >= 0 and res.faces.max() < len(res.vertices)
    assert res.max_vertex_move <= res.tolerance * (1 + 1e-9) + 1e-15
    if _is_closed_oriented_manifold(f):
        assert _is_closed_oriented_manifold(res.faces)
    # regions that kept their triangles kept all of them, unmoved
    kept = [r for r in np.unique(lab) if not res.planar[r] or r in res.untriangulable]
    for r in kept:
        a = np.sort(np.sort(v[f[lab == r]], axis=1).reshape(-1, 9), axis=0)
        b = np.sort(np.sort(res.vertices[res.faces[res.labels == r]], axis=1).reshape(-1, 9), axis=0)
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("scale", [1e-300, 3.7, 1e300])
@pytest.mark.parametrize("project", ["planes", "surfaces"])
def test_simplify_is_scale_invariant(scale, project):
    import warnings

    import trimesh

    box = trimesh.creation.box(extents=(2.0, 3.0, 4.0)).subdivide().subdivide()
    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=24)
    cyl.vertices[:, 0] += 5.0
    both = trimesh.util.concatenate([box, cyl])
    v = np.asarray(both.vertices, float)
    v = v + np.random.default_rng(0).normal(scale=1e-3, size=v.shape)
    f = np.asarray(both.faces)
    base = simplify(v, f, project=project)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = simplify(v * scale, f, project=project)
    assert np.array_equal(got.faces, base.faces) and np.array_equal(got.labels, base.labels)
    np.testing.assert_allclose(got.vertices, base.vertices * scale, rtol=1e-9, atol=1e-9 * 10.0 * scale)
    for name in ("tolerance", "noise", "max_vertex_move", "max_plane_distance", "max_distance"):
        assert getattr(got, name) == pytest.approx(getattr(base, name) * scale, rel=1e-6, abs=1e-12 * scale), name
