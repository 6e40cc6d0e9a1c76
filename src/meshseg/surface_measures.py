"""How far a region lies from a fitted surface: one compiled pass.

`measure` gives the six numbers `meshseg.surfaces.SurfaceMesh.ratio`
compares with the tolerances (docs/ALGORITHM.md, S5-S7): the RMS
(area-weighted) and largest distance of the region's vertices to the
surface, the RMS angle between its faces' normals and the normals of their
chord triangles (the triangles their vertices make once moved onto the
surface), the RMS and largest chord sag ``L theta / 8`` of its edges, and
the largest angle between a face's normal and the surface's at one of its
corners. The arithmetic is that of the numpy reference
`meshseg.surfaces.SurfaceMesh.measure_reference`, in one loop over the
vertices and one over the faces instead of some thirty array passes.

A surface goes in as a kind code and a parameter vector (`pack`):
plane ``(normal, offset)``, sphere ``(center, radius)``, cylinder ``(axis,
point, radius)``, cone ``(apex, axis, half_angle)``, torus ``(axis, center,
major_radius, minor_radius)``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit

__all__ = ["KIND_CODES", "N_SUMS", "pack", "unpack", "measure", "sums", "many", "combine", "finish", "finish_many"]

N_SUMS = 9

KIND_CODES = {"plane": 0, "sphere": 1, "cylinder": 2, "cone": 3, "torus": 4}


def pack(kind, par):
    """(code, float64 vector) of the surface `par` of `kind`."""
    if kind == "plane":
        vec = [*par["normal"], par["offset"]]
    elif kind == "sphere":
        vec = [*par["center"], par["radius"]]
    elif kind == "cylinder":
        vec = [*par["axis"], *par["point"], par["radius"]]
    elif kind == "cone":
        vec = [*par["apex"], *par["axis"], par["half_angle"]]
    elif kind == "torus":
        vec = [*par["axis"], *par["center"], par["major_radius"], par["minor_radius"]]
    else:
        raise ValueError(f"unknown surface kind {kind!r}")
    out = np.zeros(8)
    out[: len(vec)] = vec
    return KIND_CODES[kind], out


def unpack(kind, vec):
    """The parameter dict of a packed surface: the inverse of `pack`."""
    if kind == "plane":
        return {"normal": vec[:3].copy(), "offset": float(vec[3])}
    if kind == "sphere":
        return {"center": vec[:3].copy(), "radius": float(vec[3])}
    if kind == "cylinder":
        return {"axis": vec[:3].copy(), "point": vec[3:6].copy(), "radius": float(vec[6])}
    if kind == "cone":
        return {"apex": vec[:3].copy(), "axis": vec[3:6].copy(), "half_angle": float(vec[6])}
    return {"axis": vec[:3].copy(), "center": vec[3:6].copy(), "major_radius": float(vec[6]),
            "minor_radius": float(vec[7])}


def measure(kind, par, vertices, vid, w, nrm, tri, fidx, normals, areas, degenerate):
    """(rms_d, max_d, rms_angle, sag_rms, sag_max, deviation) of one region.

    `vid` (n,) are the region's vertex ids, `w` (n,) their weights, `nrm`
    (n, 3) their unit normals, `tri` (t, 3) its faces in local vertex
    numbering and `fidx` (t,) their ids; `normals`, `areas` and
    `degenerate` are the mesh's per-face arrays.
    """
    return finish(sums(kind, par, vertices, vid, w, nrm, tri, fidx, normals, areas, degenerate))


def sums(kind, par, vertices, vid, w, nrm, tri, fidx, normals, areas, degenerate):
    """The additive sums behind `measure` (``N_SUMS`` floats): over two sets
    of faces measured against one surface, `combine` of their sums is the
    sums of their union (up to the vertex normals where they meet, which
    only the sag's bound uses)."""
    code, vec = pack(kind, par)
    n, t = vid.shape[0], tri.shape[0]
    return many(np.array([code]), vec[None, :], vertices, vid, w, nrm, tri, fidx,
                np.array([0, n]), np.array([0, t]), normals, areas, degenerate)[0]


def many(codes, pars, vertices, vid, w, nrm, tri, fidx, voff, foff, normals, areas, degenerate):
    """`sums` of k regions at once: region r has the vertex records
    ``voff[r]:voff[r+1]`` and faces ``foff[r]:foff[r+1]`` of the arrays;
    `pars` is (k, 8). Returns (k, N_SUMS)."""
    return _sums_many(
        np.ascontiguousarray(codes, dtype=np.int64), np.ascontiguousarray(pars, dtype=np.float64),
        vertices, np.ascontiguousarray(vid, dtype=np.int64), np.ascontiguousarray(w, dtype=np.float64),
        np.ascontiguousarray(nrm, dtype=np.float64), np.ascontiguousarray(tri, dtype=np.int64),
        np.ascontiguousarray(fidx, dtype=np.int64), np.ascontiguousarray(voff, dtype=np.int64),
        np.ascontiguousarray(foff, dtype=np.int64), normals, areas, degenerate)


def combine(a, b):
    """The sums of the union of two disjoint sets of faces (see `sums`)."""
    out = a + b
    out[..., 2] = np.maximum(a[..., 2], b[..., 2])
    out[..., 5] = np.minimum(a[..., 5], b[..., 5])
    out[..., 8] = np.maximum(a[..., 8], b[..., 8])
    return out


def finish(s):
    """The six measures of `measure` from sums (one region: a tuple)."""
    rms_d = math.sqrt(s[1] / s[0])
    good = s[5] <= 1.5
    rms_a = math.sqrt(s[4] / max(s[3], 1e-300)) if good else 0.0
    dev = math.acos(min(max(s[5], 0.0), 1.0)) if good else 0.0
    sag_rms = math.sqrt(s[6] / s[7]) if s[7] > 0 else math.nan
    return rms_d, float(s[2]), rms_a, sag_rms, float(s[8]), dev


def finish_many(s):
    """`finish` of (k, N_SUMS) sums: six (k,) arrays."""
    with np.errstate(all="ignore"):
        good = s[:, 5] <= 1.5
        rms_d = np.sqrt(s[:, 1] / s[:, 0])
        rms_a = np.where(good, np.sqrt(s[:, 4] / np.maximum(s[:, 3], 1e-300)), 0.0)
        dev = np.where(good, np.arccos(np.clip(s[:, 5], 0.0, 1.0)), 0.0)
        sag_rms = np.where(s[:, 7] > 0, np.sqrt(s[:, 6] / np.where(s[:, 7] > 0, s[:, 7], 1.0)), np.nan)
    return rms_d, s[:, 2].copy(), rms_a, sag_rms, s[:, 8].copy(), dev


@njit(cache=True, nogil=True)
def _region_sums(code, par, vertices, vid, w, nrm, tri, fidx, normals, areas, degenerate, out):  # pragma: no cover - compiled
    n = vid.shape[0]
    sd = np.empty(n)
    sn = np.empty((n, 3))
    wsum = 0.0
    sq = 0.0
    max_d = 0.0
    for i in range(n):
        v = vid[i]
        px, py, pz = vertices[v, 0], vertices[v, 1], vertices[v, 2]
        if code == 0:
            d = px * par[0] + py * par[1] + pz * par[2] - par[3]
            nx, ny, nz = par[0], par[1], par[2]
        elif code == 1:
            qx, qy, qz = px - par[0], py - par[1], pz - par[2]
            ln = math.sqrt(qx * qx + qy * qy + qz * qz)
            d = ln - par[3]
            s = ln if ln > 0 else 1.0
            nx, ny, nz = qx / s, qy / s, qz / s
        else:
            if code == 2 or code == 4:
                ax, ay, az = par[0], par[1], par[2]
                qx, qy, qz = px - par[3], py - par[4], pz - par[5]
            else:
                ax, ay, az = par[3], par[4], par[5]
                qx, qy, qz = px - par[0], py - par[1], pz - par[2]
            h = qx * ax + qy * ay + qz * az
            rx, ry, rz = qx - h * ax, qy - h * ay, qz - h * az
            rho = math.sqrt(rx * rx + ry * ry + rz * rz)
            s = rho if rho > 0 else 1.0
            ex, ey, ez = rx / s, ry / s, rz / s
            if code == 2:
                d = rho - par[6]
                nx, ny, nz = ex, ey, ez
            elif code == 3:
                ca, sa = math.cos(par[6]), math.sin(par[6])
                d = rho * ca - h * sa
                nx, ny, nz = ca * ex - sa * ax, ca * ey - sa * ay, ca * ez - sa * az
                ln = math.sqrt(nx * nx + ny * ny + nz * nz)
                s = ln if ln > 0 else 1.0
                nx, ny, nz = nx / s, ny / s, nz / s
            else:
                d = math.hypot(rho - par[6], h) - par[7]
                t = rho - par[6]
                nx, ny, nz = t * ex + h * ax, t * ey + h * ay, t * ez + h * az
                ln = math.sqrt(nx * nx + ny * ny + nz * nz)
                s = ln if ln > 0 else 1.0
                nx, ny, nz = nx / s, ny / s, nz / s
        sd[i] = d
        sn[i, 0], sn[i, 1], sn[i, 2] = nx, ny, nz
        ad = abs(d)
        wsum += w[i]
        sq += w[i] * ad * ad
        if ad > max_d or i == 0:
            max_d = ad
    t_n = tri.shape[0]
    fa_sum = 0.0
    ang_sq = 0.0
    low = 2.0
    any_good = False
    sag_sq = 0.0
    sag_max = 0.0
    for j in range(t_n):
        f = fidx[j]
        good = not degenerate[f]
        i0, i1, i2 = tri[j, 0], tri[j, 1], tri[j, 2]
        if good:
            any_good = True
            fx, fy, fz = normals[f, 0], normals[f, 1], normals[f, 2]
            # chord triangle: the vertices moved onto the surface
            v0, v1, v2 = vid[i0], vid[i1], vid[i2]
            p0x = vertices[v0, 0] - sd[i0] * sn[i0, 0]
            p0y = vertices[v0, 1] - sd[i0] * sn[i0, 1]
            p0z = vertices[v0, 2] - sd[i0] * sn[i0, 2]
            ux = vertices[v1, 0] - sd[i1] * sn[i1, 0] - p0x
            uy = vertices[v1, 1] - sd[i1] * sn[i1, 1] - p0y
            uz = vertices[v1, 2] - sd[i1] * sn[i1, 2] - p0z
            vx = vertices[v2, 0] - sd[i2] * sn[i2, 0] - p0x
            vy = vertices[v2, 1] - sd[i2] * sn[i2, 1] - p0y
            vz = vertices[v2, 2] - sd[i2] * sn[i2, 2] - p0z
            cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
            cl = math.sqrt(cx * cx + cy * cy + cz * cz)
            ang = 0.0
            if cl > 0:
                cs = abs(cx * fx + cy * fy + cz * fz) / cl
                ang = math.acos(min(max(cs, 0.0), 1.0))
            a = areas[f]
            fa_sum += a
            ang_sq += a * ang * ang
            for c in range(3):
                k = tri[j, c]
                cc = abs(sn[k, 0] * fx + sn[k, 1] * fy + sn[k, 2] * fz)
                if cc < low:
                    low = cc
        for c in range(3):
            a_ = tri[j, c]
            b_ = tri[j, (c + 1) % 3]
            dx = vertices[vid[a_], 0] - vertices[vid[b_], 0]
            dy = vertices[vid[a_], 1] - vertices[vid[b_], 1]
            dz = vertices[vid[a_], 2] - vertices[vid[b_], 2]
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            # the smaller of the surface's and the mesh's turn along the edge:
            # acos falls, so it is the acos of the larger cosine (one acos);
            # a plane's normal does not turn
            th = 0.0
            if code != 0:
                cs = abs(sn[a_, 0] * sn[b_, 0] + sn[a_, 1] * sn[b_, 1] + sn[a_, 2] * sn[b_, 2])
                cm = abs(nrm[a_, 0] * nrm[b_, 0] + nrm[a_, 1] * nrm[b_, 1] + nrm[a_, 2] * nrm[b_, 2])
                th = math.acos(min(max(max(cs, cm), 0.0), 1.0))
            sag = length * th / 8.0
            sag_sq += sag * sag
            if sag > sag_max:
                sag_max = sag
    out[0] = wsum
    out[1] = sq
    out[2] = max_d
    out[3] = fa_sum
    out[4] = ang_sq
    out[5] = low if any_good else 2.0
    out[6] = sag_sq
    out[7] = 3.0 * t_n
    out[8] = sag_max


@njit(cache=True, nogil=True)
def _sums_many(codes, pars, vertices, vid, w, nrm, tri, fidx, voff, foff, normals, areas, degenerate):  # pragma: no cover - compiled
    k = codes.shape[0]
    out = np.empty((k, N_SUMS))
    for r in range(k):
        v0, v1, f0, f1 = voff[r], voff[r + 1], foff[r], foff[r + 1]
        _region_sums(codes[r], pars[r], vertices, vid[v0:v1], w[v0:v1], nrm[v0:v1], tri[f0:f1],
                     fidx[f0:f1], normals, areas, degenerate, out[r])
    return out
