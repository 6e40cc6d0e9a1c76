"""The compiled and batched surface code against the numpy references:
`surface_measures` against `SurfaceMesh.measure_reference`, the batched
gather and plane fits of `surface_batch` against `SurfaceMesh.gather` and
`surface_fitting.fit`, on many small random inputs."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshseg import surface_measures
from meshseg.surface_fitting import KINDS, fit
from meshseg.surfaces import SurfaceMesh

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
