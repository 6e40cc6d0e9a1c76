"""The first run: what compiles, the notice while it does, no cache at all."""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import trimesh
from numba.core import types
from numba.core.registry import CPUDispatcher

import meshseg
from meshseg import _warmup
from meshseg.stats import mesh_statistics

DATA = Path(__file__).parent / "data"
SRC = Path(meshseg.__file__).parent


def _noisy_sphere():
    mesh = trimesh.creation.icosphere(3)
    rng = np.random.default_rng(1)
    return mesh.vertices + rng.normal(scale=0.01, size=mesh.vertices.shape), np.asarray(mesh.faces)


def _run_everything_the_demo_runs(tmp_path):
    from meshseg.export import write_segmentation

    v, f = _noisy_sphere()
    seg = meshseg.segment(v, f)
    mesh_statistics(v, f)
    part = meshseg.read_mesh(DATA / "featuretype.STL")
    for name in ("s.html", "s.png"):
        write_segmentation(tmp_path / name, v, f, seg, png_size=(64, 48))
    # what a run with surfaces adds (not in the demo)
    meshseg.segment(part.vertices, part.faces, **meshseg.PRESETS["cad"]).surfaces


def _meshseg_dispatchers():
    out = {}
    for name in sorted(sys.modules):
        if name == "meshseg" or name.startswith("meshseg."):
            for attr, value in vars(sys.modules[name]).items():
                if isinstance(value, CPUDispatcher):
                    out[f"{name}.{attr}"] = value
    return out


def test_the_helper_list_holds_the_signatures_a_run_compiles(tmp_path):
    """`meshseg._warmup.KERNELS` compiles exactly what a run calls (else it would compile in vain)."""
    _run_everything_the_demo_runs(tmp_path)
    for group, module, name, signature in _warmup.KERNELS:
        dispatcher = getattr(importlib.import_module(f"meshseg.{module}"), name)
        args = _warmup.argument_types(signature)
        assert args in [tuple(s) for s in dispatcher.signatures], (module, name, dispatcher.signatures)
    assert {k[0] for k in _warmup.KERNELS} == {
        "reading", "common", "triangle_merging", "region_merging", "boundary_trimming", "surfaces",
        "statistics", "pictures",
    }


def test_no_kernel_is_compiled_for_a_literal_constant(tmp_path):
    """One compiled version per argument type: constants do not add ``Literal`` versions."""
    _run_everything_the_demo_runs(tmp_path)
    # The callees of a kernel loaded from the cache are not compiled in this
    # process: read every kernel's versions from its cache index instead.
    seen = 0
    for name, d in _meshseg_dispatchers().items():
        versions = [key[0] for key in d._cache._cache_file._load_index()] + list(d.signatures)
        seen += bool(versions)
        for sig in versions:
            assert not any(isinstance(t, types.Literal) for t in sig), (name, sig)
    assert seen > 80


def _cache_dir_of(dispatcher):
    return dispatcher._cache._cache_path


def _copy_cache_without(tmp_path, kernel_names):
    """A NUMBA_CACHE_DIR holding this session's meshseg kernels but `kernel_names`."""
    cache = tmp_path / "numba-cache"
    probe = subprocess.run(
        [sys.executable, "-c", "import meshseg.io as m; print(m._union_cells._cache._cache_path)"],
        env=dict(os.environ, NUMBA_CACHE_DIR=str(cache)), capture_output=True, text=True, check=True,
    )
    target = Path(probe.stdout.strip())
    source = Path(_cache_dir_of(meshseg.io._union_cells))
    target.mkdir(parents=True, exist_ok=True)
    for p in source.iterdir():
        if p.suffix in (".nbi", ".nbc") and not any(p.name.startswith(f"{n}-") for n in kernel_names):
            shutil.copy2(p, target / p.name)
    return cache


def test_the_first_use_notice_once_on_stderr_and_through_logging(tmp_path):
    obj = tmp_path / "box.obj"
    trimesh.creation.box().export(obj)
    # this session compiled (and cached) what `meshseg info` runs
    from meshseg import cli

    assert cli.main(["info", str(obj)]) == 0
    cache = _copy_cache_without(tmp_path, ["io._union_cells"])
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MESHSEG_COMPILE_HELPER="0")
    notice = "meshseg: compiling kernels on first use (once, about "
    first = subprocess.run([sys.executable, "-m", "meshseg", "info", str(obj)], env=env,
                           capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count(notice) == 1 and first.stderr.count("\n") == 1, first.stderr
    again = subprocess.run([sys.executable, "-m", "meshseg", "info", str(obj)], env=env,
                           capture_output=True, text=True)
    assert again.returncode == 0 and again.stderr == ""
    cache = _copy_cache_without(tmp_path / "api", ["io._union_cells"])
    code = (
        "import logging, sys\n"
        "logging.basicConfig(level=logging.INFO, format='%(name)s|%(levelname)s|%(message)s')\n"
        "import meshseg\n"
        f"meshseg.read_mesh({str(obj)!r}); meshseg.read_mesh({str(obj)!r})\n"
    )
    api = subprocess.run([sys.executable, "-c", code], env=dict(env, NUMBA_CACHE_DIR=str(cache)),
                         capture_output=True, text=True)
    assert api.returncode == 0, api.stderr
    records = [ln for ln in api.stderr.splitlines() if ln.startswith("meshseg|")]
    assert len(records) == 1 and records[0].startswith("meshseg|INFO|compiling kernels on first use"), api.stderr


def test_no_writable_cache_location_warns_and_still_runs(tmp_path):
    """NUMBA_CACHE_DIR, the package's __pycache__ and the user cache all unusable."""
    pkg = tmp_path / "site"
    shutil.copytree(SRC, pkg / "meshseg", ignore=shutil.ignore_patterns("__pycache__"))
    for d in [pkg / "meshseg", *(p for p in (pkg / "meshseg").rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("not a directory\n")  # numba's in-tree cache cannot be made
    obj = tmp_path / "box.obj"
    trimesh.creation.box().export(obj)
    env = dict(
        os.environ,
        PYTHONPATH=str(pkg),
        PYTHONDONTWRITEBYTECODE="1",
        NUMBA_CACHE_DIR="/dev/null/numba",
        XDG_CACHE_HOME="/dev/null/cache",
        HOME="/dev/null",
    )
    code = (
        "import warnings\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    import meshseg\n"
        "    m = meshseg.read_mesh(%r)\n"  # the first use loads the kernels' modules
        "assert meshseg.__file__.startswith(%r), meshseg.__file__\n"
        "from meshseg._jit import MeshsegWarning\n"
        "ours = [x for x in w if issubclass(x.category, MeshsegWarning)]\n"
        "print(len(ours), str(ours[0].message) if ours else '')\n"
        "print(m.n_faces, m.vertices.shape[0])\n"
    ) % (str(obj), str(pkg))
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    first, second = done.stdout.splitlines()
    assert first.startswith("1 no writable cache location")
    assert second == "12 8"


_COMPILE_ONE = """
import os, sys, time
from meshseg import _warmup, labels
sig = [s for g, m, k, s in _warmup.KERNELS if (m, k) == ("labels", "_relabel_dense")][0]
go = sys.argv[1]
while not os.path.exists(go):
    time.sleep(0.001)
d = labels._relabel_dense
d.compile(_warmup.argument_types(sig))
print(sum(d.stats.cache_misses.values()), sum(d.stats.cache_hits.values()))
"""


def test_two_processes_that_need_a_kernel_at_once_compile_it_once(tmp_path):
    """The per-kernel compile lock: the second process waits and loads the first one's kernel.

    What a batch's workers, and the compile helper beside a run, rely on to
    compile each kernel once on a new machine.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), MESHSEG_COMPILE_HELPER="0")
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, "-c", _COMPILE_ONE, str(go)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    time.sleep(1.0)  # both have imported meshseg and wait for the signal
    go.write_text("")
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _, err in outs]
    assert sorted(out.split() for out, _ in outs) == [["0", "1"], ["1", "0"]]  # one compiled, one loaded


def test_the_commands_ask_the_helper_for_what_they_will_run():
    """A run that merges by surfaces or writes them has the helper compile the surface kernels."""
    from meshseg.cli_commands import _helper_groups

    assert "surfaces" in _helper_groups({**meshseg.PRESETS["cad"]}, ("seg",))
    assert "surfaces" in _helper_groups({**meshseg.PRESETS["paper"], "surfaces": False}, ("surfaces",))
    plain = _helper_groups({**meshseg.PRESETS["paper"], "surfaces": False}, ("seg", "ply"))
    assert "surfaces" not in plain and "pictures" not in plain
    assert "pictures" in _helper_groups({**meshseg.PRESETS["paper"]}, ("html",))
    # every group named is one the helper knows
    assert set(_helper_groups({"surfaces": True}, ("html", "surfaces"))) <= {k[0] for k in _warmup.KERNELS}
