"""The primitive fits of `meshseg.surface_fitting`, compiled.

Surface merging fits thousands of candidate unions of a few hundred points
each; in numpy every fit was some hundred small array operations, a
millisecond or more of interpreter time for microseconds of arithmetic.
Here each fit is one compiled call with the same steps in the same order
(docs/ALGORITHM.md, S15): the unit frame, the closed-form start, the
screen, then Gauss-Newton (plane by reweighted PCA, sphere, cylinder) or
Levenberg-Marquardt with a forward-difference Jacobian (cone, torus), all
with Huber weights at ``max(1.4826 MAD, floor)``.

The dense linear algebra is small (at most 7 unknowns) and written out
in `meshseg.small_linalg`, so that no LAPACK (and no SciPy) is needed at
run time:

* symmetric eigen-decomposition by cyclic Jacobi rotations (`_eigh`),
  eigenvalues ascending like ``numpy.linalg.eigh``; an eigenvector's sign
  is arbitrary in both, and every fit fixes the signs it uses;
* linear solves by Gaussian elimination with partial pivoting (`_solve`),
  failing where a pivot is exactly zero, as LAPACK's ``gesv`` does;
* least squares by one-sided Jacobi SVD (`_lstsq`): the minimum-norm
  solution with singular values below ``eps * max(m, n) * s_max`` dropped,
  which is ``numpy.linalg.lstsq(..., rcond=None)``;
* the pseudo-inverse of the 3x3 normal scatter by its eigen-decomposition
  with relative cutoff 1e-10 (``numpy.linalg.pinv(..., rcond=1e-10)`` of a
  symmetric matrix).

A surface comes out as `meshseg.surface_measures.pack` lays it out (kind
code, 8 floats), in the units of the input points. The numpy form of the
same fits is the test suite's reference (tests/naive_fits.py).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .small_linalg import _eigh, _lstsq, _solve, _weighted_scatter

__all__ = ["fit_packed"]

HUBER_K = 1.345
ITERATIONS = 8


# ----------------------------------------------------------------------------
# helpers shared by the fits


@njit(cache=True, nogil=True, error_model="numpy")
def _kth(x, k):  # pragma: no cover - compiled
    """The k-th smallest of `x` (0-based; `x` is reordered): quickselect with
    the middle element as pivot."""
    lo, hi = 0, x.shape[0] - 1
    while lo < hi:
        pivot = x[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while x[i] < pivot:
                i += 1
            while x[j] > pivot:
                j -= 1
            if i <= j:
                x[i], x[j] = x[j], x[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            break
    return x[k]


@njit(cache=True, nogil=True, error_model="numpy")
def _median_abs(r):  # pragma: no cover - compiled
    """``numpy.median(numpy.abs(r))`` of finite `r` (NaN when one is NaN)."""
    n = r.shape[0]
    a = np.empty(n)
    for i in range(n):
        if r[i] != r[i]:
            return math.nan
        a[i] = abs(r[i])
    hi = _kth(a, n // 2)
    if n % 2:
        return hi
    lo = a[0]
    for i in range(1, n // 2):  # the largest of the lower half, which _kth left below
        if a[i] > lo:
            lo = a[i]
    return 0.5 * (lo + hi)


@njit(cache=True, nogil=True, error_model="numpy")
def _huber(r, w, floor):  # pragma: no cover - compiled
    n = r.shape[0]
    s = 1.4826 * _median_abs(r) if n else 0.0
    s = max(s, floor)
    out = np.empty(n)
    for i in range(n):
        t = abs(r[i]) / (HUBER_K * s)
        out[i] = w[i] / max(t, 1e-300) if t > 1.0 else w[i]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _perp_basis(a):  # pragma: no cover - compiled
    ln = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    ax, ay, az = a[0] / ln, a[1] / ln, a[2] / ln
    if abs(ax) < 0.9:  # a x (1, 0, 0)
        ux, uy, uz = 0.0, az, -ay
    else:  # a x (0, 1, 0)
        ux, uy, uz = -az, 0.0, ax
    lu = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / lu, uy / lu, uz / lu
    return np.array([ux, uy, uz]), np.array([ay * uz - az * uy, az * ux - ax * uz, ax * uy - ay * ux])


@njit(cache=True, nogil=True, error_model="numpy")
def _cross(a, b):  # pragma: no cover - compiled
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True, nogil=True, error_model="numpy")
def _comb(c, s0, u, s1, v):  # pragma: no cover - compiled
    """``c + s0 u + s1 v`` of 3-vectors."""
    out = np.empty(3)
    for j in range(3):
        out[j] = c[j] + s0 * u[j] + s1 * v[j]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _largest_step(step):  # pragma: no cover - compiled
    out = 0.0
    for j in range(step.shape[0]):
        out = max(out, abs(step[j]))
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _unit3(x):  # pragma: no cover - compiled
    ln = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    if not ln > 0:
        ln = 1.0
    return np.array([x[0] / ln, x[1] / ln, x[2] / ln])


@njit(cache=True, nogil=True, error_model="numpy")
def _radial(p, c, a):  # pragma: no cover - compiled
    """(height along `a`, distance from the axis) of the points `p` about
    the axis through `c` along `a`."""
    n = p.shape[0]
    h = np.empty(n)
    rho = np.empty(n)
    for i in range(n):
        qx, qy, qz = p[i, 0] - c[0], p[i, 1] - c[1], p[i, 2] - c[2]
        hh = qx * a[0] + qy * a[1] + qz * a[2]
        rx, ry, rz = qx - hh * a[0], qy - hh * a[1], qz - hh * a[2]
        h[i] = hh
        rho[i] = math.sqrt(rx * rx + ry * ry + rz * rz)
    return h, rho


@njit(cache=True, nogil=True, error_model="numpy")
def _gn_step(jac, res, rw):  # pragma: no cover - compiled
    """(ok, step) of one reweighted Gauss-Newton step."""
    jtj = _weighted_scatter(jac, rw)
    m = jac.shape[1]
    jtr = np.zeros(m)
    for i in range(jac.shape[0]):
        for j in range(m):
            jtr[j] += rw[i] * jac[i, j] * res[i]
    tr = 0.0
    for j in range(m):
        tr += jtj[j, j]
    for j in range(m):
        jtj[j, j] += 1e-12 * tr
    ok, x = _solve(jtj, jtr)
    if not ok:
        return False, x
    for j in range(m):
        x[j] = -x[j]
        if not math.isfinite(x[j]):
            return False, x
    return True, x


@njit(cache=True, nogil=True, error_model="numpy")
def _lines_meeting_point(p2, m2, w):  # pragma: no cover - compiled
    """Least-squares point closest to the 2-D lines through `p2` along `m2`."""
    a = np.zeros((2, 2))
    b = np.zeros(2)
    for i in range(p2.shape[0]):
        mx, my = m2[i, 0], m2[i, 1]
        ln = math.sqrt(mx * mx + my * my)
        if ln > 0:
            mx, my = mx / ln, my / ln
        p00, p01, p11 = 1.0 - mx * mx, -mx * my, 1.0 - my * my
        a[0, 0] += w[i] * p00
        a[0, 1] += w[i] * p01
        a[1, 0] += w[i] * p01
        a[1, 1] += w[i] * p11
        b[0] += w[i] * (p00 * p2[i, 0] + p01 * p2[i, 1])
        b[1] += w[i] * (p01 * p2[i, 0] + p11 * p2[i, 1])
    tr = a[0, 0] + a[1, 1]
    a[0, 0] += 1e-12 * tr
    a[1, 1] += 1e-12 * tr
    ok, x = _solve(a, b)
    if ok:
        return x
    ws = w.sum()
    o0 = 0.0
    o1 = 0.0
    for i in range(p2.shape[0]):
        o0 += w[i] * p2[i, 0]
        o1 += w[i] * p2[i, 1]
    return np.array([o0 / ws, o1 / ws])


@njit(cache=True, nogil=True, error_model="numpy")
def _project2(p, u, v):  # pragma: no cover - compiled
    out = np.empty((p.shape[0], 2))
    for i in range(p.shape[0]):
        out[i, 0] = p[i, 0] * u[0] + p[i, 1] * u[1] + p[i, 2] * u[2]
        out[i, 1] = p[i, 0] * v[0] + p[i, 1] * v[1] + p[i, 2] * v[2]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _wrms(r, w):  # pragma: no cover - compiled
    """(finite, weighted RMS of `r`)."""
    acc = 0.0
    for i in range(r.shape[0]):
        if not math.isfinite(r[i]):
            return False, 0.0
        acc += w[i] * r[i] * r[i]
    return True, math.sqrt(acc / w.sum())


# ----------------------------------------------------------------------------
# the fits in the unit frame: each returns (ok, packed parameters)


@njit(cache=True, nogil=True, error_model="numpy")
def _weighted_centroid(p, w):  # pragma: no cover - compiled
    s = w.sum()
    c = np.zeros(3)
    for i in range(p.shape[0]):
        for j in range(3):
            c[j] += w[i] * p[i, j]
    for j in range(3):
        c[j] /= s
    return c


@njit(cache=True, nogil=True, error_model="numpy")
def _plane(p, w, nrm, floor):  # pragma: no cover - compiled
    n_pts = p.shape[0]
    wn = np.zeros(3)
    wn_size = 0.0
    for i in range(n_pts):
        for j in range(3):
            wn[j] += w[i] * nrm[i, j]
            wn_size += w[i] * abs(nrm[i, j])
    rw = w.copy()
    c = np.zeros(3)
    nv = np.zeros(3)
    q = np.empty((n_pts, 3))
    r = np.empty(n_pts)
    for _ in range(3):
        c = _weighted_centroid(p, rw)
        for i in range(n_pts):
            for j in range(3):
                q[i, j] = p[i, j] - c[j]
        _, vecs = _eigh(_weighted_scatter(q, rw))
        nv = vecs[:, 0].copy()
        side = wn[0] * nv[0] + wn[1] * nv[1] + wn[2] * nv[2]
        if abs(side) <= 1e-12 * wn_size:  # the normals do not decide (they cancel)
            side = nv[_largest(nv)]
        if side < 0:
            for j in range(3):
                nv[j] = -nv[j]
        for i in range(n_pts):
            r[i] = q[i, 0] * nv[0] + q[i, 1] * nv[1] + q[i, 2] * nv[2]
        rw = _huber(r, w, floor)
    out = np.zeros(8)
    for j in range(3):
        out[j] = nv[j]
    out[3] = c[0] * nv[0] + c[1] * nv[1] + c[2] * nv[2]
    return True, out


@njit(cache=True, nogil=True, error_model="numpy")
def _sphere_residuals(p, c, r, d, dist, res):  # pragma: no cover - compiled
    for i in range(p.shape[0]):
        for j in range(3):
            d[i, j] = p[i, j] - c[j]
        dist[i] = math.sqrt(d[i, 0] * d[i, 0] + d[i, 1] * d[i, 1] + d[i, 2] * d[i, 2])
        res[i] = dist[i] - r


@njit(cache=True, nogil=True, error_model="numpy")
def _sphere(p, w, nrm, floor, screen):  # pragma: no cover - compiled
    n_pts = p.shape[0]
    a = np.empty((n_pts, 4))
    b = np.empty(n_pts)
    for i in range(n_pts):
        sw = math.sqrt(w[i])
        for j in range(3):
            a[i, j] = 2.0 * p[i, j] * sw
        a[i, 3] = sw
        b[i] = (p[i, 0] * p[i, 0] + p[i, 1] * p[i, 1] + p[i, 2] * p[i, 2]) * sw
    sol = _lstsq(a, b)
    c = np.array([sol[0], sol[1], sol[2]])
    r = math.sqrt(max(sol[3] + c[0] * c[0] + c[1] * c[1] + c[2] * c[2], 1e-300))
    d = np.empty((n_pts, 3))
    dist = np.empty(n_pts)
    res = np.empty(n_pts)
    if screen >= 0.0:
        _sphere_residuals(p, c, r, d, dist, res)
        fin, rms = _wrms(res, w)
        if not (fin and rms <= screen):
            return False, np.zeros(8)
    jac = np.empty((n_pts, 4))
    for _ in range(ITERATIONS):
        _sphere_residuals(p, c, r, d, dist, res)
        rw = _huber(res, w, floor)
        for i in range(n_pts):
            s = max(dist[i], 1e-300)
            for j in range(3):
                jac[i, j] = -d[i, j] / s
            jac[i, 3] = -1.0
        ok, step = _gn_step(jac, res, rw)
        if not ok:
            break
        for j in range(3):
            c[j] += step[j]
        r += step[3]
        if _largest_step(step) < 1e-12:
            break
    out = np.zeros(8)
    for j in range(3):
        out[j] = c[j]
    out[3] = abs(r)
    return True, out


@njit(cache=True, nogil=True, error_model="numpy")
def _largest(a):  # pragma: no cover - compiled
    """The index of the first component of largest magnitude."""
    k = 0
    for j in range(1, a.shape[0]):
        if abs(a[j]) > abs(a[k]):
            k = j
    return k


@njit(cache=True, nogil=True, error_model="numpy")
def _canonical_axis(a):  # pragma: no cover - compiled
    """The sign of an axis with its largest component positive (deterministic)."""
    ln = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    if a[_largest(a)] < 0:
        ln = -ln
    return np.array([a[0] / ln, a[1] / ln, a[2] / ln])


@njit(cache=True, nogil=True, error_model="numpy")
def _cylinder(p, w, nrm, floor, screen):  # pragma: no cover - compiled
    n_pts = p.shape[0]
    _, vecs = _eigh(_weighted_scatter(nrm, w))
    a = vecs[:, 0].copy()
    u, v = _perp_basis(a)
    p2 = _project2(p, u, v)
    m2 = _project2(nrm, u, v)
    c2 = _lines_meeting_point(p2, m2, w)
    c = _comb(np.zeros(3), c2[0], u, c2[1], v)
    acc = 0.0
    for i in range(n_pts):
        acc += w[i] * math.hypot(p2[i, 0] - c2[0], p2[i, 1] - c2[1])
    r = acc / w.sum()
    res = np.empty(n_pts)
    if screen >= 0.0:
        for i in range(n_pts):
            res[i] = math.hypot(p2[i, 0] - c2[0], p2[i, 1] - c2[1]) - r
        fin, rms = _wrms(res, w)
        if not (fin and rms <= screen):
            return False, np.zeros(8)
    jac = np.empty((n_pts, 5))
    for _ in range(ITERATIONS):
        u, v = _perp_basis(a)
        for i in range(n_pts):
            qx, qy, qz = p[i, 0] - c[0], p[i, 1] - c[1], p[i, 2] - c[2]
            h = qx * a[0] + qy * a[1] + qz * a[2]
            rx, ry, rz = qx - h * a[0], qy - h * a[1], qz - h * a[2]
            rho = math.sqrt(rx * rx + ry * ry + rz * rz)
            s = max(rho, 1e-300)
            ex, ey, ez = rx / s, ry / s, rz / s
            eu = ex * u[0] + ey * u[1] + ez * u[2]
            ev = ex * v[0] + ey * v[1] + ez * v[2]
            res[i] = rho - r
            jac[i, 0] = -h * eu
            jac[i, 1] = -h * ev
            jac[i, 2] = -eu
            jac[i, 3] = -ev
            jac[i, 4] = -1.0
        rw = _huber(res, w, floor)
        ok, step = _gn_step(jac, res, rw)
        if not ok:
            break
        a = _unit3(_comb(a, step[0], u, step[1], v))
        c = _comb(c, step[2], u, step[3], v)
        r += step[4]
        if _largest_step(step) < 1e-12:
            break
    a = _canonical_axis(a)
    ca = c[0] * a[0] + c[1] * a[1] + c[2] * a[2]
    out = np.zeros(8)
    for j in range(3):
        out[j] = a[j]
        out[3 + j] = c[j] - ca * a[j]  # the axis point nearest the frame's origin
    out[6] = abs(r)
    return True, out


@njit(cache=True, nogil=True, error_model="numpy")
def _revolution_axis(p, w, nrm):  # pragma: no cover - compiled
    """Axis (direction, point) of the line meeting all normal lines best."""
    n_pts = p.shape[0]
    l6 = np.empty((n_pts, 6))
    for i in range(n_pts):
        l6[i, 0], l6[i, 1], l6[i, 2] = nrm[i, 0], nrm[i, 1], nrm[i, 2]
        l6[i, 3] = p[i, 1] * nrm[i, 2] - p[i, 2] * nrm[i, 1]
        l6[i, 4] = p[i, 2] * nrm[i, 0] - p[i, 0] * nrm[i, 2]
        l6[i, 5] = p[i, 0] * nrm[i, 1] - p[i, 1] * nrm[i, 0]
    big = _weighted_scatter(l6, w)
    aa = big[3:, 3:].copy()
    ab = big[3:, :3].copy()
    bb = big[:3, :3].copy()
    vals, vecs = _eigh(bb)
    top = 0.0
    for j in range(3):
        top = max(top, abs(vals[j]))
    bb_inv = np.zeros((3, 3))
    for j in range(3):
        if abs(vals[j]) > 1e-10 * top:
            for i in range(3):
                for k in range(3):
                    bb_inv[i, k] += vecs[i, j] * vecs[k, j] / vals[j]
    # schur = aa - ab bb_inv ab^T (symmetric); mbar = -bb_inv ab^T a
    t = np.zeros((3, 3))  # ab bb_inv
    for i in range(3):
        for k in range(3):
            for j in range(3):
                t[i, k] += ab[i, j] * bb_inv[j, k]
    schur = aa.copy()
    for i in range(3):
        for k in range(3):
            for j in range(3):
                schur[i, k] -= t[i, j] * ab[k, j]
    sym = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            sym[i, k] = 0.5 * (schur[i, k] + schur[k, i])
    _, svecs = _eigh(sym)
    a = svecs[:, 0].copy()
    abt_a = np.zeros(3)
    for j in range(3):
        for i in range(3):
            abt_a[j] += ab[i, j] * a[i]
    mbar = np.zeros(3)
    for i in range(3):
        for j in range(3):
            mbar[i] -= bb_inv[i, j] * abt_a[j]
    return _unit3(a), _cross(a, mbar)


@njit(cache=True, nogil=True, error_model="numpy")
def _cone_start(p, w, a, c):  # pragma: no cover - compiled
    """(ok, axis, point, r0, tan): the 2-D total least squares line
    rho = r0 + h tan(alpha) through the (h, rho) profile about (a, c)."""
    h, rho = _radial(p, c, a)
    ws = w.sum()
    m0 = 0.0
    m1 = 0.0
    for i in range(h.shape[0]):
        m0 += w[i] * h[i]
        m1 += w[i] * rho[i]
    m0 /= ws
    m1 /= ws
    q = np.empty((h.shape[0], 2))
    for i in range(h.shape[0]):
        q[i, 0] = h[i] - m0
        q[i, 1] = rho[i] - m1
    _, vecs = _eigh(_weighted_scatter(q, w))
    d0, d1 = vecs[0, 1], vecs[1, 1]
    if d0 < 0:
        d0, d1 = -d0, -d1
    if abs(d0) < 1e-12:
        return False, a, c, 0.0, 0.0
    return True, a, _comb(c, m0, a, 0.0, a), m1, d1 / d0


@njit(cache=True, nogil=True, error_model="numpy")
def _revolution_residual(kind, x, p, a, u, v, c, out):  # pragma: no cover - compiled
    """Residuals of the cone (kind 3) or torus (4) with offsets `x` from the
    start frame (a, u, v, c), into `out`."""
    ax = _unit3(_comb(a, x[0], u, x[1], v))
    pt = _comb(c, x[2], u, x[3], v)
    if kind == 4:
        for j in range(3):
            pt[j] += x[4] * a[j]
    h, rho = _radial(p, pt, ax)
    if kind == 3:
        r, t = x[4], x[5]
        den = math.sqrt(1.0 + t * t)
        for i in range(p.shape[0]):
            out[i] = (rho[i] - r - h[i] * t) / den
    else:
        big, small = x[5], x[6]
        for i in range(p.shape[0]):
            out[i] = math.hypot(rho[i] - big, h[i]) - small


@njit(cache=True, nogil=True, error_model="numpy")
def _lm(kind, x0, p, w, a, u, v, c, floor):  # pragma: no cover - compiled
    """Levenberg-Marquardt with forward-difference Jacobian and Huber weights."""
    n_pts = p.shape[0]
    m = x0.shape[0]
    x = x0.copy()
    res = np.empty(n_pts)
    _revolution_residual(kind, x, p, a, u, v, c, res)
    rw = _huber(res, w, floor)
    cost = 0.0
    for i in range(n_pts):
        cost += rw[i] * res[i] * res[i]
    lam = 1e-3
    jac = np.empty((n_pts, m))
    col = np.empty(n_pts)
    rn = np.empty(n_pts)
    step = np.zeros(m)
    for _ in range(ITERATIONS):
        for j in range(m):
            dx = 1e-7 * max(1.0, abs(x[j]))
            xj = x.copy()
            xj[j] += dx
            _revolution_residual(kind, xj, p, a, u, v, c, col)
            for i in range(n_pts):
                jac[i, j] = (col[i] - res[i]) / dx
        jtj = _weighted_scatter(jac, rw)
        jtr = np.zeros(m)
        for i in range(n_pts):
            for j in range(m):
                jtr[j] += rw[i] * jac[i, j] * res[i]
        improved = False
        for _t in range(6):
            lhs = jtj.copy()
            for j in range(m):
                lhs[j, j] += lam * (jtj[j, j] + 1e-12)
            ok, sol = _solve(lhs, jtr)
            if not ok:
                break
            xn = np.empty(m)
            for j in range(m):
                step[j] = -sol[j]
                xn[j] = x[j] + step[j]
            _revolution_residual(kind, xn, p, a, u, v, c, rn)
            finite = True
            cn = 0.0
            for i in range(n_pts):
                if not math.isfinite(rn[i]):
                    finite = False
                    break
                cn += rw[i] * rn[i] * rn[i]
            if finite and cn <= cost:
                x = xn
                res[:] = rn
                cost = cn
                lam = max(lam / 10.0, 1e-12)
                improved = True
                break
            lam *= 10.0
        if not improved or _largest_step(step) < 1e-12:
            break
        rw = _huber(res, w, floor)
        cost = 0.0
        for i in range(n_pts):
            cost += rw[i] * res[i] * res[i]
    return x


@njit(cache=True, nogil=True, error_model="numpy")
def _cone(p, w, nrm, floor, screen):  # pragma: no cover - compiled
    # two closed-form axes: the line meeting the normal lines best, and the
    # direction about which the normals make one angle (the smallest
    # eigenvector of their covariance), placed where the projected normal
    # lines meet; the start with the smaller profile residual wins
    n_pts = p.shape[0]
    a1, c1 = _revolution_axis(p, w, nrm)
    ok1, sa1, sc1, sr1, st1 = _cone_start(p, w, a1, c1)
    ws = w.sum()
    mean_n = np.zeros(3)
    for i in range(n_pts):
        for j in range(3):
            mean_n[j] += w[i] * nrm[i, j]
    qn = np.empty((n_pts, 3))
    for i in range(n_pts):
        for j in range(3):
            qn[i, j] = nrm[i, j] - mean_n[j] / ws
    _, vecs = _eigh(_weighted_scatter(qn, w))
    a2 = vecs[:, 0].copy()
    u2, v2 = _perp_basis(a2)
    c2 = _lines_meeting_point(_project2(p, u2, v2), _project2(nrm, u2, v2), w)
    ok2, sa2, sc2, sr2, st2 = _cone_start(p, w, a2, _comb(np.zeros(3), c2[0], u2, c2[1], v2))
    best = -1
    best_cost = 0.0
    res = np.empty(n_pts)
    for k in range(2):
        if k == 0:
            ok, a, c, r0, tan_a = ok1, sa1, sc1, sr1, st1
        else:
            ok, a, c, r0, tan_a = ok2, sa2, sc2, sr2, st2
        if not ok:
            continue
        hh, rr = _radial(p, c, a)
        den = math.sqrt(1.0 + tan_a * tan_a)
        cost = 0.0
        for i in range(n_pts):
            e = (rr[i] - r0 - hh[i] * tan_a) / den
            cost += w[i] * e * e
        if best < 0 or cost < best_cost:
            best, best_cost = k, cost
    if best < 0:
        return False, np.zeros(8)
    if best == 0:
        a, c, r0, tan_a = sa1, sc1, sr1, st1
    else:
        a, c, r0, tan_a = sa2, sc2, sr2, st2
    u, v = _perp_basis(a)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, r0, tan_a])
    if screen >= 0.0:
        _revolution_residual(3, x0, p, a, u, v, c, res)
        fin, rms = _wrms(res, w)
        if not (fin and rms <= screen):
            return False, np.zeros(8)
    x = _lm(3, x0, p, w, a, u, v, c, floor)
    ax = _unit3(_comb(a, x[0], u, x[1], v))
    pt = _comb(c, x[2], u, x[3], v)
    r, t = x[4], x[5]
    if t < 0:  # the apex is on the other side: flip the axis
        for j in range(3):
            ax[j] = -ax[j]
        t = -t
    # apex: where the radius r + h t reaches 0
    back = r / t if abs(t) > 1e-12 else 1e12
    out = np.zeros(8)
    for j in range(3):
        out[j] = pt[j] - back * ax[j]
        out[3 + j] = ax[j]
    out[6] = math.atan(abs(t))
    return True, out


@njit(cache=True, nogil=True, error_model="numpy")
def _torus(p, w, nrm, floor, screen):  # pragma: no cover - compiled
    n_pts = p.shape[0]
    a, c = _revolution_axis(p, w, nrm)
    h, rho = _radial(p, c, a)
    # the profile circle in (rho, h): Kasa fit
    aa = np.empty((n_pts, 3))
    bb = np.empty(n_pts)
    for i in range(n_pts):
        sw = math.sqrt(w[i])
        aa[i, 0] = 2.0 * rho[i] * sw
        aa[i, 1] = 2.0 * h[i] * sw
        aa[i, 2] = sw
        bb[i] = (rho[i] * rho[i] + h[i] * h[i]) * sw
    sol = _lstsq(aa, bb)
    big_r, h0 = sol[0], sol[1]
    small_r = math.sqrt(max(sol[2] + big_r * big_r + h0 * h0, 1e-300))
    c = _comb(c, h0, a, 0.0, a)
    u, v = _perp_basis(a)
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, big_r, small_r])
    if screen >= 0.0:
        res = np.empty(n_pts)
        _revolution_residual(4, x0, p, a, u, v, c, res)
        fin, rms = _wrms(res, w)
        if not (fin and rms <= screen):
            return False, np.zeros(8)
    x = _lm(4, x0, p, w, a, u, v, c, floor)
    ax = _canonical_axis(_unit3(_comb(a, x[0], u, x[1], v)))
    ct = _comb(c, x[2], u, x[3], v)
    out = np.zeros(8)
    for j in range(3):
        out[j] = ax[j]
        out[3 + j] = ct[j] + x[4] * a[j]
    out[6] = x[5]
    out[7] = abs(x[6])
    return True, out


@njit(cache=True, nogil=True, error_model="numpy")
def _frame(p, w):  # pragma: no cover - compiled
    """(ok, points in the unit frame, its centre, its scale): centred on the
    weighted centroid, scaled by the weighted RMS radius (ok False when that
    is not positive)."""
    n_pts = p.shape[0]
    wsum = w.sum()
    center = _weighted_centroid(p, w)
    q = np.empty((n_pts, 3))
    acc = 0.0
    for i in range(n_pts):
        for j in range(3):
            q[i, j] = p[i, j] - center[j]
        acc += w[i] * (q[i, 0] * q[i, 0] + q[i, 1] * q[i, 1] + q[i, 2] * q[i, 2])
    scale = math.sqrt(acc / wsum)
    if not scale > 0:
        return False, q, center, 1.0
    for i in range(n_pts):
        for j in range(3):
            q[i, j] /= scale
    return True, q, center, scale


_KERNELS = (_plane, _sphere, _cylinder, _cone, _torus)  # by `surface_measures.KIND_CODES`


def fit_packed(code, p, w, nrm, scale_floor=0.0, screen=None):
    """(ok, packed parameters in the units of `p`) of the fit of kind `code`
    (`surface_measures.KIND_CODES`); see `surface_fitting.fit`.

    The points go into the unit frame here (centred on their weighted
    centroid, scaled by their weighted RMS radius), the kind's kernel fits
    them, and its parameters come back: points scale and shift, lengths
    scale, directions and angles stay.
    """
    w = np.ascontiguousarray(w, dtype=np.float64)
    ok, q, center, scale = _frame(np.ascontiguousarray(p, dtype=np.float64), w)
    if not ok:
        return False, np.zeros(8)
    nrm = np.ascontiguousarray(nrm, dtype=np.float64)
    floor = max(float(scale_floor) / scale, 1e-12)
    with np.errstate(all="ignore"):
        if code == 0:
            ok, par = _plane(q, w, nrm, floor)
        else:
            ok, par = _KERNELS[code](q, w, nrm, floor, -1.0 if screen is None else float(screen) / scale)
        if not ok:
            return False, par
        if code == 0:
            par[3] = par[3] * scale + float(center @ par[:3])
        else:
            at = 3 if code in (2, 4) else 0  # where the point, centre or apex is
            par[at:at + 3] = par[at:at + 3] * scale + center
            if code == 1:
                par[3] *= scale
            elif code != 3:
                par[6:8] *= scale
    return bool(np.all(np.isfinite(par))), par
