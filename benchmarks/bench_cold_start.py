"""The first ``meshseg demo``: wall time and compile seconds per kernel.

Runs ``meshseg demo`` in a fresh Python process with an empty
``NUMBA_CACHE_DIR`` (a new temporary directory), so that every kernel the
demo uses is compiled, and prints the process's wall time, the seconds
spent compiling (numba's ``numba:compile`` events, which fire only on a
cache miss) and, per kernel, the number of compiled signatures and the
seconds spent compiling that kernel itself, in CPU seconds of the demo's process (its
callees' own compiles, which run nested inside the caller's, are
subtracted). With a cold cache the demo starts a compile helper process
(`meshseg._warmup`); its CPU seconds and the entry kernels it compiled are
printed too (``--no-helper`` runs without it). A second run of the same
command with the now filled cache is timed as the warm reference.

Run: ``python benchmarks/bench_cold_start.py [--top 30] [--python PATH]``
(``--python``: the interpreter of another virtual environment, e.g. a fresh
one made with ``python -m venv`` + ``pip install .``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

_CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from numba.core import event

stack, rows = [], {}


class Listener(event.Listener):
    # CPU seconds of this process: on a shared machine they depend far less
    # on the other work than wall seconds do
    def on_start(self, ev):
        stack.append([time.process_time(), 0.0])

    def on_end(self, ev):
        start, inner = stack.pop()
        total = time.process_time() - start
        if stack:
            stack[-1][1] += total
        d = ev.data["dispatcher"]
        name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
        row = rows.setdefault(name, {"signatures": [], "self": 0.0, "total": 0.0})
        row["signatures"].append(str(tuple(ev.data["args"])))
        row["self"] += total - inner
        cres = d.overloads.get(tuple(ev.data["args"]))
        if cres is not None:
            row["llvm"] = row.get("llvm", 0.0) + cres.metadata.get("timers", {}).get("llvm_lock", 0.0)
        if len(stack) == 0:
            row["total"] += total


event.register("numba:compile", Listener())
from meshseg import cli
code = cli.main(sys.argv[1:])
wall = time.perf_counter() - t0
cpu = time.process_time()
sys.stdout.flush()
print("@@COLD@@" + json.dumps({"code": code, "wall_in_process": wall, "cpu": cpu, "rows": rows}))
"""


def run_demo(python, cache_dir, outdir, extra_env=()):
    helper_report = os.path.join(os.path.dirname(cache_dir), "helper.json")
    if os.path.exists(helper_report):
        os.unlink(helper_report)
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, MESHSEG_COMPILE_HELPER_REPORT=helper_report)
    env.update(extra_env)
    t0 = time.perf_counter()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run(
        [python, "-c", _CHILD, "demo", "--quiet", "--force", "-o", outdir],
        env=env, capture_output=True, text=True,
    )
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("@@COLD@@")]
    if proc.returncode != 0 or not line:
        sys.exit(f"demo failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    data = json.loads(line[0][len("@@COLD@@"):])
    data["wall"] = wall
    # the compile helper (meshseg._warmup) stops at the first kernel it finds cached
    for _ in range(600):
        if os.path.exists(helper_report) or extra_env.get("MESHSEG_COMPILE_HELPER") == "0":
            break
        time.sleep(0.1)
    data["helper"] = None
    if os.path.exists(helper_report):
        with open(helper_report, encoding="utf-8") as fh:
            data["helper"] = json.load(fh)
    # CPU seconds of the process and of any it started (a compiling helper)
    data["cpu_all"] = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    data["stderr"] = proc.stderr
    return data


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=30, help="kernels to list, by their own compile seconds")
    ap.add_argument("--python", default=sys.executable, help="interpreter to run the demo with")
    ap.add_argument("--no-helper", action="store_true",
                    help="MESHSEG_COMPILE_HELPER=0: compile everything in the demo's process")
    args = ap.parse_args()
    extra = {"MESHSEG_COMPILE_HELPER": "0"} if args.no_helper else {}
    with tempfile.TemporaryDirectory(prefix="meshseg-cold-") as tmp:
        cache, out = os.path.join(tmp, "cache"), os.path.join(tmp, "out")
        os.mkdir(cache)
        cold = run_demo(args.python, cache, out, extra)
        warm = run_demo(args.python, cache, out, extra)
    rows = cold["rows"]
    compile_s = sum(r["total"] for r in rows.values())
    n_sigs = sum(len(r["signatures"]) for r in rows.values())
    llvm_s = sum(r.get("llvm", 0.0) for r in rows.values())
    print(f"cold demo (empty NUMBA_CACHE_DIR): {cold['wall']:.1f} s wall, {cold['cpu_all']:.1f} s CPU "
          f"(all processes); in the demo's process {compile_s:.1f} s compiling {len(rows)} kernels "
          f"({n_sigs} signatures, {llvm_s:.1f} s of it in LLVM)")
    print(f"warm demo (same cache, filled): {warm['wall']:.1f} s wall, {warm['cpu_all']:.1f} s CPU, "
          f"{sum(r['total'] for r in warm['rows'].values()):.1f} s compiling")
    if cold["helper"] is not None:
        h = cold["helper"]
        print(f"compile helper process: {h['cpu']:.1f} s CPU, compiled {len(h['compiled'])} entry kernels "
              f"({', '.join(h['compiled'])}); the demo's process: {cold['cpu']:.1f} s CPU")
    else:
        print(f"no compile helper ran; the demo's process: {cold['cpu']:.1f} s CPU")
    note = [ln for ln in cold["stderr"].splitlines() if ln.strip()]
    if note:
        print("cold stderr: " + " | ".join(note))
    print()
    print(f"{'kernel':<64} {'sigs':>4} {'own s':>7}  (own: CPU s compiling it, its callees' compiles not counted)")
    order = sorted(rows.items(), key=lambda kv: -kv[1]["self"])
    for name, r in order[: args.top]:
        print(f"{name[len('meshseg.'):] if name.startswith('meshseg.') else name:<64} "
              f"{len(r['signatures']):>4} {r['self']:>7.2f}")
    rest = order[args.top:]
    if rest:
        print(f"{'(' + str(len(rest)) + ' more)':<64} {sum(len(r['signatures']) for _, r in rest):>4} "
              f"{sum(r['self'] for _, r in rest):>7.2f}")
    dup = [(n, r["signatures"]) for n, r in rows.items() if len(r["signatures"]) > 1]
    if dup:
        print()
        print("kernels compiled for more than one signature:")
        for n, sigs in dup:
            print(f"  {n}: " + "; ".join(sigs))


if __name__ == "__main__":
    main()
