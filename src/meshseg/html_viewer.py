"""The self-contained HTML viewer: one file that shows a segmentation offline.

`html_document` builds the page and `write_html` writes it atomically. The
page holds three.js (r187, MIT, vendored in ``meshseg/data/viewer`` by
``scripts/vendor_viewer_js.sh``, its licence beside it), the viewer's own
script (``meshseg/data/viewer/viewer.js``) and the data, and loads nothing
from the network.

The data are typed arrays, each deflated (zlib) and base64-encoded, that
the page inflates with the browser's ``DecompressionStream``:

- vertex positions (float32, uncompressed, scaled by a power of two into
  [-1, 1): `display_positions`) and the triangles' vertex
  indices as one byte stream (`encode_triangles`: about 0.6 bytes a
  triangle after deflating, for a 1.31M-triangle sphere);
- the labels of stage 1 and stage 3 (uint16 or uint32); stage 2 is not
  stored but replayed from its merge sequence (`RegionHierarchy`: the
  merged pairs and the dot of their normals), so that the page's
  region-angle slider gives ``seg.at_region_angle(a).stage_region_counts
  ["region_merging"]`` for any angle: the prefix of merges before the first
  ``dot < cos(radians(a))``, applied with a union-find;
- per stage, the adjacent region pairs, from which the page computes the
  region colours with a port of `meshseg.export.region_colors` (the same
  arithmetic in the same order: the colours of ``STEM.ply`` and
  ``STEM.stageN.ply``, and stage 2 at any angle coloured as that
  ``STEM.stage2.ply`` would be);
- the boundary network of the final labels (`Segmentation.boundaries`):
  its chains as line segments, its segment-vertices and junctions.

Everything else (the file name, parameters, counts and seconds) is JSON in a
``<script type="application/json">`` element with ``<``, ``>``, ``&`` and
U+2028/U+2029 written as ``\\u`` escapes, so no input text can close the
element or start markup; the page puts it on screen with ``textContent``
only. The page's scripting hook ``window.meshsegViewer`` is described in
``viewer.js``.
"""

from __future__ import annotations

import base64
import functools
import html
import json
import math
import os
import zlib
from importlib import resources

import numpy as np

from ._jit import njit
from .io import atomic_write

__all__ = ["html_document", "write_html", "iframe_html", "show", "VIEWER_STAGES"]

#: Stage names the page's stage selector and ``setStage`` accept.
VIEWER_STAGES = ("input", "triangle_merging", "region_merging", "boundary_trimming", "surface_merging")

_COMPRESS_LEVEL = 1  # zlib level: level 6 saves a few percent, in triple the time


@functools.lru_cache(maxsize=None)
def _asset(name):
    text = resources.files("meshseg").joinpath("data", "viewer", name).read_text(encoding="utf-8")
    low = text.lower()
    # inlined as is: nothing in it may end its element or start markup there
    if "</script" in low or "<!--" in low or "<script" in low or "</style" in low:
        raise RuntimeError(f"meshseg/data/viewer/{name} cannot be inlined in a page")
    return text


def _json_for_script(obj):
    """JSON text safe inside a ``<script>`` element (no ``</script>``, no markup)."""
    text = json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return (
        text.replace("&", "\\u0026")
        .replace("<", "\\u003c")
        .replace(">", "\\u003e")
        .replace("\u2028", "\\u2028")
        .replace("\u2029", "\\u2029")
    )


def _pack(arr, dtype, level):
    raw = np.ascontiguousarray(arr, dtype=dtype).tobytes()
    return base64.b64encode(zlib.compress(raw, level)).decode("ascii")


def _label_dtype(k):
    return "<u2" if k <= 65536 else "<u4"


def _finite(x):
    x = float(x)
    return x if np.isfinite(x) else None


def encode_triangles(flat, n_vertices):
    """The triangles' vertex indices as a byte stream the page decodes.

    Vertices are renumbered in the order the corners ``flat`` (``(3m,)``,
    the faces row by row) first use them. Each corner is then one unsigned
    LEB128 number: 0 for a vertex not used before (it gets the next new
    id), else ``next - id``, how far back its id lies. Nearby triangles use
    nearby vertices, so most numbers take one byte and deflate well.

    Returns
    -------
    order : (k,) int64
        Old index of each new vertex id (the vertices the faces use).
    newid : (n_vertices,) int64
        New id of each old vertex, -1 where unused.
    codes : (b,) uint8
    """
    flat = np.ascontiguousarray(flat, dtype=np.int64)
    return _encode_triangles(flat, int(n_vertices))


@njit(cache=True)
def _encode_triangles(flat, n):
    newid = np.full(n, -1, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    out = np.empty(flat.shape[0] * 10, dtype=np.uint8)
    nxt = 0
    o = 0
    for i in range(flat.shape[0]):
        v = flat[i]
        if newid[v] < 0:
            newid[v] = nxt
            order[nxt] = v
            nxt += 1
            code = 0
        else:
            code = nxt - newid[v]
        while code >= 128:
            out[o] = (code & 127) | 128
            o += 1
            code >>= 7
        out[o] = code
        o += 1
    return order[:nxt].copy(), newid, out[:o].copy()


def _surfaces_meta(seg, final):
    """The final regions' surfaces for the page, when the segmentation has
    them (surface merging ran, or `Segmentation.surfaces` was computed):
    each region's kind and its sizes (radii, the cone's half-angle in
    degrees), shown on hover. None otherwise."""
    if seg.surface_merges is None and "surfaces" not in seg.__dict__:
        return None
    s = seg.surfaces
    params = []
    for r in range(len(s)):
        par = s.parameters(r)
        out = {}
        for key in ("radius", "major_radius", "minor_radius"):
            if key in par:
                out[key] = _finite(float(par[key]))
        if "half_angle" in par:
            out["half_angle_deg"] = _finite(math.degrees(float(par["half_angle"])))
        params.append(out)
    return {"stage": final, "kinds": [str(k) for k in s.kind], "parameters": params}


def display_positions(vertices):
    """(float32 positions, e): what the page stores, `vertices` times
    ``2**-e``, the power of two that puts their largest magnitude in [0.5, 1)
    (`normalise_scale`); the page's ``ray`` and ``project`` undo it."""
    from .geometry import normalise_scale

    scaled, e = normalise_scale(np.ascontiguousarray(vertices, dtype=np.float64))
    return scaled.astype(np.float32), int(e)


def html_document(vertices, faces, segmentation, *, title=None):
    """The viewer page of a segmentation, as one string.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        The mesh that was segmented.
    segmentation : meshseg.Segmentation
    title : str, optional
        Shown in the header (for example the input file name); any text,
        shown as text.

    Returns
    -------
    str
    """
    from ._validate import check_mesh, index_pairs
    from .region_merging import _region_pairs

    seg = segmentation
    v, f = check_mesh(vertices, faces)
    if f.shape[0] != seg.n_faces:
        raise ValueError(f"`faces` has {f.shape[0]} triangles but the segmentation {seg.n_faces}")
    if not np.array_equal(f, seg._context.faces):
        raise ValueError("`faces` are not the triangles the segmentation was made of")
    face_pairs = seg.topology.face_pairs
    net = seg.boundaries
    blobs = {}
    meta_arrays = {}

    def put(name, arr, dtype, level=_COMPRESS_LEVEL):
        arr = np.asarray(arr)
        blobs[name] = _pack(arr, dtype, level)
        meta_arrays[name] = {"dtype": np.dtype(dtype).name, "length": int(arr.size)}

    order, newid, codes = encode_triangles(f.reshape(-1), v.shape[0])
    # positions in the order the triangles first use them, stored uncompressed
    # (noisy float32 coordinates deflate by a few percent, at a cost), scaled
    # by the power of two that brings them into [-1, 1) (exact; the page
    # frames the camera on them, so a mesh at 1e300 or 1e-300 shows as one at 1)
    shown, position_exponent = display_positions(v[order])
    put("positions", shown, "<f4", level=0)
    put("index_codes", codes, "u1")

    stages = []
    final = list(seg.stage_labels)[-1]
    for name, lab in seg.stage_labels.items():
        k = int(seg.stage_region_counts[name])
        entry = {"name": name, "regions": k, "seconds": _finite(seg.stage_seconds[name])}
        if name == final:
            pairs = np.asarray(net.region_pairs, dtype=np.int64).reshape(-1, 2)
        elif name != "region_merging":  # stage 2's are stage 1's, merged in the page
            pairs = _region_pairs(k, np.ascontiguousarray(lab, dtype=np.int64), index_pairs(face_pairs))
        if name != "region_merging":
            put(f"pairs_{name}", pairs, "<i4")
            put(f"labels_{name}", lab, _label_dtype(k))
        stages.append(entry)

    h = seg.hierarchy
    if h is not None:
        if not np.array_equal(h.base_labels, seg.stage_labels["triangle_merging"]):
            raise ValueError("the merge sequence does not start from the stage-1 labels")
        put("merges", np.asarray(h.merges, dtype=np.int64).reshape(-1, 2), "<i4")
        put("merge_dots", np.asarray(h.merge_dots, dtype=np.float64), "<f8")

    off = np.asarray(net.chain_offsets, dtype=np.int64)
    cv = newid[np.asarray(net.chain_vertices, dtype=np.int64)]
    if cv.size:
        # every consecutive pair of a chain is one line segment
        inner = np.ones(cv.size, dtype=bool)
        inner[off[1:] - 1] = False
        inner = inner[:-1]
        segs = np.stack([cv[:-1][inner], cv[1:][inner]], axis=1)
    else:
        segs = np.zeros((0, 2), dtype=np.int64)
    put("boundary_segments", segs, "<i4")
    put("segment_vertices", np.unique(cv[np.asarray(net.is_segment_vertex, dtype=bool)]), "<i4")
    put("junctions", newid[np.asarray(net.junctions, dtype=np.int64)], "<i4")

    from . import __version__

    params = {k: (v_ if not isinstance(v_, float) else _finite(v_)) for k, v_ in seg.parameters.items()}
    meta = {
        "title": "" if title is None else str(title),
        "version": __version__,
        "parameters": params,
        "n_vertices": int(order.shape[0]),
        "n_faces": int(f.shape[0]),
        "position_exponent": position_exponent,  # positions = vertices * 2**-position_exponent
        "stages": stages,
        "final_stage": final,
        "region_angle": params.get("region_angle"),
        "unoriented": bool(seg.parameters.get("unoriented", False)),
        "arrays": meta_arrays,
    }
    surfaces = _surfaces_meta(seg, final)
    if surfaces is not None:
        meta["surfaces"] = surfaces
    heading = "meshseg" + (f": {meta['title']}" if meta["title"] else "")
    parts = [
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n",
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n",
        # nothing may be fetched: the page is complete as it is
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
        "script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data: blob:\">\n",
        f"<title>{html.escape(heading)}</title>\n",
        "<style>\n", _asset("viewer.css"), "</style>\n</head>\n<body>\n",
        "<script type=\"application/json\" id=\"meshseg-meta\">", _json_for_script(meta), "</script>\n",
    ]
    for name, text in blobs.items():
        parts.append(f"<script type=\"application/octet-stream\" id=\"meshseg-{name}\">{text}</script>\n")
    parts += [
        "<script>\n", _asset("three.min.js"), "\n</script>\n",
        "<script>\n", _asset("viewer.js"), "\n</script>\n",
        "</body>\n</html>\n",
    ]
    return "".join(parts)


def write_html(path, vertices, faces, segmentation, *, title=None):
    """Write the viewer page (`html_document`) to `path`, atomically.

    Parameters
    ----------
    path : str or os.PathLike
    vertices, faces, segmentation, title
        As for `html_document`.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    doc = html_document(vertices, faces, segmentation, title=title)
    with atomic_write(path) as fh:
        fh.write(doc.encode("utf-8"))


def iframe_html(document, *, height=600):
    """`document` embedded as an ``<iframe srcdoc>`` (for notebooks), escaped."""
    return (
        f"<iframe srcdoc=\"{html.escape(document, quote=True)}\" "
        f"style=\"width:100%;height:{int(height)}px;border:0\" "
        "sandbox=\"allow-scripts\" title=\"meshseg viewer\"></iframe>"
    )


def title_of(path):
    """The title the CLI gives a page: the input file's name."""
    return os.path.basename(os.fspath(path)) if path else None


def show(segmentation, *, title=None, open_browser=True):
    """Open the viewer of `segmentation` in the default web browser.

    Writes the page to a new temporary file (kept, so that the browser can
    read it) and opens it with `webbrowser`. Returns the file's path.
    """
    import tempfile
    import webbrowser

    from .pipeline import Segmentation

    if not isinstance(segmentation, Segmentation):
        raise TypeError(f"show() takes a meshseg.Segmentation, got {type(segmentation).__name__}")
    fd, path = tempfile.mkstemp(prefix="meshseg-", suffix=".html")
    os.close(fd)
    segmentation.to_html(path, title=title)
    if open_browser:
        webbrowser.open("file://" + os.path.abspath(path))
    return path
