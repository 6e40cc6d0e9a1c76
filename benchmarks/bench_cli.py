"""Wall time of ``meshseg segment`` against loading the same file with trimesh.

Both are whole processes, as a user runs them: the interpreter starts,
imports, reads the file (and meshseg segments and writes its default
outputs). Each command runs once to warm the caches (numba's compiled
kernels, Python's bytecode, the OS file cache), then ``--repeat`` times
alternately; the medians and their ratio are printed (the target: ratio
<= 2.0).

``meshseg`` is the installed console script beside the interpreter (what a
user of a virtual environment runs), else ``python -m meshseg``. Both
commands run with ``PYTHONDONTWRITEBYTECODE`` unset, so that the package's
modules are compiled to bytecode once, as ``pip install`` does, rather than
on every start.

    python benchmarks/bench_cli.py [MESH] [--repeat 5]

MESH defaults to ../shared/data/meshes/turbineblade.ply (read in place,
never copied or written).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

DEFAULT = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "meshes", "turbineblade.ply")


ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def timed(cmd):
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
    return time.perf_counter() - t0


def meshseg_command():
    script = os.path.join(os.path.dirname(sys.executable), "meshseg")
    return [sys.executable, script] if os.path.isfile(script) else [sys.executable, "-m", "meshseg"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh", nargs="?", default=os.path.normpath(DEFAULT))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    mesh = os.path.abspath(args.mesh)
    with tempfile.TemporaryDirectory() as out:
        seg_cmd = [*meshseg_command(), "segment", mesh, "-o", out, "--force", "--quiet"]
        load_cmd = [sys.executable, "-c", f"import trimesh; trimesh.load({mesh!r})"]
        timed(seg_cmd)
        timed(load_cmd)
        seg, load = [], []
        for _ in range(args.repeat):
            seg.append(timed(seg_cmd))
            load.append(timed(load_cmd))
    s, t = statistics.median(seg), statistics.median(load)
    print(f"mesh: {mesh}")
    print(f"command: {' '.join(seg_cmd[:2])} segment MESH -o OUT --force --quiet")
    print(f"meshseg segment (default outputs): median {s:.2f} s  (runs: {', '.join(f'{x:.2f}' for x in seg)})")
    print(f"python -c 'import trimesh; trimesh.load(...)': median {t:.2f} s  (runs: {', '.join(f'{x:.2f}' for x in load)})")
    print(f"ratio: {s / t:.2f} (target <= 2.0)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
