"""Stage 3 (boundary trimming) and the boundary network."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from conftest import subdivided_box
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from meshseg.adjacency import build_topology
from meshseg.boundary_trimming import (
    boundary_network,
    boundary_vertex_angles,
    segment_vertices,
    trim_boundaries,
)
from meshseg.labels import relabel_first_appearance, split_connected
from meshseg.metrics import rand_index_error

# ---------------------------------------------------------------------------
# Meshes


def grid(nx, ny, z=None):
    """Flat (nx x ny)-cell grid, each cell split by its (i, j)-(i+1, j+1) diagonal.

    Returns vertices, faces and per face ``(i, j, t)``: its cell and which
    half (0: below the diagonal, 1: above).
    """
    xs, ys = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    zs = np.zeros(xs.size) if z is None else z
    v = np.c_[xs.ravel(), ys.ravel(), zs].astype(float)
    faces, cells = [], []
    for i in range(nx):
        for j in range(ny):
            a, b = i * (ny + 1) + j, (i + 1) * (ny + 1) + j
            c, d = b + 1, a + 1
            faces += [[a, b, c], [a, c, d]]
            cells += [(i, j, 0), (i, j, 1)]
    return v, np.array(faces, dtype=np.int64), np.array(cells)


def face_of(cells, i, j, t):
    return int(np.flatnonzero((cells[:, 0] == i) & (cells[:, 1] == j) & (cells[:, 2] == t))[0])


def same_partition(a, b):
    return np.array_equal(relabel_first_appearance(a), relabel_first_appearance(b))


def n_regions(labels):
    return int(np.unique(labels).size)


def connected(labels, faces, n):
    pairs = build_topology(faces, n).face_pairs
    return n_regions(split_connected(labels, pairs)) == n_regions(labels)


@pytest.fixture(scope="module")
def plane():
    """20 x 10 grid split by the straight line y = 5: region 0 below, 1 above."""
    v, f, cells = grid(20, 10)
    return v, f, cells, (cells[:, 1] >= 5).astype(np.int64)


# ---------------------------------------------------------------------------
# Constructed cases


@pytest.mark.parametrize("bump", [[(10, 5, 0)], [(10, 5, 0), (10, 5, 1)], [(10, 4, 1)]],
                         ids=["one-triangle", "two-triangles", "dent"])
def test_small_bump_is_straightened(plane, bump):
    v, f, cells, base = plane
    lab = base.copy()
    for i, j, t in bump:
        lab[face_of(cells, i, j, t)] = 1 - lab[face_of(cells, i, j, t)]
    out = trim_boundaries(v, f, lab)
    assert same_partition(out, base)  # the bump's triangles changed side, nothing else


@pytest.mark.parametrize("width", [4, 6])
def test_tooth_wider_than_trim_order_is_kept(plane, width):
    v, f, cells, base = plane
    lab = base.copy()
    tooth = (cells[:, 0] >= 8) & (cells[:, 0] < 8 + width) & (cells[:, 1] == 5)
    lab[tooth] = 0
    assert same_partition(trim_boundaries(v, f, lab, trim_order=3), lab)


def test_l_shaped_corner_is_kept():
    v, f, cells = grid(20, 10)
    lab = ((cells[:, 0] >= 10) & (cells[:, 1] >= 5)).astype(np.int64)
    assert same_partition(trim_boundaries(v, f, lab), lab)


@pytest.mark.parametrize("notch", [[(10, 5, 0)], [(10, 5, 0), (10, 5, 1)]], ids=["1", "2"])
def test_tiny_region_in_a_notch_is_absorbed(plane, notch):
    v, f, cells, base = plane
    lab = base.copy()
    for i, j, t in notch:
        lab[face_of(cells, i, j, t)] = 2
    out = trim_boundaries(v, f, lab)
    assert n_regions(out) == 2
    assert same_partition(out, base)


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5, 6])
def test_island_of_up_to_six_triangles_is_absorbed(k):
    v, f, cells = grid(12, 12)
    centre = 6 * 13 + 6  # vertex (6, 6)
    star = np.flatnonzero((f == centre).any(axis=1))
    c = v[f[star]].mean(axis=1) - v[centre]
    star = star[np.argsort(np.arctan2(c[:, 1], c[:, 0]))]  # consecutive: edge-connected
    lab = np.zeros(len(f), dtype=np.int64)
    lab[star[:k]] = 1
    assert connected(lab, f, len(v))
    out = trim_boundaries(v, f, lab)
    assert n_regions(out) == 1


def test_island_eight_edges_across_is_kept():
    v, f, cells = grid(20, 20)
    lab = ((cells[:, 0] >= 6) & (cells[:, 0] < 14) & (cells[:, 1] >= 6) & (cells[:, 1] < 14)).astype(
        np.int64
    )
    assert same_partition(trim_boundaries(v, f, lab), lab)


def test_bump_with_a_junction_inside_the_detour_is_left_alone(plane):
    v, f, cells, base = plane
    lab = base.copy()
    bump = face_of(cells, 10, 5, 0)  # apex at vertex (11, 6)
    lab[bump] = 0
    # A third region whose corner is the bump's apex (not reaching the top,
    # so region 1 stays connected around it).
    third = (cells[:, 0] >= 11) & (cells[:, 0] < 15) & (cells[:, 1] >= 6) & (cells[:, 1] < 9)
    lab[third] = 2
    assert connected(lab, f, len(v))
    out = trim_boundaries(v, f, lab)
    assert same_partition(out, lab)
    # Without the junction the same bump goes.
    lab2 = base.copy()
    lab2[bump] = 0
    assert same_partition(trim_boundaries(v, f, lab2), base)


# ---------------------------------------------------------------------------
# ABV and segment-vertices by hand


def _roof(a_deg):
    """Rectangle 4 x 2 whose bottom side is a roof of slope `a_deg`."""
    a = math.tan(math.radians(a_deg))
    return np.array(
        [[0, 0, 0], [1, a, 0], [2, 2 * a, 0], [3, a, 0], [4, 0, 0], [4, 2, 0], [2, 2, 0], [0, 2, 0]],
        dtype=float,
    )


def test_abv_of_known_polygon():
    p = _roof(6.0)
    corner = 90.0 - 6.0  # the roof rises 6 deg towards the vertical side
    expected = [corner, 180.0, 180.0 - 12.0, 180.0, corner, 90.0, 180.0, 90.0]
    np.testing.assert_allclose(boundary_vertex_angles(p), expected, atol=1e-9)


def test_segment_vertices_of_known_polygon():
    # Roof peak 12 deg from straight: once (1, a) and (3, a) are removed
    # (ABV 180), its ABV is recomputed from (0, 0) and (4, 0): still 168.
    keep = segment_vertices(_roof(6.0), trim_angle=15.0)
    assert keep.tolist() == [True, False, False, False, True, True, False, True]
    # Peak 16 deg from straight: stays.
    keep = segment_vertices(_roof(8.0), trim_angle=15.0)
    assert keep.tolist() == [True, False, True, False, True, True, False, True]
    # A fixed vertex is never removed.
    fixed = np.zeros(8, dtype=bool)
    fixed[6] = True
    keep = segment_vertices(_roof(6.0), fixed, trim_angle=15.0)
    assert keep.tolist() == [True, False, False, False, True, True, True, True]


def test_segment_vertices_recompute_from_remaining_neighbours():
    # p1 and p2 each turn by 12 deg (ABV 168, removable); equal, so p1 (lower
    # index) goes first. Then p2 is seen from p0: the chord p0-p2 points at
    # 6 deg, p2-p3 at 24 deg, ABV 162: it stays.
    t = math.radians(12.0)
    p = np.array([[0, 0, 0], [1, 0, 0], [1 + math.cos(t), math.sin(t), 0],
                  [1 + math.cos(t) + math.cos(2 * t), math.sin(t) + math.sin(2 * t), 0],
                  [1, 3, 0]], dtype=float)
    np.testing.assert_allclose(boundary_vertex_angles(p)[1:3], [168.0, 168.0], atol=1e-9)
    keep = segment_vertices(p, trim_angle=15.0)
    assert keep.tolist() == [True, False, True, True, True]


def test_a_loop_keeps_at_least_three_vertices():
    p = np.c_[np.arange(6.0), np.zeros(6), np.zeros(6)]
    p[5, 1] = 1e-3  # nearly flat: every ABV is within 15 deg of 180 or 0
    assert segment_vertices(p, trim_angle=179.0).sum() == 3


# ---------------------------------------------------------------------------
# The paper's experiments


def _noisy(v, f, x, seed):
    dm = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2).mean()
    return v + np.random.default_rng(seed).normal(0.0, x / 100.0 * dm, v.shape)


def _stage2_labels(v, f):
    """Stage-2 labels with the paper's parameters (LSC on, 20, 30)."""
    try:
        from meshseg.pipeline import segment
    except ImportError:
        segment = None
    if segment is not None:
        return segment(v, f, tri_angle=20.0, lsc=True, region_angle=30.0, trim_angle=None).labels
    from meshseg.geometry import face_geometry
    from meshseg.region_merging import region_merging_kernel
    from meshseg.triangle_merging import merge_triangles

    normals, areas, _ = face_geometry(v, f)
    pairs = build_topology(f, len(v)).face_pairs
    h = region_merging_kernel(merge_triangles(v, f), pairs, normals, areas,
                              np.zeros(len(f), bool), False)
    return h.labels_at(30.0)


def _flat_icosahedron():
    m = trimesh.creation.icosahedron()
    v, f, truth = m.vertices, m.faces, np.arange(20)
    for _ in range(4):
        v, f, index = trimesh.remesh.subdivide(v, f, return_index=True)
        t = np.empty(len(f), dtype=np.int64)
        for old, new in index.items():
            t[new] = truth[old]
        truth = t
    return np.asarray(v, float), np.asarray(f, np.int64), truth


def test_paper_icosahedron_x10():
    v0, f, truth = _flat_icosahedron()
    assert len(f) == 5120 and len(v0) == 2562
    counts, errors = [], []
    for seed in range(20):
        v = _noisy(v0, f, 10, seed)
        out = trim_boundaries(v, f, _stage2_labels(v, f), trim_angle=15.0, trim_order=3)
        counts.append(n_regions(out))
        errors.append(rand_index_error(v, f, out, truth))
    assert sum(c == 20 for c in counts) >= 18, counts
    assert max(counts) <= 22, counts
    assert max(errors) <= 0.005, errors


def test_noisy_box_gives_six_regions():
    v0, f = subdivided_box(5, extents=(1.0, 1.0, 1.0))
    assert len(f) == 12288
    counts = [n_regions(trim_boundaries(v, f, _stage2_labels(v, f)))
              for v in (_noisy(v0, f, 10, seed) for seed in range(5))]
    assert sum(c == 6 for c in counts) >= 4, counts


def test_coarse_solids_keep_their_faces():
    # Every face of these is "small" (within 3 edges of a vertex), but so
    # are all its neighbours, so none is absorbed; boundaries are straight.
    box = trimesh.creation.box()
    _, sides = np.unique(np.round(box.face_normals, 6), axis=0, return_inverse=True)
    ico = trimesh.creation.icosahedron()
    for m, lab in ((box, sides.reshape(-1)), (ico, np.arange(20))):
        assert same_partition(trim_boundaries(m.vertices, m.faces, lab), lab)


# ---------------------------------------------------------------------------
# Boundary network


def test_network_of_straight_boundary(plane):
    v, f, cells, base = plane
    net = boundary_network(v, f, base)
    assert net.region_pairs.tolist() == [[0, 1]]
    np.testing.assert_allclose(net.pair_lengths, [20.0])
    np.testing.assert_allclose(net.border_lengths, [30.0, 30.0])
    (c,) = net.chains_between(1, 0)
    path = net.chain(c)
    pts = v[path]
    assert np.all(pts[:, 1] == 5.0) and sorted(pts[:, 0]) == list(range(21))
    assert not net.chain_closed[c]
    # A straight chain simplifies to its two ends, which are junctions (border).
    seg = net.chain_segment_vertices(c)
    assert sorted(v[seg][:, 0].tolist()) == [0.0, 20.0]
    assert set(seg.tolist()) <= set(net.junctions.tolist())
    assert set(net.junctions.tolist()) == {5, 20 * 11 + 5}
    # Border chains simplify to the rectangle's corners plus the junctions.
    corners = set()
    for i in np.flatnonzero(net.chain_regions[:, 0] == -1):
        corners |= {tuple(p[:2]) for p in v[net.chain_segment_vertices(i)]}
    assert corners == {(0, 0), (20, 0), (20, 10), (0, 10), (0, 5), (20, 5)}
    lines = net.polylines(v)
    assert len(lines) == net.n_chains and all(p.shape[1] == 3 for p in lines)
    np.testing.assert_allclose(
        [np.linalg.norm(np.diff(p, axis=0), axis=1).sum() for p in lines], net.chain_lengths
    )


def test_network_island_and_junction(plane):
    v, f, cells, base = plane
    lab = base.copy()
    island = (cells[:, 0] >= 2) & (cells[:, 0] < 5) & (cells[:, 1] >= 1) & (cells[:, 1] < 3)
    lab[island] = 2
    lab[face_of(cells, 10, 5, 0)] = 3  # a triangle on the line: two junctions
    net = boundary_network(v, f, lab)
    assert net.region_pairs.tolist() == [[0, 1], [0, 2], [0, 3], [1, 3]]
    np.testing.assert_allclose(net.pair_lengths, [19.0, 10.0, 1.0, 1 + math.sqrt(2)])
    (c,) = net.chains_between(0, 2)
    assert net.chain_closed[c]
    loop = net.chain(c)
    assert loop[0] == loop[-1] and len(loop) == 11
    assert len(net.chain_segment_vertices(c)) == 5  # 4 corners, first repeated
    j = {tuple(p[:2]) for p in v[net.junctions]}
    assert {(10, 5), (11, 5)} <= j


def test_network_without_boundaries():
    v, f, _ = grid(3, 3)
    net = boundary_network(v, f, np.zeros(len(f), dtype=np.int64))
    assert net.region_pairs.shape == (0, 2) and net.pair_lengths.shape == (0,)
    assert net.n_chains == 1 and net.chain_closed[0]
    np.testing.assert_allclose(net.border_lengths, [12.0])


# ---------------------------------------------------------------------------
# Properties


@st.composite
def labelled_grids(draw):
    nx = draw(st.integers(4, 9))
    ny = draw(st.integers(4, 9))
    seed = draw(st.integers(0, 2**32 - 1))
    k = draw(st.integers(1, 8))
    rng = np.random.default_rng(seed)
    z = rng.normal(0.0, draw(st.sampled_from([0.0, 0.05, 0.3])), (nx + 1) * (ny + 1))
    v, f, _ = grid(nx, ny, z)
    centres = rng.uniform(0, [nx, ny], (k, 2))
    c = v[f].mean(axis=1)[:, :2]
    lab = np.argmin(((c[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)
    lab = split_connected(lab, build_topology(f, len(v)).face_pairs)
    return v, f, lab, rng.permutation(len(f))


def _inner_length(v, f, lab):
    net = boundary_network(v, f, lab)
    return float(net.pair_lengths.sum())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(labelled_grids(), st.sampled_from([10.0, 15.0, 25.0]), st.integers(1, 3))
def test_trimming_invariants(case, angle, order):
    v, f, lab, perm = case
    out = trim_boundaries(v, f, lab, trim_angle=angle, trim_order=order)
    assert out.shape == lab.shape and out.dtype == np.int64
    assert np.array_equal(out, relabel_first_appearance(out))  # 0..k-1 by first appearance
    assert n_regions(out) <= n_regions(lab)
    assert connected(out, f, len(v))
    assert _inner_length(v, f, out) <= _inner_length(v, f, lab) + 1e-9
    again = trim_boundaries(v, f, lab.copy(), trim_angle=angle, trim_order=order)
    assert np.array_equal(out, again)
    permuted = trim_boundaries(v, f[perm], lab[perm], trim_angle=angle, trim_order=order)
    assert same_partition(permuted, out[perm])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(labelled_grids(), st.booleans())
def test_network_lengths_and_pairs_match_the_edges(case, every_face):
    # Region pairs, shared lengths and border lengths against a plain walk
    # over the edges; one region per face makes every edge a boundary edge.
    v, f, lab, _ = case
    if every_face:
        lab = np.arange(len(f))
    net = boundary_network(v, f, lab)
    faces_of = {}
    for i, face in enumerate(f.tolist()):
        for k in range(3):
            a, b = face[k], face[(k + 1) % 3]
            faces_of.setdefault((min(a, b), max(a, b)), []).append(i)
    shared, border = {}, {}
    for (a, b), fs in faces_of.items():
        length = float(np.linalg.norm(v[a] - v[b]))
        if len(fs) == 1:
            border[int(lab[fs[0]])] = border.get(int(lab[fs[0]]), 0.0) + length
        elif lab[fs[0]] != lab[fs[1]]:
            key = (int(min(lab[fs[0]], lab[fs[1]])), int(max(lab[fs[0]], lab[fs[1]])))
            shared[key] = shared.get(key, 0.0) + length
    assert sorted(shared) == [tuple(p) for p in net.region_pairs.tolist()]
    for (a, b), length in zip(net.region_pairs.tolist(), net.pair_lengths.tolist()):
        assert length == pytest.approx(shared[(a, b)], rel=1e-12)
    for r in range(net.n_regions):
        assert net.border_lengths[r] == pytest.approx(border.get(r, 0.0), rel=1e-12, abs=1e-12)


def test_inputs_are_not_modified_and_topology_is_reused(plane):
    v, f, cells, base = plane
    lab = base.copy()
    lab[face_of(cells, 10, 5, 0)] = 0
    before = (v.copy(), f.copy(), lab.copy())
    topo = build_topology(f, len(v))
    out = trim_boundaries(v, f, lab, topology=topo)
    assert np.array_equal(out, trim_boundaries(v, f, lab))
    for a, b in zip(before, (v, f, lab)):
        assert np.array_equal(a, b)
    out[0] = 5  # writeable


def test_errors(plane):
    v, f, cells, base = plane
    with pytest.raises(ValueError, match="trim_angle"):
        trim_boundaries(v, f, base, trim_angle=0.0)
    with pytest.raises(ValueError, match="trim_order"):
        trim_boundaries(v, f, base, trim_order=0)
    with pytest.raises(ValueError, match="labels"):
        trim_boundaries(v, f, base[:-1])
    with pytest.raises(ValueError, match="topology"):
        trim_boundaries(v, f, base, topology=build_topology(f[:-1], len(v)))
    with pytest.raises(ValueError, match="points"):
        segment_vertices(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="fixed"):
        segment_vertices(np.eye(3), np.zeros(2, dtype=bool))


@pytest.mark.parametrize("sections", [32, 64, 128])
def test_cylinder_caps_are_not_noise(sections):
    # Every vertex of a cap fan is within two edges of the rim, so the hop
    # criterion alone would call the cap a noisy island; it has far more
    # triangles than a noisy part and must stay.
    import trimesh

    from meshseg import segment

    cyl = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=sections)
    seg = segment(cyl.vertices, cyl.faces, lsc=False)
    assert seg.stage_region_counts["region_merging"] == 3
    assert seg.n_regions == 3
    caps = np.abs(np.asarray(cyl.face_normals)[:, 2]) > 0.99
    for region in range(3):
        in_region = seg.labels == region
        assert caps[in_region].all() or not caps[in_region].any()


@pytest.mark.parametrize("stem", ["0-0-1-2-4-23", "1-7-11-11-14-23", "2-7-10-10-14-23"])
def test_clean_cad_patches_are_kept(stem):
    # Coarse CAD tessellations: every patch is within N edges of its own
    # boundary, yet none of them is noise. Trimming the true partition
    # changes nothing, and the whole pipeline recovers it.
    from pathlib import Path

    from meshseg import read_labels, read_mesh, segment

    data = Path(__file__).parent / "data"
    mesh = read_mesh(data / f"{stem}.off")
    truth = relabel_first_appearance(read_labels(data / f"{stem}.patch.seg"))
    got = trim_boundaries(mesh.vertices, mesh.faces, truth)
    np.testing.assert_array_equal(got, truth)
    for lsc in (True, False):
        seg = segment(mesh.vertices, mesh.faces, lsc=lsc, region_angle=20.0)
        np.testing.assert_array_equal(seg.labels, truth)


# ---------------------------------------------------------------------------
# Noisy and clean regions (the noise verdict that gates trimming)


def _noise_flags(v, f, lab):
    from meshseg import boundary_trimming as bt
    from meshseg.geometry import face_geometry

    topo = build_topology(f, len(v))
    n, _, dg = face_geometry(v, f)
    states = bt._face_states(lab, bt._corner_sums(v, topo.faces), topo.face_edges,
                             topo.edge_face_offsets, topo.edge_faces, n, dg, bt.COS_NOISE)
    return bt._noise_kernel(lab, states, int(lab.max()) + 1), states, topo, n, dg


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(labelled_grids())
def test_noise_verdict_matches_the_definition(case):
    import naive
    from meshseg.geometry import face_geometry

    v, f, lab, _ = case
    n, _, dg = face_geometry(v, f)
    got, _, _, _, _ = _noise_flags(v, f, lab)
    np.testing.assert_array_equal(got, naive.noisy_regions(v, f, lab, n, dg))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(labelled_grids(), st.integers(0, 2**32 - 1))
def test_noise_states_refreshed_at_dirty_vertices_equal_fresh_ones(case, seed):
    # Between passes only the faces at vertices of moved faces are judged
    # again; that must give what judging every face gives.
    from meshseg import boundary_trimming as bt

    v, f, lab, _ = case
    _, states, topo, n, dg = _noise_flags(v, f, lab)
    rng = np.random.default_rng(seed)
    moved = rng.choice(len(f), size=max(1, len(f) // 10), replace=False)
    lab2 = lab.copy()
    lab2[moved] = rng.integers(0, lab.max() + 1, moved.size)
    dirty = np.zeros(len(v), dtype=bool)
    dirty[f[moved].ravel()] = True
    csum = bt._corner_sums(v, topo.faces)
    args = (csum, topo.face_edges, topo.edge_face_offsets, topo.edge_faces, n, dg, bt.COS_NOISE)
    bt._refresh_states(dirty, topo.vertex_face_offsets, topo.vertex_faces, states, lab2, *args)
    np.testing.assert_array_equal(states, bt._face_states(lab2, *args))


def _tube_with_boss(sections=48, rings=8, height=4.0, boss=0.25):
    """Open cylinder of radius 1 (quads split in two), with one quad raised
    by `boss` along its normal into a box-shaped boss (4 walls, top)."""
    t = 2 * np.pi * np.arange(sections) / sections
    z = np.linspace(0.0, height, rings + 1)
    v = np.array([[math.cos(a), math.sin(a), h] for h in z for a in t])
    vid = lambda i, j: j * sections + i % sections  # noqa: E731
    faces, kind = [], []
    bi, bj = sections // 2, rings // 2
    for j in range(rings):
        for i in range(sections):
            a, b, c, d = vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)
            if (i, j) == (bi, bj):
                quad = (a, b, c, d)
                continue
            faces += [[a, b, c], [a, c, d]]
            kind += ["side", "side"]
    a, b, c, d = quad
    out = np.cross(v[b] - v[a], v[d] - v[a])
    out /= np.linalg.norm(out)
    top = len(v) + np.arange(4)
    v = np.vstack([v, v[list(quad)] + boss * out])
    ta, tb, tc, td = top
    faces += [[ta, tb, tc], [ta, tc, td]]
    kind += ["top", "top"]
    for k, (p, q) in enumerate(((a, b), (b, c), (c, d), (d, a))):
        tp, tq = top[k], top[(k + 1) % 4]
        faces += [[p, q, tq], [p, tq, tp]]
        kind += [f"wall{k}", f"wall{k}"]
    return v, np.array(faces, dtype=np.int64), np.array(kind)


def test_small_boss_on_a_clean_cylinder_survives_trimming():
    # Issue #5, D9: the cylinder's side is curved (dihedral 7.5 degrees across
    # its facets), which the mean-dihedral test took for noise, so the
    # boss's five 2-triangle faces were absorbed into it. Every side
    # triangle has a coplanar neighbour (its facet's other half): clean.
    from meshseg import segment

    v, f, kind = _tube_with_boss()
    _, truth = np.unique(kind, return_inverse=True)
    seg = segment(v, f, lsc=False)
    assert seg.stage_region_counts["region_merging"] == 6
    assert same_partition(seg.labels, truth)
    flags, _, _, _, _ = _noise_flags(v, f, truth.astype(np.int64))
    side = int(truth[np.flatnonzero(kind == "side")[0]])
    assert flags[side] == 0


def test_fragments_on_noisy_planes_are_still_absorbed():
    # The six sides of a subdivided cube with strong noise (X = 15): stage 2
    # leaves 140-180 fragments, trimming must remove every one of them.
    from meshseg import segment

    v0, f = subdivided_box(4, extents=(1.0, 1.0, 1.0))
    _, sides = np.unique(np.round(face_normals_of(v0, f), 6), axis=0, return_inverse=True)
    for seed in range(3):
        v = _noisy(v0, f, 15, seed)
        seg = segment(v, f, lsc=False)
        stage2 = seg.stage_labels["region_merging"]
        assert seg.stage_region_counts["region_merging"] > 100
        flags, _, _, _, _ = _noise_flags(v, f, stage2)
        for side in range(6):
            largest = np.bincount(stage2[sides.reshape(-1) == side]).argmax()
            assert flags[largest] == 1
        assert seg.n_regions == 6
        assert rand_index_error(v, f, seg.labels, sides.reshape(-1)) < 0.005


def face_normals_of(v, f):
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


_TIES = [[2, -2], [-2, -2], [1, 2], [2, 1], [2, 2], [-2, -2], [2, -2], [2, 2], [2, -1], [-2, 0], [2, -1]]


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(st.tuples(st.integers(-2, 2), st.integers(-2, 2)), min_size=3, max_size=14),
    st.lists(st.booleans(), min_size=14, max_size=14),
    st.sampled_from([1e-9, 10.0, 45.0, 90.0, 135.0, 179.999]),
)
@example(_TIES, [False] * 9 + [True, False], 179.999)
def test_segment_vertices_equal_the_heapq_reference(corners, fixed, angle):
    """Planar grid points: many exact ties in the angle (collinear runs, right
    angles, repeated points), where the order of removals decides the result."""
    import naive

    p = np.c_[np.array(corners, dtype=np.float64), np.zeros(len(corners))]
    fx = np.array(fixed[: len(p)])
    np.testing.assert_array_equal(segment_vertices(p, fx, trim_angle=angle), naive.segment_vertices(p, fx, angle))
