"""The compiled primitive fits (`meshseg.surface_fit_kernels`) against their
numpy form (tests/naive_fits.py) and their linear algebra against numpy's,
on many small random inputs."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from meshseg import small_linalg as fk
from meshseg.surface_fitting import KINDS, distances, fit

from naive_fits import fit_reference

SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _rotation(rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _points_on(kind, rng, n):
    """Points and unit normals on a random patch of a primitive, posed at random."""
    t = rng.uniform(0.0, rng.uniform(0.8, 2 * np.pi), n)
    s = rng.uniform(0.0, 1.0, n)
    if kind == "plane":
        p = np.c_[rng.uniform(-1, 1, (n, 2)), np.zeros(n)]
        nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    elif kind == "sphere":
        r = rng.uniform(0.3, 3.0)
        polar = rng.uniform(0.2, 1.5) * s
        nrm = np.c_[np.sin(polar) * np.cos(t), np.sin(polar) * np.sin(t), np.cos(polar)]
        p = r * nrm
    elif kind == "cylinder":
        r = rng.uniform(0.3, 3.0)
        nrm = np.c_[np.cos(t), np.sin(t), np.zeros(n)]
        p = r * nrm + np.c_[np.zeros(n), np.zeros(n), rng.uniform(0.5, 3.0) * s]
    elif kind == "cone":
        a = rng.uniform(0.2, 1.2)
        z = 1.0 + rng.uniform(0.5, 2.0) * s
        p = np.c_[z * np.tan(a) * np.cos(t), z * np.tan(a) * np.sin(t), z]
        nrm = np.c_[np.cos(a) * np.cos(t), np.cos(a) * np.sin(t), -np.sin(a) * np.ones(n)]
    else:
        big, small = rng.uniform(1.5, 4.0), rng.uniform(0.3, 1.0)
        phi = rng.uniform(-2.5, 2.5) * (s - 0.5) * 2
        nrm = np.c_[np.cos(phi) * np.cos(t), np.cos(phi) * np.sin(t), np.sin(phi)]
        p = np.c_[big * np.cos(t), big * np.sin(t), np.zeros(n)] + small * nrm
    rot = _rotation(rng)
    scale = 10.0 ** rng.uniform(-3, 3)
    shift = rng.normal(size=3) * scale * 5
    return (p @ rot.T) * scale + shift, nrm @ rot.T, scale


def _agree(kind, got, want, size, noisy=False):
    assert (got is None) == (want is None)
    if got is None:
        return
    assert set(got) == set(want)
    for key in got:
        g, w = np.asarray(got[key], dtype=float), np.asarray(want[key], dtype=float)
        unit = 1.0 if key in ("normal", "axis", "half_angle") else size
        # Levenberg-Marquardt stops after a fixed number of steps: on noisy
        # points, where it has not fully converged, roundings in another
        # order move the result by a little more
        tol = (1e-5 if noisy else 1e-6) * unit + 1e-9 * float(np.abs(w).max())
        np.testing.assert_allclose(g, w, rtol=0, atol=tol, err_msg=key)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), kind=st.sampled_from(KINDS), n=st.integers(12, 200),
       noise=st.sampled_from([0.0, 1e-4, 1e-2]), screened=st.booleans())
def test_fit_kernel_matches_the_numpy_fit_on_its_own_kind(seed, kind, n, noise, screened):
    rng = np.random.default_rng(seed)
    p, nrm, scale = _points_on(kind, rng, n)
    p = p + noise * scale * rng.normal(size=p.shape)
    w = rng.uniform(0.2, 2.0, n)
    floor = noise * scale
    screen = rng.uniform(0.1, 3.0) * (noise + 1e-3) * scale if screened else None
    got = fit(kind, p, w, nrm, scale_floor=floor, screen=screen)
    want = fit_reference(kind, p, w, nrm, scale_floor=floor, screen=screen)
    _agree(kind, got, want, scale, noisy=noise > 0)
    if got is not None and noise == 0.0 and not screened:
        # exact points: the fit of their own kind passes through them
        assert np.abs(distances(kind, got, p)).max() <= 1e-6 * scale


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 7), rank=st.integers(0, 7))
def test_eigh_matches_numpy(seed, n, rank):
    rng = np.random.default_rng(seed)
    b = rng.normal(size=(n, min(rank, n))) * 10.0 ** rng.uniform(-5, 5)
    a = b @ b.T + (np.diag(rng.normal(size=n)) if rng.random() < 0.5 else 0.0)
    vals, vecs = fk._eigh(a)
    want = np.linalg.eigvalsh(a)
    size = max(float(np.abs(a).max()), 1e-300)
    np.testing.assert_allclose(vals, want, rtol=0, atol=1e-12 * size)
    np.testing.assert_allclose(vecs.T @ vecs, np.eye(n), atol=1e-12)
    np.testing.assert_allclose(a @ vecs, vecs * vals, rtol=0, atol=1e-11 * size)


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 7))
def test_solve_matches_numpy(seed, n):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n)) + n * np.eye(n) * rng.random()
    b = rng.normal(size=n)
    ok, x = fk._solve(a, b)
    try:
        want = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        assert not ok
        return
    if np.linalg.cond(a) < 1e8:
        assert ok
        np.testing.assert_allclose(x, want, rtol=1e-6, atol=1e-8)
    singular = a.copy()
    singular[-1] = 0.0
    assert not fk._solve(singular, b)[0]


@SETTINGS
@given(seed=st.integers(0, 2**32 - 1), rows=st.integers(1, 40), cols=st.integers(1, 4), rank=st.integers(1, 4))
def test_lstsq_is_numpys_minimum_norm_solution(seed, rows, cols, rank):
    rng = np.random.default_rng(seed)
    rank = min(rank, rows, cols)
    a = rng.normal(size=(rows, rank)) @ rng.normal(size=(rank, cols))
    b = rng.normal(size=rows)
    got = fk._lstsq(a, b)
    want = np.linalg.lstsq(a, b, rcond=None)[0]
    np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-8 * max(1.0, float(np.abs(want).max())))


def test_degenerate_points_give_no_surface_and_no_error():
    p = np.ones((5, 3))
    w = np.ones(5)
    nrm = np.tile([0.0, 0.0, 1.0], (5, 1))
    for kind in KINDS:
        assert fit(kind, p, w, nrm) is None
        assert fit(kind, p[:0], w[:0], nrm[:0]) is None
    # collinear points: no cylinder, cone, sphere or torus can be determined, and none is an error
    line = np.c_[np.arange(6.0), np.zeros(6), np.zeros(6)]
    for kind in KINDS:
        got = fit(kind, line, np.ones(6), np.tile([0.0, 1.0, 0.0], (6, 1)))
        assert got is None or all(np.all(np.isfinite(v)) for v in got.values())
    with pytest.raises(ValueError, match="unknown surface kind"):
        fit("ellipsoid", line, np.ones(6), line)
