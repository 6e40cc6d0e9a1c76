"""`segment`: the three stages of the paper, and the `Segmentation` result.

After each stage, degenerate triangles (no normal, see
`meshseg.geometry`) take the label of the adjacent region they share the
most edges with (ties: the smaller label), spreading outwards through
chains of degenerate triangles; a group of degenerate triangles with no
other neighbour keeps its own regions. Every stage's labels are numbered
``0..k-1`` by first appearance (`meshseg.labels`) and every region is
edge-connected.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Mapping

import numpy as np
from ._jit import njit

from ._validate import (SMOOTHING_MAX, TRIM_ORDER_MAX, check_angle, check_bool, check_int, check_mesh,
                        canonical, check_progress)
from .adjacency import FAN_LIMIT, Topology, build_topology, ring_neighbours
from .geometry import face_geometry, normalise_scale
from .labels import relabel_first_appearance
from .normal_filter import check_method, filter_normals_prepared
from .region_merging import RegionHierarchy, region_merging_kernel
from .triangle_merging import triangle_merging_kernel

__all__ = ["segment", "Segmentation", "STAGES"]

STAGES = ("triangle_merging", "region_merging", "boundary_trimming")


@dataclass(frozen=True)
class _Context:
    """What a `Segmentation` needs to derive more results without recomputing."""

    vertices: np.ndarray  # normalised (`meshseg.geometry.normalise_scale`)
    faces: np.ndarray
    topology: Topology
    normals: np.ndarray
    areas: np.ndarray
    degenerate: np.ndarray
    unoriented: bool
    seg_normals: np.ndarray  # the normals the stages compare (filtered or `normals`)
    exponent: int = 0  # input vertices == ldexp(vertices, exponent); areas scale by 4**exponent
    input_vertices: np.ndarray | None = None

    @property
    def user_vertices(self) -> np.ndarray:
        """The vertices in the input's units (what results and outputs are given in)."""
        if self.input_vertices is not None:
            return self.input_vertices
        return np.ldexp(self.vertices, self.exponent) if self.exponent else self.vertices

    @cached_property
    def user_areas(self):
        """Face areas in the units of `user_vertices`."""
        if not self.exponent:
            return self.areas
        with np.errstate(over="ignore"):
            return np.ldexp(self.areas, 2 * self.exponent)


@dataclass(frozen=True, eq=False)
class Segmentation:
    """The result of `segment`.

    Attributes
    ----------
    labels : (m,) int64
        Final region of every triangle, ``0..n_regions-1`` numbered by first
        appearance (region 0 holds triangle 0). Every region is
        edge-connected.
    n_regions : int
    stage_labels : Mapping[str, (m,) int64]
        Labels after each stage that ran: ``"triangle_merging"``,
        ``"region_merging"``, ``"boundary_trimming"``.
    stage_region_counts : Mapping[str, int]
    stage_seconds : Mapping[str, float]
        Wall time of each stage; stage 1 includes normals, adjacency and
        the normal filtering of `normal_smoothing`.
    region_areas : (k,) float64
    region_face_counts : (k,) int64
    region_normals : (k, 3) float64
        Area-weighted mean unit normal (with `unoriented`, face normals are
        flipped to agree with the region first). Zero for a region whose
        normals cancel (a closed surface) or that has only degenerate faces.
    region_max_deviation : (k,) float64
        Largest angle in degrees between a triangle normal of the region and
        the region normal (NaN where the region has no normal).
    degenerate : (m,) bool
        Triangles without a normal.
    parameters : Mapping[str, object]
        The arguments `segment` ran with.
    hierarchy : RegionHierarchy or None
        Stage 2's recorded merge sequence (None when stage 2 was skipped).
    surface_merges : SurfaceMerges or None
        Surface merging's recorded merge sequence (``surfaces=True``; see
        `meshseg.surface_merging`), else None.
    """

    labels: np.ndarray
    n_regions: int
    stage_labels: Mapping[str, np.ndarray]
    stage_region_counts: Mapping[str, int]
    stage_seconds: Mapping[str, float]
    region_areas: np.ndarray
    region_face_counts: np.ndarray
    region_normals: np.ndarray
    region_max_deviation: np.ndarray
    degenerate: np.ndarray
    parameters: Mapping[str, object]
    hierarchy: RegionHierarchy | None
    _context: _Context = field(repr=False)
    surface_merges: object = None

    def __repr__(self) -> str:
        counts = ", ".join(f"{k}={v}" for k, v in self.stage_region_counts.items())
        return f"Segmentation(n_faces={self.labels.shape[0]}, n_regions={self.n_regions}, {counts})"

    @property
    def n_faces(self) -> int:
        return int(self.labels.shape[0])

    @property
    def topology(self) -> Topology:
        """The mesh connectivity `segment` built (`meshseg.adjacency.Topology`)."""
        return self._context.topology

    @cached_property
    def boundaries(self):
        """The region boundary network of the final labels.

        See `meshseg.boundary_network.BoundaryNetwork`: the chains of mesh
        vertices between each pair of adjacent regions, their
        segment-vertices, the junction vertices and the region adjacency
        graph with shared boundary lengths. Computed on first access.
        """
        from .boundary_network import boundary_network

        ctx = self._context
        trim = self.parameters["trim_angle"]
        return boundary_network(
            ctx.user_vertices,
            ctx.faces,
            self.labels,
            trim_angle=15.0 if trim is None else trim,
            topology=ctx.topology,
        )

    @cached_property
    def surfaces(self):
        """The primitive surface of every final region (`meshseg.fit_surfaces`).

        A `meshseg.surfaces.Surfaces`: kind, parameters and fit of each
        region. Computed on first access.
        """
        from .surfaces import SurfaceMesh, fit_surfaces

        ctx = self._context
        # fitted on the normalised coordinates (scale invariant), given back in the input's units
        mesh = SurfaceMesh(ctx.vertices, ctx.faces, ctx.normals, ctx.areas, ctx.degenerate)
        return fit_surfaces(ctx.vertices, ctx.faces, self.labels, _mesh=mesh, _exponent=ctx.exponent)

    def region_faces(self, region: int) -> np.ndarray:
        """Indices of the triangles of `region`, ascending."""
        return np.flatnonzero(self.labels == region)

    def to_html(self, path, *, title=None) -> None:
        """Write the interactive viewer page (`meshseg.html_viewer`) to `path`.

        One file that opens offline in a browser: every stage, the
        region-angle slider, boundary lines, junctions, region details.
        """
        from .html_viewer import write_html

        write_html(path, self._context.user_vertices, self._context.faces, self, title=title)

    def to_png(self, path, *, size=(1600, 1200), view="iso", stage=None) -> None:
        """Write a picture (`meshseg.render`) of the final labels, or of `stage`'s.

        `size` is ``(width, height)`` or ``"WxH"``; `view` a direction from
        the mesh to the eye (a name of `meshseg.render.VIEWS` or 3 numbers).
        """
        from .export import write_segmentation

        write_segmentation(path, self._context.user_vertices, self._context.faces, self,
                           stage=stage, png_size=size, view=view)

    def _repr_html_(self) -> str:
        """The viewer embedded in a notebook (an iframe holding the whole page)."""
        from .html_viewer import html_document, iframe_html

        return iframe_html(html_document(self._context.user_vertices, self._context.faces, self))

    def at_region_angle(self, region_angle) -> "Segmentation":
        """The segmentation `segment` would give with another `region_angle`.

        Stage 1 is reused and stage 2 is replayed from the recorded merge
        sequence (a prefix of it, since the merging is greedy); stage 3 is
        run again when it ran here. Any angle in (0, 180) is allowed.

        Raises
        ------
        ValueError
            If stage 2 did not run (``region_angle=None``).
        """
        if self.hierarchy is None:
            raise ValueError("stage 2 did not run (region_angle=None): no merge sequence to replay")
        region_angle = check_angle(region_angle, "region_angle")
        params = dict(self.parameters)
        params["region_angle"] = region_angle
        stage_labels = {"triangle_merging": self.stage_labels["triangle_merging"]}
        seconds = {"triangle_merging": self.stage_seconds["triangle_merging"]}
        t0 = time.perf_counter()
        stage_labels["region_merging"] = self.hierarchy.labels_at(region_angle)
        seconds["region_merging"] = time.perf_counter() - t0
        labels = stage_labels["region_merging"]
        if params["trim_angle"] is not None:
            t0 = time.perf_counter()
            labels = _trim(self._context, labels, params["trim_angle"], params["trim_order"])
            stage_labels["boundary_trimming"] = labels
            seconds["boundary_trimming"] = time.perf_counter() - t0
        merges = None
        if params.get("surfaces"):
            t0 = time.perf_counter()
            labels, merges = _merge_surfaces(self._context, labels, params["tri_angle"])
            stage_labels["surface_merging"] = labels
            seconds["surface_merging"] = time.perf_counter() - t0
        return _build(self._context, labels, stage_labels, seconds, params, self.hierarchy, merges)


def segment(
    vertices,
    faces,
    *,
    tri_angle=20.0,
    lsc=True,
    region_angle=30.0,
    trim_angle=15.0,
    trim_order=3,
    unoriented=False,
    normal_smoothing=0,
    normal_filter="bilateral",
    surfaces=False,
    progress=None,
):
    """Segment a triangle mesh into regions of similar surface normal.

    Runs the three stages of Kim, Yun & Lee (ACCV 2002): iterative triangle
    merging (δTri, LSC), iterative region merging (δRgn) and boundary
    trimming (δB, N).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        Triangles as vertex indices. Use `meshseg.read_mesh` for files (it
        welds duplicated vertices, which adjacency needs).
    tri_angle : float
        δTri, degrees in (0, 180): the largest normal angle within a stage-1
        region (LSC on) or between merged neighbours (LSC off).
    lsc : bool
        Local shape constraint (paper Eq. 1). Off (Eq. 2) merges smoothly
        curving surfaces, such as a cylinder's side, into one region.
    region_angle : float or None
        δRgn, degrees in (0, 180): stage 2 merges adjacent regions while
        their mean normals are within it. None skips stage 2.
    trim_angle : float or None
        δB, degrees in (0, 180): the straightness tolerance of boundary
        trimming (paper Eq. 3 and 4; the paper uses 10-20). None skips
        stage 3.
    trim_order : int
        N in [1, 100]: noisy boundary parts are looked for within the N-th mesh-edge
        neighbourhood of a segment-vertex.
    unoriented : bool
        Treat normals as lines (``|dot|``), for inconsistently wound input.
    normal_smoothing : int
        Iterations of bilateral normal filtering (`meshseg.filter_normals`
        with its other defaults) before stage 1, in [0, 10000]; the three stages then
        compare the filtered normals. 0 (the default) is the paper: the
        plain face normals. For noisy input (the README's noisy-CAD setting
        uses 5). The region statistics of the result (`region_normals`,
        `region_max_deviation`) stay on the plain face normals.
    normal_filter : {"bilateral", "guided"}
        The filter of `normal_smoothing` (`meshseg.filter_normals`'s
        `method`, with its neighbourhood): bilateral, or guided, which keeps
        45-degree chamfers under stronger noise but merges faint creases and
        thin faces (the README's sharp-noisy-CAD setting uses it). Anything
        but the default needs `normal_smoothing` >= 1.
    surfaces : bool
        Run surface merging after the paper's stages (`meshseg.surface_merging`):
        adjacent regions merge, best fit first, while one primitive surface
        (plane, cylinder, cone, sphere, torus) fits their union within the
        tolerance derived from the mesh's measured noise
        (`meshseg.fit_surfaces`). Recorded in `Segmentation.surface_merges`
        and ``stage_labels["surface_merging"]``. Off by default (the paper);
        `meshseg.PRESETS["cad"]` turns it on.
    progress : callable, optional
        Called as ``progress(stage, None)`` when a stage starts and
        ``progress(stage, seconds)`` when it ends, `stage` being one of
        `STAGES`; for progress displays. Its return value is ignored. One
        that cannot take these two arguments is a TypeError at once.

    Returns
    -------
    Segmentation

    Raises
    ------
    TypeError
        If an array has the wrong dtype (not real numbers, or not integer
        indices: booleans, complex, datetime/timedelta and object arrays
        are refused) or a parameter the wrong type (booleans and strings
        are not numbers, floats not integers).
    ValueError
        If an array is empty, has the wrong shape, NaN/inf coordinates or
        out-of-range indices, an angle is outside (0, 180) or an integer
        parameter outside its range.

    Notes
    -----
    Stage 1 is exact: the same partition as the brute-force definition
    (see `meshseg.triangle_merging`). Stage 2 is exactly greedy and records
    its merge sequence, so `Segmentation.at_region_angle` gives other δRgn
    values without recomputing stage 1.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> seg = segment(box.vertices, box.faces)
    >>> seg.n_regions
    6
    >>> dict(seg.stage_region_counts)
    {'triangle_merging': 6, 'region_merging': 6, 'boundary_trimming': 6}
    """
    vertices, faces = check_mesh(vertices, faces)
    # Scale invariance: the stages see the mesh scaled by an exact power of
    # two (docs/ALGORITHM.md "Scale"); areas are scaled back for the result.
    input_vertices = vertices
    vertices, exponent = normalise_scale(vertices)
    tri_angle = check_angle(tri_angle, "tri_angle")
    lsc = check_bool(lsc, "lsc")
    region_angle = check_angle(region_angle, "region_angle", allow_none=True)
    trim_angle = check_angle(trim_angle, "trim_angle", allow_none=True)
    trim_order = check_int(trim_order, "trim_order", 1, TRIM_ORDER_MAX)
    unoriented = check_bool(unoriented, "unoriented")
    normal_smoothing = check_int(normal_smoothing, "normal_smoothing", 0, SMOOTHING_MAX)
    normal_filter = check_method(normal_filter, "normal_filter")
    surfaces = check_bool(surfaces, "surfaces")
    if normal_filter != "bilateral" and normal_smoothing == 0:
        raise ValueError(f"`normal_filter={normal_filter!r}` filters nothing with `normal_smoothing=0`; "
                         "give `normal_smoothing` >= 1")
    params = {
        "tri_angle": tri_angle,
        "lsc": lsc,
        "region_angle": region_angle,
        "trim_angle": trim_angle,
        "trim_order": trim_order,
        "unoriented": unoriented,
        "normal_smoothing": normal_smoothing,
        "normal_filter": normal_filter,
        "surfaces": surfaces,
    }
    progress = check_progress(progress)
    report = progress if progress is not None else _silent
    _start_compile_helper(region_angle, trim_angle, ("surfaces",) if surfaces else ())
    stage_labels = {}
    seconds = {}

    report("triangle_merging", None)
    t0 = time.perf_counter()
    normals, areas, degenerate = face_geometry(vertices, faces)
    topo = build_topology(faces, vertices.shape[0])
    # The stages compare `seg_normals`; the result's statistics use `normals`.
    seg_normals = normals
    if normal_smoothing:
        seg_normals = filter_normals_prepared(vertices, faces, topo, normals, areas, degenerate,
                                              normal_smoothing, unoriented, normal_filter)
    ctx = _Context(vertices, faces, topo, normals, areas, degenerate, unoriented, seg_normals, exponent,
                   input_vertices)
    roots, flip = triangle_merging_kernel(seg_normals, degenerate, topo.face_pairs, tri_angle, lsc, unoriented)
    labels = _assign_degenerate(ctx, relabel_first_appearance(roots))
    del roots
    stage_labels["triangle_merging"] = labels
    seconds["triangle_merging"] = time.perf_counter() - t0
    report("triangle_merging", seconds["triangle_merging"])

    hierarchy = None
    if region_angle is not None:
        report("region_merging", None)
        t0 = time.perf_counter()
        # The hierarchy keeps stage 1's labels; `_build` hands the user copies.
        hierarchy = region_merging_kernel(labels, topo.face_pairs, seg_normals, areas, flip, unoriented)
        del flip
        labels = hierarchy.labels_at(region_angle)
        stage_labels["region_merging"] = labels
        seconds["region_merging"] = time.perf_counter() - t0
        report("region_merging", seconds["region_merging"])

    if trim_angle is not None:
        report("boundary_trimming", None)
        t0 = time.perf_counter()
        labels = _trim(ctx, labels, trim_angle, trim_order)
        stage_labels["boundary_trimming"] = labels
        seconds["boundary_trimming"] = time.perf_counter() - t0
        report("boundary_trimming", seconds["boundary_trimming"])

    merges = None
    if surfaces:
        report("surface_merging", None)
        t0 = time.perf_counter()
        labels, merges = _merge_surfaces(ctx, labels, tri_angle)
        stage_labels["surface_merging"] = labels
        seconds["surface_merging"] = time.perf_counter() - t0
        report("surface_merging", seconds["surface_merging"])

    return _build(ctx, labels, stage_labels, seconds, params, hierarchy, merges)


def _merge_surfaces(ctx, labels, tri_angle):
    """Surface merging, then splitting of what no primitive fits.

    A region left freeform after merging is cut again by stage 1 (LSC on)
    restricted to its own faces at half the angle (down to 1/8 of
    `tri_angle`), and merging runs again from the new regions; the record
    is that of the last round (docs/ALGORITHM.md, S9). Last, adjacent
    regions no surface explains are united where they meet smoothly (S16)
    and their faces move to the surfaces beside them that fit them (S17).
    """
    from .surface_merging import surface_merging
    from .surface_refinement import reassign_faces, region_surface, region_surfaces, unite_unexplained
    from .surfaces import SurfaceMesh, measure_noise, region_face_lists

    # on the normalised coordinates, as the stages: scale invariant, and no square overflows
    mesh = SurfaceMesh(ctx.vertices, ctx.faces, ctx.normals, ctx.areas, ctx.degenerate)
    labels = np.ascontiguousarray(labels, dtype=np.int64)
    measure_noise(mesh, labels)
    pairs = ctx.topology.face_pairs
    out, record = surface_merging(mesh, labels, pairs)
    angle = tri_angle
    for _ in range(3):
        k = int(out.max()) + 1
        free = np.zeros(k, dtype=bool)
        known = {}  # the surfaces found here serve the tidying below when this is the last round
        for r, fidx in enumerate(region_face_lists(out, k)):
            if fidx.shape[0] > 2:
                known[r] = region_surface(mesh, fidx)
                free[r] = known[r][0] == "freeform"
        if not free.any():
            break
        angle = angle / 2.0
        inside = free[out]
        same = (out[pairs[:, 0]] == out[pairs[:, 1]]) & inside[pairs[:, 0]]
        roots, _ = triangle_merging_kernel(ctx.seg_normals, ctx.degenerate, pairs[same], angle, True, ctx.unoriented)
        # faces outside freeform regions keep their region; inside, the new cut
        key = np.where(inside, k + roots, out)
        start = relabel_first_appearance(key)
        out, record = surface_merging(mesh, start, pairs)
        known = {}  # merged again: nothing found above holds
    surfaces = region_surfaces(mesh, out, int(out.max()) + 1, known) if out.size else None
    out, record, surfaces = unite_unexplained(mesh, out, record, pairs, tri_angle, surfaces)
    out, record = reassign_faces(mesh, out, record, pairs, surfaces)
    if ctx.exponent:  # the noise in the input's units
        record = dataclasses.replace(record, noise=math.ldexp(record.noise, ctx.exponent))
    return out, record


def _silent(stage, seconds):
    return None


def _start_compile_helper(region_angle, trim_angle, extra=()):
    """With a cold kernel cache, compile the later stages in a second process (`meshseg._warmup`)."""
    from ._warmup import start

    groups = {"common", "triangle_merging", *extra}
    if region_angle is not None:
        groups.add("region_merging")
    if trim_angle is not None:
        groups.add("boundary_trimming")
    start(groups)


def _trim(ctx, labels, trim_angle, trim_order):
    from .boundary_trimming import _trim_validated

    out = _trim_validated(
        ctx.vertices,
        ctx.faces,
        np.ascontiguousarray(labels, dtype=np.int64),
        trim_angle,
        trim_order,
        ctx.topology,
        (ctx.seg_normals, ctx.areas, ctx.degenerate),
        ctx.normals,
    )
    return relabel_first_appearance(out)


def _build(ctx, labels, stage_labels, seconds, params, hierarchy, surface_merges=None):
    # Every array the result exposes is its own copy: editing one (they are
    # writeable) must not change another or what `at_region_angle` replays.
    labels = np.array(labels, dtype=np.int64)
    stage_labels = {k: np.array(v, dtype=np.int64) for k, v in stage_labels.items()}
    stats = region_statistics(ctx.normals, ctx.areas, ctx.degenerate, labels, unoriented=ctx.unoriented)
    if ctx.exponent:
        with np.errstate(over="ignore"):  # (an area beyond 1e308 is reported as inf)
            stats = (np.ldexp(stats[0], 2 * ctx.exponent),) + tuple(stats[1:])
    return Segmentation(
        labels=labels,
        n_regions=int(stats[0].shape[0]),
        stage_labels=MappingProxyType(dict(stage_labels)),
        stage_region_counts=MappingProxyType(
            {k: int(v.max()) + 1 for k, v in stage_labels.items()}
        ),
        stage_seconds=MappingProxyType(dict(seconds)),
        region_areas=stats[0],
        region_face_counts=stats[1],
        region_normals=stats[2],
        region_max_deviation=stats[3],
        degenerate=ctx.degenerate.copy(),
        parameters=MappingProxyType(dict(params)),
        hierarchy=hierarchy,
        _context=ctx,
        surface_merges=surface_merges,
    )


def region_statistics(normals, areas, degenerate, labels, *, unoriented=False):
    """Per-region area, face count, mean unit normal and largest deviation.

    Parameters
    ----------
    normals : (m, 3) float64
    areas : (m,) float64
    degenerate : (m,) bool
    labels : (m,) int64, ``0..k-1``
    unoriented : bool
        Normals are lines: the region normal is the principal direction of
        the area-weighted normal scatter (its sign chosen so most area
        agrees), faces are flipped to agree with it, then averaged.

    Returns
    -------
    areas : (k,) float64
    face_counts : (k,) int64
    normals : (k, 3) float64
    max_deviation : (k,) float64 degrees, NaN where a region has no normal
    """
    k = int(labels.max()) + 1
    if not unoriented:
        return _oriented_statistics(
            canonical(normals, np.float64),
            canonical(areas, np.float64),
            canonical(degenerate, np.bool_),
            canonical(labels, np.int64),
            k,
        )
    w = np.where(degenerate, 0.0, areas)
    r_area = np.bincount(labels, weights=areas, minlength=k)
    r_count = np.bincount(labels, minlength=k).astype(np.int64)
    if unoriented:
        scatter = np.zeros((k, 3, 3))
        for i in range(3):
            for j in range(3):
                scatter[:, i, j] = np.bincount(labels, weights=w * normals[:, i] * normals[:, j], minlength=k)
        _, vecs = np.linalg.eigh(scatter)
        axis = vecs[:, :, 2]
        proj = np.einsum("ij,ij->i", normals, axis[labels])
        agree = np.bincount(labels, weights=w * proj, minlength=k)
        axis[agree < 0] *= -1.0
        proj = np.einsum("ij,ij->i", normals, axis[labels])
        face_sign = np.where(proj < 0, -1.0, 1.0)
    else:
        face_sign = np.ones(labels.shape[0])
    sums = np.stack(
        [np.bincount(labels, weights=w * face_sign * normals[:, i], minlength=k) for i in range(3)],
        axis=1,
    )
    length = np.linalg.norm(sums, axis=1)
    has = length > 1e-9 * np.maximum(r_area, 1e-300)
    r_normal = np.zeros((k, 3))
    r_normal[has] = sums[has] / length[has, None]
    cosines = np.einsum("ij,ij->i", normals, r_normal[labels]) * face_sign
    ang = np.degrees(np.arccos(np.clip(cosines, -1.0, 1.0)))
    ang[degenerate] = -1.0
    dev = np.full(k, -1.0)
    np.maximum.at(dev, labels, ang)
    dev[(dev < 0) | ~has] = np.nan
    return r_area, r_count, r_normal, dev


@njit(cache=True)
def _oriented_statistics(normals, areas, degenerate, labels, k):
    """`region_statistics` without `unoriented`, in two passes over the faces.

    Sums run in face order, as ``np.bincount`` does.
    """
    m = labels.shape[0]
    r_area = np.zeros(k)
    r_count = np.zeros(k, dtype=np.int64)
    sums = np.zeros((k, 3))
    for i in range(m):
        r = labels[i]
        r_area[r] += areas[i]
        r_count[r] += 1
        if not degenerate[i]:
            w = areas[i]
            sums[r, 0] += w * normals[i, 0]
            sums[r, 1] += w * normals[i, 1]
            sums[r, 2] += w * normals[i, 2]
    r_normal = np.zeros((k, 3))
    has = np.zeros(k, dtype=np.bool_)
    for r in range(k):
        length = math.sqrt(sums[r, 0] * sums[r, 0] + sums[r, 1] * sums[r, 1] + sums[r, 2] * sums[r, 2])
        if length > 1e-9 * max(r_area[r], 1e-300):
            has[r] = True
            r_normal[r, 0] = sums[r, 0] / length
            r_normal[r, 1] = sums[r, 1] / length
            r_normal[r, 2] = sums[r, 2] / length
    # The largest angle is the angle of the smallest cosine (acos is
    # monotone), so one acos per region instead of one per face.
    low = np.full(k, np.inf)
    for i in range(m):
        if degenerate[i]:
            continue
        r = labels[i]
        c = normals[i, 0] * r_normal[r, 0] + normals[i, 1] * r_normal[r, 1] + normals[i, 2] * r_normal[r, 2]
        if c < low[r]:
            low[r] = c
    dev = np.full(k, np.nan)
    for r in range(k):
        if has[r] and low[r] != np.inf:
            dev[r] = math.degrees(math.acos(min(1.0, max(-1.0, low[r]))))
    return r_area, r_count, r_normal, dev


def _assign_degenerate(ctx, labels):
    if not ctx.degenerate.any():
        return labels
    topo = ctx.topology
    out = _spread_degenerate(
        labels, ctx.degenerate, topo.face_edges, topo.edge_face_offsets, topo.edge_faces
    )
    return relabel_first_appearance(out)


@njit(cache=True)
def _spread_degenerate(labels, degenerate, face_edges, e_off, e_faces):
    m = labels.shape[0]
    out = labels.copy()
    done = ~degenerate
    # Each round decides the pending faces next to a face decided in the
    # round before (the others see the same state as then, so they would
    # stay undecided): a long chain of degenerate faces costs its length,
    # not its length squared.
    pending = np.flatnonzero(degenerate)
    new_lab = np.empty(pending.shape[0], dtype=np.int64)
    listed = np.full(m, -1, dtype=np.int64)
    cand = np.empty(3, dtype=np.int64)
    votes = np.empty(3, dtype=np.int64)
    prev = -1
    nxt = -1
    rounds = 0
    while True:
        changed = 0
        # One round: decide every pending face from the previous round's state.
        for i in range(pending.shape[0]):
            f = pending[i]
            new_lab[i] = -1
            if done[f]:
                continue
            nc = 0
            for k in range(3):
                e = face_edges[f, k]
                if e < 0:
                    continue
                dup = False
                for k2 in range(k):
                    if face_edges[f, k2] == e:
                        dup = True
                if dup:
                    continue
                # Labels present on this edge (each counted once per edge);
                # on a fan, only f's two ring neighbours are adjacent (D1b).
                lo = e_off[e]
                hi = e_off[e + 1]
                fan = hi - lo > FAN_LIMIT
                if fan:
                    prev, nxt = ring_neighbours(e_faces, lo, hi, f)
                    hi = lo + 2
                for j in range(lo, hi):
                    g = e_faces[j]
                    if fan:
                        g = prev if j == lo else nxt
                    if g == f or not done[g]:
                        continue
                    lg = out[g]
                    seen_on_edge = False
                    if fan:
                        seen_on_edge = j > lo and done[prev] and prev != f and out[prev] == lg
                    else:
                        for j2 in range(lo, j):
                            g2 = e_faces[j2]
                            if g2 != f and done[g2] and out[g2] == lg:
                                seen_on_edge = True
                                break
                    if seen_on_edge:
                        continue
                    found = False
                    for c in range(nc):
                        if cand[c] == lg:
                            votes[c] += 1
                            found = True
                    if not found:
                        if nc == cand.shape[0]:
                            nc2 = np.empty(2 * nc, dtype=np.int64)
                            nv2 = np.empty(2 * nc, dtype=np.int64)
                            for c in range(nc):  # no slice assignment (see region_merging._grow)
                                nc2[c] = cand[c]
                                nv2[c] = votes[c]
                            cand = nc2
                            votes = nv2
                        cand[nc] = lg
                        votes[nc] = 1
                        nc += 1
            if nc == 0:
                continue
            best = 0
            for c in range(1, nc):
                if votes[c] > votes[best] or (votes[c] == votes[best] and cand[c] < cand[best]):
                    best = c
            new_lab[i] = cand[best]
        for i in range(pending.shape[0]):
            if new_lab[i] >= 0:
                f = pending[i]
                out[f] = new_lab[i]
                done[f] = True
                changed += 1
        if changed == 0:
            break
        # The next round: the pending neighbours of the faces just decided.
        rounds += 1
        nxt_pending = np.empty(new_lab.shape[0], dtype=np.int64)
        n_next = 0
        for i in range(pending.shape[0]):
            if new_lab[i] < 0:
                continue
            f = pending[i]
            for k in range(3):
                e = face_edges[f, k]
                if e < 0:
                    continue
                lo = e_off[e]
                hi = e_off[e + 1]
                fan = hi - lo > FAN_LIMIT
                if fan:
                    prev, nxt = ring_neighbours(e_faces, lo, hi, f)
                    hi = lo + 2
                for j in range(lo, hi):
                    g = e_faces[j]
                    if fan:
                        g = prev if j == lo else nxt
                    if not done[g] and listed[g] != rounds:
                        listed[g] = rounds
                        nxt_pending[n_next] = g
                        n_next += 1
        pending = nxt_pending[:n_next]
    return out
