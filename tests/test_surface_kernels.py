"""The compiled and batched surface code against the numpy references:
`surface_measures` against `SurfaceMesh.measure_reference`, the batched
gather and plane fits of `surface_batch` against `SurfaceMesh.gather` and
`surface_fitting.fit`, on many small random inputs."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshseg import surface_measures
from meshseg.surface_fitting import KINDS, N_PARAMETERS, fit
from meshseg.surfaces import SurfaceMesh, region_face_lists

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _random_mesh(rng, n_vertices, n_faces, degenerate=True):
    v = rng.normal(size=(n_vertices, 3))
    faces = np.array([rng.choice(n_vertices, 3, replace=False) for _ in range(n_faces)], dtype=np.int64)
    if degenerate and n_faces > 1 and rng.random() < 0.3:  # a degenerate face (two equal corners' positions)
        v[faces[0, 1]] = v[faces[0, 0]]
    return v, faces


def _random_surface(rng, kind):
    unit = rng.normal(size=3)
    unit /= np.linalg.norm(unit)
    if kind == "plane":
        return {"normal": unit, "offset": float(rng.normal())}
    if kind == "sphere":
        return {"center": rng.normal(size=3), "radius": float(rng.uniform(0.1, 3))}
    if kind == "cylinder":
        return {"axis": unit, "point": rng.normal(size=3), "radius": float(rng.uniform(0.1, 3))}
    if kind == "cone":
        return {"apex": rng.normal(size=3), "axis": unit, "half_angle": float(rng.uniform(0.05, 1.5))}
    return {"axis": unit, "center": rng.normal(size=3), "major_radius": float(rng.uniform(0.5, 3)),
            "minor_radius": float(rng.uniform(0.1, 1))}


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 12), n_faces=st.integers(1, 10),
       kind=st.sampled_from(KINDS), fitted=st.booleans())
def test_measure_kernel_matches_reference(seed, n_vertices, n_faces, kind, fitted):
    rng = np.random.default_rng(seed)
    v, faces = _random_mesh(rng, n_vertices, n_faces)
    mesh = SurfaceMesh(v, faces)
    fidx = np.sort(rng.choice(n_faces, rng.integers(1, n_faces + 1), replace=False))
    vid, w, nrm, tri = mesh.gather(fidx)
    par = fit(kind, v[vid], w, nrm) if fitted else None
    if par is None:
        par = _random_surface(rng, kind)
    got = mesh.measure(kind, par, fidx, vid, w, nrm, tri)
    want = mesh.measure_reference(kind, par, fidx, vid, w, nrm, tri)
    # atol: arccos near 1 turns a rounding of 1e-16 in a cosine into 1.5e-8,
    # and a fit to a few points may place a surface far out (a radius of
    # 1e12), where one rounding of its parameters is eps times that
    big = max(float(np.max(np.abs(x))) for x in par.values())
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-7 + 1e-14 * big)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_faces=st.integers(2, 12))
def test_sums_of_parts_combine_to_the_union(seed, n_faces):
    rng = np.random.default_rng(seed)
    # no face without area: a part made only of such faces weighs its vertices alike
    v, faces = _random_mesh(rng, 14, n_faces, degenerate=False)
    mesh = SurfaceMesh(v, faces)
    kind = KINDS[int(rng.integers(len(KINDS)))]
    par = _random_surface(rng, kind)
    cut = int(rng.integers(1, n_faces))
    perm = rng.permutation(n_faces)
    parts = [np.sort(perm[:cut]), np.sort(perm[cut:])]

    def sums(fidx):
        vid, w, nrm, tri = mesh.gather(fidx)
        return surface_measures.sums(kind, par, v, vid, w, nrm, tri, fidx, mesh.normals, mesh.areas, mesh.degenerate)

    whole = sums(np.arange(n_faces))
    both = surface_measures.combine(sums(parts[0]), sums(parts[1]))
    # everything but the sag (whose bound uses the vertex normals of each part) adds up
    keep = [0, 1, 2, 3, 4, 5, 7]
    np.testing.assert_allclose(both[keep], whole[keep], rtol=1e-9, atol=1e-12)


def test_measure_of_an_exact_plane_is_zero():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    f = np.array([[0, 1, 2], [1, 3, 2]])
    mesh = SurfaceMesh(v, f)
    fidx = np.arange(2)
    vid, w, nrm, tri = mesh.gather(fidx)
    out = mesh.measure("plane", {"normal": np.array([0.0, 0, 1]), "offset": 0.0}, fidx, vid, w, nrm, tri)
    assert out == pytest.approx((0, 0, 0, 0, 0, 0), abs=1e-15)


def _random_regions(rng, n_faces):
    labels = rng.integers(0, max(1, n_faces // 2), n_faces)
    labels = np.unique(labels, return_inverse=True)[1].ravel()
    k = int(labels.max()) + 1
    order = np.argsort(labels, kind="stable")
    foff = np.searchsorted(labels[order], np.arange(k + 1))
    return order, foff


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 15), n_faces=st.integers(1, 14))
def test_gather_many_matches_gather(seed, n_vertices, n_faces):
    """The compiled gathering against the numpy one, region by region, and
    one region at a time (`SurfaceMesh.gather`) against both."""
    from meshseg.surface_batch import gather_many

    rng = np.random.default_rng(seed)
    v, faces = _random_mesh(rng, n_vertices, n_faces)
    mesh = SurfaceMesh(v, faces)
    order, foff = _random_regions(rng, n_faces)
    g = gather_many(mesh, order, foff)
    for r in range(foff.shape[0] - 1):
        fidx, vid, w, nrm, tri = g.region(r)
        want = mesh.gather_reference(order[foff[r]:foff[r + 1]])
        assert np.array_equal(fidx, order[foff[r]:foff[r + 1]])
        assert np.array_equal(vid, want[0]) and np.array_equal(tri, want[3])
        np.testing.assert_allclose(w, want[1], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(nrm, want[2], rtol=1e-9, atol=1e-12)
        alone = mesh.gather(order[foff[r]:foff[r + 1]])
        assert np.array_equal(alone[0], vid) and np.array_equal(alone[3], tri)
        assert np.array_equal(alone[1], w) and np.array_equal(alone[2], nrm)
    assert (mesh.gather_arrays()[4] == -1).all()  # the scratch is left as it was found


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 40), n_faces=st.integers(1, 60),
       step=st.integers(1, 7))
def test_region_setup_and_sampling_match_numpy(seed, n_vertices, n_faces, step):
    from meshseg.surface_batch import region_setup, sample_faces

    rng = np.random.default_rng(seed)
    v, faces = _random_mesh(rng, n_vertices, n_faces)
    mesh = SurfaceMesh(v, faces)
    fidx = np.sort(rng.choice(n_faces, rng.integers(1, n_faces + 1), replace=False))
    vid, w, nrm, tri = mesh.gather_reference(fidx)
    # the numpy form
    fa, es, fw = mesh.areas[fidx], mesh.edge_sq[fidx], mesh.fw[fidx]
    ebar = np.sqrt(fa @ es / fa.sum()) if fa.sum() > 0 else np.sqrt(es.mean())
    good = fw > 0
    shape = np.sqrt(fw[good] @ (0.75 * es[good] / fa[good] ** 2) / fw[good].sum()) if good.any() else 0.0
    got = region_setup(fidx, mesh.areas, mesh.edge_sq, mesh.fw)
    np.testing.assert_allclose(got, (ebar, shape), rtol=1e-12)
    keep = np.zeros(vid.shape[0], dtype=bool)
    keep[::step] = True
    fsel = keep[tri.min(axis=1)]
    used = keep.copy()
    used[tri[fsel].ravel()] = True
    new = np.cumsum(used) - 1
    g_fsel, g_used, g_new = sample_faces(np.ascontiguousarray(tri, dtype=np.int64), vid.shape[0], step)
    assert np.array_equal(g_fsel, fsel) and np.array_equal(g_used, used) and np.array_equal(g_new, new)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 15), n_faces=st.integers(0, 14))
def test_face_setup_matches_numpy(seed, n_vertices, n_faces):
    from meshseg.surface_batch import face_setup

    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n_vertices, 3)) * 10.0 ** rng.uniform(-3, 3)
    faces = rng.integers(0, n_vertices, size=(n_faces, 3))  # repeated corners too
    cen, esq, emax = face_setup(v, faces)
    c0, c1, c2 = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    e2 = np.stack([((b - a) ** 2).sum(axis=1) for a, b in ((c0, c1), (c1, c2), (c2, c0))], axis=1)
    np.testing.assert_allclose(cen, (c0 + c1 + c2) / 3.0, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(esq, e2.mean(axis=1), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(emax, np.sqrt(e2.max(axis=1)) if n_faces else np.zeros(0), rtol=1e-12, atol=1e-300)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n_vertices=st.integers(3, 15), n_faces=st.integers(1, 14),
       floor=st.sampled_from([0.0, 1e-3, 0.1]), flat=st.booleans())
def test_fit_planes_many_matches_fit(seed, n_vertices, n_faces, floor, flat):
    from meshseg.surface_batch import fit_planes_many, gather_many

    rng = np.random.default_rng(seed)
    v, faces = _random_mesh(rng, n_vertices, n_faces)
    if flat:  # nearly planar: the case the fits are made for
        v[:, 2] = 0.01 * v[:, 2]
    mesh = SurfaceMesh(v, faces)
    order, foff = _random_regions(rng, n_faces)
    g = gather_many(mesh, order, foff)
    normals, offsets, ok = fit_planes_many(mesh, g, floor)
    for r in range(foff.shape[0] - 1):
        _, vid, w, nrm, _ = g.region(r)
        want = fit("plane", v[vid], w, nrm, scale_floor=floor)
        assert ok[r] == (want is not None)
        if want is None:
            continue
        # eigenvectors of a (nearly) repeated eigenvalue are not determined
        ev = np.linalg.eigvalsh(np.cov((v[vid] - v[vid].mean(0)).T, aweights=w) if vid.shape[0] > 1 else np.eye(3))
        if ev[1] - ev[0] < 1e-6 * max(ev[2], 1e-300):
            continue
        np.testing.assert_allclose(normals[r], want["normal"], atol=1e-6)
        assert offsets[r] == pytest.approx(want["offset"], abs=1e-6)


def _reference_fit(v, f, labels):
    """fit_surfaces region by region, every region through first_fits and select."""
    from meshseg.surfaces import region_face_lists

    mesh = SurfaceMesh(np.asarray(v, float), np.asarray(f, np.int64))
    k = int(labels.max()) + 1
    regions = region_face_lists(labels, k)
    fits = [mesh.first_fits(fidx) if fidx.shape[0] else None for fidx in regions]
    mesh.set_noise(fits, regions, labels)
    return mesh, [mesh.select(fidx, cache=fits[r]) for r, fidx in enumerate(regions)]


@pytest.mark.parametrize("tri_angle", [4.0, 12.0])
def test_fit_surfaces_matches_the_region_by_region_reference(tri_angle):
    import meshseg
    from surface_meshes import noisy, place, torus

    v0, f = torus(sections=32, rows=16)
    v, _ = place(v0, 2)
    v = noisy(v, f, 2.0, 2)
    labels = meshseg.segment(v, f, tri_angle=tri_angle, region_angle=None, trim_angle=None).labels
    got = meshseg.fit_surfaces(v, f, labels)
    mesh, want = _reference_fit(v, f, labels)
    regions = region_face_lists(labels, int(labels.max()) + 1)
    assert got.noise == pytest.approx(mesh.noise, rel=1e-12)
    assert len(set(got.kind)) > 1
    sizes = np.bincount(labels)
    for r, (kind, par, rms_d, max_d, rms_a, ratio) in enumerate(want):
        assert got.kind[r] == kind
        if kind == "freeform" and sizes[r] < 6:
            continue  # the closest of fits with about as many parameters as points: rounding decides
        # abs: an angle from the arccos of a cosine rounded near 1 is 1.5e-8
        # radians, a ratio of 1e-4 to the tolerance of an exact triangle
        assert got.fit_ratio[r] == pytest.approx(ratio, rel=1e-6, abs=1e-3)
        assert got.rms_distance[r] == pytest.approx(rms_d, rel=1e-6, abs=1e-12)
        if kind == "freeform" and mesh.gather(regions[r])[0].shape[0] < 3 * N_PARAMETERS[par["closest"]]:
            # the closest fit has nearly as many parameters as points (fewer
            # than 3 per parameter, the support surface merging asks for):
            # so ill-conditioned that the last bit of a vertex normal, which
            # the batched and the one-by-one gathering round differently,
            # moves it in the seventh digit
            continue
        for key, val in par.items():
            if isinstance(val, str):
                assert got.parameters(r)[key] == val
            else:
                np.testing.assert_allclose(got.parameters(r)[key], val, rtol=1e-6, atol=1e-9)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(KINDS))
def test_unpack_inverts_pack(seed, kind):
    par = _random_surface(np.random.default_rng(seed), kind)
    code, vec = surface_measures.pack(kind, par)
    assert code == surface_measures.KIND_CODES[kind]
    back = surface_measures.unpack(kind, vec)
    assert set(back) == set(par)
    for key, val in par.items():
        np.testing.assert_array_equal(back[key], val)
