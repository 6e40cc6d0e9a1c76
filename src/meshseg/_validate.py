"""Input checks, done once at the public API boundary.

Kernels trust what these functions return: C-contiguous ``float64``
vertices, C-contiguous ``int64`` faces with every index in range.
Messages name the argument, what was expected and what came.
"""

from __future__ import annotations

import numbers

import numpy as np

__all__ = [
    "check_mesh", "check_angle", "check_int", "check_bool", "check_labels", "index_pairs",
]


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
    if v.dtype == np.bool_ or not (
        np.issubdtype(v.dtype, np.floating) or np.issubdtype(v.dtype, np.integer)
    ):
        raise TypeError(f"`vertices` must be real numbers, got dtype {v.dtype}")
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"`vertices` must be (n, 3), got shape {v.shape}")
    if v.shape[0] == 0:
        raise ValueError("`vertices` is empty: a mesh needs at least 3 vertices")
    v = np.ascontiguousarray(v, dtype=np.float64)
    if not np.isfinite(v).all():  # (a row-wise reduction is 15x slower)
        bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
        raise ValueError(
            f"`vertices` has {bad.size} row(s) with NaN or infinite coordinates "
            f"(first: row {bad[0]})"
        )

    f = _as_array(faces, "faces")
    if f.dtype == np.bool_ or not np.issubdtype(f.dtype, np.integer):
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
    f = np.ascontiguousarray(f, dtype=np.int64)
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
    """Return `value` as a float angle in degrees, strictly inside (0, 180)."""
    if value is None:
        if allow_none:
            return None
        raise TypeError(f"`{name}` must be an angle in degrees, got None")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"`{name}` must be a real number of degrees, got {type(value).__name__}")
    a = float(value)
    if not np.isfinite(a) or not 0.0 < a < 180.0:
        raise ValueError(f"`{name}` must be in (0, 180) degrees, got {value!r}")
    return a


def check_int(value, name, minimum):
    """Return `value` as a Python int >= `minimum`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"`{name}` must be an integer, got {type(value).__name__}")
    if int(value) < minimum:
        raise ValueError(f"`{name}` must be >= {minimum}, got {value!r}")
    return int(value)


def check_bool(value, name):
    """Return `value` as a bool; accepts Python and numpy booleans only."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"`{name}` must be True or False, got {type(value).__name__}")
    return bool(value)


def check_labels(labels, n_faces, name="labels"):
    """Return `labels` as a contiguous int64 (m,) array for a mesh of `n_faces`."""
    lab = _as_array(labels, name)
    if lab.dtype == np.bool_ or not np.issubdtype(lab.dtype, np.integer):
        raise TypeError(f"`{name}` must be integer region ids, got dtype {lab.dtype}")
    if lab.shape != (n_faces,):
        raise ValueError(f"`{name}` must have shape ({n_faces},), one per face, got {lab.shape}")
    lab = np.ascontiguousarray(lab, dtype=np.int64)
    if n_faces and lab.min() < 0:
        raise ValueError(f"`{name}` must be >= 0, got {int(lab.min())}")
    return lab


def _as_array(x, name):
    try:
        return np.asarray(x)
    except (ValueError, TypeError) as exc:  # ragged lists, objects numpy cannot convert
        raise ValueError(f"`{name}` could not be converted to an array: {exc}") from None


def index_pairs(pairs):
    """`pairs` as a C-contiguous (p, 2) array of int32 or int64 indices.

    Topology arrays are int32 and pass through without a copy; other
    integer arrays become int64 (kernels compile for both).
    """
    a = np.asarray(pairs)
    if a.dtype != np.int32:
        a = a.astype(np.int64, copy=False)
    return np.ascontiguousarray(a).reshape(-1, 2)
