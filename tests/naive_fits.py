"""The numpy form of meshseg's primitive fits: the reference of
`meshseg.surface_fit_kernels` (the compiled fits `surface_fitting.fit`
runs), step for step the same algorithm (see `meshseg.surface_fitting`),
array by array."""

import math

import numpy as np

from meshseg.surface_fitting import HUBER_K, _radial, _unit

_ITER = 8


def _perp_basis(a):
    a = a / np.linalg.norm(a)
    t = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, t)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def _canonical_axis(a):
    """The sign of an axis with its largest component positive (deterministic)."""
    a = a / np.linalg.norm(a)
    return -a if a[np.argmax(np.abs(a))] < 0 else a


# ----------------------------------------------------------------------------
# robust weights


def _huber(r, w, floor):
    s = 1.4826 * float(np.median(np.abs(r))) if r.size else 0.0
    s = max(s, floor)
    t = np.abs(r) / (HUBER_K * s)
    return w * np.where(t > 1.0, 1.0 / np.maximum(t, 1e-300), 1.0)


# ----------------------------------------------------------------------------
# the fits (in the unit frame)


def _fit_plane_unit(p, w, nrm, floor):
    rw = w
    for _ in range(3):
        c = (rw @ p) / rw.sum()
        q = p - c
        cov = (q * rw[:, None]).T @ q
        _, vecs = np.linalg.eigh(cov)
        n = vecs[:, 0]
        side = (w @ nrm) @ n
        if abs(side) <= 1e-12 * float(w @ np.abs(nrm).sum(axis=1)):  # the normals do not decide
            side = n[np.argmax(np.abs(n))]
        if side < 0:
            n = -n
        r = (p - c) @ n
        rw = _huber(r, w, floor)
    return {"normal": n, "offset": float(c @ n)}


def _fit_sphere_unit(p, w, nrm, floor, screen=None):
    a = np.hstack([2.0 * p, np.ones((p.shape[0], 1))])
    b = np.einsum("ij,ij->i", p, p)
    sw = np.sqrt(w)
    sol = np.linalg.lstsq(a * sw[:, None], b * sw, rcond=None)[0]
    c = sol[:3]
    r = math.sqrt(max(sol[3] + c @ c, 1e-300))
    if not _screened(lambda x: np.linalg.norm(p - x[:3], axis=1) - x[3], [*c, r], w, screen):
        return None
    rw = w
    for _ in range(_ITER):
        d = p - c
        dist = np.linalg.norm(d, axis=1)
        res = dist - r
        rw = _huber(res, w, floor)
        jac = np.hstack([-d / np.maximum(dist, 1e-300)[:, None], -np.ones((p.shape[0], 1))])
        step = _gn_step(jac, res, rw)
        if step is None:
            break
        c = c + step[:3]
        r = r + step[3]
        if np.abs(step).max() < 1e-12:
            break
    return {"center": c, "radius": abs(float(r))}


def _gn_step(jac, res, rw):
    jw = jac * rw[:, None]
    jtj = jw.T @ jac
    jtr = jw.T @ res
    try:
        step = -np.linalg.solve(jtj + 1e-12 * np.trace(jtj) * np.eye(jtj.shape[0]), jtr)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(step)):
        return None
    return step


def _axis_from_normals(w, nrm):
    scatter = (nrm * w[:, None]).T @ nrm
    _, vecs = np.linalg.eigh(scatter)
    return vecs[:, 0]


def _lines_meeting_point(p2, m2, w):
    """Least-squares point closest to the 2-D lines through `p2` along `m2`."""
    m2 = _unit(m2)
    proj = np.eye(2)[None] - m2[:, :, None] * m2[:, None, :]
    a = np.einsum("i,ijk->jk", w, proj)
    b = np.einsum("i,ijk,ik->j", w, proj, p2)
    try:
        return np.linalg.solve(a + 1e-12 * np.trace(a) * np.eye(2), b)
    except np.linalg.LinAlgError:
        return (w @ p2) / w.sum()


def _fit_cylinder_unit(p, w, nrm, floor, screen=None):
    a = _axis_from_normals(w, nrm)
    u, v = _perp_basis(a)
    p2 = np.stack([p @ u, p @ v], axis=1)
    m2 = np.stack([nrm @ u, nrm @ v], axis=1)
    c2 = _lines_meeting_point(p2, m2, w)
    c = c2[0] * u + c2[1] * v
    r = float(w @ np.linalg.norm(p2 - c2, axis=1) / w.sum())
    if not _screened(lambda x: np.linalg.norm(p2 - x[:2], axis=1) - x[2], [*c2, r], w, screen):
        return None
    for _ in range(_ITER):
        u, v = _perp_basis(a)
        q = p - c
        h, rv, rho = _radial(q, a)
        e = rv / np.maximum(rho, 1e-300)[:, None]
        res = rho - r
        rw = _huber(res, w, floor)
        eu, ev = e @ u, e @ v
        jac = np.stack([-h * eu, -h * ev, -eu, -ev, -np.ones_like(h)], axis=1)
        step = _gn_step(jac, res, rw)
        if step is None:
            break
        a = _unit(a + step[0] * u + step[1] * v)
        c = c + step[2] * u + step[3] * v
        r = r + step[4]
        if np.abs(step).max() < 1e-12:
            break
    a = _canonical_axis(a)
    c = c - (c @ a) * a  # the axis point nearest the frame's origin (the centroid)
    return {"axis": a, "point": c, "radius": abs(float(r))}


def _revolution_axis(p, w, nrm):
    """Axis (direction, point) of the line meeting all normal lines best."""
    m = np.cross(p, nrm)
    l6 = np.hstack([nrm, m])  # line (n, p x n); axis (a, c x a) meets it iff a.m_i + n_i.(c x a) = 0
    big = (l6 * w[:, None]).T @ l6
    # rows: [n, m]; unknown x = (mbar, a) with l6 . (mbar, a) = n.mbar + m.a
    aa = big[3:, 3:]
    ab = big[3:, :3]
    bb = big[:3, :3]
    bb_inv = np.linalg.pinv(bb, rcond=1e-10)
    schur = aa - ab @ bb_inv @ ab.T
    _, vecs = np.linalg.eigh(0.5 * (schur + schur.T))
    a = vecs[:, 0]
    mbar = -bb_inv @ ab.T @ a
    # mbar = c x a for the axis point c nearest the origin: c = a x mbar
    c = np.cross(a, mbar)
    return _unit(a), c


def _lm(params, residual, w, floor, iters=_ITER):
    """Levenberg-Marquardt with forward-difference Jacobian and Huber weights."""
    x = np.array(params, dtype=np.float64)
    res = residual(x)
    rw = _huber(res, w, floor)
    cost = float(rw @ (res * res))
    lam = 1e-3
    for _ in range(iters):
        jac = np.empty((res.shape[0], x.shape[0]))
        for j in range(x.shape[0]):
            dx = 1e-7 * max(1.0, abs(x[j]))
            xj = x.copy()
            xj[j] += dx
            jac[:, j] = (residual(xj) - res) / dx
        jw = jac * rw[:, None]
        jtj = jw.T @ jac
        jtr = jw.T @ res
        improved = False
        for _ in range(6):
            try:
                step = -np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), jtr)
            except np.linalg.LinAlgError:
                break
            xn = x + step
            rn = residual(xn)
            if np.all(np.isfinite(rn)):
                cn = float(rw @ (rn * rn))
                if cn <= cost:
                    x, res, cost = xn, rn, cn
                    lam = max(lam / 10.0, 1e-12)
                    improved = True
                    break
            lam *= 10.0
        if not improved or np.abs(step).max() < 1e-12:
            break
        rw = _huber(res, w, floor)
        cost = float(rw @ (res * res))
    return x


def _screened(residual, x0, w, screen):
    """False when the closed-form estimate is already far outside tolerance."""
    if screen is None:
        return True
    r = residual(np.asarray(x0, dtype=np.float64))
    return bool(np.all(np.isfinite(r))) and math.sqrt(float(w @ (r * r)) / float(w.sum())) <= screen


def _cone_start(p, w, nrm, a, c):
    """Closed-form cone about the axis (a, c): a 2-D total least squares line
    rho = r0 + h tan(alpha) through the (h, rho) profile."""
    h, _, rho = _radial(p - c, a)
    pts = np.stack([h, rho], axis=1)
    mean = (w @ pts) / w.sum()
    q = pts - mean
    _, vecs = np.linalg.eigh((q * w[:, None]).T @ q)
    d = vecs[:, 1]
    if d[0] < 0:
        d = -d
    if abs(d[0]) < 1e-12:
        return None
    return a, c + mean[0] * a, mean[1], d[1] / d[0]


def _fit_cone_unit(p, w, nrm, floor, screen=None):
    # Two closed-form axes: the line meeting the normal lines best, and the
    # direction about which the normals make one angle (the smallest
    # eigenvector of their covariance: a cone's normals lie on a circle of
    # the Gauss sphere), placed where the projected normal lines meet. The
    # second is the better on a narrow band (a chamfer one triangle wide).
    starts = []
    a1, c1 = _revolution_axis(p, w, nrm)
    starts.append(_cone_start(p, w, nrm, a1, c1))
    mean_n = (w @ nrm) / w.sum()
    qn = nrm - mean_n
    _, vecs = np.linalg.eigh((qn * w[:, None]).T @ qn)
    a2 = vecs[:, 0]
    u2, v2 = _perp_basis(a2)
    c2 = _lines_meeting_point(np.stack([p @ u2, p @ v2], 1), np.stack([nrm @ u2, nrm @ v2], 1), w)
    starts.append(_cone_start(p, w, nrm, a2, c2[0] * u2 + c2[1] * v2))
    best = None
    for st in starts:
        if st is None:
            continue
        a, c, r0, tan_a = st
        hh, _, rr = _radial(p - c, a)
        res = (rr - r0 - hh * tan_a) / math.sqrt(1.0 + tan_a * tan_a)
        cost = float(w @ (res * res))
        if best is None or cost < best[0]:
            best = (cost, st)
    if best is None:
        return None
    a, c, r0, tan_a = best[1]
    u, v = _perp_basis(a)

    def unpack(x):
        ax = _unit(a + x[0] * u + x[1] * v)
        pt = c + x[2] * u + x[3] * v
        return ax, pt, x[4], x[5]

    def residual(x):
        ax, pt, r, t = unpack(x)
        hh, _, rr = _radial(p - pt, ax)
        return (rr - r - hh * t) / math.sqrt(1.0 + t * t)

    x0 = [0.0, 0.0, 0.0, 0.0, r0, tan_a]
    if not _screened(residual, x0, w, screen):
        return None
    x = _lm(x0, residual, w, floor)
    ax, pt, r, t = unpack(x)
    if t < 0:  # the apex is on the other side: flip the axis
        ax, t = -ax, -t
    # apex: where the radius r + h t reaches 0
    apex = pt - (r / t) * ax if abs(t) > 1e-12 else pt - 1e12 * ax
    return {"apex": apex, "axis": ax, "half_angle": float(math.atan(abs(t)))}


def _fit_torus_unit(p, w, nrm, floor, screen=None):
    a, c = _revolution_axis(p, w, nrm)
    h, _, rho = _radial(p - c, a)
    # profile circle in (rho, h): Kasa fit
    pts = np.stack([rho, h], axis=1)
    aa = np.hstack([2.0 * pts, np.ones((pts.shape[0], 1))])
    bb = np.einsum("ij,ij->i", pts, pts)
    sw = np.sqrt(w)
    sol = np.linalg.lstsq(aa * sw[:, None], bb * sw, rcond=None)[0]
    big_r, h0 = sol[0], sol[1]
    small_r = math.sqrt(max(sol[2] + big_r * big_r + h0 * h0, 1e-300))
    c = c + h0 * a
    u, v = _perp_basis(a)

    def unpack(x):
        ax = _unit(a + x[0] * u + x[1] * v)
        ct = c + x[2] * u + x[3] * v + x[4] * a
        return ax, ct, x[5], x[6]

    def residual(x):
        ax, ct, rr_big, rr = unpack(x)
        hh, _, rh = _radial(p - ct, ax)
        return np.hypot(rh - rr_big, hh) - rr

    x0 = [0.0, 0.0, 0.0, 0.0, 0.0, big_r, small_r]
    if not _screened(residual, x0, w, screen):
        return None
    x = _lm(x0, residual, w, floor)
    ax, ct, rr_big, rr = unpack(x)
    return {"axis": _canonical_axis(ax), "center": ct,
            "major_radius": float(rr_big), "minor_radius": abs(float(rr))}


_FITS = {
    "plane": _fit_plane_unit,
    "sphere": _fit_sphere_unit,
    "cylinder": _fit_cylinder_unit,
    "cone": _fit_cone_unit,
    "torus": _fit_torus_unit,
}


def fit_reference(kind, p, w, nrm, scale_floor=0.0, screen=None):
    """`meshseg.surface_fitting.fit` in numpy."""
    wsum = float(w.sum())
    center = (w @ p) / wsum
    q = p - center
    scale = math.sqrt(float(w @ np.einsum("ij,ij->i", q, q)) / wsum)
    if not scale > 0:
        return None
    q = q / scale
    floor = max(scale_floor / scale, 1e-12)
    with np.errstate(all="ignore"):
        try:
            if kind != "plane":
                par = _FITS[kind](q, w, nrm, floor, None if screen is None else screen / scale)
            else:
                par = _FITS[kind](q, w, nrm, floor)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            return None
    if par is None:
        return None
    return _from_unit(kind, par, center, scale)


def _from_unit(kind, par, center, scale):
    out = {}
    for key, val in par.items():
        if key in ("normal", "axis"):
            out[key] = np.asarray(val, dtype=np.float64)
        elif key in ("point", "center", "apex"):
            out[key] = np.asarray(val, dtype=np.float64) * scale + center
        elif key in ("radius", "major_radius", "minor_radius"):
            out[key] = float(val) * scale
        elif key == "offset":
            out[key] = float(val) * scale + float(center @ par["normal"])
        else:
            out[key] = float(val)
    if not all(np.all(np.isfinite(v)) for v in out.values()):
        return None
    return out
