"""Pictures of a segmentation: a z-buffer rasteriser and a PNG writer.

No well-kept Python library renders a mesh offscreen with only what
``pip install`` brings (pyrender and vispy need an OpenGL context or
EGL/OSMesa system libraries, matplotlib's 3D axes sort whole triangles
without a depth buffer), so meshseg rasterises itself, in numba:

- **view**: orthographic, looking at the centre of the bounding box from
  direction `view` (default ``(1, 1, 1)``, isometric), with +Z up (+Y when
  looking along Z); the projected bounding box's eight corners are fitted
  into the picture with a margin of 4 % of its smaller side;
- **surface**: every triangle covers the pixels whose centres lie inside it
  or on its edges (edge functions evaluated at the centre, in float64); of
  the triangles covering a pixel, the nearest one (largest depth along
  `view`, interpolated at the centre) is shown, the lowest face id on an
  exact tie. `face_buffer` computes this; its test compares it with the
  brute-force definition on random meshes;
- **shading**: flat, one light (from the eye, tilted up and right, both
  sides of a triangle lit alike): colour x (0.45 + 0.55 |cos|), the region
  colours of `meshseg.export.region_colors` (those of ``STEM.ply``);
- **lines**: the mesh edges between triangles of different regions and the
  mesh border, drawn over the surface in dark grey where they are not
  hidden (their depth within 1.5 pixels of the surface's);
- **file**: an 8-bit RGB PNG written with zlib at a fixed level (1), so
  the same input gives the same bytes.
"""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np

from ._jit import njit
from ._validate import check_labels, check_mesh

__all__ = ["VIEWS", "boundary_edges", "encode_png", "face_buffer", "parse_size", "parse_view", "render_labels",
           "write_png"]

#: Named view directions (from the mesh towards the eye).
VIEWS = {
    "iso": (1.0, 1.0, 1.0),
    "front": (0.0, -1.0, 0.0),
    "back": (0.0, 1.0, 0.0),
    "left": (-1.0, 0.0, 0.0),
    "right": (1.0, 0.0, 0.0),
    "top": (0.0, 0.0, 1.0),
    "bottom": (0.0, 0.0, -1.0),
}
DEFAULT_SIZE = (1600, 1200)
BACKGROUND = (255, 255, 255)
LINE_COLOR = (25, 25, 25)
_MARGIN = 0.04
_AMBIENT = 0.45


def parse_size(size):
    """`size` as ``(width, height)``: a pair of ints or a ``"WxH"`` string."""
    if size is None:
        return DEFAULT_SIZE
    if isinstance(size, str):
        parts = size.lower().split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise ValueError(f"picture size must look like 1600x1200, got {size!r}")
        size = (int(parts[0]), int(parts[1]))
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise TypeError(f"picture size must be (width, height), got {size!r}") from None
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise ValueError(f"picture width and height must be in 1..16384, got {w}x{h}")
    return w, h


def parse_view(view):
    """`view` as a unit (3,) float64: a name of `VIEWS`, ``"x,y,z"`` or 3 numbers."""
    if view is None:
        view = VIEWS["iso"]
    if isinstance(view, str):
        key = view.strip().lower()
        if key in VIEWS:
            view = VIEWS[key]
        else:
            try:
                view = [float(x) for x in key.split(",")]
            except ValueError:
                raise ValueError(
                    f"view must be one of {', '.join(VIEWS)} or 'x,y,z', got {view!r}"
                ) from None
    d = np.asarray(view, dtype=np.float64).reshape(-1)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
        raise ValueError(f"view must be a nonzero finite 3-vector, got {view!r}")
    return d / np.linalg.norm(d)


def _camera(vertices, view, size):
    """Screen x, y (pixels) and depth of every vertex, and the pixel size."""
    d = parse_view(view)
    w, h = size
    up = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up, d)
    right /= np.linalg.norm(right)
    up2 = np.cross(d, right)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre = (lo + hi) / 2.0
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    cx, cy = (corners - centre) @ right, (corners - centre) @ up2
    ex = max(float(cx.max() - cx.min()), 1e-300)
    ey = max(float(cy.max() - cy.min()), 1e-300)
    margin = _MARGIN * min(w, h)
    scale = min((w - 2 * margin) / ex, (h - 2 * margin) / ey)
    if not np.isfinite(scale) or scale <= 0:
        scale = 1.0
    rel = vertices - centre
    sx = w / 2.0 + (rel @ right) * scale
    sy = h / 2.0 - (rel @ up2) * scale
    depth = (rel @ d) * scale  # in pixels, larger = nearer the eye
    light = d + 0.35 * right + 0.5 * up2
    return sx, sy, depth, light / np.linalg.norm(light)


@njit(cache=True)
def _raster(sx, sy, depth, faces, w, h):
    """Face id (-1: background) and depth at every pixel centre."""
    ids = np.full((h, w), -1, dtype=np.int32)
    zbuf = np.full((h, w), -np.inf)
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, bx, by, cx, cy = sx[a], sy[a], sx[b], sy[b], sx[c], sy[c]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area == 0.0 or not math.isfinite(area):
            continue
        x0 = max(0, int(math.floor(min(ax, bx, cx) - 0.5)))
        x1 = min(w - 1, int(math.ceil(max(ax, bx, cx) - 0.5)))
        y0 = max(0, int(math.floor(min(ay, by, cy) - 0.5)))
        y1 = min(h - 1, int(math.ceil(max(ay, by, cy) - 0.5)))
        za, zb, zc = depth[a], depth[b], depth[c]
        for j in range(y0, y1 + 1):
            py = j + 0.5
            for i in range(x0, x1 + 1):
                px = i + 0.5
                w0 = (cx - bx) * (py - by) - (cy - by) * (px - bx)
                w1 = (ax - cx) * (py - cy) - (ay - cy) * (px - cx)
                w2 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                if area < 0.0:
                    w0, w1, w2 = -w0, -w1, -w2
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                z = (w0 * za + w1 * zb + w2 * zc) / (w0 + w1 + w2)
                if z > zbuf[j, i]:
                    zbuf[j, i] = z
                    ids[j, i] = f
    return ids, zbuf


@njit(cache=True)
def _lines(image, zbuf, sx, sy, depth, segs, tol, width, color):
    """Draw segments (vertex pairs) where they are not behind the surface."""
    h, w = zbuf.shape
    r = width // 2
    for s in range(segs.shape[0]):
        a, b = segs[s, 0], segs[s, 1]
        x0, y0, z0 = sx[a] - 0.5, sy[a] - 0.5, depth[a]
        x1, y1, z1 = sx[b] - 0.5, sy[b] - 0.5, depth[b]
        n = int(math.ceil(max(abs(x1 - x0), abs(y1 - y0)))) + 1
        for k in range(n + 1):
            t = k / n
            x = x0 + (x1 - x0) * t
            y = y0 + (y1 - y0) * t
            z = z0 + (z1 - z0) * t
            ci = int(math.floor(x + 0.5))
            cj = int(math.floor(y + 0.5))
            for dj in range(-r, width - r):
                for di in range(-r, width - r):
                    i = ci + di
                    j = cj + dj
                    if i < 0 or j < 0 or i >= w or j >= h:
                        continue
                    if z + tol >= zbuf[j, i]:
                        image[j, i, 0] = color[0]
                        image[j, i, 1] = color[1]
                        image[j, i, 2] = color[2]


def face_buffer(vertices, faces, *, size=None, view=None):
    """The triangle shown at every pixel of a picture, ``(h, w)`` int32, -1 for none.

    See the module docstring for the view and the coverage rule.
    """
    v, f = check_mesh(vertices, faces)
    w, h = parse_size(size)
    sx, sy, depth, _ = _camera(v, view, (w, h))
    ids, _ = _raster(sx, sy, depth, f, w, h)
    return ids


def boundary_edges(labels, topology):
    """Mesh edges ``(e, 2)`` between triangles of different labels, or on the border."""
    off = np.asarray(topology.edge_face_offsets, dtype=np.int64)
    lab = np.asarray(labels)[np.asarray(topology.edge_faces, dtype=np.int64)]
    count = np.diff(off)
    has = count > 0
    starts = off[:-1][has]
    lo = np.minimum.reduceat(lab, starts) if starts.size else np.zeros(0, dtype=lab.dtype)
    hi = np.maximum.reduceat(lab, starts) if starts.size else np.zeros(0, dtype=lab.dtype)
    keep = np.zeros(count.shape[0], dtype=bool)
    keep[has] = (lo != hi) | (count[has] == 1)
    return np.asarray(topology.edges)[keep]


def render_labels(vertices, faces, labels, *, size=None, view=None, topology=None, region_pairs=None,
                  lines=True):
    """A picture of a labelling, ``(h, w, 3)`` uint8 RGB.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int
        Region of every triangle, ``0..k-1``.
    size : (int, int) or "WxH", optional
        Default 1600 x 1200.
    view : str or (3,) float, optional
        Direction from the mesh to the eye: a name of `VIEWS` or a vector;
        default ``"iso"``, ``(1, 1, 1)``.
    topology : meshseg.adjacency.Topology, optional
        The mesh's (for example ``seg.topology``); built when omitted.
    region_pairs : (q, 2) int, optional
        Adjacent regions for the colours; found from `topology` when
        omitted.
    lines : bool
        Draw the region boundaries and the mesh border.
    """
    from .adjacency import build_topology
    from .export import region_colors
    from .geometry import face_geometry

    v, f = check_mesh(vertices, faces)
    lab = check_labels(labels, f.shape[0])
    w, h = parse_size(size)
    if topology is None:
        topology = build_topology(f, v.shape[0])
    k = int(lab.max()) + 1 if lab.size else 0
    if region_pairs is None:
        from ._validate import index_pairs
        from .region_merging import _region_pairs

        region_pairs = _region_pairs(k, lab, index_pairs(topology.face_pairs))
    colors = region_colors(k, region_pairs)[:, :3].astype(np.float64)
    sx, sy, depth, light = _camera(v, view, (w, h))
    ids, zbuf = _raster(sx, sy, depth, f, w, h)
    normals, _, _ = face_geometry(v, f)
    shade = _AMBIENT + (1.0 - _AMBIENT) * np.abs(normals @ light)
    face_rgb = np.clip(np.rint(colors[lab] * shade[:, None]), 0, 255).astype(np.uint8)
    # id -1 (no triangle) takes the last row: the background
    image = np.concatenate([face_rgb, np.array([BACKGROUND], dtype=np.uint8)])[ids]
    if lines:
        segs = np.ascontiguousarray(boundary_edges(lab, topology), dtype=np.int64)
        width = max(1, int(round(min(w, h) / 600)))
        _lines(image, zbuf, sx, sy, depth, segs, 1.5, width, np.array(LINE_COLOR, dtype=np.uint8))
    return image


def encode_png(image):
    """8-bit RGB PNG bytes of an ``(h, w, 3)`` uint8 image.

    Rows unfiltered, zlib level 1: on shaded noisy surfaces level 6 makes
    the file 17 % smaller in four times the time.
    """
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"image must be (h, w, 3) uint8, got shape {img.shape}")
    h, w, _ = img.shape
    rows = np.empty((h, 1 + 3 * w), dtype=np.uint8)
    rows[:, 0] = 0  # filter type None
    rows[:, 1:] = img.reshape(h, 3 * w)

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    return b"".join([
        b"\x89PNG\r\n\x1a\n",
        chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)),
        chunk(b"IDAT", zlib.compress(rows.tobytes(), 1)),
        chunk(b"IEND", b""),
    ])


def write_png(path, vertices, faces, labels, *, size=None, view=None, topology=None, region_pairs=None):
    """Write `render_labels` as a PNG file, atomically.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    from .io import atomic_write

    data = encode_png(render_labels(vertices, faces, labels, size=size, view=view, topology=topology,
                                    region_pairs=region_pairs))
    with atomic_write(path) as fh:
        fh.write(data)
