"""Reading meshes and per-face label files.

`read_mesh` turns a mesh file into the ``(vertices, faces)`` arrays the
segmentation works on, with three guarantees that general-purpose loaders
do not give:

* **Every triangle is kept, in file order**, including degenerate and
  duplicate ones, so that line *i* of a ``.seg`` label file still belongs
  to face *i*.
* **Polygons are split into triangle fans in place**: a polygon
  ``(v0, v1, ..., vk)`` becomes ``(v0, v1, v2), (v0, v2, v3), ...,
  (v0, vk-1, vk)``, emitted where the polygon stood. Faces with fewer than
  three corners are skipped.
* **Coincident vertices are welded** (`weld_vertices`), because an STL file
  is a triangle soup and many exporters repeat vertices per face, and face
  adjacency needs shared vertex indices.

Formats, by suffix (case-insensitive):

========  ==================================================================
``.stl``  parsed here, binary (so that a short file is reported as
          truncated) and ASCII (``vertex`` lines of each ``solid`` ...
          ``endsolid``); several ASCII solids are concatenated in file
          order.
``.obj``  parsed here: ``v`` and ``f`` records (negative indices and ``\\``
          line continuations included); ``o``, ``g``, ``usemtl`` and
          texture/normal indices are ignored, so objects and groups share
          one vertex list and come out as one part in file order.
``.off``  parsed here: ``OFF``/``COFF``/``NOFF``/``CNOFF``/``STOFF``
          headers, ``#`` comments, per-face colours ignored.
``.ply``  parsed here (format 1.0: ascii, binary_little_endian,
          binary_big_endian): ``vertex`` ``x``/``y``/``z`` and the face
          ``vertex_indices`` (or ``vertex_index``) list; other elements and
          properties are skipped. Values take their declared type (an ASCII
          ``float`` is single precision). Lists may vary in length (trimesh
          assumes every binary list has the length of the first one).
``.glb``  glTF 2.0 through ``trimesh.load``; each scene node is placed by
``.gltf`` its world transform and the parts are concatenated in the order
          of their node names (sorted as strings). Only these formats
          import trimesh, and only when read.
========  ==================================================================

The text readers are written here rather than taken from trimesh because
trimesh reorders faces: ``triangulate_quads`` emits all triangles, then the
first halves of all quads, then the second halves, then the n-gons, and its
OBJ loader splits the file at ``usemtl`` and rebuilds the chunks in reverse
order and duplicates vertices per normal/texture index.

``.seg`` label files (`read_labels`, `write_labels`) hold one integer per
line; line *i* is the label of face *i* (the Princeton Segmentation
Benchmark format).
"""

from __future__ import annotations

import io as _stdio
import json
from contextlib import contextmanager
import math
import os
import re
import stat
import tempfile
from dataclasses import dataclass

import numpy as np
from ._jit import njit

from ._validate import canonical, check_real
from .geometry import bounding_box

__all__ = [
    "SUFFIXES",
    "WELD_TOLERANCE",
    "Mesh",
    "ReadError",
    "read_mesh",
    "weld_vertices",
    "read_labels",
    "write_labels",
]

SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")

#: Default weld tolerance, relative to the bounding-box diagonal. The cracks
#: in exporters' STL files (shared corners rounded differently) are far
#: below it (``featuretype.STL`` closes at 1e-12), while real distinct
#: vertices can be much closer than a visible feature: the meshing teeth of
#: ``gears.stl`` start to fuse at 3e-7. 1e-8 sits well inside that range.
WELD_TOLERANCE = 1e-8


class ReadError(ValueError):
    """A mesh or label file could not be read.

    The message is one line: the file, a colon, and the problem.
    """


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh read from a file, welded and ready to segment.

    Attributes
    ----------
    vertices : (n, 3) float64
        Welded vertex positions; each is the position of the first stored
        vertex of its cluster, in order of first occurrence.
    faces : (m, 3) int64
        Triangles in file order (polygons fanned in place).
    path : str
        The file, as given to `read_mesh`.
    n_stored_vertices : int
        Vertices as stored in the file (all parts), before welding.
    n_source_faces : int
        Faces (polygons) as stored in the file, before triangulation; for
        triangle-only formats this equals the triangle count.
    n_welded : int
        Stored vertices removed because they coincide with an earlier one.
    n_unreferenced : int
        Vertices (after welding) dropped because no face uses them.
    n_parts : int
        Scene geometries concatenated (1 for a single mesh).
    """

    vertices: np.ndarray
    faces: np.ndarray
    path: str
    n_stored_vertices: int
    n_source_faces: int
    n_welded: int
    n_unreferenced: int
    n_parts: int

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


# ----------------------------------------------------------------------------
# welding


def weld_vertices(vertices, faces, *, tolerance=None):
    """Merge coincident vertices and drop the ones no face uses.

    Two vertices merge when every coordinate differs by less than
    `tolerance`; merging is transitive (single linkage). Vertices that
    differ by ``2 * tolerance`` or more in some coordinate are never merged
    directly, only through a chain of closer vertices.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
        Indices into `vertices`; not modified.
    tolerance : float, optional
        Absolute merge distance (per coordinate). Default
        ``WELD_TOLERANCE * diagonal`` of the bounding box of `vertices`.
        ``0`` merges exactly equal positions only.

    Returns
    -------
    vertices : (k, 3) float64
        One vertex per cluster that a face uses, at the position of the
        cluster's first vertex, ordered by that first vertex's index.
    faces : (m, 3) int64
        The same faces, in the same order, renumbered. Faces are never
        removed, even when welding collapses them.

    Raises
    ------
    ValueError
        If `tolerance` is negative or not finite, or too small for the
        coordinate range to be gridded in 64-bit integers.

    Notes
    -----
    Positions are snapped to a grid of cell ``2 * tolerance`` at the 8
    combinations of a zero or half-cell offset per axis; vertices sharing a
    cell in any of the 8 grids are joined with a union-find that keeps the
    smallest index as the root. Two points closer than `tolerance` per axis
    share a cell in at least one grid, whichever side of a cell boundary
    they fall on, so the result does not depend on where the grid lines
    happen to be. The output is deterministic: it depends only on the input
    order.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],
    ...               [1, 0, 0], [1, 1, 0], [0, 1, 1e-12]], dtype=float)
    >>> f = np.array([[0, 1, 2], [3, 4, 5]])
    >>> wv, wf = weld_vertices(v, f)
    >>> wv.shape, wf.tolist()
    ((4, 3), [[0, 1, 2], [1, 3, 2]])
    """
    v = canonical(vertices, np.float64)
    f = canonical(faces, np.int64)
    root = _weld_roots(v, tolerance)
    return _compact(v, f, root)[:2]


def _weld_roots(v, tolerance):
    """For each vertex, the smallest index of its weld cluster."""
    n = v.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = bounding_box(canonical(v, np.float64))
    if tolerance is None:
        # (halves first: the diagonal of coordinates near 1e308 overflows)
        tol = WELD_TOLERANCE * 2.0 * math.hypot(*(hi * 0.5 - lo * 0.5))
    else:
        tol = check_real(tolerance, "tolerance", "a length")
        if tol < 0:
            raise ValueError(f"`tolerance` must be a finite number >= 0, got {tolerance!r}")
    if tol == 0.0:
        _, first, inverse = np.unique(v, axis=0, return_index=True, return_inverse=True)
        return first[inverse.reshape(-1)].astype(np.int64)
    with np.errstate(over="ignore"):  # (a tiny tolerance: refused just below)
        scaled = (v * 0.5 - lo * 0.5) / tol
    if not float(scaled.max()) <= 2.0**52:
        span = 2.0 * float((hi * 0.5 - lo * 0.5).max())
        raise ValueError(f"`tolerance` {tol!r} is too small for coordinates spanning {span!r}")
    return _union_cells(scaled)


@njit(cache=True)
def _union_cells(scaled):
    """Union-find over points sharing a grid cell in any of the 8 offset grids.

    `scaled` are the coordinates in units of the cell size. Each grid's
    cells are found with an open-addressing hash table keyed by the integer
    cell coordinates (exact keys, so no false merges). Roots are always the
    smallest index of a set, so each point ends up pointing at the first
    occurrence of its cluster.
    """
    n = scaled.shape[0]
    parent = np.arange(n)
    size = 1
    while size < 2 * n:
        size *= 2
    mask = size - 1
    kx = np.empty(size, dtype=np.int64)
    ky = np.empty(size, dtype=np.int64)
    kz = np.empty(size, dtype=np.int64)
    first = np.empty(size, dtype=np.int64)
    for g in range(8):
        ox = 0.5 * (g & 1)
        oy = 0.5 * ((g >> 1) & 1)
        oz = 0.5 * ((g >> 2) & 1)
        first[:] = -1
        for i in range(n):
            cx = np.int64(math.floor(scaled[i, 0] + ox))
            cy = np.int64(math.floor(scaled[i, 1] + oy))
            cz = np.int64(math.floor(scaled[i, 2] + oz))
            h = (cx * np.int64(-7046029254386353131)) ^ (cy * np.int64(-4658895280553007687)) ^ (
                cz * np.int64(-3750763034362895579)
            )
            h ^= h >> np.int64(29)
            slot = h & mask
            while first[slot] >= 0 and not (kx[slot] == cx and ky[slot] == cy and kz[slot] == cz):
                slot = (slot + 1) & mask
            j = first[slot]
            if j < 0:
                first[slot] = i
                kx[slot] = cx
                ky[slot] = cy
                kz[slot] = cz
                continue
            # find roots with path halving
            a = i
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            b = j
            while parent[b] != b:
                parent[b] = parent[parent[b]]
                b = parent[b]
            if a < b:
                parent[b] = a
            elif b < a:
                parent[a] = b
    for i in range(n):
        # parents always point to smaller indices, so one pass resolves all
        parent[i] = parent[parent[i]]
    return parent


def _compact(v, f, root):
    """Apply cluster roots: renumber faces, drop unreferenced clusters."""
    n = v.shape[0]
    is_root = root == np.arange(n)
    used = np.zeros(n, dtype=bool)
    used[root[f.reshape(-1)]] = True
    keep = np.flatnonzero(used)
    new_index = np.full(n, -1, dtype=np.int64)
    new_index[keep] = np.arange(keep.size)
    faces = new_index[root[f]]
    n_welded = int(n - is_root.sum())
    n_unreferenced = int(is_root.sum() - keep.size)
    return v[keep].copy(), faces, n_welded, n_unreferenced


# ----------------------------------------------------------------------------
# reading meshes


def read_mesh(path, *, tolerance=None):
    """Read a triangle mesh file, triangulated and welded.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.obj``, ``.ply``, ``.stl``, ``.off``, ``.glb`` or ``.gltf``
        file. It is only read, never modified.
    tolerance : float, optional
        Weld tolerance passed to `weld_vertices` (default relative to the
        bounding-box diagonal, `WELD_TOLERANCE`).

    Returns
    -------
    Mesh

    Raises
    ------
    ReadError
        If the file is missing, unreadable, empty, truncated, malformed, of
        an unsupported suffix, or holds no triangles.

    Notes
    -----
    See the module notes for the triangulation order and how each format
    is read. Faces keep the file order; vertices are those of
    `weld_vertices`, so vertices that no face uses are dropped.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "quad.off").write_text("OFF\\n4 1 0\\n0 0 0\\n1 0 0\\n1 1 0\\n0 1 0\\n4 0 1 2 3\\n")
    >>> m = read_mesh(d / "quad.off")
    >>> m.faces.tolist(), m.n_source_faces
    ([[0, 1, 2], [0, 2, 3]], 1)
    """
    name = os.fspath(path)
    if not isinstance(name, str):
        name = os.fsdecode(name)
    suffix = os.path.splitext(name)[1].lower()
    if suffix not in SUFFIXES:
        shown = f"'{suffix}'" if suffix else "(no suffix)"
        raise ReadError(
            f"{name}: unsupported format {shown} (supported: {', '.join(SUFFIXES)})"
        )
    data = _read_bytes(name)
    if not data.strip():
        raise ReadError(f"{name}: file is empty")
    if suffix in (".obj", ".off", ".ply") and data.startswith(_BOM):
        data = data[len(_BOM):]  # a UTF-8 byte order mark before text
    try:
        parsed = _READERS[suffix](name, data)
    except ReadError:
        raise
    except MemoryError:
        raise ReadError(f"{name}: not enough memory to read it") from None
    except Exception as exc:  # any parser failure becomes one line naming the file
        raise ReadError(f"{name}: cannot parse {suffix[1:].upper()} file ({_one_line(exc)})") from exc
    vertices, faces, n_source_faces, n_parts = parsed
    if faces.shape[0] == 0:
        raise ReadError(f"{name}: no triangles found (the file has no faces with 3+ corners)")
    n_stored = int(vertices.shape[0])
    if faces.min() < 0 or faces.max() >= n_stored:
        bad = int(faces.min()) if faces.min() < 0 else int(faces.max())
        raise ReadError(f"{name}: face index {bad} is out of range for {n_stored} vertices")
    if not np.isfinite(vertices).all():
        raise ReadError(f"{name}: vertex coordinates include NaN or infinity")
    try:
        root = _weld_roots(vertices, tolerance)
    except ValueError as exc:
        raise ReadError(f"{name}: {exc}") from exc
    v, f, n_welded, n_unreferenced = _compact(vertices, faces, root)
    return Mesh(
        vertices=v,
        faces=f,
        path=name,
        n_stored_vertices=n_stored,
        n_source_faces=int(n_source_faces),
        n_welded=n_welded,
        n_unreferenced=n_unreferenced,
        n_parts=int(n_parts),
    )


_BOM = b"\xef\xbb\xbf"


def _read_bytes(name):
    """The bytes of the regular file `name`.

    Anything else (a directory, a FIFO, a device such as ``/dev/zero`` or
    ``/dev/urandom``, a socket) is refused before it is read, so reading
    never blocks and never runs without end: the file is checked with
    ``stat``, opened non-blocking and checked again on its descriptor
    (which is what is read), then read for the size it has.
    """
    try:
        st = os.stat(name)
    except FileNotFoundError:
        raise ReadError(f"{name}: file not found") from None
    except OSError as exc:
        raise ReadError(f"{name}: cannot read file ({exc.strerror or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ReadError(f"{name}: is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ReadError(f"{name}: is a {_file_kind(st.st_mode)}, not a regular file")
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(name, flags)
    except OSError as exc:
        raise ReadError(f"{name}: cannot read file ({exc.strerror or exc})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):  # replaced between the two checks
            raise ReadError(f"{name}: is a {_file_kind(st.st_mode)}, not a regular file")
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            data = fh.read(st.st_size + 1)
            # (a file that grows while it is read: keep what it had)
            return data[: st.st_size] if len(data) > st.st_size else data
    except OSError as exc:
        raise ReadError(f"{name}: cannot read file ({exc.strerror or exc})") from None
    except MemoryError:
        raise ReadError(f"{name}: not enough memory to read {st.st_size:,} bytes") from None
    finally:
        if fd >= 0:
            os.close(fd)


def _file_kind(mode):
    for test, kind in ((stat.S_ISFIFO, "FIFO (named pipe)"), (stat.S_ISCHR, "character device"),
                       (stat.S_ISBLK, "block device"), (stat.S_ISSOCK, "socket")):
        if test(mode):
            return kind
    return "special file"


# Records are split at \n, \r\n and \r only: `str.splitlines` also splits
# at \x0b \x0c \x1c-\x1e \x85 U+2028 U+2029, which a comment or name may hold.
_NEWLINE = re.compile(r"\r\n|\r|\n")
# Tokens are separated by ASCII blanks only (`str.split()` also splits at
# \x1c-\x1f and Unicode spaces).
_BLANKS = re.compile(r"[ \t\x0b\x0c]+")
_ASCII_BLANKS = " \t\x0b\x0c\r\n"


def _records(text):
    """The lines of `text` (see `_NEWLINE`) and a tokenizer for them."""
    lines = _NEWLINE.split(text)
    if any(c.isspace() for c in set(text).difference(_ASCII_BLANKS)):
        def tokens(line):
            return [t for t in _BLANKS.split(line) if t]
    else:  # only ASCII blanks: the fast split is the same
        def tokens(line):
            return line.split()
    return lines, tokens


def _index_out_of_range(name, values):
    big = max(values, key=abs)
    shown = str(big) if len(str(big)) <= 30 else f"{str(big)[:12]}...({len(str(big))} digits)"
    return ReadError(f"{name}: face index {shown} is out of range")


def _one_line(exc):
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _fan(flat, counts, name="mesh"):
    """Triangle fans of polygons given as concatenated corners and sizes.

    Polygon ``(v0, ..., vk)`` gives ``(v0, vi, vi+1)`` for ``i = 1..k-1``,
    in place. Polygons with fewer than 3 corners give nothing.
    """
    try:
        flat = np.asarray(flat, dtype=np.int64)
    except OverflowError:  # a Python int beyond 64 bits
        raise _index_out_of_range(name, flat) from None
    counts = np.asarray(counts, dtype=np.int64)
    if counts.size and flat.size == 3 * counts.size and (counts == 3).all():
        return flat.reshape(-1, 3).copy()  # triangles only: nothing to fan
    starts = np.concatenate(([0], np.cumsum(counts)[:-1])) if counts.size else counts
    n_tri = np.maximum(counts - 2, 0)
    poly = np.repeat(np.arange(counts.size), n_tri)
    # position of each triangle within its fan
    k = np.arange(poly.size) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri)
    s = starts[poly]
    return np.stack((flat[s], flat[s + k + 1], flat[s + k + 2]), axis=1)


def _text(name, data):
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        # some exporters write Latin-1 names in comments; numbers are ASCII
        text = data.decode("latin-1")
        if "\x00" in text:
            raise ReadError(f"{name}: not a text file (binary data found)") from None
        return text


def _read_obj(name, data):
    text = _text(name, data)
    verts = []
    flat = []
    counts = []
    pending = ""
    lines, split = _records(text)
    for lineno, raw in enumerate(lines, start=1):
        line = pending + raw
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        tokens = split(line)
        if not tokens:
            continue
        key = tokens[0]
        if key == "v":
            try:
                verts.append((float(tokens[1]), float(tokens[2]), float(tokens[3])))
            except (IndexError, ValueError):
                raise ReadError(
                    f"{name}: line {lineno}: vertex needs 3 numbers, got {line.strip()!r}"
                ) from None
        elif key == "f":
            n_v = len(verts)
            try:
                idx = [int(tok.split("/", 1)[0]) for tok in tokens[1:]]
            except ValueError:
                raise ReadError(
                    f"{name}: line {lineno}: bad face index in {line.strip()!r}"
                ) from None
            if 0 in idx:
                raise ReadError(f"{name}: line {lineno}: face index 0 (OBJ indices start at 1)")
            # OBJ is 1-based; negative indices count back from the last vertex so far
            flat.extend(i - 1 if i > 0 else n_v + i for i in idx)
            counts.append(len(idx))
    vertices = np.array(verts, dtype=np.float64).reshape(-1, 3)
    faces = _fan(flat, counts, name)
    return vertices, faces, len(counts), 1


_OFF_HEADER = re.compile(r"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def _read_off(name, data):
    text = _text(name, data)
    lines = []
    records, split = _records(text)
    for lineno, raw in enumerate(records, start=1):
        tokens = split(raw.split("#", 1)[0])
        if tokens:
            lines.append((lineno, tokens))
    if not lines:
        raise ReadError(f"{name}: file is empty")
    head = lines[0][1]
    match = _OFF_HEADER.match(head[0])
    if not match:
        raise ReadError(f"{name}: not an OFF file (first word is {head[0][:20]!r}, expected 'OFF')")
    if match.group(4) or match.group(5):
        raise ReadError(f"{name}: unsupported OFF variant {head[0]!r} (only 3D OFF is read)")
    rest = lines[1:]
    counts_tokens = head[1:]
    if not counts_tokens:
        if not rest:
            raise ReadError(f"{name}: file is truncated (no vertex/face count line)")
        counts_tokens = rest[0][1]
        rest = rest[1:]
    try:
        n_v, n_f = int(counts_tokens[0]), int(counts_tokens[1])
    except (IndexError, ValueError):
        raise ReadError(f"{name}: bad vertex/face count line {' '.join(counts_tokens)!r}") from None
    if n_v < 0 or n_f < 0:
        raise ReadError(f"{name}: negative vertex/face count {n_v} {n_f}")
    if len(rest) < n_v:
        raise ReadError(f"{name}: file is truncated (expected {n_v} vertices, found {len(rest)})")
    try:
        vertices = np.array([t[:3] for _, t in rest[:n_v]], dtype=np.float64).reshape(-1, 3)
    except ValueError:
        for lineno, t in rest[:n_v]:
            try:
                np.array(t[:3], dtype=np.float64).reshape(3)
            except ValueError:
                raise ReadError(f"{name}: line {lineno}: vertex needs 3 numbers, got {' '.join(t)!r}") from None
        raise
    face_lines = rest[n_v : n_v + n_f]
    if len(face_lines) < n_f:
        raise ReadError(f"{name}: file is truncated (expected {n_f} faces, found {len(face_lines)})")
    flat = []
    counts = []
    for lineno, t in face_lines:
        try:
            k = int(t[0])
            idx = [int(x) for x in t[1 : k + 1]]
        except ValueError:
            raise ReadError(f"{name}: line {lineno}: bad face record {' '.join(t)!r}") from None
        if len(idx) != k:
            raise ReadError(f"{name}: line {lineno}: face lists {len(idx)} of its {k} corners")
        flat.extend(idx)
        counts.append(k)
    return vertices, _fan(flat, counts, name), n_f, 1


_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def _read_stl(name, data):
    size = len(data)
    n_binary = int.from_bytes(data[80:84], "little") if size >= 84 else -1
    if size >= 84 and 84 + 50 * n_binary == size:
        return _stl_binary(data, n_binary)
    head = data[:512].lstrip().lower()
    if head.startswith(b"solid") and (b"facet" in data[:4096].lower() or b"endsolid" in data.lower()):
        return _stl_ascii(name, data)
    if size < 84:
        raise ReadError(f"{name}: file is truncated (a binary STL needs at least 84 bytes, found {size})")
    found = (size - 84) // 50
    if found < n_binary:
        raise ReadError(
            f"{name}: file is truncated (expected {n_binary} triangles, found {found})"
        )
    # longer than its header says: some exporters pad; read what the header declares
    return _stl_binary(data, n_binary)


def _stl_binary(data, n):
    rec = np.frombuffer(data, dtype=_STL_RECORD, count=n, offset=84)
    vertices = rec["vertices"].reshape(-1, 3).astype(np.float64)
    return vertices, np.arange(3 * n, dtype=np.int64).reshape(n, 3), n, 1


_STL_VERTEX = re.compile(rb"^[ \t]*vertex\b([^\r\n]*)", re.MULTILINE)


def _stl_ascii(name, data):
    lower = data.lower()
    opens = [m.start() for m in re.finditer(rb"^\s*solid\b", lower, flags=re.MULTILINE)]
    closes = [m.start() for m in re.finditer(rb"^\s*endsolid\b", lower, flags=re.MULTILINE)]
    n_open, n_close = len(opens), len(closes)
    if n_close < n_open:
        raise ReadError(
            f"{name}: file is truncated (ASCII STL has {n_open} 'solid' but {n_close} 'endsolid')"
        )
    n_corners = len(_STL_VERTEX.findall(lower))
    verts = []
    pos = 0
    for start in opens:
        if start < pos:
            continue  # a 'solid' line inside the previous solid
        end = next((c for c in closes if c > start), -1)
        if end < 0:
            break
        pos = end
        rows = _STL_VERTEX.findall(lower, start, end)
        if len(rows) < 1:
            continue  # an empty solid is no part
        if len(rows) % 3:
            raise ReadError(
                f"{name}: malformed ASCII STL ({len(rows)} 'vertex' lines in a solid, "
                f"not a multiple of 3)"
            )
        tokens = [row.split() for row in rows]
        bad = next((t for t in tokens if len(t) != 3), None)
        try:
            if bad is not None:
                raise ValueError
            v = np.array(b" ".join(rows).decode("latin-1").split(), dtype=np.float64)
        except ValueError:
            if bad is None:
                bad = next(t for t in tokens if not _all_floats(t))
            shown = b" ".join(bad).decode("latin-1")[:40]
            raise ReadError(
                f"{name}: malformed ASCII STL (a vertex needs 3 numbers, got {shown!r})"
            ) from None
        verts.append(v.reshape(-1, 3))
    if not verts:
        raise ReadError(f"{name}: no triangles found in ASCII STL")
    vertices = np.concatenate(verts)
    n = vertices.shape[0] // 3
    if n_corners != 3 * n:
        raise ReadError(
            f"{name}: malformed ASCII STL ({n_corners} 'vertex' lines for {n} triangles)"
        )
    return vertices, np.arange(3 * n, dtype=np.int64).reshape(n, 3), n, len(verts)


def _all_floats(tokens):
    try:
        [float(t) for t in tokens]
    except ValueError:
        return False
    return True


# ----------------------------------------------------------------------------
# PLY

#: PLY scalar types (names of PLY 1.0 and their sized aliases) -> numpy codes
_PLY_TYPES = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}

_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


@dataclass(frozen=True)
class _PlyProperty:
    """One property: a scalar (`count` None) or a list (`count` its length type)."""

    name: str
    dtype: np.dtype
    count: np.dtype | None = None


@dataclass(frozen=True)
class _PlyElement:
    name: str
    length: int
    properties: tuple


@dataclass(frozen=True)
class _PlyHeader:
    """A parsed PLY header: `endian` is None for ASCII, else '<' or '>'."""

    endian: str | None
    elements: tuple
    body: int  # offset of the first body byte
    n_lines: int  # header lines, for body line numbers


def _ply_header(name, data):
    """Parse the header of a PLY file (format 1.0)."""
    # The header may be long (comments), but it is text before the body:
    # look for its end in the whole file (what is read is the file anyway).
    end = re.search(rb"^[ \t]*end_header[ \t]*\r?$", data, flags=re.MULTILINE)
    first = data[: data.find(b"\n")] if b"\n" in data else data[:40]
    if first.strip() != b"ply":
        shown = first.strip()[:20].decode("latin-1")
        raise ReadError(f"{name}: not a PLY file (first line is {shown!r}, expected 'ply')")
    if end is None:
        raise ReadError(f"{name}: PLY header is not terminated (no 'end_header' line)")
    nl = data.find(b"\n", end.end())
    body = len(data) if nl < 0 else nl + 1
    lines = data[: end.start()].split(b"\n")
    endian = fmt = None
    elements = []  # [name, length, [properties]]
    for lineno, raw_bytes in enumerate(lines[1:], start=2):
        raw = raw_bytes.decode("latin-1")
        tokens = [t.decode("latin-1") for t in raw_bytes.split()]  # ASCII blanks only
        if not tokens or tokens[0] in ("comment", "obj_info"):
            continue
        key = tokens[0]
        where = f"{name}: line {lineno}"
        if key == "format":
            if len(tokens) != 3 or tokens[1] not in _PLY_FORMATS:
                raise ReadError(
                    f"{where}: bad PLY format line {raw.strip()[:60]!r} (expected 'format "
                    "ascii|binary_little_endian|binary_big_endian 1.0')"
                )
            if tokens[2] not in ("1.0", "1"):
                raise ReadError(f"{where}: unsupported PLY version {tokens[2][:20]!r} (only 1.0 is read)")
            if fmt is not None:
                raise ReadError(f"{where}: second PLY format line")
            fmt = tokens[1]
            endian = _PLY_FORMATS[fmt]
        elif key == "element":
            if fmt is None:
                raise ReadError(f"{where}: PLY element before the format line")
            try:
                if len(tokens) != 3:
                    raise ValueError
                length = int(tokens[2])
                if length < 0:
                    raise ValueError
            except ValueError:
                raise ReadError(
                    f"{where}: bad PLY element line {raw.strip()[:60]!r} (expected 'element NAME COUNT')"
                ) from None
            elements.append((tokens[1], length, []))
        elif key == "property":
            if not elements:
                raise ReadError(f"{where}: PLY property before any element")
            if len(tokens) == 3 and tokens[1] != "list":
                types, prop = tokens[1:2], tokens[2]
            elif len(tokens) == 5 and tokens[1] == "list":
                types, prop = tokens[2:4], tokens[4]
            else:
                raise ReadError(
                    f"{where}: bad PLY property line {raw.strip()[:60]!r} (expected 'property TYPE "
                    "NAME' or 'property list COUNTTYPE ITEMTYPE NAME')"
                )
            unknown = [t for t in types if t not in _PLY_TYPES]
            if unknown:
                raise ReadError(f"{where}: unknown PLY property type {unknown[0][:20]!r}")
            dts = [np.dtype((endian or "=") + _PLY_TYPES[t]) for t in types]
            if len(dts) == 2 and dts[0].kind not in "iu":
                raise ReadError(f"{where}: PLY list count type {types[0]!r} is not an integer type")
            if any(p.name == prop for p in elements[-1][2]):
                raise ReadError(f"{where}: PLY property {prop[:40]!r} declared twice")
            if len(dts) == 1:
                elements[-1][2].append(_PlyProperty(prop, dts[0]))
            else:
                elements[-1][2].append(_PlyProperty(prop, dts[1], dts[0]))
        else:
            raise ReadError(f"{where}: unknown PLY header line {raw.strip()[:60]!r}")
    if fmt is None:
        raise ReadError(f"{name}: PLY header has no format line")
    if len({e[0] for e in elements}) != len(elements):
        raise ReadError(f"{name}: PLY header declares an element twice")
    # Declared counts against the file, before anything is allocated: a
    # binary record takes at least its scalars' and list counts' bytes, an
    # ASCII one at least one value and a separator.
    room = len(data) - body
    for ename, length, props in elements:
        least = 2 if endian is None else sum((p.count or p.dtype).itemsize for p in props)
        if length and least and length > room // least:
            raise ReadError(
                f"{name}: file is truncated (expected {length} {ename[:40]} records, "
                f"found {room // least})"
            )
    return _PlyHeader(
        endian=endian,
        elements=tuple(_PlyElement(n, k, tuple(p)) for n, k, p in elements),
        body=body,
        n_lines=data[:body].count(b"\n"),
    )


def _read_ply(name, data):
    header = _ply_header(name, data)
    if header.endian is None:
        elements = _ply_ascii_elements(name, data, header)
    else:
        elements = _ply_binary_elements(name, data, header)
    by_name = {e.name: e for e in header.elements}
    if "vertex" not in elements:
        raise ReadError(f"{name}: PLY file has no vertex element")
    vd = elements["vertex"]
    for c in "xyz":
        prop = next((p for p in by_name["vertex"].properties if p.name == c), None)
        if prop is None or prop.count is not None:
            raise ReadError(f"{name}: PLY vertex element has no scalar property {c!r}")
    vertices = np.column_stack([np.asarray(vd[c], dtype=np.float64).reshape(-1) for c in "xyz"])
    if "face" not in elements:
        return vertices, np.zeros((0, 3), dtype=np.int64), 0, 1
    lists = [p.name for p in by_name["face"].properties if p.count is not None]
    key = next((k for k in ("vertex_indices", "vertex_index") if k in lists), None)
    if key is None:
        if not lists:
            raise ReadError(f"{name}: PLY face element has no 'vertex_indices' list")
        key = lists[0]
    flat, counts = elements["face"][key]
    if flat.dtype.kind == "f":
        # Float indices: whole numbers are indices, anything else is an error
        # (a cast would truncate 1.7 to 1 without a word).
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(flat) | (flat != np.floor(flat))
        if bad.any():
            raise ReadError(f"{name}: PLY face index {float(flat[np.flatnonzero(bad)[0]])!r} is not a whole number")
        if flat.size and np.abs(flat).max() >= 2.0**63:
            raise ReadError(f"{name}: PLY face index {float(np.abs(flat).max())!r} is out of range")
    return vertices, _fan(flat.astype(np.int64), counts.astype(np.int64), name), counts.size, 1


def _ply_ascii_elements(name, data, header):
    """Read the ASCII body: one record per non-blank line, element after element.

    Returns ``{element: {property: values}}``, a list property as
    ``(flat items, counts)``. Values are read as float64 and cast to the
    declared type, as a PLY reader that honours the header does.
    """
    body = data[header.body :]
    u = np.frombuffer(body, dtype=np.uint8)
    ws = (u == 32) | (u == 9) | (u == 10) | (u == 13) | (u == 11) | (u == 12)
    starts = ~ws
    starts[1:] &= ws[:-1]
    newlines = np.flatnonzero(u == 10)
    line_of_token = np.searchsorted(newlines, np.flatnonzero(starts))
    per_line = np.bincount(line_of_token, minlength=newlines.size + 1)
    records = np.flatnonzero(per_line)  # body line index of each record
    widths = per_line[records]
    offsets = np.concatenate(([0], np.cumsum(widths)))
    tokens = body.decode("latin-1").split()
    # only the records the header declares are read; anything after is ignored
    n_records = min(sum(e.length for e in header.elements), records.size)
    used = int(offsets[n_records])
    try:
        values = np.array(tokens[:used], dtype=np.float64)
    except ValueError:
        for i, tok in enumerate(tokens[:used]):
            try:
                float(tok)
            except ValueError:
                rec = int(np.searchsorted(offsets, i, side="right")) - 1
                raise ReadError(
                    f"{name}: line {header.n_lines + 1 + int(records[rec])}: "
                    f"expected a number, got {tok[:20]!r}"
                ) from None
        raise
    out = {}
    row = 0
    for element in header.elements:
        n = element.length
        if n == 0:
            out[element.name] = {p.name: _ply_empty(p) for p in element.properties}
            continue
        if row + n > records.size:
            raise ReadError(
                f"{name}: file is truncated (expected {n} {element.name} records, "
                f"found {records.size - row})"
            )
        rows = slice(row, row + n)
        lineno = header.n_lines + 1 + records[rows]
        out[element.name] = _ply_ascii_element(
            name, element, values, offsets[row : row + n], widths[rows], lineno
        )
        row += n
    return out


def _ply_empty(prop):
    if prop.count is None:
        return np.zeros(0, dtype=prop.dtype)
    return np.zeros(0, dtype=prop.dtype), np.zeros(0, dtype=np.int64)


def _ply_ascii_element(name, element, values, start, width, lineno):
    """Columns of one ASCII element, `start`/`width` its records' token spans."""
    props = element.properties

    def bad_width(i, expected):
        raise ReadError(
            f"{name}: line {int(lineno[i])}: {element.name} record has {int(width[i])} values, "
            f"expected {int(expected)}"
        )

    n_lists = sum(p.count is not None for p in props)
    if n_lists <= 1:
        # one list at most: its count sits at a fixed column, so every
        # record's layout follows from that count (vectorised, any lengths)
        at = next((i for i, p in enumerate(props) if p.count is not None), len(props))
        after = len(props) - at - 1 if n_lists else 0
        if n_lists:
            if (width < at + 1).any():
                bad_width(np.flatnonzero(width < at + 1)[0], at + 1)
            raw = values[start + at]
            with np.errstate(invalid="ignore", over="ignore"):
                counts = raw.astype(props[at].count).astype(np.int64)
            if (counts != raw).any() or (counts < 0).any():
                i = int(np.flatnonzero((counts != raw) | (counts < 0))[0])
                raise ReadError(
                    f"{name}: line {int(lineno[i])}: bad list length {float(raw[i])!r} in {element.name} record"
                )
        else:
            counts = np.zeros(start.size, dtype=np.int64)
        expected = len(props) + counts  # a list's count is one value too
        wrong = np.flatnonzero(width != expected)
        if wrong.size:
            bad_width(wrong[0], expected[wrong[0]])
        columns = {}
        for i, p in enumerate(props[:at]):
            columns[p.name] = values[start + i].astype(p.dtype)
        if n_lists:
            first = start + at + 1
            if counts.size and (counts == counts[0]).all():
                items = values[first[:, None] + np.arange(counts[0])].reshape(-1)
            else:
                total = int(counts.sum())
                base = np.repeat(first - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
                items = values[base + np.arange(total)]
            columns[props[at].name] = (items.astype(props[at].dtype), counts)
            tail = first + counts
            for i, p in enumerate(props[at + 1 :]):
                columns[p.name] = values[tail + i].astype(p.dtype)
        return columns
    # several lists: record by record
    columns = {p.name: [] for p in props}
    for r in range(start.size):
        pos = int(start[r])
        end = pos + int(width[r])
        for p in props:
            count = 1
            if p.count is not None:
                raw = values[pos] if pos < end else np.nan
                with np.errstate(invalid="ignore", over="ignore"):
                    count = int(np.asarray(raw).astype(p.count))
                if count != raw or count < 0:
                    raise ReadError(
                        f"{name}: line {int(lineno[r])}: bad list length {float(raw)!r} in {element.name} record"
                    )
                pos += 1
            if pos + count > end:
                raise ReadError(
                    f"{name}: line {int(lineno[r])}: {element.name} record is too short "
                    f"({int(width[r])} values)"
                )
            columns[p.name].append(values[pos : pos + count].astype(p.dtype))
            pos += count
        if pos != end:
            bad_width(r, pos - int(start[r]))
    out = {}
    for p in props:
        parts = columns[p.name]
        if p.count is None:
            out[p.name] = np.concatenate(parts)
        else:
            counts = np.array([a.size for a in parts], dtype=np.int64)
            out[p.name] = (np.concatenate(parts), counts)
    return out


def _ply_binary_elements(name, data, header):
    """Read a binary PLY body; same result layout as `_ply_ascii_elements`."""
    pos = header.body
    out = {}
    for element in header.elements:
        key, n, props = element.name, element.length, element.properties
        if not any(p.count is not None for p in props):
            dtype = np.dtype([(p.name, p.dtype) for p in props])
            if pos + n * dtype.itemsize > len(data):
                found = (len(data) - pos) // max(dtype.itemsize, 1)
                raise ReadError(
                    f"{name}: file is truncated (expected {n} {key} records, found {found})"
                )
            arr = np.frombuffer(data, dtype=dtype, count=n, offset=pos)
            pos += n * dtype.itemsize
            out[key] = {p.name: arr[p.name] for p in props}
            continue
        fixed = _ply_constant_lists(data, pos, n, props)
        if fixed is not None:
            arr, size = fixed
            pos += size
            columns = {}
            for p in props:
                if p.count is None:
                    columns[p.name] = arr[p.name]
                else:
                    items = arr[p.name]
                    counts = np.full(n, items.shape[1], dtype=np.int64)
                    columns[p.name] = (items.reshape(-1), counts)
            out[key] = columns
            continue
        columns = {p.name: [] for p in props}
        for row in range(n):
            for p in props:
                count = 1
                if p.count is not None:
                    if pos + p.count.itemsize > len(data):
                        raise ReadError(
                            f"{name}: file is truncated (expected {n} {key} records, found {row})"
                        )
                    count = int(np.frombuffer(data, dtype=p.count, count=1, offset=pos)[0])
                    pos += p.count.itemsize
                if pos + count * p.dtype.itemsize > len(data):
                    raise ReadError(
                        f"{name}: file is truncated (expected {n} {key} records, found {row})"
                    )
                columns[p.name].append(np.frombuffer(data, dtype=p.dtype, count=count, offset=pos))
                pos += count * p.dtype.itemsize
        result = {}
        for p in props:
            parts = columns[p.name]
            if p.count is None:
                result[p.name] = np.concatenate(parts) if parts else _ply_empty(p)
            elif parts:
                counts = np.array([a.size for a in parts], dtype=np.int64)
                result[p.name] = (np.concatenate(parts), counts)
            else:
                result[p.name] = _ply_empty(p)
        out[key] = result
    return out


def _ply_constant_lists(data, pos, n, props):
    """Read all rows at once if every list has the length of the first row's.

    Returns ``(records, n_bytes)`` or None when the lengths vary.
    """
    fields = []
    offset = pos
    for p in props:
        if p.count is None:
            fields.append((p.name, p.dtype))
            offset += p.dtype.itemsize
            continue
        if offset + p.count.itemsize > len(data):
            return None
        count = int(np.frombuffer(data, dtype=p.count, count=1, offset=offset)[0])
        fields.append((p.name + "\0count", p.count))
        fields.append((p.name, p.dtype, (count,)))
        offset += p.count.itemsize + count * p.dtype.itemsize
    dtype = np.dtype(fields)
    if n == 0 or pos + n * dtype.itemsize > len(data):
        return None
    arr = np.frombuffer(data, dtype=dtype, count=n, offset=pos)
    for p in props:
        if p.count is not None and not (arr[p.name + "\0count"] == arr[p.name].shape[1]).all():
            return None
    return arr, n * dtype.itemsize


_GLB_MAGIC = b"glTF"
_GLB_JSON = 0x4E4F534A
_GLB_BIN = 0x004E4942
_GLTF_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_GLTF_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _glb_document(name, data):
    """The JSON document and binary chunk length of a GLB container, checked."""
    if len(data) < 20 or data[:4] != _GLB_MAGIC:
        raise ReadError(f"{name}: not a GLB file (no 'glTF' magic)")
    version, length = (int.from_bytes(data[i : i + 4], "little") for i in (4, 8))
    if version != 2:
        raise ReadError(f"{name}: unsupported GLB version {version} (only 2 is read)")
    if length > len(data):
        raise ReadError(f"{name}: file is truncated (GLB header declares {length:,} bytes, found {len(data):,})")
    chunk_len, chunk_type = (int.from_bytes(data[i : i + 4], "little") for i in (12, 16))
    if chunk_type != _GLB_JSON:
        raise ReadError(f"{name}: malformed GLB (its first chunk is not JSON)")
    if 20 + chunk_len > length:
        raise ReadError(f"{name}: file is truncated (GLB JSON chunk of {chunk_len:,} bytes)")
    doc = _gltf_json(name, data[20 : 20 + chunk_len])
    pos = 20 + chunk_len + (-chunk_len % 4)
    bin_len = 0
    if pos + 8 <= length:
        bl, bt = (int.from_bytes(data[i : i + 4], "little") for i in (pos, pos + 4))
        if bt == _GLB_BIN:
            if pos + 8 + bl > length:
                raise ReadError(f"{name}: file is truncated (GLB binary chunk of {bl:,} bytes)")
            bin_len = bl
    return doc, bin_len


def _gltf_json(name, text):
    try:
        doc = json.loads(text.decode("utf-8-sig") if isinstance(text, bytes) else text)
    except UnicodeDecodeError:
        raise ReadError(f"{name}: malformed glTF (its JSON is not UTF-8 text)") from None
    except (ValueError, RecursionError):
        raise ReadError(f"{name}: not a glTF file (it is not JSON text)") from None
    if not isinstance(doc, dict):
        raise ReadError(f"{name}: malformed glTF (its JSON is not an object)")
    return doc


def _gltf_check_sizes(name, doc, bin_len, folder):
    """Declared buffer, view and accessor sizes against each other and the
    file (or the files a .gltf names), before trimesh allocates anything."""
    def items(key):
        value = doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
            raise ReadError(f"{name}: malformed glTF ('{key}' is not a list of objects)")
        return value

    def count(obj, key, default=None):
        value = obj.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ReadError(f"{name}: malformed glTF ({key} {str(value)[:30]!r} is not a count)")
        return value

    sizes = []
    for i, buf in enumerate(items("buffers")):
        n = count(buf, "byteLength")
        uri = buf.get("uri")
        if uri is None:
            have = bin_len
        elif not isinstance(uri, str):
            raise ReadError(f"{name}: malformed glTF (buffer {i} uri is not a string)")
        elif uri.startswith("data:"):
            have = len(uri)  # base64: at least as long as what it holds
        else:
            have = _gltf_external_size(name, folder, uri)
        if n > have:
            raise ReadError(f"{name}: glTF buffer {i} declares {n:,} bytes, only {have:,} are there")
        sizes.append(n)
    views = []
    for i, view in enumerate(items("bufferViews")):
        b = count(view, "buffer")
        if b >= len(sizes):
            raise ReadError(f"{name}: glTF bufferView {i} names buffer {b}, which does not exist")
        off, n = count(view, "byteOffset", 0), count(view, "byteLength")
        if off + n > sizes[b]:
            raise ReadError(f"{name}: glTF bufferView {i} ({off:,} + {n:,} bytes) runs past its buffer")
        views.append((n, count(view, "byteStride", 0)))
    for i, acc in enumerate(items("accessors")):
        n = count(acc, "count")
        size = _GLTF_COMPONENT_BYTES.get(acc.get("componentType"), 4) * _GLTF_TYPE_SIZE.get(acc.get("type"), 1)
        if "bufferView" not in acc:
            if n > 1 << 28:
                raise ReadError(f"{name}: glTF accessor {i} declares {n:,} elements without data")
            continue
        v = count(acc, "bufferView")
        if v >= len(views):
            raise ReadError(f"{name}: glTF accessor {i} names bufferView {v}, which does not exist")
        off = count(acc, "byteOffset", 0)
        length, stride = views[v]
        need = 0 if n == 0 else off + (n - 1) * max(stride, size) + size
        if need > length:
            raise ReadError(f"{name}: glTF accessor {i} needs {need:,} bytes, its bufferView has {length:,}")
    for i, image in enumerate(items("images")):
        uri = image.get("uri")
        if isinstance(uri, str) and not uri.startswith("data:"):
            _gltf_external_size(name, folder, uri)


def _gltf_external_size(name, folder, uri):
    """The size of the regular file a .gltf's relative `uri` names."""
    from urllib.parse import unquote

    if folder is None:
        raise ReadError(f"{name}: a GLB cannot reference the external file {uri[:60]!r}")
    path = os.path.join(folder, unquote(uri))
    try:
        st = os.stat(path)
    except OSError:
        raise ReadError(f"{name}: glTF references {uri[:60]!r}, which cannot be read") from None
    if not stat.S_ISREG(st.st_mode):
        raise ReadError(f"{name}: glTF references {uri[:60]!r}, which is not a regular file")
    return st.st_size


def _read_gltf(name, data):
    suffix = os.path.splitext(name)[1].lower()
    if suffix == ".glb":
        doc, bin_len = _glb_document(name, data)
        _gltf_check_sizes(name, doc, bin_len, None)
    else:
        doc = _gltf_json(name, data)
        _gltf_check_sizes(name, doc, 0, os.path.dirname(os.path.abspath(name)))
    import trimesh

    if suffix == ".glb":
        scene = trimesh.load(
            _stdio.BytesIO(data), file_type="glb", process=False, force="scene"
        )
    else:
        # a .gltf may reference buffers next to it: load by path for the resolver
        scene = trimesh.load(name, file_type="gltf", process=False, force="scene")
    graph = scene.graph
    verts, faces, offset, n_parts = [], [], 0, 0
    for node in sorted(graph.nodes_geometry):
        transform, geom_name = graph[node]
        geom = scene.geometry[geom_name]
        if not hasattr(geom, "faces"):
            continue  # point clouds and paths carry no triangles
        v = np.asarray(geom.vertices, dtype=np.float64).reshape(-1, 3)
        v = v @ transform[:3, :3].T + transform[:3, 3]
        verts.append(v)
        faces.append(np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3) + offset)
        offset += v.shape[0]
        n_parts += 1
    if not n_parts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), 0, 0
    faces = np.concatenate(faces)
    return np.concatenate(verts), faces, faces.shape[0], n_parts


_READERS = {
    ".obj": _read_obj,
    ".off": _read_off,
    ".stl": _read_stl,
    ".ply": _read_ply,
    ".glb": _read_gltf,
    ".gltf": _read_gltf,
}


# ----------------------------------------------------------------------------
# label files


def read_labels(path, n_faces=None):
    """Read a ``.seg`` file: one integer label per line, line *i* = face *i*.

    Parameters
    ----------
    path : str or os.PathLike
    n_faces : int, optional
        If given, the file must hold exactly this many labels.

    Returns
    -------
    labels : (m,) int64

    Raises
    ------
    ReadError
        If the file is missing or unreadable, a line is not an integer
        (the message gives the line number), or the count differs from
        `n_faces`.

    Notes
    -----
    Blank lines at the end of the file are ignored; a blank line before
    the last label is an error, since it would shift every later face.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "part.seg"
    >>> write_labels(p, [0, 0, 1])
    >>> read_labels(p, n_faces=3).tolist()
    [0, 0, 1]
    """
    name = os.fspath(path)
    if not isinstance(name, str):
        name = os.fsdecode(name)
    text = _text(name, _read_bytes(name))
    lines = _NEWLINE.split(text)
    while lines and not lines[-1].strip():
        lines.pop()
    labels = np.empty(len(lines), dtype=np.int64)
    for i, line in enumerate(lines):
        try:
            labels[i] = int(line.strip())
        except (ValueError, OverflowError):
            raise ReadError(
                f"{name}: line {i + 1}: expected an integer label, got {line.strip()[:40]!r}"
            ) from None
    if n_faces is not None and labels.size != int(n_faces):
        raise ReadError(
            f"{name}: has {labels.size} labels but the mesh has {int(n_faces)} faces"
        )
    return labels


@contextmanager
def atomic_write(path, *, text=False):
    """Open a temporary file beside `path`; on success it replaces `path`.

    The temporary file gets the usual umask mode, is flushed and fsynced,
    then renamed over `path`; on any failure it is removed, so an
    interrupted write never leaves a partial file.
    """
    name = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(name))
    base = os.path.basename(name)
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=".tmp", dir=directory)
    try:
        umask = os.umask(0)
        os.umask(umask)
        # mkstemp makes the file private (0600); give it the usual umask mode
        os.chmod(tmp, 0o666 & ~umask)
        if text:
            fh = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        else:
            fh = os.fdopen(fd, "wb")
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, name)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_labels(path, labels):
    """Write labels as a ``.seg`` file, one integer per line, atomically.

    The labels go to a temporary file in the same directory, which then
    replaces `path` in one step (``os.replace``): readers see the old file
    or the new one, never a partial one.

    Parameters
    ----------
    path : str or os.PathLike
    labels : (m,) int

    Raises
    ------
    TypeError
        If `labels` is not integer-valued.
    ValueError
        If `labels` is not one-dimensional.
    OSError
        If the directory is not writable.
    """
    lab = np.asarray(labels)
    if lab.dtype == np.bool_ or not np.issubdtype(lab.dtype, np.integer):
        raise TypeError(f"`labels` must be integers, got dtype {lab.dtype}")
    if lab.ndim != 1:
        raise ValueError(f"`labels` must be (m,), got shape {lab.shape}")
    if not lab.size:
        text = ""
    elif lab.min() >= 0 and lab.max() < max(1024, lab.size // 4):
        # Few distinct ids (regions): format each once, then pick.
        table = np.array([str(i) for i in range(int(lab.max()) + 1)], dtype=object)
        text = "\n".join(table[lab].tolist()) + "\n"
    else:
        text = "\n".join(map(str, lab.tolist())) + "\n"
    with atomic_write(path, text=True) as fh:
        fh.write(text)
