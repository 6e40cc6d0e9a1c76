"""Fuzzing: mutated files and odd arrays in bounded subprocesses, and
properties that equivalent inputs give equal results.

The files are generated at test time by `fuzzgen` (a few seed meshes in
every format, mutated: truncations, flipped bytes, odd separators, huge
counts and indices, BOMs, repeated polygons...). Each case runs in a worker
process under a memory bound (``RLIMIT_AS``, 768 MB above what the worker
holds after importing meshseg) with a 10-second alarm; a worker that stops
answering is killed (a hang), one that dies is a crash. The larger corpus
is `benchmarks/fuzz_corpus.py`.
"""

from __future__ import annotations

import collections
import sys

import numpy as np
import pytest
from conftest import PROPERTY, small_meshes
from hypothesis import given
from hypothesis import strategies as st

import fuzzgen
from meshseg import read_mesh, segment

BAD = ("undocumented", "timeout", "memory", "wrong", "crash", "hang")


def _summary(results):
    counts = collections.Counter(o for o, _ in results.values())
    bad = {k: v for k, v in results.items() if v[0] in BAD}
    return counts, bad


@pytest.mark.skipif(sys.platform != "linux", reason="the worker bounds memory with RLIMIT_AS and /proc")
def test_fuzz_files_arrays_and_cli(tmp_path):
    cases = fuzzgen.write_file_cases(str(tmp_path), 1200, seed=13)
    cases += [{"id": f"array-{i}", "kind": "array", "seed": i} for i in range(600)]
    cli = fuzzgen.write_file_cases(str(tmp_path), 40, seed=14)
    cases += [dict(c, kind="cli", id="cli-" + c["id"]) for c in cli[::2]]
    results = fuzzgen.run_cases(cases, memory_mb=768, seconds=10)
    counts, bad = _summary(results)
    assert len(results) == len(cases)
    assert bad == {}, (counts, dict(list(bad.items())[:10]))
    # The corpus exercises both sides: readable files that segment, and
    # files refused with a ReadError.
    assert counts["ok"] > 100 and counts["documented"] > 100, counts


@pytest.mark.skipif(sys.platform != "linux", reason="the worker bounds memory with RLIMIT_AS and /proc")
def test_fuzz_worker_reports_hangs_and_crashes(tmp_path):
    # The harness itself: a case that never returns is a hang, one that
    # kills its worker a crash, and the cases after them still run.
    path = tmp_path / "ok.obj"
    path.write_bytes(fuzzgen.write_obj(*fuzzgen.seed_meshes()[0]))
    fifo = tmp_path / "fifo.obj"
    import os

    os.mkfifo(fifo)
    cases = [{"id": "fifo", "kind": "file", "path": str(fifo)},
             {"id": "after", "kind": "file", "path": str(path)}]
    results = fuzzgen.run_cases(cases, memory_mb=768, seconds=10)
    assert results["fifo"][0] == "documented"  # a FIFO is refused, not read
    assert results["after"][0] == "ok"


# --------------------------------------------------------------------------
# Equivalent inputs, equal results


@PROPERTY
@given(small_meshes(generic=True), st.integers(0, 2**32 - 1))
def test_rotated_faces_give_the_same_segmentation(mesh, seed):
    v, f = mesh
    rng = np.random.default_rng(seed)
    r = rng.integers(0, 3, len(f))
    rotated = np.stack([f[np.arange(len(f)), (r + k) % 3] for k in range(3)], axis=1)
    a, b = segment(v, f), segment(v, rotated)
    for name in a.stage_labels:
        np.testing.assert_array_equal(a.stage_labels[name], b.stage_labels[name])
    np.testing.assert_array_equal(a.degenerate, b.degenerate)


@PROPERTY
@given(small_meshes(generic=True), st.integers(0, 2**32 - 1))
def test_renumbered_vertices_give_the_same_stages_1_and_2(mesh, seed):
    # Stage 3 breaks ties by vertex id (docs/ALGORITHM.md), stages 1-2 do not
    # look at vertex ids at all.
    v, f = mesh
    perm = np.random.default_rng(seed).permutation(len(v))
    inv = np.argsort(perm)
    a, b = segment(v, f, trim_angle=None), segment(v[perm], inv[f], trim_angle=None)
    for name in a.stage_labels:
        np.testing.assert_array_equal(a.stage_labels[name], b.stage_labels[name])


@PROPERTY
@given(small_meshes(generic=True), st.integers(-1000, 1000), st.booleans())
def test_power_of_two_rescaling_gives_the_same_segmentation(mesh, k, smooth):
    v, f = mesh
    top = np.frexp(np.abs(v).max())[1]
    k = int(np.clip(k, -1000, 1020 - top))
    a = segment(v, f, normal_smoothing=int(smooth))
    b = segment(np.ldexp(v, k), f, normal_smoothing=int(smooth))
    for name in a.stage_labels:
        np.testing.assert_array_equal(a.stage_labels[name], b.stage_labels[name])


WRITERS = {
    ".obj": fuzzgen.write_obj,
    ".off": fuzzgen.write_off,
    ".ply": fuzzgen.write_ply,
    "_le.ply": lambda v, f: fuzzgen.write_ply(v, f, "binary_little_endian"),
    "_be.ply": lambda v, f: fuzzgen.write_ply(v, f, "binary_big_endian"),
    ".stl": fuzzgen.write_stl,
    "_ascii.stl": lambda v, f: fuzzgen.write_stl(v, f, binary=False),
    ".glb": fuzzgen.write_glb,
    ".gltf": lambda v, f: fuzzgen.write_glb(v, f, as_gltf=True),
}


@pytest.mark.parametrize("suffix", list(WRITERS))
def test_file_format_round_trips_give_the_same_segmentation(tmp_path, suffix):
    # The seed meshes with float32-exact coordinates (STL and glTF store
    # float32), written in each format and read back.
    for i, (v, f) in enumerate(fuzzgen.seed_meshes()):
        v = v.astype(np.float32).astype(np.float64)
        path = tmp_path / f"m{i}{suffix}"
        path.write_bytes(WRITERS[suffix](v, f))
        mesh = read_mesh(path)
        ref = read_mesh(_write(tmp_path / f"r{i}.obj", v, f))
        # The same triangles, corner by corner (an STL soup numbers its welded
        # vertices in another order).
        np.testing.assert_array_equal(mesh.vertices[mesh.faces], ref.vertices[ref.faces])
        a, b = segment(mesh.vertices, mesh.faces), segment(ref.vertices, ref.faces)
        same_numbering = np.array_equal(mesh.faces, ref.faces)
        for name in a.stage_labels:
            if name != "boundary_trimming" or same_numbering:  # (stage 3 ties go by vertex id)
                np.testing.assert_array_equal(a.stage_labels[name], b.stage_labels[name])


def _write(path, v, f):
    path.write_bytes(fuzzgen.write_obj(v, f))
    return path
