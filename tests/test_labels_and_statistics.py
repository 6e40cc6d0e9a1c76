"""Label renumbering and per-region statistics against plain numpy.

`relabel_first_appearance` has a one-pass table path for ids in a range
close to the array length and numpy's ``unique`` otherwise;
`region_statistics` has a compiled path for oriented normals. Both must
give what the obvious numpy formulation gives.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from conftest import PROPERTY

from meshseg.labels import relabel_first_appearance
from meshseg.pipeline import region_statistics


def first_appearance_reference(labels):
    out, seen = [], {}
    for x in labels.tolist():
        seen.setdefault(x, len(seen))
        out.append(seen[x])
    return np.array(out, dtype=np.int64)


@PROPERTY
@given(
    st.lists(st.integers(-3, 2**40), min_size=1, max_size=60),
    st.sampled_from([np.int64, np.int32, np.uint32, np.int16]),
    st.booleans(),
)
def test_relabel_matches_the_definition(values, dtype, dense):
    labels = np.array(values, dtype=np.int64)
    if dense:  # ids in 0..4m: the table path
        labels = np.abs(labels) % (4 * labels.size)
    if np.iinfo(dtype).min > labels.min() or np.iinfo(dtype).max < labels.max():
        labels = labels % 100 if dtype != np.int16 else labels % 50
    labels = labels.astype(dtype)
    before = labels.copy()
    got = relabel_first_appearance(labels)
    assert got.dtype == np.int64
    assert np.array_equal(got, first_appearance_reference(labels))
    assert np.array_equal(labels, before)  # the input is not modified


def test_relabel_of_two_dimensional_and_empty_input():
    assert relabel_first_appearance(np.zeros(0, dtype=np.int64)).shape == (0,)
    got = relabel_first_appearance(np.array([[5, 5], [2, 5]]))
    assert got.tolist() == [0, 0, 1, 0]


def statistics_reference(normals, areas, degenerate, labels):
    k = int(labels.max()) + 1
    r_area = np.array([areas[labels == r].sum() for r in range(k)])
    r_count = np.array([(labels == r).sum() for r in range(k)])
    r_normal = np.zeros((k, 3))
    dev = np.full(k, np.nan)
    for r in range(k):
        sel = (labels == r) & ~degenerate
        s = (areas[sel, None] * normals[sel]).sum(axis=0)
        n = np.linalg.norm(s)
        if n > 1e-9 * max(r_area[r], 1e-300):
            r_normal[r] = s / n
            if sel.any():
                c = np.clip(normals[sel] @ r_normal[r], -1.0, 1.0)
                dev[r] = np.degrees(np.arccos(c)).max()
    return r_area, r_count, r_normal, dev


@PROPERTY
@given(st.integers(1, 40), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_oriented_region_statistics_match_numpy(m, k, seed):
    rng = np.random.default_rng(seed)
    normals = rng.normal(size=(m, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    areas = rng.uniform(0.1, 2.0, m)
    degenerate = rng.random(m) < 0.2
    normals[degenerate] = 0.0
    labels = relabel_first_appearance(rng.integers(0, k, m))
    if rng.random() < 0.3:  # a region whose normals cancel
        normals[labels == 0] = [0.0, 0.0, 1.0]
        normals[np.flatnonzero(labels == 0)[::2]] = [0.0, 0.0, -1.0]
    got = region_statistics(normals, areas, degenerate, labels)
    want = statistics_reference(normals, areas, degenerate, labels)
    np.testing.assert_allclose(got[0], want[0], rtol=1e-12)
    assert np.array_equal(got[1], want[1])
    np.testing.assert_allclose(got[2], want[2], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got[3], want[3], rtol=1e-7, atol=1e-5, equal_nan=True)
