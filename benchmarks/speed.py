"""Speed of the whole meshseg pipeline beside the baselines, in one run.

For each mesh, in a fresh process: seconds (best of ``--repeat``) of

* meshseg ``segment`` with every stage (default parameters) and with stages
  1+2 only, from arrays, normals and adjacency included;
* trimesh ``face_adjacency`` + ``face_adjacency_angles`` on a fresh
  ``Trimesh`` (the reference every ratio is taken against);
* the baselines of ``quality.py``: connected components of the
  dihedral-angle graph (trimesh adjacency + scipy) and trimesh ``facets``;
* when ``benchmarks/peers/cgal_segment`` is built (``benchmarks/peers/build.sh``),
  CGAL's region growing of planes and CGAL's variational shape approximation
  with the parameters of ``quality.py``: the seconds of the CGAL call as timed
  by the C++ program itself (no file I/O), and apart from them the seconds it
  takes to build CGAL's halfedge mesh from the triangles;

plus the peak memory one ``segment`` call adds (see ``bench_engine.py``).
Meshes: the noisy icospheres and box of ``bench_engine.py`` and
``turbineblade.ply`` read from the data folder (``--data``).

    python benchmarks/speed.py [--repeat 3] [--data ../shared/data]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import bench_engine  # noqa: E402  (the shared mesh makers and memory probe)
import quality  # noqa: E402  (the baselines)

MESHES = ["icosphere6", "icosphere7", "icosphere8", "box400k", "turbineblade"]


def load(name, data):
    if name == "turbineblade":
        import meshseg

        mesh = meshseg.read_mesh(os.path.join(data, "meshes", "turbineblade.ply"))
        return mesh.vertices, mesh.faces
    return bench_engine.make(name)


def best(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def run_one(name, repeat, data):
    import trimesh

    import meshseg

    v, f = load(name, data)
    meshseg.segment(*bench_engine._small())  # load (or compile) the kernels
    # Peak first, while the process holds no freed memory it could reuse.
    peak = bench_engine._peak_bytes(lambda: meshseg.segment(v, f))

    def adjacency():
        m = trimesh.Trimesh(v, f, process=False)
        m.face_adjacency
        return m.face_adjacency_angles

    full_s, seg = best(lambda: meshseg.segment(v, f), repeat)
    s12_s, _ = best(lambda: meshseg.segment(v, f, trim_angle=None), repeat)
    ref_s, _ = best(adjacency, repeat)
    dih_s, dih = best(lambda: quality.dihedral_components(v, f)[0], repeat)
    fac_s, fac = best(lambda: quality.trimesh_facets(v, f)[0], repeat)
    cgal = cgal_runs(v, f, repeat) if quality.cgal_built() else {}
    return {
        **cgal,
        "mesh": name,
        "faces": int(f.shape[0]),
        "full_s": full_s,
        "stages12_s": s12_s,
        "trimesh_s": ref_s,
        "dihedral_s": dih_s,
        "facets_s": fac_s,
        "regions": dict(seg.stage_region_counts),
        "dihedral_regions": int(dih.max()) + 1,
        "facets_regions": int(fac.max()) + 1,
        "peak_bytes_per_face": peak / f.shape[0],
    }


def cgal_runs(v, f, repeat):
    """Best of `repeat` runs of each CGAL peer, seconds as reported by the program."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        off = os.path.join(tmp, "mesh.off")
        quality.write_off(off, v, f)
        for key, method, options in (
            ("cgal_rg", "rg", quality.RG_OPTIONS),
            ("cgal_vsa", "vsa", ("--error-drop", quality.VSA_ERROR_DROP, *quality.VSA_OPTIONS)),
        ):
            infos = [quality.run_cgal(off, method, *options)[1] for _ in range(repeat)]
            out[f"{key}_s"] = min(i["segment_seconds"] for i in infos)
            out[f"{key}_regions"] = infos[0]["labels"]
            out.setdefault("cgal_build_s", min(i["build_seconds"] for i in infos))
    return out


def ratio_cell(r, key, ref):
    return f"{r[key]:.3f} ({r[key] / ref:.2f})" if key in r else "not built"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--data", default=os.path.join(HERE, "..", "..", "shared", "data"))
    ap.add_argument("--meshes", nargs="*", default=MESHES)
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(run_one(args.one, args.repeat, args.data)))
        return 0
    rows = []
    for name in args.meshes:
        if name == "turbineblade" and not os.path.exists(os.path.join(args.data, "meshes", "turbineblade.ply")):
            print(f"# skipped turbineblade: not found under {args.data}/meshes", file=sys.stderr)
            continue
        cmd = [sys.executable, __file__, "--one", name, "--repeat", str(args.repeat), "--data", args.data]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        rows.append(json.loads(out.strip().splitlines()[-1]))
    print(f"# {time.strftime('%Y-%m-%d')}, {platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}; best of {args.repeat}; ratios against trimesh "
          "face_adjacency + face_adjacency_angles in the same process")
    print()
    print("| mesh | faces | meshseg all stages s (ratio) | meshseg stages 1+2 s (ratio) | trimesh adj+angles s "
          "| dihedral CC s (ratio) | trimesh facets s (ratio) | CGAL region growing s (ratio) "
          "| CGAL VSA s (ratio) | CGAL mesh build s "
          "| regions: meshseg / dihedral CC / facets / CGAL RG / CGAL VSA | peak B/face |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        ref = r["trimesh_s"]
        final = list(r["regions"].values())[-1]
        cgal_regions = f" / {r['cgal_rg_regions']} / {r['cgal_vsa_regions']}" if "cgal_rg_s" in r else " / - / -"
        build = f"{r['cgal_build_s']:.3f}" if "cgal_build_s" in r else "not built"
        print(
            f"| {r['mesh']} | {r['faces']:,} | {r['full_s']:.3f} ({r['full_s'] / ref:.2f}) | "
            f"{r['stages12_s']:.3f} ({r['stages12_s'] / ref:.2f}) | {ref:.3f} | "
            f"{r['dihedral_s']:.3f} ({r['dihedral_s'] / ref:.2f}) | {r['facets_s']:.3f} ({r['facets_s'] / ref:.2f}) | "
            f"{ratio_cell(r, 'cgal_rg_s', ref)} | {ratio_cell(r, 'cgal_vsa_s', ref)} | {build} | "
            f"{final} / {r['dihedral_regions']} / {r['facets_regions']}{cgal_regions} | "
            f"{r['peak_bytes_per_face']:.0f} |"
        )
    print()
    if quality.cgal_built():
        print(f"CGAL {quality.cgal_version()}: region growing with max_angle {quality.BASELINE_ANGLE:g} deg, "
              f"max_distance {100 * quality.RG_MAX_DISTANCE_REL:g} % of the bounding-box diagonal, "
              f"min_region_size 1; VSA (L2,1, hierarchical seeding) stopped at error drop "
              f"{quality.VSA_ERROR_DROP:g}, then {quality.VSA_ITERATIONS} iterations. CGAL seconds are the "
              "segmentation call as timed by benchmarks/peers/cgal_segment (no file I/O); building its "
              "halfedge mesh from the triangle soup (orientation included) is the separate build column.")
    else:
        print(f"CGAL peers not measured: {quality.PEER} is not built "
              "(apt-get install -y libcgal-dev libeigen3-dev && benchmarks/peers/build.sh).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
