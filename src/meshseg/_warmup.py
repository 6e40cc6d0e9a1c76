"""The first run: a second process compiles the later stages' kernels meanwhile.

With an empty kernel cache, `meshseg.segment` spends most of its first
call compiling, one kernel after the other, on one core. When the cache
does not yet hold the last kernel a run needs, `start` launches one
helper process (``python -m meshseg._warmup``) that compiles the kernels
of `KERNELS` that the run will need into the same file cache: stage 2
first (the caller reaches it only after the topology and stage 1), then
**from the end of the pipeline backwards** (numba's cache is file based and
safe between processes), while the calling process compiles from the
front. When the caller reaches a kernel the helper has finished, it loads
it from the cache, and when it needs a kernel the helper is compiling at
that moment it waits for it (`meshseg._jit` serialises compiling a kernel
between processes with a file lock); the helper stops at the first kernel
it finds cached or being compiled (the two met), when its parent is gone,
or when its list is done.
The kernels and the results are exactly those of a run without the
helper: the helper compiles the very signatures the run uses (a test
checks `KERNELS` against the signatures a run compiles).

The helper is not started when the cache is warm, when no cache can be
written (`meshseg._jit.cache_available`), when ``MESHSEG_COMPILE_HELPER=0``
is set in the environment, or when the machine has a single CPU.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import threading

__all__ = ["KERNELS", "start", "compile_backwards"]

# (group, module, kernel, argument types) of every kernel a run calls from
# Python, in the order a run calls them (``meshseg demo``: all but
# "surfaces"). Groups: "reading"
# (`meshseg.read_mesh`), "common" (every `segment`), the three stages,
# "surfaces" (surface merging, `segment(surfaces=True)`, and
# `fit_surfaces`), "statistics" (`meshseg.stats.mesh_statistics`, the
# command line's report), "pictures" (``.html`` and ``.png`` outputs).
KERNELS = (
    ("reading", "geometry", "bounding_box", "float64[:, ::1]"),
    ("reading", "io", "_union_cells", "float64[:, ::1]"),
    ("common", "geometry", "_face_geometry", "float64[:, ::1], int64[:, ::1], float64"),
    ("common", "adjacency", "_topology_arrays", "int64[:, ::1], int64"),
    ("triangle_merging", "triangle_merging", "_candidates", "float64[:, ::1], bool[::1], int32[:, ::1], float64, boolean"),
    ("triangle_merging", "triangle_merging", "_order_keys", "float64[::1]"),
    ("triangle_merging", "triangle_merging", "_sorted_pairs", "int32[:, ::1], uint64[::1], int64, int64, float64[::1]"),
    ("triangle_merging", "shape_constraint", "_init_records", "float64[:, ::1], int32[::1], int32[::1], float64[:, :], int32[:, :]"),
    ("triangle_merging", "shape_constraint", "_lsc_kernel", "float64[:, ::1], int32[:, ::1], float64, float64, boolean, boolean, int64, int64, boolean, int32[::1], int32[::1], float64[:, :], int32[:, :], float64[:, ::1], int64"),
    ("common", "labels", "_relabel_dense", "int64[::1], int64"),
    ("surfaces", "surface_batch", "_face_setup", "float64[:, ::1], int64[:, ::1]"),
    ("surfaces", "surface_batch", "_gather_kernel", "int64[:, ::1], int64[::1], int64[::1], float64[::1], float64[::1], float64[:, ::1], int64[::1]"),
    ("surfaces", "surface_batch", "region_setup", "int64[::1], float64[::1], float64[::1], float64[::1]"),
    ("surfaces", "surface_measures", "_sums_many", "int64[::1], float64[:, ::1], float64[:, ::1], int64[::1], float64[::1], float64[:, ::1], int64[:, ::1], int64[::1], int64[::1], int64[::1], float64[:, ::1], float64[::1], bool[::1]"),
    ("surfaces", "surface_fit_kernels", "_frame", "float64[:, ::1], float64[::1]"),
    ("surfaces", "surface_fit_kernels", "_plane", "float64[:, ::1], float64[::1], float64[:, ::1], float64"),
    ("surfaces", "surface_fit_kernels", "_cylinder", "float64[:, ::1], float64[::1], float64[:, ::1], float64, float64"),
    ("surfaces", "surface_fit_kernels", "_cone", "float64[:, ::1], float64[::1], float64[:, ::1], float64, float64"),
    ("surfaces", "surface_fit_kernels", "_sphere", "float64[:, ::1], float64[::1], float64[:, ::1], float64, float64"),
    ("surfaces", "surface_fit_kernels", "_torus", "float64[:, ::1], float64[::1], float64[:, ::1], float64, float64"),
    ("region_merging", "region_merging", "_region_pairs", "int64, int64[::1], int32[:, ::1]"),
    ("region_merging", "region_merging", "_greedy", "int64, int64[::1], float64[:, ::1], float64[::1], float64[::1], int64[:, ::1], boolean, float64, float64, boolean"),
    ("region_merging", "region_merging", "_replay_labels", "int64, int64[:, ::1], int64[::1]"),
    ("boundary_trimming", "boundary_trimming", "_compact_kernel", "int64[::1], int64"),
    ("boundary_trimming", "boundary_trimming", "_prepare", "float64[:, ::1], int32[:, ::1], int32[::1], int32[::1]"),
    ("boundary_trimming", "region_noise", "_corner_sums", "float64[:, ::1], int64[:, ::1]"),
    ("boundary_trimming", "boundary_network", "_classify", "int64[::1], int32[:, ::1], int32[::1], int32[::1], int32[::1], int32[::1], int64[::1], boolean, bool[::1], bool[::1], int64[::1], bool[::1], bool[::1], bool[::1], int64[::1], int64[::1]"),
    ("boundary_trimming", "boundary_network", "_trace_chains", "int32[:, ::1], int32[::1], int32[::1], int64[::1], bool[::1], int64[::1], bool[::1], int64[::1], int32[::1], int32[::1], int64[::1], int64, bool[::1]"),
    ("boundary_trimming", "boundary_network", "_extract", "float64[:, ::1], int64[::1], int64[::1], bool[::1], bool[::1], int64[::1], int64[:, ::1], float64"),
    ("boundary_trimming", "trimming_pass", "_chain_preds", "int64[::1], int64[::1], bool[::1], int64[:, :, ::1]"),
    ("boundary_trimming", "boundary_trimming", "_group_faces", "int64[::1], int64"),
    ("boundary_trimming", "region_noise", "_face_states", "int64[::1], float64[:, ::1], int32[:, ::1], int32[::1], int32[::1], float64[:, ::1], bool[::1], float64"),
    ("boundary_trimming", "region_noise", "_noise_kernel", "int64[::1], int8[::1], int64"),
    ("boundary_trimming", "region_noise", "_region_normals_kernel", "int64[::1], float64[:, ::1], float64[::1], int64"),
    ("boundary_trimming", "trimming_pass", "_trim_pass", "int8[::1], float64[:, ::1], float64[:, ::1], int64[:, ::1], int64[::1], int32[:, ::1], int32[::1], int32[::1], int64[::1], int32[::1], int32[::1], float64[::1], int32[:, ::1], int64[::1], int64[::1], int64[::1], int64[:, ::1], bool[::1], bool[::1], int64[:, :, ::1], int64[::1], int64[::1], bool[::1], bool[::1], int64[::1], int64[::1], int64, float64, bool[::1], int64[::1], int32[::1], int32[::1], int32[::1], int64[::1], int64[::1], int64[::1], int64[::1], int64[::1], int64[::1], int32[::1], int32[::1], int64[::1], int64[::1], float64[::1], int64[:, ::1], float64[::1], int64[::1], int32[:, :, ::1], int32[:, ::1], int32[::1], int64[::1], int64[::1], bool[::1], int64[:, ::1], bool[::1], int64[::1], int32[:, :, ::1]"),
    ("boundary_trimming", "region_noise", "_stale_regions", "bool[::1], int32[::1], int32[::1], int64[::1], int64"),
    ("boundary_trimming", "region_noise", "_refresh_states", "bool[::1], int32[::1], int32[::1], int8[::1], int64[::1], float64[:, ::1], int32[:, ::1], int32[::1], int32[::1], float64[:, ::1], bool[::1], float64"),
    ("boundary_trimming", "boundary_trimming", "_candidate_edges", "int64[::1], bool[::1], int64[::1], int32[::1], int64"),
    ("boundary_trimming", "region_noise", "_update_region_stats", "bool[::1], int64[::1], int64[::1], int64[::1], float64[:, ::1], float64[::1], int8[::1], int8[::1], float64[:, ::1]"),
    ("common", "labels", "_split_kernel", "int64[::1], int32[:, ::1]"),
    ("common", "pipeline", "_oriented_statistics", "float64[:, ::1], float64[::1], bool[::1], int64[::1], int64"),
    ("statistics", "stats", "_summary", "float64[:, ::1], int64[:, ::1], int32[:, ::1], int32[::1], int32[:, ::1], int32[::1], int32[::1], int32[:, ::1]"),
    ("pictures", "boundary_network", "_vertex_adjacency", "int32[:, ::1], int64"),
    ("pictures", "html_viewer", "_encode_triangles", "int64[::1], int64"),
    ("pictures", "render", "_raster", "float64[::1], float64[::1], float64[::1], int64[:, ::1], int64, int64"),
    ("pictures", "render", "_lines", "uint8[:, :, ::1], float64[:, ::1], float64[::1], float64[::1], float64[::1], int64[:, ::1], float64, int64, uint8[::1]"),
)

_started = {"done": False}
_lock = threading.Lock()


def _dispatcher(module, name):
    try:
        mod = importlib.import_module(f"meshseg.{module}")
    except ImportError:
        return None
    return getattr(mod, name, None)


def argument_types(signature):
    """The tuple of numba types a `KERNELS` signature string names."""
    from numba.core import sigutils

    args, _ = sigutils.normalize_signature(f"({signature},)")
    return tuple(args)


def _is_cached(dispatcher, signature):
    """Whether numba's file cache holds `dispatcher` for `signature` (no loading)."""
    try:
        args = argument_types(signature)
        cache = dispatcher._cache
        index = cache._cache_file._load_index()
        key = cache._index_key(args, dispatcher.targetctx.codegen())
        return key in index
    except Exception:  # numba internals moved: assume cold, the helper then checks itself
        return False


def _busy(dispatcher):
    """Whether another process holds the compile lock of `dispatcher` now."""
    try:
        import fcntl

        from ._jit import lock_path

        fd = os.open(lock_path(dispatcher), os.O_RDWR | os.O_CREAT, 0o666)
    except Exception:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def start(groups):
    """Launch the helper for `groups` (see `KERNELS`) once per process, when useful."""
    with _lock:
        if _started["done"]:
            return None
        _started["done"] = True
    if os.environ.get("MESHSEG_COMPILE_HELPER", "1") == "0" or (os.cpu_count() or 1) < 2:
        return None
    from ._jit import cache_available

    if not cache_available():
        return None
    wanted = [k for k in KERNELS if k[0] in groups]
    last = next((k for k in reversed(wanted) if _dispatcher(k[1], k[2]) is not None), None)
    if last is None or _is_cached(_dispatcher(last[1], last[2]), last[3]):
        return None
    cmd = [sys.executable, "-m", "meshseg._warmup", str(os.getpid()), ",".join(sorted(set(groups)))]
    # the helper imports this very package, wherever it was imported from
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p))
    try:
        proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            close_fds=True, start_new_session=True, env=env,
        )
    except OSError:
        return None
    _started["proc"] = proc
    # reaped by a thread, so that it never lingers as a zombie
    threading.Thread(target=proc.wait, daemon=True).start()
    return proc


#: The helper's head start: stage 2, which the caller reaches only after
#: the topology and stage 1; then the rest from the end backwards.
HEAD_START = ("region_merging",)


def compile_backwards(groups, parent=None):
    """Compile the kernels of `groups`: `HEAD_START` first, then the rest from the last backwards.

    A head-start kernel that is cached or being compiled is skipped; in the
    backward part the first such kernel ends the work (the caller got there).
    """
    head = [k for k in KERNELS if k[0] in HEAD_START]
    tail = [k for k in reversed(KERNELS) if k[0] not in HEAD_START]
    done = []
    for i, (group, module, name, signature) in enumerate(head + tail):
        if group not in groups:
            continue
        if parent is not None and os.getppid() != parent:
            break
        dispatcher = _dispatcher(module, name)
        if dispatcher is None:
            continue
        if _is_cached(dispatcher, signature) or _busy(dispatcher):
            if i < len(head):
                continue
            break  # the calling process got here first
        try:
            dispatcher.compile(argument_types(signature))
        except Exception:  # a stale entry: the caller compiles what it needs itself
            continue
        done.append(name)
    return done


def _main(argv):
    parent = int(argv[0])
    groups = set(argv[1].split(","))
    import warnings

    warnings.simplefilter("ignore")
    done = compile_backwards(groups, parent)
    report = os.environ.get("MESHSEG_COMPILE_HELPER_REPORT")
    if report:  # benchmarks/bench_cold_start.py: what the helper compiled, in CPU seconds
        import json
        import time

        with open(report, "w", encoding="utf-8") as fh:
            json.dump({"compiled": done, "cpu": time.process_time()}, fh)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
