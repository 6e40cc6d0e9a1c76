"""`meshseg.stable_sort.stable_argsort` is ``np.argsort(kind="stable")``, through a kernel."""

from __future__ import annotations

import numba
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from meshseg.stable_sort import RUN, stable_argsort


@numba.njit
def _argsort(keys, n, pad):
    order = np.full(n + pad, -7, np.int64)
    stable_argsort(keys, n, order)
    return order


_FLOATS = st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 2.0, np.inf, -np.inf, np.nan, 1e-300, -3.25])


@settings(max_examples=300, deadline=None)
@given(
    st.lists(_FLOATS | st.floats(allow_nan=True, allow_infinity=True), max_size=5 * RUN + 3),
    st.integers(0, 3),
    st.integers(0, 2),
)
def test_float_keys_in_the_order_of_numpy_stable_argsort(values, extra, pad):
    keys = np.array(values + [9.0] * extra, dtype=np.float64)  # keys beyond n are not sorted
    n = len(values)
    order = _argsort(keys, n, pad)
    assert np.array_equal(order[:n], np.argsort(keys[:n], kind="stable"))
    assert np.all(order[n:] == -7)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(-5, 5) | st.integers(-(2**63), 2**63 - 1), max_size=9 * RUN + 1))
def test_integer_keys_in_the_order_of_numpy_stable_argsort(values):
    keys = np.array(values, dtype=np.int64)
    assert np.array_equal(_argsort(keys, keys.size, 0), np.argsort(keys, kind="stable"))


def test_long_runs_of_ties_keep_their_input_order():
    rng = np.random.default_rng(3)
    keys = rng.integers(0, 4, size=1000).astype(np.float64)
    keys[::7] = np.nan
    assert np.array_equal(_argsort(keys, keys.size, 0), np.argsort(keys, kind="stable"))
