"""Writing segmentations: label files, coloured meshes, reports, boundaries.

`write_segmentation` picks the writer from the file name:

===============  ===========================================================
``.seg``         one integer label per line, line *i* = triangle *i* (the
                 Princeton Segmentation Benchmark format; `write_seg`)
``.ply``         binary PLY, vertices as given, one RGBA colour and the
                 region id per face (`write_ply`); MeshLab and Blender show
                 the face colours as they are
``.json``        parameters, version, input statistics, per-stage counts
                 and seconds, and per region its faces, area, normal,
                 largest normal deviation, colour and neighbours
                 (`write_json`)
``.obj``         one ``g region_K`` group per region (`write_obj`)
``.glb``         binary glTF, one mesh with per-corner colours that are
                 constant over each face (`write_glb`)
``.npz``         the labels and every stage's labels as arrays (`write_npz`)
``.edges.obj``   the region boundary network as polylines (``l`` records)
``.edges.ply``   the same as PLY ``edge`` elements (`write_edges`)
``.simplified``  the planar simplification (`meshseg.simplify`) as a
``.ply``         coloured PLY (`write_simplified`)
``.html``        the interactive viewer, one offline page
                 (`meshseg.html_viewer.write_html`)
``.png``         a picture: flat-shaded regions and boundary lines, rendered
                 headlessly (`meshseg.render.write_png`)
``.surfaces.csv`` one row per region: its fitted surface kind, fit and
                 parameters (`write_surfaces_csv`, `meshseg.fit_surfaces`)
===============  ===========================================================

`write_mesh` writes any triangle mesh with region labels as PLY, OBJ, GLB
or binary STL (`write_stl`: no colours; the region id in each facet's
attribute bytes), by suffix.

Every writer builds the file under a temporary name in the target
directory and then ``os.replace``-s it onto the target, so a reader (or an
interrupted run) sees the old file or the complete new one, never part of
one; on any error the temporary file is removed.

Region colours (`region_colors`) are a golden-ratio hue sequence indexed
by region id, so region *K* gets the same colour in every file of a run;
where two adjacent regions would come out alike, the higher id steps to
the next candidate colour until it differs from all its neighbours.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from ._validate import check_labels, check_mesh
from .io import atomic_write, write_labels

__all__ = [
    "OUTPUT_SUFFIXES",
    "region_colors",
    "write_segmentation",
    "write_seg",
    "write_ply",
    "write_json",
    "write_obj",
    "write_glb",
    "FormatError",
    "write_npz",
    "write_edges",
    "write_mesh",
    "write_simplified",
    "write_stl",
    "write_surfaces_csv",
]

#: Suffixes `write_segmentation` understands (longest match wins).
OUTPUT_SUFFIXES = (".seg", ".ply", ".json", ".obj", ".glb", ".npz", ".edges.obj", ".edges.ply",
                   ".simplified.ply", ".html", ".png", ".surfaces.csv")
#: Suffixes `write_mesh` understands.
MESH_SUFFIXES = (".ply", ".obj", ".glb", ".stl")

_GOLDEN = 0.6180339887498949  # 1/phi: consecutive ids get far-apart hues
# (saturation, value) levels cycled with the id, so ids whose hues are close
# (ids a Fibonacci number apart) usually differ in brightness too
_LEVELS = np.array([[0.70, 0.95], [0.95, 0.75], [0.45, 0.90]])
_MIN_DISTANCE = 60.0  # RGB distance (0..441) adjacent regions should keep
_MAX_TRIES = 64


# ----------------------------------------------------------------------------
# colours


def region_colors(n_regions, region_pairs=None):
    """A distinct, stable RGBA colour for every region.

    Parameters
    ----------
    n_regions : int
    region_pairs : (q, 2) int, optional
        Adjacent regions. Each region whose colour is within an RGB
        distance of 60 of an adjacent region's steps, in increasing id
        order, to its next candidate colour until it is at least that far
        from all its neighbours (or, after 64 candidates, the farthest one
        found). Adjacent regions never share a colour.

    Returns
    -------
    (n_regions, 4) uint8
        Opaque colours (alpha 255). Without `region_pairs`, region *K*'s
        colour depends only on *K*.

    Examples
    --------
    >>> region_colors(3).tolist()
    [[242, 73, 73, 255], [10, 63, 191, 255], [186, 230, 126, 255]]
    """
    k = int(n_regions)
    ids = np.arange(k)
    colors = _candidate(ids, np.zeros(k, dtype=np.int64))
    if region_pairs is None or k == 0:
        return colors
    pairs = np.asarray(region_pairs, dtype=np.int64).reshape(-1, 2)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    if pairs.size == 0:
        return colors
    both = np.concatenate([pairs, pairs[:, ::-1]])
    order = np.lexsort((both[:, 1], both[:, 0]))
    both = both[order]
    offsets = np.searchsorted(both[:, 0], np.arange(k + 1))
    nbrs = both[:, 1]
    rgb = colors[:, :3].astype(np.float64)
    close = np.linalg.norm(rgb[pairs[:, 0]] - rgb[pairs[:, 1]], axis=1) < _MIN_DISTANCE
    for r in np.unique(pairs[close].max(axis=1)):
        nb = nbrs[offsets[r] : offsets[r + 1]]
        tries = np.arange(_MAX_TRIES)
        cand = _candidate(np.full(_MAX_TRIES, r), tries)[:, :3].astype(np.float64)
        dist = np.linalg.norm(cand[:, None, :] - rgb[nb][None, :, :], axis=2).min(axis=1)
        good = np.flatnonzero(dist >= _MIN_DISTANCE)
        pick = int(good[0]) if good.size else int(np.argmax(dist))
        rgb[r] = cand[pick]
    colors[:, :3] = rgb.astype(np.uint8)
    return colors


def _candidate(ids, tries):
    """Colour candidate `tries` of each region id, (len, 4) uint8."""
    hue = np.mod(ids * _GOLDEN + tries * 0.1381966, 1.0)
    sat, val = _LEVELS[np.mod(ids + tries, 3)].T
    h6 = hue * 6.0
    sector = np.floor(h6).astype(np.int64) % 6
    frac = h6 - np.floor(h6)
    p = val * (1.0 - sat)
    q = val * (1.0 - sat * frac)
    t = val * (1.0 - sat * (1.0 - frac))
    table = np.stack(
        [
            np.stack([val, t, p], 1),
            np.stack([q, val, p], 1),
            np.stack([p, val, t], 1),
            np.stack([p, q, val], 1),
            np.stack([t, p, val], 1),
            np.stack([val, p, q], 1),
        ]
    )
    rgb = table[sector, np.arange(ids.shape[0])]
    out = np.full((ids.shape[0], 4), 255, dtype=np.uint8)
    out[:, :3] = np.round(rgb * 255.0).astype(np.uint8)
    return out


# ----------------------------------------------------------------------------
# atomic files


def _suffix(path):
    low = os.fspath(path).lower()
    for s in sorted(OUTPUT_SUFFIXES, key=len, reverse=True):
        if low.endswith(s):
            return s
    return os.path.splitext(low)[1]


# ----------------------------------------------------------------------------
# dispatch


def write_segmentation(path, vertices, faces, segmentation, *, stage=None, mesh_stats=None,
                       png_size=None, view=None, outputs=None, curved="keep", project="planes"):
    """Write a segmentation to `path`, in the format its suffix names.

    Parameters
    ----------
    path : str or os.PathLike
        Ends in one of `OUTPUT_SUFFIXES`.
    vertices : (n, 3) float
    faces : (m, 3) int
        The mesh that was segmented.
    segmentation : meshseg.Segmentation
    stage : str, optional
        Write the labels after this stage (a key of
        ``segmentation.stage_labels``) instead of the final labels; for
        ``.seg``, ``.ply``, ``.obj``, ``.glb`` and ``.png`` only.
    mesh_stats : dict, optional
        Input statistics for the ``.json`` report
        (`meshseg.stats.mesh_statistics`, plus anything else to record);
        its ``"path"`` names the input in the ``.html`` page's header.
    png_size : (int, int), optional
        Width and height of a ``.png`` (default 1600 x 1200).
    view : (3,) float, optional
        Direction from the mesh to the eye for a ``.png`` (default
        ``(1, 1, 1)``, isometric).
    outputs : list of dict, optional
        For the ``.json`` report: the sibling files of the set
        (`meshseg.output_set.OutputSet.manifest`).
    curved : {"keep", "decimate"}
    project : {"planes", "surfaces"}
        For a ``.simplified.ply``: `meshseg.simplify`'s `curved` and `project`.

    Raises
    ------
    ValueError
        If the suffix is not one of `OUTPUT_SUFFIXES`, or `stage` did not
        run or is given for a format that holds every stage.
    OSError
        If the file cannot be written.

    Examples
    --------
    >>> import pathlib, tempfile, trimesh, meshseg
    >>> box = trimesh.creation.box()
    >>> seg = meshseg.segment(box.vertices, box.faces)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "box.ply"
    >>> write_segmentation(out, box.vertices, box.faces, seg)
    >>> len(set(map(tuple, trimesh.load(out, process=False).visual.face_colors)))
    6
    """
    suffix = _suffix(path)
    if suffix not in OUTPUT_SUFFIXES:
        raise ValueError(
            f"{os.fspath(path)}: unsupported output format '{suffix}' "
            f"(supported: {', '.join(OUTPUT_SUFFIXES)})"
        )
    if stage is None:
        labels = segmentation.labels
        pairs = segmentation.boundaries.region_pairs
    else:
        if stage not in segmentation.stage_labels:
            raise ValueError(
                f"`stage` must be one of {sorted(segmentation.stage_labels)}, got {stage!r}"
            )
        if suffix in (".json", ".npz", ".edges.obj", ".edges.ply", ".simplified.ply", ".html", ".surfaces.csv"):
            raise ValueError(f"`stage` is not supported for {suffix} files")
        labels = segmentation.stage_labels[stage]
        pairs = None
    if suffix == ".html":
        from .html_viewer import title_of, write_html

        title = title_of((mesh_stats or {}).get("path"))
        write_html(path, vertices, faces, segmentation, title=title)
    elif suffix == ".png":
        from .render import write_png

        write_png(path, vertices, faces, labels, size=png_size, view=view,
                  topology=segmentation.topology, region_pairs=pairs)
    elif suffix == ".seg":
        write_seg(path, labels)
    elif suffix == ".ply":
        write_ply(path, vertices, faces, labels, region_pairs=pairs)
    elif suffix == ".obj":
        write_obj(path, vertices, faces, labels)
    elif suffix == ".glb":
        write_glb(path, vertices, faces, labels, region_pairs=pairs)
    elif suffix == ".json":
        write_json(path, segmentation, mesh_stats=mesh_stats, outputs=outputs)
    elif suffix == ".npz":
        write_npz(path, segmentation)
    elif suffix == ".simplified.ply":
        write_simplified(path, vertices, faces, segmentation, curved=curved, project=project)
    elif suffix == ".surfaces.csv":
        write_surfaces_csv(path, segmentation.surfaces, segmentation.region_face_counts, segmentation.region_areas)
    else:
        write_edges(path, vertices, segmentation.boundaries)


# ----------------------------------------------------------------------------
# writers


def write_seg(path, labels):
    """Write one integer label per line (line *i* = face *i*), atomically.

    See `meshseg.io.write_labels`.
    """
    write_labels(path, labels)


def _face_colors(faces, labels, region_pairs):
    if region_pairs is None:
        from .adjacency import build_topology
        from .labels import region_pairs as pairs_of

        n = int(faces.max()) + 1 if faces.size else 0
        region_pairs = pairs_of(labels, build_topology(faces, n).face_pairs)
    k = int(labels.max()) + 1 if labels.size else 0
    return region_colors(k, region_pairs)[labels]


def write_ply(path, vertices, faces, labels, *, region_pairs=None):
    """Write a binary PLY with a colour and region id per face.

    Parameters
    ----------
    path : str or os.PathLike
    vertices : (n, 3) float
        Written as doubles, unchanged.
    faces : (m, 3) int
        Written in order, so face *i* of the file is face *i* here.
    labels : (m,) int
        Region ids ``0..k-1``; each face gets ``region_colors(k)[label]``
        as ``red green blue alpha`` and its label as the ``int region``
        face property.
    region_pairs : (q, 2) int, optional
        Adjacent regions for `region_colors`; computed from `faces` when
        omitted.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    v, f = check_mesh(vertices, faces)
    lab = check_labels(labels, f.shape[0])
    colors = _face_colors(f, lab, region_pairs)
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment meshseg {_version()}: face colours = regions\n"
        f"element vertex {v.shape[0]}\n"
        "property double x\nproperty double y\nproperty double z\n"
        f"element face {f.shape[0]}\n"
        "property list uchar int vertex_indices\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
        "property int region\n"
        "end_header\n"
    ).encode("ascii")
    rec = np.empty(
        f.shape[0],
        dtype=[("n", "u1"), ("v", "<i4", (3,)), ("c", "u1", (4,)), ("r", "<i4")],
    )
    rec["n"] = 3
    rec["v"] = f
    rec["c"] = colors
    rec["r"] = lab
    with atomic_write(path) as fh:
        fh.write(head)
        fh.write(np.ascontiguousarray(v, dtype="<f8").tobytes())
        fh.write(rec.tobytes())


def write_obj(path, vertices, faces, labels):
    """Write a Wavefront OBJ with one ``g region_K`` group per region.

    Parameters
    ----------
    path : str or os.PathLike
    vertices : (n, 3) float
        Written in order (``v`` records), so vertex indices are kept.
    faces : (m, 3) int
    labels : (m,) int

    Notes
    -----
    Each region's faces are written as one block after its ``g`` record,
    ``region_0`` first, keeping their input order within the block; so the
    file's *j*-th face is input face ``np.argsort(labels, kind="stable")[j]``.
    Vertices keep their order and indices.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    v, f = check_mesh(vertices, faces)
    lab = check_labels(labels, f.shape[0])
    order = np.argsort(lab, kind="stable")
    k = int(lab.max()) + 1 if lab.size else 0
    starts = np.searchsorted(lab[order], np.arange(k + 1))
    vtext = "".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in v.tolist())
    with atomic_write(path, text=True) as fh:
        fh.write(f"# meshseg {_version()}: {k} regions as groups region_0..region_{k - 1}\n")
        fh.write("# faces grouped by region, each group in input face order\n")
        fh.write(vtext)
        ff = (f[order] + 1).tolist()
        for r in range(k):
            fh.write(f"g region_{r}\n")
            fh.write("".join(f"f {a} {b} {c}\n" for a, b, c in ff[starts[r] : starts[r + 1]]))


class FormatError(ValueError):
    """The data cannot be written in the format asked for (for example
    coordinates beyond single precision in ``.glb`` or ``.stl``)."""


def _check_single_precision(v, path):
    """Refuse coordinates that a single-precision format (glTF, STL) cannot hold:
    beyond float32's range, or so small that every one of them would round to 0."""
    top = float(np.abs(v).max()) if v.size else 0.0
    kind = os.path.splitext(os.fspath(path))[1] or "this"
    limit = float(np.finfo(np.float32).max)
    if top > limit:
        raise FormatError(f"a {kind} file cannot hold coordinates up to {top:.3g} (single-precision floats, "
                          f"at most {limit:.3g}); scale the mesh or write .ply, .obj or .npz")
    if 0.0 < top < float(np.finfo(np.float32).smallest_subnormal):
        raise FormatError(f"a {kind} file cannot hold coordinates of at most {top:.3g}: in single precision "
                          f"they all round to 0; scale the mesh or write .ply, .obj or .npz")


def write_glb(path, vertices, faces, labels, *, region_pairs=None):
    """Write a binary glTF (``.glb``) coloured by region.

    glTF has no per-face colours, so every face gets its own three vertices
    (positions repeated) carrying the face's colour (``COLOR_0``); faces
    keep their order.

    Parameters
    ----------
    path : str or os.PathLike
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int
    region_pairs : (q, 2) int, optional
        As for `write_ply`.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    import trimesh

    v, f = check_mesh(vertices, faces)
    lab = check_labels(labels, f.shape[0])
    _check_single_precision(v, path)
    colors = _face_colors(f, lab, region_pairs)
    mesh = trimesh.Trimesh(
        vertices=v[f].reshape(-1, 3),
        faces=np.arange(3 * f.shape[0], dtype=np.int64).reshape(-1, 3),
        vertex_colors=np.repeat(colors, 3, axis=0),
        process=False,
    )
    data = mesh.export(file_type="glb")
    with atomic_write(path) as fh:
        fh.write(data)


def write_stl(path, vertices, faces, labels):
    """Write a binary STL; each facet's 2 attribute bytes hold its region id
    (modulo 65536). STL has no shared vertices and no colours.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    from .geometry import normalise_scale

    v, f = check_mesh(vertices, faces)
    lab = check_labels(labels, f.shape[0])
    _check_single_precision(v, path)
    tri = v[f]
    tn = normalise_scale(v)[0][f]  # the normals' directions, where no cross product overflows
    n = np.cross(tn[:, 1] - tn[:, 0], tn[:, 2] - tn[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
    rec = np.empty(f.shape[0], dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = n
    rec["v"] = tri
    rec["a"] = lab % 65536
    head = f"meshseg {_version()}: attribute = region".encode("ascii")[:80].ljust(80, b" ")
    with atomic_write(path) as fh:
        fh.write(head)
        fh.write(np.uint32(f.shape[0]).tobytes())
        fh.write(rec.tobytes())


def write_mesh(path, vertices, faces, labels, *, region_pairs=None):
    """Write a mesh with region labels, in the format its suffix names
    (one of `MESH_SUFFIXES`: `write_ply`, `write_obj`, `write_glb`,
    `write_stl`).

    Raises
    ------
    ValueError
        If the suffix is not one of `MESH_SUFFIXES`.
    OSError
        If the file cannot be written.
    """
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix == ".ply":
        write_ply(path, vertices, faces, labels, region_pairs=region_pairs)
    elif suffix == ".obj":
        write_obj(path, vertices, faces, labels)
    elif suffix == ".glb":
        write_glb(path, vertices, faces, labels, region_pairs=region_pairs)
    elif suffix == ".stl":
        write_stl(path, vertices, faces, labels)
    else:
        raise ValueError(
            f"{os.fspath(path)}: unsupported mesh format '{suffix}' (supported: {', '.join(MESH_SUFFIXES)})"
        )


def write_simplified(path, vertices, faces, segmentation, *, tolerance=None, curved="keep", project="planes"):
    """Write the planar simplification of a segmentation (`meshseg.simplify`,
    `curved` and `project` as there) with `write_mesh`; returns the
    `meshseg.Simplification`."""
    from .simplify import simplify

    result = simplify(vertices, faces, segmentation, tolerance=tolerance, curved=curved, project=project)
    write_mesh(path, result.vertices, result.faces, result.labels)
    return result


def write_npz(path, segmentation):
    """Write the labels and every stage's labels as a compressed ``.npz``.

    Arrays: ``labels`` (final), one per stage that ran under its stage name
    (``triangle_merging``, ``region_merging``, ``boundary_trimming``),
    ``region_normals``, ``region_areas``, ``region_face_counts`` and
    ``region_max_deviation``. Read with ``np.load(path)`` (no pickles).

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    arrays = {"labels": np.asarray(segmentation.labels)}
    for name, lab in segmentation.stage_labels.items():
        arrays[name] = np.asarray(lab)
    arrays["region_normals"] = np.asarray(segmentation.region_normals)
    arrays["region_areas"] = np.asarray(segmentation.region_areas)
    arrays["region_face_counts"] = np.asarray(segmentation.region_face_counts)
    arrays["region_max_deviation"] = np.asarray(segmentation.region_max_deviation)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, **arrays)


def write_edges(path, vertices, network):
    """Write a boundary network as polylines, ``.edges.obj`` or ``.edges.ply``.

    Parameters
    ----------
    path : str or os.PathLike
        ``*.obj``: ``v`` records for the boundary vertices and one ``l``
        record per chain, grouped as ``g boundary_A_B`` (regions A < B) or
        ``g border_B`` (region B along the mesh border). ``*.ply``: binary
        ``vertex`` and ``edge`` elements (``vertex1``, ``vertex2``:
        the only edge properties trimesh reads), chain by chain in the
        order of the OBJ groups. A closed chain ends at its first vertex.
    vertices : (n, 3) float
    network : meshseg.boundary_network.BoundaryNetwork
        For example ``segmentation.boundaries``.

    Raises
    ------
    ValueError
        If the suffix is neither ``.obj`` nor ``.ply``.
    OSError
        If the file cannot be written.
    """
    low = os.fspath(path).lower()
    if not low.endswith((".obj", ".ply")):
        raise ValueError(f"{os.fspath(path)}: boundary networks are written as .obj or .ply")
    v = np.asarray(vertices, dtype=np.float64)
    regions = np.asarray(network.chain_regions, dtype=np.int64).reshape(-1, 2)
    off = np.asarray(network.chain_offsets, dtype=np.int64)
    cv = np.asarray(network.chain_vertices, dtype=np.int64)
    order = np.lexsort((regions[:, 1], regions[:, 0]))
    used, local = np.unique(cv, return_inverse=True)
    local = local.reshape(-1)
    if low.endswith(".obj"):
        with atomic_write(path, text=True) as fh:
            fh.write(f"# meshseg {_version()}: region boundaries, one polyline per chain\n")
            fh.write("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in v[used].tolist()))
            last = None
            for c in order.tolist():
                a, b = regions[c].tolist()
                if (a, b) != last:
                    fh.write(f"g border_{b}\n" if a < 0 else f"g boundary_{a}_{b}\n")
                    last = (a, b)
                ids = local[off[c] : off[c + 1]] + 1
                fh.write("l " + " ".join(map(str, ids.tolist())) + "\n")
        return
    pieces = [local[off[c] : off[c + 1]] for c in order.tolist()]
    rec = np.empty(sum(p.size - 1 for p in pieces), dtype=[("a", "<i4"), ("b", "<i4")])
    if pieces:
        rec["a"] = np.concatenate([p[:-1] for p in pieces])
        rec["b"] = np.concatenate([p[1:] for p in pieces])
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment meshseg {_version()}: region boundaries\n"
        f"element vertex {used.size}\n"
        "property double x\nproperty double y\nproperty double z\n"
        f"element edge {rec.size}\n"
        "property int vertex1\nproperty int vertex2\n"
        "end_header\n"
    ).encode("ascii")
    with atomic_write(path) as fh:
        fh.write(head)
        fh.write(np.ascontiguousarray(v[used], dtype="<f8").tobytes())
        fh.write(rec.tobytes())


def write_json(path, segmentation, *, mesh_stats=None, outputs=None):
    """Write a JSON report of a segmentation (valid JSON: NaN becomes null).

    Parameters
    ----------
    path : str or os.PathLike
    segmentation : meshseg.Segmentation
    mesh_stats : dict, optional
        Stored as ``"input"``, for example `meshseg.stats.mesh_statistics`
        plus the file's welding counts.
    outputs : list of dict, optional
        Stored as ``"outputs"``: the files written with this report, each
        ``{"file", "bytes", "sha256"}`` (`meshseg.output_set`), so that a
        reader can check that the set is complete (`verify_set`).

    Notes
    -----
    Keys: ``meshseg_version``, ``parameters`` (as `meshseg.segment` ran),
    ``input``, ``stages`` (``name``, ``regions``, ``seconds`` per stage
    that ran, in order), ``n_regions``, ``seconds``, ``regions``: per
    region ``id``, ``faces``, ``area``, ``normal`` (unit, null where the
    region has none), ``max_deviation_deg`` (null likewise), ``color``
    (RGBA as in the ``.ply``), ``neighbours`` (ascending),
    ``boundary_lengths`` (shared length with each neighbour),
    ``border_length`` (along the mesh border) and ``surface`` (the fitted
    surface, `meshseg.fit_surfaces`, when the segmentation merged by
    surfaces or its surfaces were already computed; null otherwise:
    ``kind``, ``rms_distance``,
    ``max_distance``, their ``_rel`` forms, ``rms_angle_deg`` and
    ``parameters``); and ``surfaces``: the counts per kind and the
    measured ``noise`` and ``normal_noise_deg`` the kinds were chosen by.

    Raises
    ------
    OSError
        If the file cannot be written.
    """
    seg = segmentation
    net = seg.boundaries
    k = seg.n_regions
    pairs = np.asarray(net.region_pairs, dtype=np.int64).reshape(-1, 2)
    lengths = np.asarray(net.pair_lengths, dtype=np.float64)
    nbrs = [[] for _ in range(k)]
    nlen = [[] for _ in range(k)]
    for (a, b), length in zip(pairs.tolist(), lengths.tolist()):
        nbrs[a].append(b)
        nlen[a].append(length)
        nbrs[b].append(a)
        nlen[b].append(length)
    colors = region_colors(k, pairs).tolist()
    border = np.asarray(net.border_lengths, dtype=np.float64)
    regions = []
    normals = seg.region_normals.tolist()
    has_normal = np.linalg.norm(seg.region_normals, axis=1) > 0
    # The surfaces cost more than stages 1+2 on large meshes: they are reported
    # when the segmentation used them (surface merging) or they were already
    # computed (asked for, e.g. by a ``.surfaces.csv`` written before).
    surf = seg.surfaces if (seg.parameters.get("surfaces") or "surfaces" in seg.__dict__) else None
    records = surf.records() if surf is not None else None
    for r in range(k):
        order = np.argsort(nbrs[r], kind="stable").tolist()
        regions.append(
            {
                "id": r,
                "faces": int(seg.region_face_counts[r]),
                "area": float(seg.region_areas[r]),
                "normal": normals[r] if has_normal[r] else None,
                "max_deviation_deg": float(seg.region_max_deviation[r]),
                "color": colors[r],
                "neighbours": [nbrs[r][i] for i in order],
                "boundary_lengths": [nlen[r][i] for i in order],
                "border_length": float(border[r]) if r < border.size else 0.0,
                "surface": None if records is None else {
                    "kind": records[r]["kind"],
                    "rms_distance": records[r]["rms_distance"],
                    "max_distance": records[r]["max_distance"],
                    "rms_distance_rel": records[r]["rms_distance_rel"],
                    "max_distance_rel": records[r]["max_distance_rel"],
                    "rms_angle_deg": records[r]["rms_angle"],
                    "parameters": records[r]["parameters"],
                },
            }
        )
    report = {
        "meshseg_version": _version(),
        "parameters": dict(seg.parameters),
        "input": dict(mesh_stats) if mesh_stats is not None else None,
        "stages": [
            {"name": name, "regions": int(seg.stage_region_counts[name]), "seconds": float(seg.stage_seconds[name])}
            for name in seg.stage_labels
        ],
        "n_regions": int(k),
        "n_faces": int(seg.labels.shape[0]),
        "seconds": float(sum(seg.stage_seconds.values())),
        "surfaces": None if surf is None else {
            "counts": surf.counts(), "noise": surf.noise, "normal_noise_deg": surf.normal_noise,
        },
        "regions": regions,
    }
    if outputs is not None:
        report["outputs"] = list(outputs)
    with atomic_write(path, text=True) as fh:
        # streamed: a value json cannot encode fails midway, after part of
        # the file went out, which the temporary name keeps invisible
        json.dump(_plain(report), fh, indent=1, allow_nan=False)
        fh.write("\n")


SURFACE_COLUMNS = (
    "region", "kind", "faces", "area", "rms_distance", "max_distance", "rms_distance_rel",
    "max_distance_rel", "rms_angle_deg", "normal_x", "normal_y", "normal_z", "offset",
    "axis_x", "axis_y", "axis_z", "point_x", "point_y", "point_z", "radius", "apex_x", "apex_y",
    "apex_z", "half_angle_deg", "center_x", "center_y", "center_z", "major_radius", "minor_radius",
    "closest",
)


def write_surfaces_csv(path, surfaces, face_counts=None, areas=None):
    """Write one CSV row per region of a `meshseg.surfaces.Surfaces`, atomically.

    Columns are `SURFACE_COLUMNS`: the region id, its kind, face count and
    area (empty when not given), the fit (distances in mesh units and
    relative to the bounding-box diagonal, RMS normal angle in degrees) and
    the parameters of its kind (empty cells for the others; a freeform
    region gives its closest primitive's, named in ``closest``). Numbers
    are written with 17 significant digits (exact round trip).
    """
    rows = [",".join(SURFACE_COLUMNS)]
    for rec in surfaces.records():
        par = rec["parameters"]
        cell = {c: "" for c in SURFACE_COLUMNS}
        r = rec["region"]
        cell["region"] = str(r)
        cell["kind"] = rec["kind"]
        if face_counts is not None:
            cell["faces"] = str(int(face_counts[r]))
        if areas is not None:
            cell["area"] = _num(areas[r])
        for key in ("rms_distance", "max_distance", "rms_distance_rel", "max_distance_rel"):
            cell[key] = _num(rec[key])
        cell["rms_angle_deg"] = _num(rec["rms_angle"])
        for key, val in par.items():
            if key == "closest":
                cell["closest"] = str(val)
            elif key == "half_angle":
                cell["half_angle_deg"] = _num(math.degrees(val))
            elif isinstance(val, list):
                for axis, x in zip("xyz", val):
                    cell[f"{key}_{axis}"] = _num(x)
            else:
                cell[key] = _num(val)
        rows.append(",".join(cell[c] for c in SURFACE_COLUMNS))
    with atomic_write(path, text=True) as fh:
        fh.write("\n".join(rows) + "\n")


def _num(x):
    x = float(x)
    return repr(x) if math.isfinite(x) else ""


def _plain(x):
    """`x` with numpy scalars made Python numbers and NaN/inf made None."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else None
    return x


def _version():
    from . import __version__

    return __version__
