"""Analytic test meshes: surfaces of revolution sampled on a grid, a plane grid."""

import numpy as np


def revolve(profile, sections, closed=False):
    """Triangulate the surface swept by `profile` (rows (rho, z)) around z.

    `closed`: the profile is a closed curve (a torus). Returns (vertices, faces).
    """
    profile = np.asarray(profile, dtype=np.float64)
    nv = profile.shape[0]
    u = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    rho, z = profile[:, 0], profile[:, 1]
    verts = np.stack(
        [rho[None, :] * np.cos(u)[:, None], rho[None, :] * np.sin(u)[:, None], np.broadcast_to(z, (sections, nv))],
        axis=-1,
    ).reshape(-1, 3)
    idx = np.arange(sections * nv).reshape(sections, nv)
    i1 = np.roll(idx, -1, axis=0)
    cols = nv if closed else nv - 1
    a, b = idx[:, :cols], i1[:, :cols]
    c, d = np.roll(i1, -1, axis=1)[:, :cols], np.roll(idx, -1, axis=1)[:, :cols]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces


def cylinder(radius=2.0, height=5.0, sections=32, rows=6):
    z = np.linspace(-height / 2, height / 2, rows + 1)
    return revolve(np.stack([np.full_like(z, radius), z], 1), sections)


def cone(r0=1.0, r1=3.0, height=4.0, sections=32, rows=6):
    t = np.linspace(0.0, 1.0, rows + 1)
    return revolve(np.stack([r0 + (r1 - r0) * t, height * t], 1), sections)


def sphere_zone(radius=2.0, lat0=-1.2, lat1=1.2, sections=32, rows=12):
    lat = np.linspace(lat0, lat1, rows + 1)
    return revolve(np.stack([radius * np.cos(lat), radius * np.sin(lat)], 1), sections)


def torus(major=3.0, minor=1.0, sections=48, rows=24, v0=0.0, v1=2 * np.pi):
    closed = np.isclose(v1 - v0, 2 * np.pi)
    v = np.linspace(v0, v1, rows, endpoint=False) if closed else np.linspace(v0, v1, rows + 1)
    return revolve(np.stack([major + minor * np.cos(v), minor * np.sin(v)], 1), sections, closed=closed)


def plane_grid(n=10, size=4.0):
    x = np.linspace(0, size, n + 1)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    verts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], 1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return verts, faces


def rotation(seed):
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def place(verts, seed, shift=(1.0, -2.0, 3.0)):
    """Rotate (random, by `seed`) and translate; return (verts, rotation)."""
    rot = rotation(seed)
    return verts @ rot.T + np.asarray(shift), rot


def noisy(verts, faces, x, seed):
    """Gaussian noise per coordinate, sigma = x/100 of the mean edge length."""
    if x == 0:
        return verts
    e = verts[faces[:, [1, 2, 0]]] - verts[faces]
    mean = float(np.linalg.norm(e, axis=2).mean())
    return verts + np.random.default_rng(seed).normal(scale=x / 100.0 * mean, size=verts.shape)
