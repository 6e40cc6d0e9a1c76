"""What the first run compiles: helpers without a Python wrapper, each thing once."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys

import numpy as np
import pytest

import meshseg
from meshseg._jit import HelperDispatcher

# Every kernel module that is not being decorated elsewhere at import time.
_MODULES = (
    "adjacency", "boundary_network", "boundary_trimming", "geometry", "labels", "metrics",
    "noisy_part_removal", "normal_filter", "pipeline", "region_merging", "region_noise",
    "shape_constraint", "stats", "triangle_merging", "trimming_pass",
)


def test_a_helper_called_from_python_raises_instead_of_crashing():
    """A helper has no Python wrapper; numba would jump to a null address."""
    from meshseg.adjacency import ring_neighbours
    from meshseg.region_merging import _find

    assert isinstance(ring_neighbours, HelperDispatcher) and isinstance(_find, HelperDispatcher)
    with pytest.raises(TypeError, match="helper of other kernels"):
        _find(np.arange(3), 1)
    # the kernels that call them still run (they are compiled with the helpers linked in)
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    assert meshseg.segment(v, f).n_regions == 4


def test_the_entry_kernels_keep_their_python_wrapper():
    """Every kernel `meshseg._warmup.KERNELS` calls from Python is not a helper."""
    from meshseg import _warmup

    for _, module, name, _ in _warmup.KERNELS:
        d = getattr(importlib.import_module(f"meshseg.{module}"), name)
        assert not isinstance(d, HelperDispatcher), (module, name)
    helpers = [
        name
        for m in _MODULES
        for name, d in vars(importlib.import_module(f"meshseg.{m}")).items()
        if isinstance(d, HelperDispatcher)
    ]
    assert len(helpers) > 60


_ONCE = r"""
import numpy as np
from numba.core import event
from meshseg._jit import njit

compiled = []


class Listener(event.Listener):
    def on_start(self, ev):
        d = ev.data["dispatcher"]
        compiled.append((d.py_func.__qualname__, str(tuple(ev.data["args"]))))

    def on_end(self, ev):
        pass


event.register("numba:compile", Listener())


@njit(cache=False, helper=True)
def grid(n, k):
    return np.full((n, 3), k, np.int16)


@njit(cache=False, helper=True)
def at(a, i):
    return a[i, 0] + i


@njit(cache=False)
def entry(idx):
    g = grid(4, 7)
    h = np.full((idx.size, 3), 2, np.int16)
    s = 0
    for i in range(idx.size):
        s += at(g, idx[i]) + at(h, i) + at(g, 1)
    return s


assert entry(np.array([0, 3], np.int32)) == (7 + 0 + 7 + 3) + (2 + 0 + 2 + 1) + 2 * (7 + 1)
print(sum(name.endswith("full") for name, _ in compiled), sum(name == "at" for name, _ in compiled))
"""


def test_numba_functions_and_helpers_compile_once_per_run(tmp_path):
    """`np.full` used by a helper and by a kernel compiles once; ``at`` once for int32 and int64 indices."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), MESHSEG_COMPILE_HELPER="0")
    done = subprocess.run([sys.executable, "-c", _ONCE], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["1", "1"]
