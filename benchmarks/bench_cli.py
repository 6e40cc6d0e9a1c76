"""Wall time of ``meshseg segment`` against loading the same file with trimesh.

Both are whole processes, as a user runs them: the interpreter starts,
imports, reads the file (and meshseg segments and writes its default
outputs). Each command runs once to warm the caches (numba's compiled
kernels, the OS file cache), then ``--repeat`` times alternately; the
medians and their ratio are printed (the target: ratio <= 2.0).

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


def timed(cmd):
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mesh", nargs="?", default=os.path.normpath(DEFAULT))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    mesh = os.path.abspath(args.mesh)
    with tempfile.TemporaryDirectory() as out:
        seg_cmd = [sys.executable, "-m", "meshseg", "segment", mesh, "-o", out, "--force", "--quiet"]
        load_cmd = [sys.executable, "-c", f"import trimesh; trimesh.load({mesh!r})"]
        timed(seg_cmd)
        timed(load_cmd)
        seg, load = [], []
        for _ in range(args.repeat):
            seg.append(timed(seg_cmd))
            load.append(timed(load_cmd))
    s, t = statistics.median(seg), statistics.median(load)
    print(f"mesh: {mesh}")
    print(f"meshseg segment (default outputs): median {s:.2f} s  (runs: {', '.join(f'{x:.2f}' for x in seg)})")
    print(f"python -c 'import trimesh; trimesh.load(...)': median {t:.2f} s  (runs: {', '.join(f'{x:.2f}' for x in load)})")
    print(f"ratio: {s / t:.2f} (target <= 2.0)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
