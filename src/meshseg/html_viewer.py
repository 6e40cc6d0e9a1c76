"""The self-contained HTML viewer: one file that shows a segmentation offline.

`html_document` builds the page and `write_html` writes it atomically. The
page holds three.js (r187, MIT, vendored in ``meshseg/data/viewer`` by
``scripts/vendor_viewer_js.sh``, its licence beside it), the viewer's own
script (``meshseg/data/viewer/viewer.js``) and the data, and loads nothing
from the network.

The data are typed arrays, each deflated (zlib) and base64-encoded, that
the page inflates with the browser's ``DecompressionStream``:

- vertex positions (float32) and the triangles' vertex indices as
  differences of consecutive indices (int32; small numbers compress well);
- the labels of stage 1 and stage 3 (uint16 or uint32); stage 2 is not
  stored but replayed from its merge sequence (`RegionHierarchy`: the
  merged pairs and the dot of their normals), so that the page's
  region-angle slider gives ``seg.at_region_angle(a).stage_region_counts
  ["region_merging"]`` for any angle: the prefix of merges before the first
  ``dot < cos(radians(a))``, applied with a union-find;
- per stage, the adjacent region pairs and the region colours of
  `meshseg.export.region_colors` (the colours of ``STEM.ply`` and
  ``STEM.stageN.ply``);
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
import html
import json
import os
import zlib
from importlib import resources

import numpy as np

from .io import atomic_write

__all__ = ["html_document", "write_html", "iframe_html", "VIEWER_STAGES"]

#: Stage names the page's stage selector and ``setStage`` accept.
VIEWER_STAGES = ("input", "triangle_merging", "region_merging", "boundary_trimming")

_COMPRESS_LEVEL = 1  # zlib level: level 6 saves a few percent, in triple the time


def _asset(name):
    return resources.files("meshseg").joinpath("data", "viewer", name).read_text(encoding="utf-8")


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


def _pack(arr, dtype):
    raw = np.ascontiguousarray(arr, dtype=dtype).tobytes()
    return base64.b64encode(zlib.compress(raw, _COMPRESS_LEVEL)).decode("ascii")


def _label_dtype(k):
    return "<u2" if k <= 65536 else "<u4"


def _finite(x):
    x = float(x)
    return x if np.isfinite(x) else None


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
    from ._validate import check_mesh
    from .export import region_colors
    from .labels import region_pairs as pairs_of

    seg = segmentation
    v, f = check_mesh(vertices, faces)
    if f.shape[0] != seg.n_faces:
        raise ValueError(f"`faces` has {f.shape[0]} triangles but the segmentation {seg.n_faces}")
    if f.shape[0] >= 2**24 - 1:
        raise ValueError(f"the HTML viewer shows at most {2**24 - 2:,} triangles, got {f.shape[0]:,}")
    face_pairs = seg.topology.face_pairs
    net = seg.boundaries
    blobs = {}
    meta_arrays = {}

    def put(name, arr, dtype):
        arr = np.asarray(arr)
        blobs[name] = _pack(arr, dtype)
        meta_arrays[name] = {"dtype": np.dtype(dtype).name, "length": int(arr.size)}

    put("positions", v.astype(np.float32), "<f4")
    flat = f.reshape(-1).astype(np.int64)
    put("index_deltas", np.diff(flat, prepend=0), "<i4")

    stages = []
    final = list(seg.stage_labels)[-1]
    for name, lab in seg.stage_labels.items():
        k = int(seg.stage_region_counts[name])
        entry = {"name": name, "regions": k, "seconds": _finite(seg.stage_seconds[name])}
        if name == final:
            pairs = np.asarray(net.region_pairs, dtype=np.int64).reshape(-1, 2)
        else:
            pairs = pairs_of(lab, face_pairs)
        put(f"pairs_{name}", pairs, "<i4")
        put(f"colors_{name}", region_colors(k, pairs)[:, :3], "u1")
        if name != "region_merging":
            put(f"labels_{name}", lab, _label_dtype(k))
        stages.append(entry)

    h = seg.hierarchy
    if h is not None:
        if not np.array_equal(h.base_labels, seg.stage_labels["triangle_merging"]):
            raise ValueError("the merge sequence does not start from the stage-1 labels")
        put("merges", np.asarray(h.merges, dtype=np.int64).reshape(-1, 2), "<i4")
        put("merge_dots", np.asarray(h.merge_dots, dtype=np.float64), "<f8")

    off = np.asarray(net.chain_offsets, dtype=np.int64)
    cv = np.asarray(net.chain_vertices, dtype=np.int64)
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
    put("junctions", np.asarray(net.junctions, dtype=np.int64), "<i4")

    from . import __version__

    params = {k: (v_ if not isinstance(v_, float) else _finite(v_)) for k, v_ in seg.parameters.items()}
    meta = {
        "title": "" if title is None else str(title),
        "version": __version__,
        "parameters": params,
        "n_vertices": int(v.shape[0]),
        "n_faces": int(f.shape[0]),
        "stages": stages,
        "final_stage": final,
        "region_angle": params.get("region_angle"),
        "unoriented": bool(seg.parameters.get("unoriented", False)),
        "arrays": meta_arrays,
    }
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
