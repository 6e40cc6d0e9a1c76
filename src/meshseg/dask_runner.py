"""Run a batch's files on ``dask.distributed``: slots, warm-up, timeouts, crashes.

The coordinator (`run_jobs`) hands each thread of a worker the file it
runs and one more that waits there (`PREFETCH`), pinning each task to that
worker (``workers=[address]``, ``allow_other_workers=False``); a worker
runs its tasks in the order it got them. The coordinator therefore knows at
every moment which file each worker runs and since when, which gives three
things no task retry can:

* a **timeout** counts from the moment the file's thread was free for it
  (handed to an idle thread, or the end of the file before it, as the
  coordinator sees it); a file past it gets a ``timeout`` record, its task
  is cancelled and its worker restarted through its nanny
  (``Client.restart_workers``; a worker without a nanny is ended instead);
* a **crash** (segfault, out of memory, killed) is seen either as the
  task's ``KilledWorker`` (a local cluster is started with
  ``distributed.scheduler.allowed-failures`` = 0, so one death is one
  failure) or, on any scheduler, as the worker leaving the cluster while it
  held the file: the file gets a ``crashed`` record and is never retried
  on another worker; files that were only waiting on that worker, or
  sharing the restarted worker of a timeout, go back to the queue;
* **memory**: a worker gets another file only while the estimated peaks of
  the files it holds (about 400 B per triangle, `estimate_peak_bytes`) stay
  within 80 % of its memory limit; a file larger than that runs alone.

**Compiled kernels.** Before a worker gets files it runs `warm_up`: the
whole per-file path (read, segment, write, with the batch's options) on a
small built-in mesh. Every worker warms up as soon as it joins. On a
machine with an empty numba cache the kernels are still compiled once:
numba's cache (``NUMBA_CACHE_DIR``, or ``__pycache__`` beside the package)
is shared by every process of the machine, and `meshseg._jit` compiles a
kernel under a file lock, so a worker that needs a kernel another worker
is compiling waits for it and loads it from the cache. Warming up one
worker alone first would leave the others idle for the seconds a warm-up
takes even when the cache is full. Each record's ``compiled`` field
counts the kernels its file compiled (0 when the warm-up covered them).
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import sys
import tempfile
import threading
import time
import uuid

from .output_set import file_digest

__all__ = ["Job", "run_jobs", "run_file", "warm_up", "estimate_peak_bytes", "file_digest"]

#: Peak memory of segmenting a mesh, bytes per triangle (measured, rounded up).
BYTES_PER_TRIANGLE = 400
#: Share of a worker's memory limit that the files it holds may use.
MEMORY_SHARE = 0.8
#: Files handed to a worker beyond one per thread, waiting there for a free thread, so
#: that a thread never idles while its next file travels from the coordinator.
PREFETCH = 1
#: A batch gives up when its cluster has had no worker for this long.
NO_WORKERS_SECONDS = 900
DIED = "the worker {} died while processing this file (crash, out of memory or killed)"
#: How many times a warm-up may lose its worker before the batch gives up.
WARM_UP_DEATHS = 3


# ----------------------------------------------------------------------------
# worker side


def _compile_count():
    """Kernels this process compiled so far (numba cache misses of meshseg's dispatchers)."""
    try:
        from numba.core.dispatcher import Dispatcher
    except ImportError:  # pragma: no cover - numba is a dependency
        return 0
    n = 0
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "meshseg" or name.startswith("meshseg.")):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, Dispatcher):
                n += sum(value.stats.cache_misses.values())
    return n


def _namespace(options, path, outdir, force):
    ns = argparse.Namespace(**options)
    ns.input, ns.outdir, ns.force, ns.quiet = path, outdir, force, True
    return ns


def run_file(options, path, outdir, force):
    """Segment one file as ``meshseg segment`` would; runs on a worker.

    Never raises for a bad file: returns a dict with ``status`` ``ok`` or
    ``error`` (and ``error``, the one-line message), ``size``, ``sha256``,
    ``triangles``, ``regions``, ``n_regions``, ``written`` (absolute
    paths), ``seconds``, ``compiled`` and ``pid``.
    """
    from . import cli, cli_commands
    from .io import ReadError

    t0 = time.perf_counter()
    before = _compile_count()
    out = {"pid": os.getpid(), "size": None, "sha256": None}
    try:
        out["size"], out["sha256"] = file_digest(path)
    except OSError:
        pass  # read_mesh names the problem below
    try:
        seg, written, _ = cli_commands._segment_and_write(_namespace(options, path, outdir, force), cli._Status(False))
        out.update(
            status="ok", error=None, triangles=int(seg.n_faces),
            regions={k: int(v) for k, v in seg.stage_region_counts.items()},
            n_regions=int(seg.n_regions), written=[os.path.abspath(p) for p in written],
        )
    except (ReadError, cli.CommandError, ValueError, TypeError) as exc:
        out.update(status="error", error=" ".join(str(exc).split()))
    except OSError as exc:
        where = exc.filename if exc.filename is not None else "output"
        out.update(status="error", error=f"{where}: {exc.strerror or exc}")
    except MemoryError:
        out.update(status="error", error=f"{path}: out of memory")
    except Exception as exc:  # a bug: one line, the batch goes on
        out.update(status="error", error=f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())}")
    out["seconds"] = time.perf_counter() - t0
    out["compiled"] = _compile_count() - before
    return out


def _write_off(path, vertices, faces):
    with open(path, "w", encoding="ascii") as fh:
        fh.write(f"OFF\n{len(vertices)} {len(faces)} 0\n")
        fh.writelines(f"{x!r} {y!r} {z!r}\n" for x, y, z in vertices.tolist())
        fh.writelines(f"3 {a} {b} {c}\n" for a, b, c in faces.tolist())


def warm_up_mesh():
    """``(vertices, faces)`` that take the per-file path through its data-dependent kernels.

    The paper's noisy icosahedron (5,120 triangles), the bundled CAD part
    beside it, and a few faces of the kinds that switch code paths on: a
    repeated index, three collinear corners, a duplicate, a non-manifold fin
    and an isolated triangle.
    """
    import numpy as np

    from . import demo
    from .io import read_mesh

    v1, f1 = demo.noisy_icosahedron()
    cad = read_mesh(demo.bundled_model_path())
    v2 = cad.vertices - cad.vertices.min(axis=0) + v1.max(axis=0) + 1.0
    v = np.concatenate([v1, v2])
    f = np.concatenate([f1, cad.faces + len(v1)])
    a, b, c = (int(x) for x in f1[0])
    n = len(v)
    extra_v = [0.5 * (v[a] + v[b]), v[a] + 3.0 * (v[c] - v[a]), v.min(axis=0) - 5.0,
               v.min(axis=0) - [4.0, 5.0, 5.0], v.min(axis=0) - [5.0, 4.0, 5.0]]
    extra_f = [[a, a, b], [a, n, b], [a, b, c], [a, b, n + 1], [n + 2, n + 3, n + 4]]
    return np.concatenate([v, np.array(extra_v)]), np.concatenate([f, np.array(extra_f)])


def warm_up(options):
    """Load (or compile, once) every kernel a file of the batch needs; runs on a worker.

    Runs `run_file`'s path with the batch's `options` on `warm_up_mesh`
    in a temporary folder. Raises what the
    options cause (a ``ValueError`` for a bad parameter), so a batch whose
    every file would fail stops before it starts. Returns ``{pid,
    compiled, seconds, memory_limit}``.
    """
    from . import cli, cli_commands

    t0 = time.perf_counter()
    before = _compile_count()
    key = repr(sorted(options.items()))
    tmp = tempfile.mkdtemp(prefix="meshseg-warm-up-")
    try:
        if key in _WARMED:  # this process ran these options' kernels already
            return _warm_info(before, t0)
        path = os.path.join(tmp, "warm_up.off")
        _write_off(path, *warm_up_mesh())
        cli_commands._segment_and_write(_namespace(options, path, os.path.join(tmp, "out"), True), cli._Status(False))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    _WARMED.add(key)
    return _warm_info(before, t0)


_WARMED = set()


def _warm_info(before, t0):
    limit = 0
    try:
        from distributed import get_worker

        limit = int(get_worker().memory_manager.memory_limit or 0)
    except (ImportError, ValueError, AttributeError):
        pass
    return {"pid": os.getpid(), "compiled": _compile_count() - before,
            "seconds": time.perf_counter() - t0, "memory_limit": limit}


# ----------------------------------------------------------------------------
# memory estimate


def estimate_triangles(path, size):
    """A cheap upper-ish estimate of a file's triangle count from its header or size."""
    suffix = os.path.splitext(path)[1].lower()
    try:
        with open(path, "rb") as fh:
            head = fh.read(1 << 16)
    except OSError:
        return 0
    if suffix == ".stl":
        if size >= 84:
            n = int.from_bytes(head[80:84], "little")
            if 84 + 50 * n == size:
                return n
        return size // 200  # ASCII: a facet is 7 lines, 200-260 bytes
    if suffix == ".ply":
        for line in head.split(b"end_header")[0].splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[0] == b"element" and parts[1] == b"face" and parts[2].isdigit():
                return 2 * int(parts[2])  # quads are two triangles
        return size // 15
    if suffix == ".off":
        lines = [ln.split(b"#")[0].split() for ln in head.splitlines()]
        lines = [ln for ln in lines if ln]
        if lines and lines[0][0].endswith(b"OFF"):
            counts = lines[0][1:] if len(lines[0]) > 1 else (lines[1] if len(lines) > 1 else [])
            if len(counts) >= 2 and counts[1].isdigit():
                return 2 * int(counts[1])
        return size // 20
    return size // 18  # OBJ (~35 B a triangle), GLB (~18 B), anything else


def estimate_peak_bytes(path, size):
    """The peak memory of segmenting `path`: ``BYTES_PER_TRIANGLE`` per triangle plus the file."""
    return BYTES_PER_TRIANGLE * estimate_triangles(path, size) + int(size)


# ----------------------------------------------------------------------------
# coordinator side


class Job:
    """One file to run: where it is, where its outputs go, and its memory estimate."""

    __slots__ = ("path", "outdir", "force", "peak", "name")

    def __init__(self, path, outdir, force, peak, name):
        self.path, self.outdir, self.force, self.peak, self.name = path, outdir, force, peak, name


class _Worker:
    def __init__(self, address, wid, nthreads, memory_limit):
        self.address, self.id, self.nthreads = address, wid, max(1, int(nthreads or 1))
        self.memory_limit = int(memory_limit or 0)
        self.state = "new"  # new -> warming -> ready; restarting after a timeout
        self.running = {}   # future key -> _Running

    def budget(self):
        return MEMORY_SHARE * self.memory_limit if self.memory_limit > 0 else float("inf")

    def held(self):
        return sum(r.job.peak for r in self.running.values())

    def promote(self, now):
        """The first `nthreads` files handed to this worker are the ones it runs: their clocks start.

        Not on a worker being restarted: it is still busy with the file that
        timed out, and the files waiting there go back to the queue.
        """
        if self.state == "restarting":
            return
        for r in list(self.running.values())[: self.nthreads]:
            if r.started is None:
                r.started = now


class _Running:
    __slots__ = ("job", "future", "worker", "started")

    def __init__(self, job, future, worker, started):
        self.job, self.future, self.worker, self.started = job, future, worker, started


def _crash_result(job, seconds, message):
    return {"status": "crashed", "error": message, "seconds": seconds}


def run_jobs(client, options, jobs, *, timeout=None, on_result, on_idle=None, poll=0.2):
    """Run `jobs` on `client`'s workers; call ``on_result(job, result, worker)`` for each.

    Every job gets exactly one `on_result` call, in the coordinating
    thread, with `run_file`'s dict or, for a file the batch could not
    finish, ``{"status": "timeout" | "crashed", "error": ..., "seconds":
    ...}``. Returns ``{"workers": how many ran files or warmed up,
    "warm_ups": [{"worker", "compiled", "seconds"}, ...]}``.
    """
    from distributed import KilledWorker, wait

    queue = collections.deque(jobs)
    workers = {}        # address -> _Worker
    running = {}        # future key -> _Running
    warming = {}        # future key -> (_Worker, future)
    restarting = set()  # worker ids being replaced after a timeout
    replacing = []      # the threads replacing them
    warm_ups = []       # {worker, compiled, seconds} of every finished warm-up
    seen_workers = set()
    warm_deaths = 0
    next_info = 0.0
    workerless_since = None

    def finish(r, result):
        running.pop(r.future.key, None)
        r.worker.running.pop(r.future.key, None)
        on_result(r.job, result, r.worker.address)

    def requeue(r):
        running.pop(r.future.key, None)
        r.worker.running.pop(r.future.key, None)
        queue.appendleft(r.job)

    def lost(w, message):
        """Worker `w` left: the files it ran crashed (unless we restarted it); the ones waiting go back."""
        if workers.get(w.address) is not w:
            return
        for r in list(w.running.values()):
            r.future.cancel()
            if w.id in restarting or r.started is None:
                requeue(r)
            else:
                finish(r, _crash_result(r.job, time.monotonic() - r.started, f"{r.job.path}: {message}"))
        for key, (ww, fut) in list(warming.items()):
            if ww is w:
                fut.cancel()
                del warming[key]
        restarting.discard(w.id)
        workers.pop(w.address, None)

    while queue or running:
        now = time.monotonic()
        # 1. results
        for r in [r for r in running.values() if r.future.done()]:
            fut = r.future
            if fut.key not in running:  # already settled with its lost worker
                continue
            if fut.status == "finished":
                finish(r, fut.result())
            elif fut.status == "error":
                exc = fut.exception()
                if r.worker.id in restarting:
                    requeue(r)
                elif isinstance(exc, KilledWorker):
                    # the worker is gone: its running files crashed, its waiting ones go back,
                    # and nothing more goes there (its replacement joins as a new worker)
                    lost(r.worker, DIED.format(r.worker.address))
                else:
                    finish(r, _crash_result(r.job, now - (r.started or now), f"{r.job.path}: task failed: "
                                            f"{type(exc).__name__}: {' '.join(str(exc).split())}"))
            else:  # cancelled by someone else: the scheduler lost it
                finish(r, _crash_result(r.job, now - (r.started or now), f"{r.job.path}: task was cancelled"))
        for w in workers.values():
            w.promote(now)
        for key, (w, fut) in list(warming.items()):
            if not fut.done():
                continue
            del warming[key]
            if fut.status == "finished":
                info = fut.result()
                warm_ups.append({"worker": w.address, "compiled": info["compiled"],
                                 "seconds": round(info["seconds"], 3)})
                if info.get("memory_limit"):
                    w.memory_limit = info["memory_limit"]
                w.state = "ready"
            elif fut.status == "error":
                exc = fut.exception()
                if isinstance(exc, KilledWorker) or w.id in restarting:
                    warm_deaths += 1
                    if warm_deaths >= WARM_UP_DEATHS:
                        raise RuntimeError(f"workers died {warm_deaths} times while loading meshseg's kernels")
                    w.state = "new"
                else:
                    raise exc
            else:
                w.state = "new"
        # 2. the cluster's workers: gone, replaced, new
        if now >= next_info or not workers:
            info = client.scheduler_info()["workers"]
            next_info = now + 0.5
            for address, w in list(workers.items()):
                cur = info.get(address)
                if cur is None or _identity(address, cur) != w.id or cur.get("status") in ("closing", "closed"):
                    lost(w, DIED.format(address))
            for address, cur in info.items():
                if address not in workers and cur.get("status", "running") == "running":
                    wid = _identity(address, cur)
                    if wid in seen_workers:
                        continue
                    seen_workers.add(wid)
                    workers[address] = _Worker(address, wid, cur.get("nthreads"), cur.get("memory_limit"))
            if workers:
                workerless_since = None
            else:
                workerless_since = workerless_since or now
                if now - workerless_since > NO_WORKERS_SECONDS:
                    raise RuntimeError(f"the cluster has had no workers for {NO_WORKERS_SECONDS} s; "
                                       f"{len(queue) + len(running)} files were not run (rerun with --resume)")
                if on_idle is not None:
                    on_idle("waiting for workers")
        # 3. timeouts
        if timeout is not None:
            for r in [r for r in running.values() if r.started is not None and now - r.started > timeout]:
                r.future.cancel()
                w = r.worker
                finish(r, {"status": "timeout", "seconds": now - r.started,
                           "error": f"{r.job.path}: still running after the {timeout:g} s timeout; "
                           "its worker was restarted"})
                if w.id not in restarting:
                    restarting.add(w.id)
                    w.state = "restarting"
                    t = threading.Thread(target=_replace_worker, args=(client, w.address), daemon=True)
                    t.start()
                    replacing.append(t)
        # 4. warm-ups: every new worker at once (the compile lock makes one of them compile)
        for w in workers.values():
            if w.state != "new":
                continue
            fut = client.submit(warm_up, options, key=f"meshseg-warm-up-{uuid.uuid4().hex}",
                                workers=[w.address], allow_other_workers=False, pure=False)
            warming[fut.key] = (w, fut)
            w.state = "warming"
        # 5. hand out files
        for w in workers.values():
            while queue and w.state == "ready" and len(w.running) < (1 + PREFETCH) * w.nthreads:
                job = _take(queue, w)
                if job is None:
                    break
                fut = client.submit(run_file, options, job.path, job.outdir, job.force,
                                    key=f"meshseg-file-{job.name}-{uuid.uuid4().hex[:12]}",
                                    workers=[w.address], allow_other_workers=False, pure=False)
                r = _Running(job, fut, w, None)
                running[fut.key] = r
                w.running[fut.key] = r
            w.promote(time.monotonic())
        # 6. wait for something to happen
        futures = [r.future for r in running.values()] + [f for _, f in warming.values()]
        if futures:
            try:
                wait(futures, timeout=poll, return_when="FIRST_COMPLETED")
            except TimeoutError:
                pass
        else:
            time.sleep(poll)
    for _, fut in warming.values():  # a warm-up the batch no longer needs
        fut.cancel()
    for t in replacing:  # leave the cluster whole
        t.join()
    return {"workers": len({u["worker"] for u in warm_ups}), "warm_ups": warm_ups}


def _identity(address, info):
    """What tells one worker process from its replacement: the scheduler's ``id`` is
    only the worker's name (a restarted worker keeps it), so the address and the
    worker's own scratch folder, which every new worker process makes afresh."""
    return (address, info.get("local_directory"))


def _take(queue, w, scan=64):
    """The first queued job (of the next `scan`) that fits in `w`'s memory; any one if `w` is idle."""
    if not w.running:
        return queue.popleft()
    room = w.budget() - w.held()
    for i in range(min(scan, len(queue))):
        if queue[i].peak <= room:
            job = queue[i]
            del queue[i]
            return job
    return None


def _replace_worker(client, address):
    """Restart `address` through its nanny; end it when it has none."""
    try:
        status = client.restart_workers([address], timeout=120, raise_for_error=False)
        if status.get(address) in ("OK", "removed"):
            return
    except Exception:
        pass
    try:
        client.run(os._exit, 1, workers=[address], wait=False)
    except Exception:
        pass
