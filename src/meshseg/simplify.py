"""Planar simplification: a light mesh made of a segmentation's regions.

`simplify` replaces every *planar* region by a triangulation of its boundary
loops (holes included) through a few kept boundary vertices, and keeps the
triangles of every other region. docs/ALGORITHM.md ("Planar
simplification") states the rules; in short:

1. **Tolerance.** ``tolerance`` (a distance) defaults to
   ``max(TOLERANCE_NOISE * noise, TOLERANCE_FLOOR * diagonal)``, ``noise``
   being `mesh_noise`: a robust estimate of the vertex noise's standard
   deviation from the offset of every region-interior vertex from the mean
   of its neighbours along its normal.
2. **Planar regions.** A region is planar when its area-weighted normal
   sum is at least half its area (not folded), every vertex of it lies
   within ``tolerance`` of its least-squares plane (area-weighted fit of
   its triangles' corners) and, with the default tolerance, the
   root-mean-square distance is at most ``PLANAR_RMS * noise`` (or the
   floor): noise spreads a plane's vertices by about ``noise``, a curved
   surface by its sagitta.
3. **Vertex moves.** A boundary vertex all of whose regions are planar
   moves to the least-squares point of its regions' planes nearest to it
   (minimum-norm solution, directions in which the planes do not constrain
   it stay), and at most ``tolerance`` (a longer move is shortened).
   Junctions joined by a chain whose two ends' planes meet in one point
   within ``tolerance`` of both become one vertex.
4. **Kept vertices.** Each chain of the boundary network is simplified once
   and shared by both its regions: a chain between two planar regions (or a
   planar region and the mesh border) keeps its ends and the vertices the
   Douglas-Peucker rule needs to stay within ``tolerance`` of the chain (on
   the moved positions); a chain beside a non-planar region keeps all its
   vertices (the curved region keeps its triangles, so no T-junction). A
   region loop left with fewer than 3 kept vertices keeps its vertex
   farthest from the kept ones until it has 3.
5. **Triangulation** of each planar region's loops in its plane
   (`meshseg.polygon_triangulation`, mapbox-earcut). A region whose loops
   are refused, whose triangles do not all face along its normal, or whose
   triangles would make an edge non-manifold or open is tried again with
   its chains simplified at a quarter, then a sixteenth of the tolerance,
   then not at all (vertices unmoved); if it still fails it keeps its
   original triangles (counted in ``untriangulable``), its chains keep all
   their vertices, and the neighbours are triangulated again.
6. **Curved regions** keep their triangles, or with ``curved="decimate"``
   are decimated with their boundaries locked, within ``tolerance`` of
   their input triangles (`meshseg.curved_decimation`); a region whose
   decimation breaks a guarantee keeps its triangles.
7. **Projection onto fitted surfaces** (``project="surfaces"``): only
   regions `meshseg.fit_surfaces` finds planes (or freeform with a plane
   fit as close as noise alone puts it) are flattened; those it
   finds cylinders, cones, spheres or tori keep their triangles with their
   vertices moved onto the fitted surface, boundary vertices onto the
   intersection of their regions' surfaces (`meshseg.surface_projection`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from ._jit import njit

from meshseg._validate import check_labels, check_mesh

__all__ = ["Simplification", "simplify", "mesh_noise", "TOLERANCE_NOISE", "TOLERANCE_FLOOR"]

TOLERANCE_NOISE = 15.0
"""Default tolerance in units of the measured vertex noise (`mesh_noise`)."""
TOLERANCE_FLOOR = 1e-7
"""Smallest default tolerance, as a fraction of the bounding-box diagonal."""
PLANAR_RMS = 2.0
"""With the default tolerance, a planar region's root-mean-square plane distance
is at most this many times the measured noise (or the floor)."""
CURVED = ("keep", "decimate")
"""The choices of ``simplify(..., curved=)``."""
PROJECT = ("planes", "surfaces")
"""The choices of ``simplify(..., project=)``."""
MIN_EIGEN = 0.0076
"""Plane-normal matrix eigenvalues below this (planes within ~5 degrees) leave the vertex free."""


@dataclass(frozen=True, eq=False)
class Simplification:
    """The result of `simplify`.

    Attributes
    ----------
    vertices : (n', 3) float64
    faces : (m', 3) int64
        Counter-clockwise as the input's.
    labels : (m',) int64
        The region of every output triangle (the segmentation's ids).
    n_regions : int
    planar : (k,) bool
        Regions found planar (rule 2).
    untriangulable : (u,) int64
        Planar regions that kept their original triangles (rule 5).
    tolerance : float
    noise : float
        `mesh_noise` of the input.
    max_vertex_move : float
        Largest distance a kept vertex moved.
    max_plane_distance : float
        Largest distance of an input vertex of a triangulated region to the
        region's plane.
    input_faces : int
    decimated : (d,) int64
        Curved regions decimated (``curved="decimate"``, rule 6).
    max_curved_distance : float
        Largest distance between a decimated region and its input triangles
        (both ways).
    projected : (q,) int64
        Regions projected onto their fitted primitive (``project="surfaces"``,
        rule 7).
    """

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray
    n_regions: int
    planar: np.ndarray
    untriangulable: np.ndarray
    tolerance: float
    noise: float
    max_vertex_move: float
    max_plane_distance: float
    input_faces: int
    decimated: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    max_curved_distance: float = 0.0
    projected: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def n_untriangulable(self) -> int:
        return int(self.untriangulable.shape[0])

    @property
    def max_distance(self) -> float:
        """``max(max_vertex_move, max_plane_distance, max_curved_distance)``: the summary's distance."""
        return max(self.max_vertex_move, self.max_plane_distance, self.max_curved_distance)

    def __repr__(self) -> str:
        return (f"Simplification(faces {self.input_faces} -> {self.faces.shape[0]}, "
                f"vertices {self.vertices.shape[0]}, regions {self.n_regions}, "
                f"untriangulable {self.n_untriangulable}, max_distance {self.max_distance:.3g})")


def simplify(vertices, faces, labels=None, *, tolerance=None, curved="keep", project="planes",
             topology=None, **segment_arguments):
    """Planar simplification of a segmented mesh.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    labels : (m,) int or meshseg.Segmentation, optional
        Region of every triangle; None segments with `segment_arguments`
        first (`meshseg.segment`).
    tolerance : float, optional
        Distance bound of rules 2-4 (see the module docstring); default from
        the mesh's measured noise.
    curved : {"keep", "decimate"}
        What happens to the non-planar regions: "keep" their triangles, or
        "decimate" them within `tolerance` with their boundaries locked
        (rule 6).
    project : {"planes", "surfaces"}
        "planes": planar regions are flattened onto their planes, the others
        keep their vertices. "surfaces": `meshseg.fit_surfaces` is run (or
        the Segmentation's `surfaces` used); only regions it finds planes
        (or freeform ones with a plane fit as close as noise alone puts it)
        are flattened, and those it finds cylinders, cones, spheres or tori
        have their vertices projected onto the fitted surface (rule 7).
    topology : meshseg.adjacency.Topology, optional
        Precomputed `build_topology(faces, n)`.
    **segment_arguments
        Passed to `meshseg.segment` when `labels` is None.

    Returns
    -------
    Simplification

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box().subdivide().subdivide()
    >>> s = simplify(box.vertices, box.faces)
    >>> s.faces.shape, s.vertices.shape
    ((12, 3), (8, 3))
    """
    from meshseg.adjacency import build_topology
    from meshseg.pipeline import Segmentation, segment

    if not isinstance(curved, str) or curved not in CURVED:
        raise ValueError(f"`curved` must be one of {', '.join(CURVED)}, got {curved!r}")
    if not isinstance(project, str) or project not in PROJECT:
        raise ValueError(f"`project` must be one of {', '.join(PROJECT)}, got {project!r}")
    v, f = check_mesh(vertices, faces)
    if labels is None:
        labels = segment(v, f, **segment_arguments)
    elif segment_arguments:
        raise TypeError(f"segment arguments {sorted(segment_arguments)} need labels=None")
    surfaces = None
    if isinstance(labels, Segmentation):
        if labels.n_faces != f.shape[0]:
            raise ValueError(f"the segmentation has {labels.n_faces} faces, the mesh {f.shape[0]}")
        topology = labels.topology if topology is None else topology
        if project == "surfaces":
            surfaces = labels.surfaces
        labels = labels.labels
    lab = check_labels(labels, f.shape[0])
    if topology is None:
        topology = build_topology(f, v.shape[0])
    elif topology.n_faces != f.shape[0] or topology.n_vertices != v.shape[0]:
        raise ValueError("`topology` does not belong to this mesh")
    if tolerance is not None:
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float, np.floating, np.integer)):
            raise TypeError(f"`tolerance` must be a number, got {type(tolerance).__name__}")
        tolerance = float(tolerance)
        if not np.isfinite(tolerance) or tolerance < 0:
            raise ValueError(f"`tolerance` must be a finite distance >= 0, got {tolerance}")
    from meshseg.geometry import normalise_scale
    from meshseg.planar_regions import simplify_regions

    # on coordinates scaled by a power of two (exact), as the stages: no
    # square overflows or underflows; the result in the input's units
    vn, e = normalise_scale(v)
    if project == "surfaces":
        if surfaces is None:
            from meshseg.surfaces import fit_surfaces

            surfaces = fit_surfaces(vn, f, lab)
        else:
            surfaces = surfaces.rescaled(-e)
    out = simplify_regions(vn, f, lab, topology, None if tolerance is None else math.ldexp(tolerance, -e),
                           curved=curved, surfaces=surfaces)
    if not e:
        return out
    return dataclasses.replace(
        out, vertices=np.ldexp(out.vertices, e), tolerance=math.ldexp(out.tolerance, e),
        noise=math.ldexp(out.noise, e), max_vertex_move=math.ldexp(out.max_vertex_move, e),
        max_plane_distance=math.ldexp(out.max_plane_distance, e),
        max_curved_distance=math.ldexp(out.max_curved_distance, e))


def mesh_noise(vertices, faces, labels, *, topology=None):
    """Robust estimate of the standard deviation of the vertex noise.

    For every vertex off the region boundaries and the mesh border with at
    least 3 neighbours, the offset ``r`` of the vertex from the mean of its
    neighbours along its normal (area-weighted face normals); the estimate
    is ``1.4826 * median(|r|) * sqrt(k / (k + 1))`` (``k``: the median
    neighbour count; the mean of ``k`` noisy neighbours is itself off by
    ``sigma / sqrt(k)``). 0 with fewer than 10 such vertices (a coarse
    tessellation has no interior vertices to measure).
    """
    from meshseg.adjacency import build_topology
    from meshseg.boundary_network import boundary_network
    from meshseg.geometry import face_geometry

    v, f = check_mesh(vertices, faces)
    lab = check_labels(labels, f.shape[0])
    topo = build_topology(f, v.shape[0]) if topology is None else topology
    normals, areas, _ = face_geometry(v, f)
    net = boundary_network(v, f, lab, topology=topo)
    return noise_of(v, f, topo, net.chain_vertices, normals, areas)


def noise_of(v, f, topo, boundary_vertices, normals, areas):
    """`mesh_noise` with the boundary vertices and face geometry at hand."""
    n = v.shape[0]
    e = topo.edges
    if e.shape[0] == 0:
        return 0.0
    a = np.concatenate([e[:, 0], e[:, 1]])
    b = np.concatenate([e[:, 1], e[:, 0]])
    k = np.bincount(a, minlength=n).astype(np.float64)
    ok = k >= 3
    ok[boundary_vertices] = False
    if np.count_nonzero(ok) < 10:
        return 0.0
    corner = f.ravel()
    vn = np.stack([np.bincount(corner, weights=np.repeat(areas * normals[:, i], 3), minlength=n)
                   for i in range(3)], axis=1)
    s1 = np.stack([np.bincount(a, weights=v[b, i], minlength=n) for i in range(3)], axis=1)
    idx = np.flatnonzero(ok)
    ln = np.linalg.norm(vn[idx], axis=1)
    good = ln > 0
    idx = idx[good]
    if idx.size < 10:
        return 0.0
    mean = s1[idx] / k[idx, None]
    r = np.abs(np.einsum("ij,ij->i", vn[idx] / ln[good, None], v[idx] - mean))
    km = float(np.median(k[idx]))
    return float(1.4826 * np.median(r) * np.sqrt(km / (km + 1.0)))


def default_tolerance(v, noise):
    """``max(TOLERANCE_NOISE * noise, TOLERANCE_FLOOR * diagonal)``."""
    diag = float(np.linalg.norm(v.max(0) - v.min(0))) if v.shape[0] else 0.0
    return max(TOLERANCE_NOISE * noise, TOLERANCE_FLOOR * diag)


@njit(cache=True)
def douglas_peucker(points, off, verts, tol, keep):
    """Douglas-Peucker on every sequence of a CSR, in place on `keep`.

    Sequence ``c`` is ``verts[off[c]:off[c + 1]]`` (vertex ids into
    `points`); its ends are kept. An interior position is kept when it is
    the farthest from the segment between the kept positions around it and
    more than ``tol[c]`` away (recursively). Positions where `keep` is already
    True stay kept and split the sequence.
    """
    stack = np.empty((verts.shape[0] + 2, 2), dtype=np.int64)
    for c in range(off.shape[0] - 1):
        s = off[c]
        e = off[c + 1] - 1
        if e <= s:
            continue
        keep[s] = True
        keep[e] = True
        top = 0
        # split at the positions already kept
        last = s
        for p in range(s + 1, e + 1):
            if keep[p]:
                stack[top, 0] = last
                stack[top, 1] = p
                top += 1
                last = p
        while top > 0:
            top -= 1
            i = stack[top, 0]
            j = stack[top, 1]
            if j - i < 2:
                continue
            a0 = points[verts[i], 0]
            a1 = points[verts[i], 1]
            a2 = points[verts[i], 2]
            d0 = points[verts[j], 0] - a0
            d1 = points[verts[j], 1] - a1
            d2 = points[verts[j], 2] - a2
            dd = d0 * d0 + d1 * d1 + d2 * d2
            best = -1.0
            bp = -1
            for p in range(i + 1, j):
                x0 = points[verts[p], 0] - a0
                x1 = points[verts[p], 1] - a1
                x2 = points[verts[p], 2] - a2
                t = 0.0
                if dd > 0.0:
                    t = (x0 * d0 + x1 * d1 + x2 * d2) / dd
                    t = min(1.0, max(0.0, t))
                y0 = x0 - t * d0
                y1 = x1 - t * d1
                y2 = x2 - t * d2
                dist = y0 * y0 + y1 * y1 + y2 * y2
                if dist > best:
                    best = dist
                    bp = p
            if best > tol[c] * tol[c]:
                keep[bp] = True
                stack[top, 0] = i
                stack[top, 1] = bp
                top += 1
                stack[top, 0] = bp
                stack[top, 1] = j
                top += 1
    return keep
