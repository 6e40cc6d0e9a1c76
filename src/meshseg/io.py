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
``.ply``  parsed by `meshseg.ply_reader` (format 1.0: ascii, binary_little_endian,
          binary_big_endian): ``vertex`` ``x``/``y``/``z`` and the face
          ``vertex_indices`` (or ``vertex_index``) list; other elements and
          properties are skipped. Values take their declared type (an ASCII
          ``float`` is single precision). Lists may vary in length (trimesh
          assumes every binary list has the length of the first one).
``.glb``  glTF 2.0 through ``trimesh.load`` (`meshseg.gltf_reader`); each scene node is placed by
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
# PLY and glTF: their readers are modules of their own (`meshseg.ply_reader`,
# `meshseg.gltf_reader`), imported when a file of theirs is read.


def _read_ply(name, data):
    from .ply_reader import read_ply

    return read_ply(name, data)


def _read_gltf(name, data):
    from .gltf_reader import read_gltf

    return read_gltf(name, data)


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
