"""Input checks, done once at the public API boundary.

Kernels trust what these functions return: C-contiguous ``float64``
vertices, C-contiguous ``int64`` faces with every index in range.
Messages name the argument, what was expected and what came.

Arrays are canonicalised here, once (`canonical`): whatever the caller's
layout, byte order, writeability or ndarray subclass (a read-only
``np.load(mmap_mode="r")`` map, a big-endian or strided view), the kernels
receive plain, writeable, native-order, C-contiguous arrays of the one
dtype they are compiled for, so numba never compiles another
specialisation for a new array type.

Parameter ranges are bounded (`TRIM_ORDER_MAX`, `SMOOTHING_MAX`) so that no
argument can ask for unbounded work.
"""

from __future__ import annotations

import inspect
import math
import numbers

import numpy as np

__all__ = [
    "check_mesh", "check_angle", "check_int", "check_real", "check_bool", "check_labels",
    "check_progress", "real_number", "index_pairs", "canonical", "TRIM_ORDER_MAX", "SMOOTHING_MAX",
]

#: The largest `trim_order` (N): noisy boundary parts within 100 mesh edges
#: of a segment-vertex; the paper's N is a few edges.
TRIM_ORDER_MAX = 100
#: The largest number of normal-filtering passes (`normal_smoothing`,
#: `filter_normals`'s `iterations`); a handful is what noise needs, the bound
#: keeps the work proportional to the mesh.
SMOOTHING_MAX = 10000


def canonical(a, dtype):
    """`a` as a plain, writeable, native-order, C-contiguous ndarray of `dtype`.

    A copy only when something differs: the array kernels are compiled for
    (numba compiles a new specialisation for a read-only, non-contiguous or
    foreign-byte-order array, which takes seconds per kernel).
    """
    a = np.asarray(a)  # (a subclass such as np.memmap becomes an ndarray view)
    dtype = np.dtype(dtype)
    if a.dtype != dtype or not a.flags.c_contiguous or not a.flags.writeable or not a.flags.aligned:
        a = np.array(a, dtype=dtype, order="C")
    return a


def _is_real_dtype(dtype):
    # timedelta64 is a subtype of np.signedinteger: test the kind, not the type.
    return dtype.kind in "iuf"


def _is_integer_dtype(dtype):
    return dtype.kind in "iu"


def check_mesh(vertices, faces):
    """Return ``(vertices, faces)`` as contiguous float64 / int64 arrays.

    The inputs are never modified; a copy is made only when the dtype or
    layout requires one.

    Raises
    ------
    TypeError
        If `vertices` is not real-valued or `faces` is not integer-valued.
    ValueError
        If a shape is wrong, an array is empty, a coordinate is NaN or
        infinite, or a face index is out of range.
    """
    v = _as_array(vertices, "vertices")
    if not _is_real_dtype(v.dtype):
        raise TypeError(f"`vertices` must be real numbers, got dtype {v.dtype}")
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"`vertices` must be (n, 3), got shape {v.shape}")
    if v.shape[0] == 0:
        raise ValueError("`vertices` is empty: a mesh needs at least 3 vertices")
    with np.errstate(over="ignore"):  # (a float128 beyond float64 becomes inf: reported below)
        v = canonical(v, np.float64)
    if not np.isfinite(v).all():  # (a row-wise reduction is 15x slower)
        bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
        raise ValueError(
            f"`vertices` has {bad.size} row(s) with NaN or infinite coordinates "
            f"(first: row {bad[0]})"
        )

    f = _as_array(faces, "faces")
    if not _is_integer_dtype(f.dtype):
        if f.size == 0 and f.dtype == np.float64:
            # np.asarray([]) is float64; report the emptiness, not the dtype.
            raise ValueError("`faces` is empty: nothing to segment")
        raise TypeError(f"`faces` must be integer vertex indices, got dtype {f.dtype}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(
            f"`faces` must be (m, 3) triangles, got shape {f.shape}"
            + (" (triangulate polygons first, or use meshseg.read_mesh)" if f.ndim == 2 else "")
        )
    if f.shape[0] == 0:
        raise ValueError("`faces` is empty: nothing to segment")
    if np.issubdtype(f.dtype, np.unsignedinteger) and f.max() > np.iinfo(np.int64).max:
        raise ValueError(f"`faces` index {f.max()} is out of range for {v.shape[0]} vertices")
    f = canonical(f, np.int64)
    lo, hi = int(f.min()), int(f.max())
    if lo < 0 or hi >= v.shape[0]:
        bad = lo if lo < 0 else hi
        row = int(np.flatnonzero((f == bad).any(axis=1))[0])
        raise ValueError(
            f"`faces` index {bad} (face {row}) is out of range for "
            f"{v.shape[0]} vertices (valid: 0..{v.shape[0] - 1})"
        )
    return v, f


def check_angle(value, name, *, allow_none=False):
    """Return `value` as a float angle in degrees, strictly inside (0, 180).

    Python and numpy real numbers only: booleans, strings and arrays are a
    TypeError; NaN, infinities and values out of range (however large) a
    ValueError.
    """
    if value is None:
        if allow_none:
            return None
        raise TypeError(f"`{name}` must be an angle in degrees, got None")
    a = _real(value, name, "a real number of degrees")
    if not 0.0 < a < 180.0:
        raise ValueError(f"`{name}` must be in (0, 180) degrees, got {_short(value)}")
    return a


def check_real(value, name, what="a real number"):
    """Return `value` (a Python or numpy real number, not a bool) as a finite float."""
    a = _real(value, name, what)
    if not math.isfinite(a):
        raise ValueError(f"`{name}` must be finite, got {_short(value)}")
    return a


def _real(value, name, what):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"`{name}` must be {what}, got {type(value).__name__}")
    try:
        a = float(value)
    except (OverflowError, ValueError):  # an int beyond float range
        raise ValueError(f"`{name}` is out of range, got {_short(value)}") from None
    return a


real_number = _real


def _short(value):
    text = repr(value)
    return text if len(text) <= 40 else text[:20] + "..." + text[-8:] + f" ({len(text)} characters)"


def check_int(value, name, minimum, maximum=None):
    """Return `value` as a Python int in ``[minimum, maximum]``.

    Python and numpy integers only: booleans, floats (even whole ones) and
    strings are a TypeError.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"`{name}` must be an integer, got {type(value).__name__}")
    i = int(value)
    if i < minimum or (maximum is not None and i > maximum):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise ValueError(f"`{name}` must be {bound}, got {_short(value)}")
    return i


def check_progress(progress):
    """`progress` if it is None or callable as ``progress(stage, seconds)``."""
    if progress is None:
        return None
    if not callable(progress):
        raise TypeError(f"`progress` must be callable or None, got {type(progress).__name__}")
    try:
        sig = inspect.signature(progress)
    except (TypeError, ValueError):  # some builtins have no signature: trust them
        return progress
    try:
        sig.bind("triangle_merging", None)
    except TypeError as exc:
        raise TypeError(
            f"`progress` must accept two positional arguments (stage, seconds): {exc}"
        ) from None
    return progress


def check_bool(value, name):
    """Return `value` as a bool; accepts Python and numpy booleans only."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be True or False, got {type(value).__name__}")
    return bool(value)


def check_labels(labels, n_faces, name="labels"):
    """Return `labels` as a contiguous int64 (m,) array for a mesh of `n_faces`."""
    lab = _as_array(labels, name)
    if not _is_integer_dtype(lab.dtype):
        raise TypeError(f"`{name}` must be integer region ids, got dtype {lab.dtype}")
    if lab.shape != (n_faces,):
        raise ValueError(f"`{name}` must have shape ({n_faces},), one per face, got {lab.shape}")
    if lab.dtype.kind == "u" and lab.size and lab.max() > np.iinfo(np.int64).max:
        raise ValueError(f"`{name}` has a region id beyond 2**63 - 1")
    lab = canonical(lab, np.int64)
    if n_faces and lab.min() < 0:
        raise ValueError(f"`{name}` must be >= 0, got {int(lab.min())}")
    return lab


def _as_array(x, name):
    try:
        return np.asarray(x)
    except (ValueError, TypeError, OverflowError) as exc:  # ragged lists, objects numpy cannot convert
        raise ValueError(f"`{name}` could not be converted to an array: {exc}") from None


def index_pairs(pairs):
    """`pairs` as a C-contiguous (p, 2) array of int32 or int64 indices.

    Topology arrays are int32 and pass through without a copy; other
    integer arrays become int64 (kernels compile for both).
    """
    a = np.asarray(pairs)
    return canonical(a, np.int32 if a.dtype == np.int32 else np.int64).reshape(-1, 2)
