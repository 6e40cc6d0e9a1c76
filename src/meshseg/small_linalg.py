"""Dense linear algebra of a few unknowns, compiled, without LAPACK.

The primitive fits (`meshseg.surface_fit_kernels`) solve systems of at
most 7 unknowns thousands of times; numba's ``numpy.linalg`` needs SciPy's
LAPACK at run time, which meshseg does not depend on. Each routine here
matches its numpy counterpart (tests/test_fit_kernels.py):

* `_eigh`: symmetric eigen-decomposition by cyclic Jacobi rotations,
  eigenvalues ascending as ``numpy.linalg.eigh`` gives them (an
  eigenvector's sign is arbitrary in both);
* `_solve`: Gaussian elimination with partial pivoting, failing on an
  exactly zero pivot as LAPACK's ``gesv`` does;
* `_lstsq`: the minimum-norm least-squares solution by one-sided Jacobi
  SVD, singular values at most ``eps * max(m, n) * s_max`` dropped, which
  is ``numpy.linalg.lstsq(..., rcond=None)``;
* `_weighted_scatter`: ``(x * w[:, None]).T @ x``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit

_EPS = 2.220446049250313e-16


@njit(cache=True, nogil=True, error_model="numpy")
def _rotation(theta):  # pragma: no cover - compiled
    """(cos, sin) of the Jacobi rotation with cot(2 phi) = `theta`: the
    smaller root t of t^2 + 2 theta t - 1 = 0 (|phi| <= 45 degrees)."""
    if abs(theta) > 1e150:
        t = 0.5 / theta
    else:
        t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
        if theta < 0.0:
            t = -t
    c = 1.0 / math.sqrt(t * t + 1.0)
    return c, t * c


@njit(cache=True, nogil=True, error_model="numpy")
def _rotate_columns(a, p, q, c, s):  # pragma: no cover - compiled
    """Columns p and q of `a` turned by the rotation (c, s), in place."""
    for k in range(a.shape[0]):
        akp, akq = a[k, p], a[k, q]
        a[k, p] = c * akp - s * akq
        a[k, q] = s * akp + c * akq


@njit(cache=True, nogil=True, error_model="numpy")
def _eigh(a):  # pragma: no cover - compiled
    """(eigenvalues ascending, eigenvectors as columns) of the symmetric `a`."""
    n = a.shape[0]
    m = a.copy()
    v = np.zeros((n, n))
    for i in range(n):
        v[i, i] = 1.0
    total = 0.0
    for i in range(n):
        for j in range(n):
            total += m[i, j] * m[i, j]
    for _ in range(100):
        off = 0.0
        for i in range(n - 1):
            for j in range(i + 1, n):
                off += m[i, j] * m[i, j]
        if not off > 1e-36 * total:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = m[p, q]
                if apq == 0.0:
                    continue
                c, s = _rotation((m[q, q] - m[p, p]) / (2.0 * apq))
                _rotate_columns(m, p, q, c, s)
                for k in range(n):
                    mpk, mqk = m[p, k], m[q, k]
                    m[p, k] = c * mpk - s * mqk
                    m[q, k] = s * mpk + c * mqk
                _rotate_columns(v, p, q, c, s)
    # ascending, ties in index order (a selection: n is at most 7)
    taken = np.zeros(n, dtype=np.bool_)
    out_vals = np.empty(n)
    out_vecs = np.empty((n, n))
    for j in range(n):
        pick = -1
        for i in range(n):
            if not taken[i] and (pick < 0 or m[i, i] < m[pick, pick]):
                pick = i
        if pick < 0:  # NaN on the diagonal: keep the index order
            for i in range(n):
                if not taken[i]:
                    pick = i
                    break
        taken[pick] = True
        out_vals[j] = m[pick, pick]
        for i in range(n):
            out_vecs[i, j] = v[i, pick]
    return out_vals, out_vecs


@njit(cache=True, nogil=True, error_model="numpy")
def _solve(a, b):  # pragma: no cover - compiled
    """(ok, x) with ``a x = b``; ok False on an exactly zero pivot."""
    n = a.shape[0]
    m = a.copy()
    x = b.copy()
    for col in range(n):
        piv = col
        best = abs(m[col, col])
        for r in range(col + 1, n):
            if abs(m[r, col]) > best:
                best = abs(m[r, col])
                piv = r
        if m[piv, col] == 0.0:
            return False, x
        if piv != col:
            for k in range(n):
                m[col, k], m[piv, k] = m[piv, k], m[col, k]
            x[col], x[piv] = x[piv], x[col]
        for r in range(col + 1, n):
            f = m[r, col] / m[col, col]
            if f != 0.0:
                for k in range(col, n):
                    m[r, k] -= f * m[col, k]
                x[r] -= f * x[col]
    for r in range(n - 1, -1, -1):
        acc = x[r]
        for k in range(r + 1, n):
            acc -= m[r, k] * x[k]
        x[r] = acc / m[r, r]
    return True, x


@njit(cache=True, nogil=True, error_model="numpy")
def _lstsq(a, b):  # pragma: no cover - compiled
    """Minimum-norm least-squares solution of ``a x ~ b`` (one-sided Jacobi SVD)."""
    rows, n = a.shape
    u = a.copy()
    v = np.zeros((n, n))
    for i in range(n):
        v[i, i] = 1.0
    for _ in range(60):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(rows):
                    alpha += u[i, p] * u[i, p]
                    beta += u[i, q] * u[i, q]
                    gamma += u[i, p] * u[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                c, s = _rotation((beta - alpha) / (2.0 * gamma))
                _rotate_columns(u, p, q, c, s)
                _rotate_columns(v, p, q, c, s)
        if not rotated:
            break
    sig = np.empty(n)
    smax = 0.0
    for j in range(n):
        acc = 0.0
        for i in range(rows):
            acc += u[i, j] * u[i, j]
        sig[j] = math.sqrt(acc)
        if sig[j] > smax:
            smax = sig[j]
    cut = _EPS * max(rows, n) * smax
    x = np.zeros(n)
    for j in range(n):
        if not sig[j] > cut:
            continue
        acc = 0.0
        for i in range(rows):
            acc += u[i, j] * b[i]
        coef = acc / (sig[j] * sig[j])  # u's column is sigma times the unit singular vector
        for i in range(n):
            x[i] += coef * v[i, j]
    return x


@njit(cache=True, nogil=True, error_model="numpy")
def _weighted_scatter(x, w):  # pragma: no cover - compiled
    """``(x * w[:, None]).T @ x``."""
    n, d = x.shape
    out = np.zeros((d, d))
    for i in range(n):
        for j in range(d):
            wj = w[i] * x[i, j]
            for k in range(d):
                out[j, k] += wj * x[i, k]
    return out
