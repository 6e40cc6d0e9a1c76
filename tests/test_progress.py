"""The `progress` callback of `segment` and the public topology."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from meshseg import STAGES, segment
from meshseg.adjacency import build_topology


def test_progress_reports_each_stage_start_and_end_in_order():
    box = trimesh.creation.box()
    events = []
    seg = segment(box.vertices, box.faces, progress=lambda stage, s: events.append((stage, s)))
    assert [e[0] for e in events] == [s for s in STAGES for _ in (0, 1)]
    assert [e[1] is None for e in events] == [True, False] * 3
    for stage, s in events[1::2]:
        assert s == seg.stage_seconds[stage]


def test_progress_skips_stages_that_do_not_run():
    box = trimesh.creation.box()
    events = []
    segment(box.vertices, box.faces, region_angle=None, trim_angle=None, progress=lambda *a: events.append(a[0]))
    assert events == ["triangle_merging", "triangle_merging"]


def test_progress_must_be_callable():
    box = trimesh.creation.box()
    with pytest.raises(TypeError, match="`progress`"):
        segment(box.vertices, box.faces, progress=3)


def test_topology_is_the_one_segment_used():
    box = trimesh.creation.box()
    seg = segment(box.vertices, box.faces)
    ref = build_topology(np.asarray(box.faces, dtype=np.int64), len(box.vertices))
    np.testing.assert_array_equal(seg.topology.face_pairs, ref.face_pairs)
    np.testing.assert_array_equal(seg.topology.edges, ref.edges)
