"""Meshes built in code, hypothesis strategies and partition helpers.

The test modules import the plain functions and strategies from here
(``from conftest import ...``); the fixtures are the usual pytest ones.

Random meshes come in two flavours:

* ``small_meshes()``: anything the stages must handle: grids with random
  or quantised heights (quantised ones have many exactly tied pair
  angles), perturbed closed surfaces, two pieces, random winding flips, and
  now and then a duplicated face, a degenerate face (a repeated index or
  three collinear vertices), a non-manifold fin, an isolated face and an
  unreferenced vertex;
* ``small_meshes(generic=True)``: every coordinate perturbed by continuous
  noise and no duplicated or degenerate faces, so that no two pair angles
  (and no two region-normal angles) tie with probability 1. Only there do
  order-dependent properties (permutation, rotation) hold exactly.
"""

from __future__ import annotations

import os
import pathlib
from collections import deque

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from meshseg.adjacency import FAN_LIMIT as _FAN_LIMIT

DATA = pathlib.Path(__file__).parent / "data"


def _shared_data():
    """The third-party data folder ``shared/data`` beside the repository.

    Tests that read non-redistributable files from it are skipped when it
    is absent; ``MESHSEG_SHARED_DATA`` points elsewhere.
    """
    env = os.environ.get("MESHSEG_SHARED_DATA")
    if env:
        return pathlib.Path(env)
    beside = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data"
    return beside if beside.is_dir() else pathlib.Path("/work/shared/data")


SHARED_DATA = _shared_data()
SHARED_MESHES = SHARED_DATA / "meshes"

# Under CI every property test draws the same examples each run (a green
# main stays green); local runs keep exploring new ones.
settings.register_profile("ci", derandomize=True, deadline=None)
if os.environ.get("CI"):
    settings.load_profile("ci")

# ~200 examples per property; meshes are small so the slow references stay fast.
PROPERTY = settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

# --------------------------------------------------------------------------
# Meshes built in code.


def as_arrays(mesh):
    """``(vertices float64, faces int64)`` copies of a trimesh."""
    return (
        np.array(mesh.vertices, dtype=np.float64),
        np.array(mesh.faces, dtype=np.int64),
    )


def tet():
    """A regular-ish tetrahedron, outward normals."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    return v, f


def cube():
    return as_arrays(trimesh.creation.box())


def subdivided_box(levels, extents=(1.0, 2.0, 3.0)):
    """A box whose 12 triangles are split 4-to-1 `levels` times (flat faces stay flat)."""
    v, f = as_arrays(trimesh.creation.box(extents=extents))
    for _ in range(levels):
        v, f = trimesh.remesh.subdivide(v, f)
    return np.asarray(v, np.float64), np.asarray(f, np.int64)


def flat_icosahedron(levels=4):
    """An icosahedron subdivided `levels` times, not projected: still 20 flat faces."""
    v, f = as_arrays(trimesh.creation.icosahedron())
    for _ in range(levels):
        v, f = trimesh.remesh.subdivide(v, f)
    return np.asarray(v, np.float64), np.asarray(f, np.int64)


def cylinder(sections=64):
    return as_arrays(trimesh.creation.cylinder(radius=1.0, height=2.0, sections=sections))


def grid(heights, jitter=None, diagonals=None):
    """A height field over an ``nx x ny`` vertex grid, two triangles per cell.

    Parameters
    ----------
    heights : (nx, ny) float
    jitter : (nx, ny, 2) float, optional
        Added to the integer x, y positions.
    diagonals : (nx-1, ny-1) bool, optional
        Which diagonal splits each cell (default: all the same way).
    """
    heights = np.asarray(heights, dtype=np.float64)
    nx, ny = heights.shape
    xs, ys = np.meshgrid(np.arange(nx, dtype=np.float64), np.arange(ny, dtype=np.float64), indexing="ij")
    if jitter is not None:
        xs = xs + jitter[..., 0]
        ys = ys + jitter[..., 1]
    v = np.stack([xs.ravel(), ys.ravel(), heights.ravel()], axis=1)
    if diagonals is None:
        diagonals = np.zeros((nx - 1, ny - 1), dtype=bool)
    faces = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            a, b, c, d = i * ny + j, (i + 1) * ny + j, (i + 1) * ny + j + 1, i * ny + j + 1
            if diagonals[i, j]:
                faces += [[a, b, d], [b, c, d]]
            else:
                faces += [[a, b, c], [a, c, d]]
    return v, np.array(faces, dtype=np.int64)


@pytest.fixture
def tet_mesh():
    return tet()


@pytest.fixture
def cube_mesh():
    return cube()


@pytest.fixture(scope="session")
def icosahedron_5120():
    return flat_icosahedron(4)


# --------------------------------------------------------------------------
# Random small meshes.


def _random_grid(rng, generic, scale):
    nx, ny = int(rng.integers(2, 7)), int(rng.integers(2, 7))
    if generic:
        h = rng.normal(scale=scale, size=(nx, ny))
        jitter = rng.uniform(-0.2, 0.2, size=(nx, ny, 2))
    else:
        # Quantised heights: many coplanar cells and exactly tied pair angles.
        h = rng.integers(-1, 2, size=(nx, ny)) * scale if rng.random() < 0.5 else rng.normal(scale=scale, size=(nx, ny))
        jitter = None
    return grid(h, jitter, rng.random((nx - 1, ny - 1)) < 0.5)


def _random_closed(rng, generic, scale):
    kind = int(rng.integers(0, 3))
    if kind == 0:
        v, f = as_arrays(trimesh.creation.icosahedron())
    elif kind == 1:
        v, f = subdivided_box(int(rng.integers(0, 2)))
    else:
        v, f = tet()
    noise = scale * 0.3 if generic else (0.0 if rng.random() < 0.4 else scale * 0.3)
    if generic:
        noise = max(noise, 1e-3)
    v = v + rng.normal(scale=noise, size=v.shape)
    return v, f


def _flip_some(rng, f, p):
    flip = rng.random(f.shape[0]) < p
    f = f.copy()
    f[flip] = f[flip][:, ::-1]
    return f


def _build_random(seed, generic, scale, flip_p, extras):
    rng = np.random.default_rng(seed)
    pieces = [(_random_grid if rng.random() < 0.6 else _random_closed)(rng, generic, scale)]
    if rng.random() < 0.2:
        v2, f2 = _random_grid(rng, generic, scale)
        pieces.append((v2 + np.array([10.0, 0.0, 0.0]), f2))
    vs, fs, n = [], [], 0
    for v, f in pieces:
        vs.append(v)
        fs.append(f + n)
        n += v.shape[0]
    v = np.concatenate(vs)
    f = np.concatenate(fs)
    extra_f = []
    extra_v = []
    nv = v.shape[0]
    for e in extras:
        src = f[int(rng.integers(0, f.shape[0]))]
        if e == "fin":
            # A non-manifold fin: a new vertex on one edge of an existing face.
            a, b = src[0], src[1]
            p = 0.5 * (v[a] + v[b]) + rng.normal(size=3)
            extra_v.append(p)
            extra_f.append([a, b, nv + len(extra_v) - 1])
        elif e == "duplicate":
            extra_f.append(list(src[::-1]) if rng.random() < 0.5 else list(src))
        elif e == "repeated":
            extra_f.append([src[0], src[0], src[1]])
        elif e == "collinear":
            a, b = src[0], src[1]
            extra_v.append(0.5 * (v[a] + v[b]))
            extra_f.append([a, nv + len(extra_v) - 1, b])
        elif e == "isolated":
            base = rng.normal(size=3) + 20.0
            extra_v += [base, base + [1.0, 0.0, 0.0], base + [0.0, 1.0, 0.3]]
            k = nv + len(extra_v)
            extra_f.append([k - 3, k - 2, k - 1])
        elif e == "unreferenced":
            extra_v.append(rng.normal(size=3))
    if extra_v:
        v = np.concatenate([v, np.array(extra_v, dtype=np.float64).reshape(-1, 3)])
    if extra_f:
        f = np.concatenate([f, np.array(extra_f, dtype=np.int64)])
        # Put the extras anywhere, not only at the end.
        f = f[rng.permutation(f.shape[0])]
    f = _flip_some(rng, f, flip_p)
    return np.ascontiguousarray(v, np.float64), np.ascontiguousarray(f, np.int64)


@st.composite
def small_meshes(draw, generic=False):
    """``(vertices, faces)`` of a random mesh with at most ~60 faces."""
    seed = draw(st.integers(0, 2**32 - 1))
    scale = draw(st.sampled_from([0.05, 0.2, 0.5, 1.0]))
    flip_p = draw(st.sampled_from([0.0, 0.0, 0.1, 0.5]))
    kinds = ["fin", "isolated", "unreferenced"]
    if not generic:
        kinds += ["duplicate", "repeated", "collinear"]
    extras = draw(st.lists(st.sampled_from(kinds), max_size=3))
    return _build_random(seed, generic, scale, flip_p, extras)


@st.composite
def fan_meshes(draw):
    """A small random mesh plus fans of up to 3 * _FAN_LIMIT faces on a few
    of its edges (some of them copies of one face, in either winding), the
    faces shuffled."""
    v, f = draw(small_meshes())
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    faces = [f]
    verts = [v]
    n = v.shape[0]
    for _ in range(draw(st.integers(1, 3))):
        a, b = (int(x) for x in f[rng.integers(f.shape[0])][:2])
        if a == b:
            continue
        k = draw(st.integers(_FAN_LIMIT - 2, 3 * _FAN_LIMIT))
        new = rng.normal(size=(k, 3))
        verts.append(new)
        third = n + np.arange(k)
        n += k
        if draw(st.booleans()):  # copies of one face
            third[:] = third[0]
        flip = rng.random(k) < 0.5
        fan = np.where(flip[:, None], np.c_[b * np.ones(k, int), np.full(k, a), third],
                       np.c_[np.full(k, a), b * np.ones(k, int), third])
        faces.append(fan)
    faces = np.concatenate(faces)
    faces = faces[rng.permutation(faces.shape[0])]
    return np.concatenate(verts), np.ascontiguousarray(faces, dtype=np.int64)


tri_angles = st.one_of(
    st.floats(5.0, 60.0),
    st.sampled_from([0.5, 20.0, 44.0, 46.0, 89.0, 90.0, 91.0, 120.0, 150.0, 179.0]),
)
region_angles = st.one_of(st.floats(1.0, 60.0), st.sampled_from([30.0, 90.0, 120.0, 179.0]))


# --------------------------------------------------------------------------
# Partitions and connectivity, computed independently of the library.


def partition(labels, ids=None):
    """The partition as a set of frozensets of face ids (``ids[i]`` names face ``i``)."""
    ids = range(len(labels)) if ids is None else ids
    groups = {}
    for i, x in zip(ids, labels):
        groups.setdefault(int(x), set()).add(int(i))
    return {frozenset(g) for g in groups.values()}


def is_first_appearance(labels):
    """Labels are ``0..k-1`` and each new region gets the next id."""
    nxt = 0
    for x in labels:
        if x == nxt:
            nxt += 1
        elif not 0 <= x < nxt:
            return False
    return True


def face_sides(face):
    """The distinct undirected edges of a face (a repeated index drops a side)."""
    out = set()
    for k in range(3):
        a, b = int(face[k]), int(face[(k + 1) % 3])
        if a != b:
            out.add((min(a, b), max(a, b)))
    return out


def edge_map(faces):
    """``{edge: sorted list of faces}`` by a dictionary over face sides."""
    out = {}
    for i, face in enumerate(faces):
        for e in face_sides(face):
            out.setdefault(e, []).append(i)
    return out


def neighbours(faces):
    """Adjacency lists (faces sharing an edge), from `edge_map`."""
    nb = [set() for _ in range(len(faces))]
    for fs in edge_map(faces).values():
        for a in fs:
            for b in fs:
                if a != b:
                    nb[a].add(b)
    return nb


def bfs_components(n, nb, keep=lambda a, b: True):
    """Component id of each of `n` nodes over adjacency lists, edges filtered by `keep`."""
    comp = [-1] * n
    c = 0
    for s in range(n):
        if comp[s] >= 0:
            continue
        comp[s] = c
        queue = deque([s])
        while queue:
            x = queue.popleft()
            for y in nb[x]:
                if comp[y] < 0 and keep(x, y):
                    comp[y] = c
                    queue.append(y)
        c += 1
    return comp


def regions_connected(labels, faces, nb=None):
    """Whether every region of `labels` is one edge-connected piece (own BFS)."""
    nb = neighbours(faces) if nb is None else nb
    comp = bfs_components(len(labels), nb, lambda a, b: labels[a] == labels[b])
    return len(set(comp)) == len(set(int(x) for x in labels))


def replay(labels, merges):
    """Apply a merge list ``[(a, b, ...)]`` (region b joins a) to `labels`."""
    k = int(np.max(labels)) + 1
    parent = list(range(k))

    def find(x):
        while parent[x] != x:
            x = parent[x]
        return x

    for a, b, *_ in merges:
        parent[find(int(b))] = find(int(a))
    return np.array([find(int(x)) for x in labels], dtype=np.int64)


def random_rotation(rng):
    """A random orthogonal matrix (rotation or reflection) from a QR decomposition."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))
