"""A stable argsort for kernels: ``np.argsort(keys[:n], kind="stable")`` into a given buffer.

numba's own stable argsort (``kind="mergesort"``) is a generic, recursive
implementation that costs about a CPU second to compile per key type, on
the first run; the kernels of stages 1 and the topology each used it. This
one is a plain bottom-up merge sort (insertion-sorted runs of `RUN`, then
merges that take from the right run only when its key is strictly less),
so it compiles in a fraction of that, writes the order into the caller's
buffer (no allocation for short inputs), and returns exactly the
permutation of ``np.argsort(kind="stable")``: a stable sort's result is
determined by the keys alone. Keys compare as numpy and numba order them:
``NaN`` after every number, ``-0.0`` equal to ``0.0``. The kernels pass
float64 keys only (integer ids as floats, exact below 2**53), so that it
is compiled once.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit

__all__ = ["RUN", "stable_argsort"]

#: Runs of this many keys are insertion-sorted before the merges.
RUN = 16


@njit(cache=True, helper=True)
def stable_argsort(keys, n, order):
    """``order[:n]`` = the stable argsort of ``keys[:n]`` (a 1-d int64 buffer of size >= n)."""
    for lo in range(0, n, RUN):
        hi = min(lo + RUN, n)
        for i in range(lo, hi):
            x = keys[i]
            j = i
            while j > lo:
                y = keys[order[j - 1]]
                # x strictly before y (NaN last), else x stays after y: stable
                if x < y or (y != y and x == x):
                    order[j] = order[j - 1]
                    j -= 1
                else:
                    break
            order[j] = i
    if n <= RUN:
        return
    src = order
    dst = np.empty(n, np.int64)
    in_order = True  # whether `src` is the caller's buffer
    width = RUN
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i = lo
            j = mid
            k = lo
            while i < mid and j < hi:
                a = keys[src[i]]
                b = keys[src[j]]
                if b < a or (a != a and b == b):  # the right key strictly first
                    dst[k] = src[j]
                    j += 1
                else:
                    dst[k] = src[i]
                    i += 1
                k += 1
            while i < mid:
                dst[k] = src[i]
                i += 1
                k += 1
            while j < hi:
                dst[k] = src[j]
                j += 1
                k += 1
        src, dst = dst, src
        in_order = not in_order
        width *= 2
    if not in_order:
        for i in range(n):
            order[i] = src[i]
