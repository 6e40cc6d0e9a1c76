"""Batches: segment every mesh file of folders, patterns or lists, on Dask.

`batch` (``meshseg.batch``, and ``meshseg batch``) finds the input files,
plans which to run (``resume`` skips the done ones), runs them on a
``dask.distributed`` cluster through `meshseg.dask_runner`, appends one
ledger record per file as results arrive (`meshseg.ledger`) and ends with a
summary.

**Inputs and outputs.** An input is a file (always taken, whatever its
suffix: an unreadable one gets an ``error`` record), a folder (searched
recursively for the suffixes `read_mesh` reads) or a glob pattern (``**``
spans folders; matches are filtered by suffix, matched folders are
searched). Each input has a root: the folder itself, a file's folder, or a
pattern's folder before its first wildcard. A file's outputs go to
``OUTDIR/<its folder relative to the common folder of all roots>/``, named
as ``meshseg segment`` names them, so ``a/part.stl`` and ``b/part.stl``
never collide. Two inputs whose outputs would still share names (``x.stl``
and ``x.obj`` in one folder) are both kept in the ledger: the first in
sorted order runs, the others get an ``error`` record naming it. Files
inside OUTDIR are never taken from folders or patterns, and a file reached
twice is taken once.

**Resume.** With ``resume=True`` an input is skipped when the ledger's last
record for its path is ``ok`` with the same content hash (sha256), the same
parameters and meshseg version, and all its outputs exist; the others run
again, overwriting what an interrupted run left. Before anything runs the
ledger is rewritten (atomically) with only the records it keeps: those of
the skipped files and of paths outside this batch. So at any moment the
ledger holds at most one record per path, and when a run ends (however
often it was killed and resumed before) exactly one per input.
"""

from __future__ import annotations

import datetime
import glob
import json
import os
import sys
import time

from .ledger import LEDGER_NAME, SUMMARY_NAME, Ledger, last_records, read_ledger

__all__ = ["batch", "discover", "local_cluster", "segment_options"]

#: Namespace fields that are not segment parameters (the command's own).
_NOT_PARAMETERS = frozenset({
    "input", "outdir", "force", "quiet", "debug", "handler", "command",
    "jobs", "scheduler", "timeout", "resume",
})
SLOWEST = 10
FAILED_LISTED = 100


# ----------------------------------------------------------------------------
# inputs


def discover(inputs, outdir=None):
    """The input files of a batch: ``[(absolute path, output subfolder)]``, sorted.

    Raises
    ------
    meshseg.cli.CommandError
        For an input that names nothing, or when no mesh file is found.
    """
    from .cli import CommandError
    from .io import SUFFIXES

    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    skip = os.path.realpath(outdir) if outdir is not None else None
    found, roots, seen = [], [], set()

    def add(path):
        real = os.path.realpath(path)
        if real not in seen:
            seen.add(real)
            found.append(os.path.abspath(path))

    def walk(top):
        for here, dirs, files in os.walk(top):
            dirs[:] = sorted(d for d in dirs if os.path.realpath(os.path.join(here, d)) != skip)
            for name in sorted(files):
                if os.path.splitext(name)[1].lower() in SUFFIXES:
                    add(os.path.join(here, name))

    def inside_outdir(path):
        real = os.path.realpath(path)
        return skip is not None and (real == skip or real.startswith(skip + os.sep))

    for arg in inputs:
        arg = os.fspath(arg)
        if glob.has_magic(arg):
            matches = sorted(glob.glob(arg, recursive=True))
            if not matches:
                raise CommandError(f"{arg}: no file or folder matches this pattern")
            roots.append(_pattern_root(arg))
            for m in matches:
                if inside_outdir(m):
                    continue
                if os.path.isdir(m):
                    walk(m)
                elif os.path.splitext(m)[1].lower() in SUFFIXES:
                    add(m)
        elif os.path.isdir(arg):
            roots.append(arg)
            if not inside_outdir(arg):
                walk(arg)
        elif os.path.exists(arg):
            roots.append(os.path.dirname(arg) or ".")
            add(arg)
        else:
            raise CommandError(f"{arg}: no such file or folder")
    if not found:
        raise CommandError(f"no mesh files ({', '.join(SUFFIXES)}) found in {', '.join(map(os.fspath, inputs))}")
    common = os.path.commonpath([os.path.abspath(r) for r in roots])
    return sorted((p, os.path.dirname(os.path.relpath(p, common))) for p in found)


def _pattern_root(pattern):
    parts = []
    for part in pattern.replace(os.sep, "/").split("/"):
        if glob.has_magic(part):
            break
        parts.append(part)
    root = "/".join(parts)
    return root if root else ("/" if pattern.startswith("/") else ".")


# ----------------------------------------------------------------------------
# options


def segment_options(**overrides):
    """The segment options of a batch: ``meshseg segment``'s defaults with `overrides`.

    Keys are the command's option names with ``_`` for ``-`` (its argparse
    destinations: ``tri_angle``, ``lsc``, ``region_angle``, ``formats``,
    ``stages``, ...); ``formats`` also takes ``"seg,ply"`` or a list of names.
    """
    from .cli import _formats, _resolve_segment_args, build_parser

    ns = build_parser().parse_args(["segment", "INPUT"])
    _resolve_segment_args(ns)  # the defaults as values (not the parser's markers)
    options = {k: v for k, v in vars(ns).items() if k not in _NOT_PARAMETERS}
    for key, value in overrides.items():
        if key not in options:
            raise TypeError(f"unknown segment option {key!r} (choose from {', '.join(sorted(options))})")
        if key == "formats" and value is not None:
            text = value if isinstance(value, str) else ",".join(value)
            try:
                value = [_formats(text)]
            except Exception as exc:  # argparse.ArgumentTypeError
                raise ValueError(f"`formats`: {exc}") from None
        options[key] = value
    return options


def _parameters(options):
    from .cli import DEFAULT_FORMATS, _dedupe

    out = {k: v for k, v in sorted(options.items()) if k not in _NOT_PARAMETERS}
    if "formats" in out:
        out["formats"] = _dedupe(f for g in (out["formats"] or [DEFAULT_FORMATS]) for f in g)
    return json.loads(json.dumps(out))  # plain JSON values, as read back from the ledger


# ----------------------------------------------------------------------------
# the batch


def batch(inputs, outdir, *, client=None, workers=None, scheduler=None, timeout=None,
          resume=False, force=False, progress=False, **options):
    """Segment every mesh file of `inputs` into `outdir`, on a Dask cluster.

    Parameters
    ----------
    inputs : str, os.PathLike or list of them
        Files, folders (searched recursively) or glob patterns.
    outdir : str or os.PathLike
        Receives each file's outputs under its relative folder, the ledger
        ``meshseg-batch.jsonl`` and the summary ``meshseg-batch-summary.json``.
    client : distributed.Client, optional
        Run on this client's cluster (left open). Default: a local cluster
        of `workers` single-threaded worker processes, closed at the end.
    workers : int, optional
        Workers of the local cluster (default: the cores this process may use).
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:port``) instead.
    timeout : float, optional
        Seconds a file may take; past it: a ``timeout`` record and the worker restarted.
    resume : bool
        Skip files whose ``ok`` record still holds (see the module notes).
    force : bool
        Start a new ledger over an existing one and overwrite outputs.
    progress : bool
        Show a progress bar on stderr.
    **options
        Segment options, as in `segment_options` (``tri_angle=25``, ``lsc=False``,
        ``formats="seg,json"``, ``stages=True``, ...).

    Returns
    -------
    dict
        The summary, also written to ``outdir/meshseg-batch-summary.json``:
        ``files``, ``ok``, ``error``, ``timeout``, ``crashed``, ``resumed``,
        ``triangles``, ``seconds``, ``triangles_per_second``, ``workers``,
        ``warm_ups`` (per worker: kernels ``compiled`` and ``seconds``),
        ``slowest``, ``failed``, ``ledger``, ``summary``, ``parameters``, ``version``.

    Raises
    ------
    meshseg.cli.CommandError
        For inputs that name nothing, an unusable `outdir`, or an existing
        ledger without `resume` or `force`.
    ValueError, TypeError
        For bad options (checked by the warm-up before any file runs).
    """
    return _run(inputs, outdir, segment_options(**options), client=client, workers=workers,
                scheduler=scheduler, timeout=timeout, resume=resume, force=force, progress=progress)


def _run(inputs, outdir, options, *, client, workers, scheduler, timeout, resume, force, progress):
    from . import __version__
    from .cli import CommandError, _prepare_outdir, _stem
    from .dask_runner import Job, estimate_peak_bytes, file_digest

    if timeout is not None and not timeout > 0:
        raise ValueError(f"`timeout` must be > 0 seconds, got {timeout}")
    outdir = os.path.abspath(_prepare_outdir(os.fspath(outdir)))
    files = discover(inputs, outdir)
    ledger_path = os.path.join(outdir, LEDGER_NAME)
    if os.path.exists(ledger_path) and not (resume or force):
        raise CommandError(f"{ledger_path}: a batch ledger is already there (use --resume to "
                           "finish that batch, or --force to start a new one)")
    parameters = _parameters(options)
    base = {"parameters": parameters, "version": __version__}
    previous = last_records(read_ledger(ledger_path)) if resume else {}
    ours = {p for p, _ in files}
    keep = [rec for path, rec in previous.items() if path not in ours]
    counts = dict.fromkeys(("ok", "error", "timeout", "crashed"), 0)
    resumed, early, jobs, owners = [], [], [], {}
    for path, sub in files:
        target = os.path.join(outdir, sub)
        name = (os.path.normcase(target), _stem(path))
        if name in owners:
            early.append(_record(base, path, outdir, {
                "status": "error", "seconds": 0.0,
                "error": f"{path}: its outputs would have the names of those of {owners[name]} "
                         "(same folder and stem); rename one of them"}, None, file_digest))
            continue
        owners[name] = path
        rec = previous.get(path)
        if rec is not None and _still_ok(rec, base, outdir, path, file_digest):
            resumed.append(rec)
            continue
        try:
            size = os.path.getsize(path)
        except OSError:
            size = 0
        jobs.append(Job(path, target, bool(force or resume), estimate_peak_bytes(path, size),
                        os.path.join(sub, os.path.basename(path))))
    # biggest first: the long files start early and the small ones fill the gaps
    jobs.sort(key=lambda j: -j.peak)
    keep += resumed
    for rec in resumed:
        counts["ok"] += 1

    bar = _Progress(len(jobs) + len(early), enabled=progress)
    tri = [0]
    slowest, failed, ledger = [], [], []
    t0 = time.perf_counter()
    run = {"workers": 0, "warm_ups": []}

    def record(rec):
        if not ledger:  # opened at the first result: a batch that fails to start leaves no ledger
            ledger.append(Ledger.open(outdir, keep))
        ledger[0].append(rec)
        counts[rec["status"]] += 1
        tri[0] += rec.get("triangles") or 0
        slowest.append(rec)
        slowest.sort(key=lambda r: -r["seconds"])
        del slowest[SLOWEST:]
        if rec["status"] != "ok":
            failed.append({"path": rec["path"], "status": rec["status"], "error": rec["error"]})
        bar.update(rec["status"] == "ok", tri[0], time.perf_counter() - t0)

    def on_result(job, result, worker):
        record(_record(base, job.path, outdir, result, worker, file_digest))

    try:
        for rec in early:
            record(rec)
        if jobs:
            with _cluster(client, scheduler, workers) as c:
                from .dask_runner import run_jobs

                run = run_jobs(c, options, jobs, timeout=timeout, on_result=on_result)
        if not ledger:
            ledger.append(Ledger.open(outdir, keep))
    finally:
        bar.close()
        for x in ledger:
            x.close()
    seconds = time.perf_counter() - t0
    summary = {
        "files": len(files),
        **counts,
        "resumed": len(resumed),
        "triangles": tri[0],
        "seconds": round(seconds, 3),
        "triangles_per_second": round(tri[0] / seconds, 1) if seconds > 0 else 0.0,
        "workers": run["workers"],
        "warm_ups": run["warm_ups"],
        "slowest": [{"path": r["path"], "status": r["status"], "seconds": r["seconds"],
                     "triangles": r.get("triangles")} for r in slowest],
        "failed": failed[:FAILED_LISTED],
        "ledger": ledger_path,
        "summary": os.path.join(outdir, SUMMARY_NAME),
        "parameters": parameters,
        "version": __version__,
    }
    from .io import atomic_write

    with atomic_write(summary["summary"], text=True) as fh:
        json.dump(summary, fh, indent=1, ensure_ascii=True)
        fh.write("\n")
    return summary


def _still_ok(rec, base, outdir, path, file_digest):
    if rec.get("status") != "ok" or rec.get("parameters") != base["parameters"] or rec.get("version") != base["version"]:
        return False
    outputs = rec.get("outputs") or []
    if not outputs or not all(os.path.isfile(os.path.join(outdir, p)) for p in outputs):
        return False
    try:
        size, digest = file_digest(path)
    except OSError:
        return False
    return size == rec.get("size") and digest == rec.get("sha256")


def _record(base, path, outdir, result, worker, file_digest=None):
    size, digest = result.get("size"), result.get("sha256")
    if digest is None and file_digest is not None:
        try:
            size, digest = file_digest(path)
        except OSError:
            pass
    ok = result["status"] == "ok"
    return {
        "path": path,
        "size": size,
        "sha256": digest,
        **base,
        "status": result["status"],
        "error": result.get("error"),
        "triangles": result.get("triangles") if ok else None,
        "regions": result.get("regions") if ok else None,
        "n_regions": result.get("n_regions") if ok else None,
        "seconds": round(float(result.get("seconds", 0.0)), 4),
        "outputs": [os.path.relpath(p, outdir) for p in result.get("written", [])] if ok else [],
        "compiled": result.get("compiled"),
        "worker": worker,
        "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds"),
    }


def local_cluster(n_workers):
    """The local cluster of ``meshseg batch``: `n_workers` single-threaded worker processes.

    With ``distributed.scheduler.allowed-failures`` = 0 (a worker's death is
    its file's crash, never a retry elsewhere), no dashboard, and glibc's
    malloc at its defaults: Dask's nannies set ``MALLOC_TRIM_THRESHOLD_`` =
    65536 for their workers, which turns off glibc's adaptive mmap
    threshold, so every array over 128 KiB is mapped and zeroed afresh;
    segmenting takes 35-50 % longer that way (benchmarks/RESULTS.md).
    """
    import dask
    from distributed import LocalCluster

    config = {
        "distributed.scheduler.allowed-failures": 0,
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    }
    with dask.config.set(config):
        # no dashboard, and the scheduler's HTTP endpoints on a free port (not 8787,
        # which another cluster may hold)
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", scheduler_kwargs={"dashboard": False},
                            silence_logs=40)


class _cluster:
    """The client to run on: the given one, one at `scheduler`, or a new local cluster."""

    def __init__(self, client, scheduler, workers):
        self.client, self.scheduler, self.workers = client, scheduler, workers
        self._own = []

    def __enter__(self):
        if self.client is not None:
            return self.client
        from distributed import Client

        if self.scheduler is not None:
            c = Client(self.scheduler, timeout=60)
            self._own = [c]
            return c
        cluster = local_cluster(self.workers or _cores())
        c = Client(cluster)
        self._own = [c, cluster]
        return c

    def __exit__(self, *exc):
        for x in self._own:
            try:
                x.close()
            except Exception:
                pass


def _cores():
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class _Progress:
    """A tqdm bar on stderr: files done, failed, triangles per second."""

    def __init__(self, total, enabled):
        self.failed = 0
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="file", file=sys.stderr, dynamic_ncols=True, leave=False)

    def update(self, ok, triangles, seconds):
        self.failed += not ok
        if self.bar is not None:
            rate = triangles / seconds if seconds > 0 else 0.0
            self.bar.set_postfix_str(f"failed {self.failed}, {rate:,.0f} triangles/s", refresh=False)
            self.bar.update(1)

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


# ----------------------------------------------------------------------------
# the command


def add_arguments(p):
    """Turn a parser holding ``meshseg segment``'s arguments into ``meshseg batch``'s."""
    from .cli import _whole_number

    for action in p._actions:
        if action.dest == "input":
            action.nargs = "+"
            action.help = ("mesh files, folders (searched recursively for .obj .ply .stl .off "
                           ".glb .gltf) or glob patterns (quote them; ** spans folders)")
        elif action.dest == "outdir":
            action.required, action.default = True, None
            action.help = ("directory for the outputs (each file's under its relative folder), "
                           "the ledger meshseg-batch.jsonl and the summary meshseg-batch-summary.json")
        elif action.dest == "force":
            action.help = "start a new ledger over an existing one and overwrite output files"
        elif action.dest == "quiet":
            action.help = "no progress bar on stderr (the summary stays)"
    g = p.add_argument_group("batch")
    g.add_argument("-j", "--jobs", type=_whole_number(1), default=None, metavar="N",
                   help="worker processes of the local cluster (default: the number of cores)")
    g.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on the Dask cluster at ADDRESS (tcp://host:port) instead of a local one")
    g.add_argument("--timeout", type=_seconds, default=None, metavar="SECONDS",
                   help="a file still running after SECONDS gets a 'timeout' record and its worker is restarted")
    g.add_argument("--resume", action="store_true",
                   help="skip files whose ledger record is ok with the same content, parameters "
                   "and version and whose outputs exist; run the rest")


def _seconds(text):
    import argparse
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be > 0 seconds, got {text}")
    return value


def run_command(args):
    """``meshseg batch``: run, print the summary; exit status 0 when every file is ok, else 1."""
    from .cli import _progress_enabled

    if args.jobs is not None and args.scheduler is not None:
        from .cli import CommandError

        raise CommandError("give -j/--jobs or --scheduler, not both (the scheduler's cluster has its own workers)")
    options = {k: v for k, v in vars(args).items() if k not in _NOT_PARAMETERS}
    s = _run(args.input, args.outdir, options, client=None, workers=args.jobs, scheduler=args.scheduler,
             timeout=args.timeout, resume=args.resume, force=args.force, progress=_progress_enabled(args))
    print(format_summary(s))
    return 0 if s["ok"] == s["files"] else 1


def format_summary(s):
    """The summary as a few lines of text."""
    lines = [
        f"meshseg batch: {s['files']:,} files: {s['ok']:,} ok ({s['resumed']:,} from an earlier run), "
        f"{s['error']:,} error, {s['timeout']:,} timeout, {s['crashed']:,} crashed; "
        f"{s['triangles']:,} triangles in {s['seconds']:.2f} s ({s['triangles_per_second']:,.0f} triangles/s) "
        f"on {s['workers']} worker{'' if s['workers'] == 1 else 's'}"
    ]
    if s["slowest"]:
        lines.append("slowest:")
        lines += [f"  {r['seconds']:8.2f} s  {r['status']:<7}  {r['path']}" for r in s["slowest"][:5]]
    if s["failed"]:
        lines.append("not ok:")
        lines += [f"  {r['status']:<7}  {r['error']}" for r in s["failed"][:20]]
        more = s["files"] - s["ok"] - min(20, len(s["failed"]))
        if more > 0:
            lines.append(f"  ... and {more:,} more (see the ledger)")
    lines.append(f"ledger: {s['ledger']}")
    lines.append(f"summary: {s['summary']}")
    return "\n".join(lines)
