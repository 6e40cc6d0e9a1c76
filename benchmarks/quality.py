"""Segmentation quality of meshseg against ground truth, beside simple baselines.

Writes Markdown tables (machine, date and versions at the top) to
``benchmarks/QUALITY.md``:

1. CAD B-rep ground truth (``groundtruth/{mfcad,abc,brepnet_f360,trimesh_step}``):
   meshseg with LSC off against ``.sharp.seg`` and with LSC on against
   ``.patch.seg``, with default parameters and with stage 2 skipped
   (``region_angle=None``).
2. Noisy CAD: the same models remeshed to near-uniform triangles
   (pymeshlab's isotropic explicit remeshing when importable, otherwise
   ``trimesh.remesh.subdivide_to_size``), refined where the remesh does not
   follow the part (`faithful_remesh`), labels carried over by the nearest
   point of the original surface, then Gaussian vertex noise of X % of the
   mean edge length (X = 0, 2, 5, 10; 3 seeds).
3. The paper's icosahedron per stage (flat 4x subdivided, 5,120 triangles;
   X = 0, 5, 10, 12.3, 20; 5 seeds) beside the paper's numbers.
4. PSB models against all their human segmentations.

Every table also scores two baselines on the same input: connected
components of the dihedral-angle graph (adjacent faces joined when their
normals differ by at most 20 degrees, the default ``tri_angle``) and
trimesh ``facets`` (coplanar groups; faces in no facet are singletons).
When ``benchmarks/peers/cgal_segment`` is built (``benchmarks/peers/build.sh``,
needs Debian's ``libcgal-dev``), the tables also score CGAL's region growing
of planes and CGAL's variational shape approximation (VSA), and section 5
sums the methods up; otherwise those rows are skipped with a note.

The data are read in place from ``--data`` (never copied: several sets are
non-commercial or unlicensed, see the data README). pymeshlab is a
benchmark-only dependency (``pip install pymeshlab``).

Run: ``python benchmarks/quality.py [--data DIR] [--out benchmarks/QUALITY.md] [--quick]``.
"""

from __future__ import annotations

import argparse
import datetime
import glob
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from importlib.metadata import PackageNotFoundError, version

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CAD_SETS = ("mfcad", "abc", "brepnet_f360", "trimesh_step")
MEASURES = ("cut_discrepancy", "hamming", "hamming_rm", "hamming_rf", "rand_index_error", "gce", "lce")
PAPER_ICOSAHEDRON = {10.0: (1256, 54, 22)}
BASELINE_ANGLE = 20.0
PEER = os.path.join(REPO, "benchmarks", "peers", "cgal_segment")
RG_MAX_DISTANCE_REL = 0.01  # of the bounding-box diagonal
VSA_ERROR_DROP = 0.1  # CGAL's own default stop criterion
VSA_ITERATIONS = 20  # CGAL's default for approximate_triangle_mesh
VSA_RELAXATIONS = 5  # idem, per seeding round


# --------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------


def cad_models(data):
    """(set/name, off path) of every CAD ground-truth model, in a fixed order."""
    out = []
    for s in CAD_SETS:
        for off in sorted(glob.glob(os.path.join(data, "groundtruth", s, "*.off"))):
            out.append((f"{s}/{os.path.basename(off)[:-4]}", off))
    return out


def load_cad(off):
    import meshseg

    mesh = meshseg.read_mesh(off)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    sharp = np.asarray(meshseg.read_labels(off[:-4] + ".sharp.seg"), dtype=np.int64)
    patch = np.asarray(meshseg.read_labels(off[:-4] + ".patch.seg"), dtype=np.int64)
    for name, lab in (("sharp", sharp), ("patch", patch)):
        if len(lab) != len(f):
            raise ValueError(f"{off}: {len(f)} faces after welding but {len(lab)} {name} labels")
    return v, f, sharp, patch


def mean_edge_length(v, f):
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def add_noise(v, f, x, seed):
    """Isotropic Gaussian noise per coordinate, sigma = x/100 of the mean edge length."""
    if x == 0:
        return v.copy()
    rng = np.random.default_rng(seed)
    return v + rng.normal(scale=x / 100.0 * mean_edge_length(v, f), size=v.shape)


def remesher_name():
    try:
        import pymeshlab  # noqa: F401
    except ImportError:
        return "trimesh.remesh.subdivide_to_size (pymeshlab not importable; not isotropic)"
    try:
        pv = version("pymeshlab")
    except PackageNotFoundError:
        pv = "?"
    return f"pymeshlab {pv} meshing_isotropic_explicit_remeshing"


def remesh(v, f, target_pct, feature_deg=20.0):
    """Near-uniform remesh, target edge `target_pct` % of the bounding-box diagonal."""
    try:
        import pymeshlab
    except ImportError:
        import trimesh

        diag = float(np.linalg.norm(v.max(0) - v.min(0)))
        nv, nf = trimesh.remesh.subdivide_to_size(v, f, max_edge=target_pct / 100.0 * diag)
        return np.asarray(nv, np.float64), np.asarray(nf, np.int64)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v, f))
    ms.meshing_isotropic_explicit_remeshing(
        iterations=10, targetlen=pymeshlab.PercentageValue(target_pct), featuredeg=feature_deg
    )
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64)


def closest_triangle(points, tri, chunk=512, point_normals=None, tri_normals=None, tie=0.0):
    """Index of the triangle of `tri` (m, 3, 3) closest to each of `points` (n, 3).

    Exact point-triangle distances (Ericson, *Real-Time Collision Detection*,
    5.1.5, vectorised), without trimesh's optional ``rtree`` dependency. An
    upper bound per point comes from the triangle owning the nearest of a
    few barycentric samples (scipy cKDTree); only triangles whose bounding
    sphere comes within that bound are then measured exactly.

    With `point_normals` and `tri_normals`, every triangle within `tie` of
    the smallest distance counts as closest and the one whose normal agrees
    best with the point's wins: two bodies touching along a face give two
    coincident, opposite triangles, and the point belongs to the one it
    faces like.
    """
    from scipy.spatial import cKDTree

    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac = b - a, c - a
    n = 4
    ij = np.array([(i, j) for i in range(n + 1) for j in range(n + 1 - i)], dtype=np.float64) / n
    bary = np.column_stack([1 - ij.sum(1), ij[:, 0], ij[:, 1]])
    owner = np.repeat(np.arange(len(tri)), len(bary))
    _, idx = cKDTree(np.einsum("sk,mkd->msd", bary, tri).reshape(-1, 3)).query(points)
    guess = owner[idx]
    upper = np.sqrt(_point_triangle_sqdist(points, a[guess], b[guess], c[guess], ab[guess], ac[guess]))
    centre = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centre[:, None], axis=2).max(axis=1)
    out = guess.copy()
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk]
        bound = upper[s : s + chunk, None] * (1 + 1e-9) + 1e-12 + tie
        near = np.linalg.norm(p[:, None] - centre[None], axis=2) - radius[None] <= bound
        pi, ti = np.nonzero(near)
        d = _point_triangle_sqdist(p[pi], a[ti], b[ti], c[ti], ab[ti], ac[ti])
        if point_normals is not None:
            dist = np.sqrt(d)
            dmin = np.full(len(p), np.inf)
            np.minimum.at(dmin, pi, dist)
            keep = dist <= dmin[pi] + tie
            pi, ti, d = pi[keep], ti[keep], d[keep]
            agree = np.einsum("ij,ij->i", point_normals[s + pi], tri_normals[ti])
            order = np.lexsort((ti, d, -agree, pi))  # per point: best normal, then distance, index
        else:
            order = np.lexsort((ti, d, pi))  # per point: smallest distance, then smallest index
        first = np.ones(len(order), bool)
        first[1:] = pi[order][1:] != pi[order][:-1]
        out[s + pi[order][first]] = ti[order][first]
    return out


def _point_triangle_sqdist(p, a, b, c, ab, ac):
    dot = lambda x, y: np.einsum("...d,...d->...", x, y)  # noqa: E731
    ap, bp, cp = p - a, p - b, p - c
    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        # Interior by default, then overwrite with each Voronoi region (order matters).
        q = a + v[..., None] * ab + w[..., None] * ac
        t = np.clip(d1 / (d1 - d3), 0, 1)  # edge ab
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        q = np.where(m[..., None], a + t[..., None] * ab, q)
        t = np.clip(d2 / (d2 - d6), 0, 1)  # edge ac
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        q = np.where(m[..., None], a + t[..., None] * ac, q)
        t = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)  # edge bc
        m = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        q = np.where(m[..., None], b + t[..., None] * (c - b), q)
    q = np.where(((d1 <= 0) & (d2 <= 0))[..., None], a, q)
    q = np.where(((d3 >= 0) & (d4 <= d3))[..., None], b, q)
    q = np.where(((d6 >= 0) & (d5 <= d6))[..., None], c, q)
    diff = p - q
    return dot(diff, diff)


def transfer_index(v0, f0, n0, v1, f1, n1):
    """Index of the original triangle each new face takes its label from
    (`n0`, `n1`: the two meshes' face normals).

    The original triangle closest to the new face's centroid; original
    triangles within 1e-6 of the bounding-box diagonal of the closest one
    tie, and the tie goes to the one whose normal agrees best with the new
    face's: where two bodies of a part touch, their coincident faces point
    opposite ways and a face takes the label of its own side.
    """
    tie = 1e-6 * float(np.linalg.norm(v0.max(axis=0) - v0.min(axis=0)))
    return closest_triangle(v1[f1].mean(axis=1), v0[f0], point_normals=n1, tri_normals=n0, tie=tie)


def unfaithful_area(n0, n1, a1, idx, feature_deg=20.0):
    """Area fraction of new faces (normals `n1`, areas `a1`) whose normal is
    over `feature_deg` from their original triangle's (``n0[idx]``)."""
    off = np.einsum("ij,ij->i", n1, n0[idx]) < np.cos(np.radians(feature_deg))
    return float(a1[off].sum() / a1.sum())


# A remesh is faithful when at most this fraction of its area has normals
# further than the feature angle from the original surface under them.
FAITHFUL = 0.0025
REFINE_STEPS = 3


def faithful_remesh(v0, f0, target_pct):
    """Remesh at `target_pct`, refined where the remesh does not follow the part.

    A target edge longer than a part's thinnest walls folds them: their
    triangles then face up to 174 degrees away from the surface they stand
    for, and the carried-over labels describe a surface that is not there.
    So while the unfaithful area (`unfaithful_area`) is above `FAITHFUL`,
    the target edge is divided by sqrt 2 (at most `REFINE_STEPS` times), and
    a refinement is kept only when it at least halves that area: when it
    does not, the deviation does not come from the resolution. The rule
    looks at the remesh and the original only, never at a segmentation.
    It sees folded triangles, not features the remesh dropped: a wall that
    disappears leaves no face to measure (truth regions lost that way show
    as fewer truth regions in the tables).

    Returns (v, f, idx, target, tried) with `idx` the original triangle of
    each face (`transfer_index`) and `tried` a list of (target, unfaithful
    area) for every resolution remeshed.
    """

    from meshseg.geometry import face_geometry

    n0 = face_geometry(v0, f0)[0]

    def attempt(target):
        v, f = remesh(v0, f0, target)
        n1, a1, _ = face_geometry(v, f)
        idx = transfer_index(v0, f0, n0, v, f, n1)
        return (v, f, idx), unfaithful_area(n0, n1, a1, idx)

    target = target_pct
    mesh, bad = attempt(target)
    tried = [(target, bad)]
    for _ in range(REFINE_STEPS):
        if bad <= FAITHFUL:
            break
        finer = target / np.sqrt(2.0)
        finer_mesh, finer_bad = attempt(finer)
        tried.append((finer, finer_bad))
        if finer_bad > bad / 2:
            break
        target, mesh, bad = finer, finer_mesh, finer_bad
    v, f, idx = mesh
    return v, f, idx, target, tried


def icosahedron_5120():
    """Flat-subdivided icosahedron (not projected) and the 20 true faces."""
    import trimesh

    ico = trimesh.creation.icosahedron()
    v, f = np.asarray(ico.vertices, np.float64), np.asarray(ico.faces, np.int64)
    normals0 = np.asarray(ico.face_normals)
    for _ in range(4):
        v, f = trimesh.remesh.subdivide(v, f)
    v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    truth = np.argmax(n @ normals0.T, axis=1)
    assert len(f) == 5120 and len(np.unique(truth)) == 20
    return v, f, truth


def psb_models(data):
    out = []
    for off in glob.glob(os.path.join(data, "groundtruth", "psb", "*.off")):
        name = os.path.basename(off)[:-4]
        segs = sorted(glob.glob(os.path.join(data, "groundtruth", "psb", name, "*.seg")))
        if segs:
            out.append((name, off, segs))
    return sorted(out, key=lambda t: int(t[0]) if t[0].isdigit() else t[0])


# --------------------------------------------------------------------------
# Segmenters
# --------------------------------------------------------------------------


def run_meshseg(v, f, **kw):
    import meshseg

    t = time.perf_counter()
    s = meshseg.segment(v, f, **kw)
    return s, time.perf_counter() - t


def dihedral_components(v, f, angle=BASELINE_ANGLE):
    """Connected components of adjacent faces whose normals differ by <= angle degrees."""
    import trimesh
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = time.perf_counter()
    m = trimesh.Trimesh(v, f, process=False)
    adj = m.face_adjacency
    keep = m.face_adjacency_angles <= np.radians(angle)
    a = adj[keep]
    g = coo_matrix((np.ones(len(a)), (a[:, 0], a[:, 1])), shape=(len(f), len(f)))
    _, lab = connected_components(g, directed=False)
    return lab.astype(np.int64), time.perf_counter() - t


def trimesh_facets(v, f):
    """trimesh ``facets`` as a labelling; faces in no facet are singletons."""
    import trimesh

    t = time.perf_counter()
    m = trimesh.Trimesh(v, f, process=False)
    lab = np.full(len(f), -1, dtype=np.int64)
    for i, fac in enumerate(m.facets):
        lab[fac] = i
    rest = lab < 0
    lab[rest] = len(m.facets) + np.arange(rest.sum())
    return lab, time.perf_counter() - t


def cgal_built():
    return os.access(PEER, os.X_OK)


def write_off(path, v, f):
    """ASCII OFF with coordinates printed exactly (17 significant digits)."""
    with open(path, "w") as fh:
        fh.write(f"OFF\n{len(v)} {len(f)} 0\n")
        np.savetxt(fh, np.asarray(v, np.float64), fmt="%.17g")
        np.savetxt(fh, np.column_stack([np.full(len(f), 3), np.asarray(f, np.int64)]), fmt="%d")


def run_cgal(off, method, *options):
    """One run of ``cgal_segment`` on an OFF file: (labels, the program's JSON report).

    The report's ``segment_seconds`` is the CGAL call alone, timed by the
    program (no file I/O, no halfedge-mesh building: ``build_seconds``).
    """
    with tempfile.TemporaryDirectory() as tmp:
        seg = os.path.join(tmp, "labels.seg")
        run = subprocess.run([PEER, method, off, seg, *map(str, options)], capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"{PEER} {method} failed ({run.returncode}): {run.stderr.strip()}")
        labels = np.loadtxt(seg, dtype=np.int64, ndmin=1)
    return labels, json.loads(run.stdout.strip().splitlines()[-1])


def cgal_segment(v, f, method, *options):
    """``run_cgal`` on arrays: (labels, segmentation seconds as timed by the program)."""
    with tempfile.TemporaryDirectory() as tmp:
        off = os.path.join(tmp, "mesh.off")
        write_off(off, v, f)
        labels, info = run_cgal(off, method, *options)
    if len(labels) != len(f):
        raise RuntimeError(f"cgal_segment wrote {len(labels)} labels for {len(f)} faces")
    return labels, info["segment_seconds"]


RG_OPTIONS = ("--max-angle", BASELINE_ANGLE, "--max-distance-rel", RG_MAX_DISTANCE_REL, "--min-region-size", 1)
VSA_OPTIONS = ("--iterations", VSA_ITERATIONS, "--relaxations", VSA_RELAXATIONS)
RG_LABEL = "CGAL region growing"
VSA_LABEL = f"CGAL VSA, error drop {VSA_ERROR_DROP:g}"
ORACLE_LABEL = "CGAL VSA, proxies = truth count (oracle)"


def cgal_region_growing(v, f):
    return cgal_segment(v, f, "rg", *RG_OPTIONS)


def cgal_vsa(v, f, proxies=None):
    """VSA stopped by the error drop, or with `proxies` proxies when given."""
    stop = ("--proxies", proxies) if proxies else ("--error-drop", VSA_ERROR_DROP)
    return cgal_segment(v, f, "vsa", *stop, *VSA_OPTIONS)


def baselines(v, f):
    yield f"dihedral CC <= {BASELINE_ANGLE:g} deg", *dihedral_components(v, f)
    yield "trimesh facets", *trimesh_facets(v, f)
    if cgal_built():
        yield RG_LABEL, *cgal_region_growing(v, f)
        yield VSA_LABEL, *cgal_vsa(v, f)


def oracle(v, f, n_truth):
    """VSA told the number of true regions: rows only when the peer is built."""
    if cgal_built():
        yield ORACLE_LABEL, *cgal_vsa(v, f, proxies=int(n_truth))


def score(v, f, labels, refs):
    from meshseg.metrics import evaluate

    return evaluate(v, f, labels, refs)


# --------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------


def fmt(x, digits=4):
    if x is None:
        return ""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if np.isnan(x):
        return "n/a"
    return f"{x:.{digits}f}"


def pct(x):
    return "n/a" if x is None or np.isnan(x) else f"{100 * x:.3f}%"


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def metric_cells(e):
    return [
        fmt(e["cut_discrepancy"]),
        fmt(e["hamming"]),
        fmt(e["hamming_rm"]),
        fmt(e["hamming_rf"]),
        pct(e["rand_index_error"]),
        fmt(e["gce"]),
        fmt(e["lce"]),
    ]


METRIC_HEADER = ["CD", "HD", "Rm", "Rf", "RI error", "GCE", "LCE"]


def header_block(args):
    import meshseg

    def ver(p):
        try:
            return version(p)
        except PackageNotFoundError:
            return "not installed"

    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        commit = subprocess.run(
            ["git", "-C", REPO, "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", REPO, "status", "--porcelain", "--", "src"], capture_output=True, text=True
        ).stdout.strip()
        commit += " (src/ has uncommitted changes)" if dirty else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "?"
    lines = [
        "# meshseg segmentation quality",
        "",
        f"Produced by `python benchmarks/quality.py{' --quick' if args.quick else ''}`.",
        "",
        f"- Machine: {cpu}, {os.cpu_count()} logical cores (shared), {platform.system()} {platform.release()}",
        f"- Date: {datetime.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}",
        f"- Python {platform.python_version()}; meshseg {meshseg.__version__} (git {commit}); "
        f"numpy {ver('numpy')}; trimesh {ver('trimesh')}; scipy {ver('scipy')}; numba {ver('numba')}; "
        f"pymeshlab {ver('pymeshlab')}",
        "- Measures (PSB, Chen et al. 2009, `meshseg.metrics.evaluate`): CD cut discrepancy, "
        "HD Hamming distance with its Rm/Rf parts, RI error = 1 - Rand index, GCE/LCE "
        "consistency errors. Lower is better for all; 0 is a perfect match. CD is n/a when "
        "one labelling has no cuts.",
        "- Seconds are wall time of one call (meshseg after a warm-up call, so numba compile "
        "time is excluded); the machine is shared, so they are indicative only.",
        f"- Baselines: *dihedral CC* = connected components of trimesh `face_adjacency` pairs "
        f"with `face_adjacency_angles` <= {BASELINE_ANGLE:g} deg (scipy); *trimesh facets* = "
        "`Trimesh.facets` (coplanar groups, trimesh's default tolerance), other faces singletons.",
        f"- CGAL peers ({'CGAL ' + cgal_version() + ', ' if cgal_built() else ''}section 5): "
        + ("region growing of planes and variational shape approximation, seconds timed by the "
           "C++ program itself." if cgal_built() else "not built, skipped."),
        "",
    ]
    return "\n".join(lines)


# --------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------


def section_cad(args, log, tally):
    rows = []
    for name, off in cad_models(args.data):
        v, f, sharp, patch = load_cad(off)
        ns, np_ = len(np.unique(sharp)), len(np.unique(patch))
        configs = [
            ("meshseg LSC off", dict(lsc=False), "sharp"),
            ("meshseg LSC off, region_angle=None", dict(lsc=False, region_angle=None), "sharp"),
            ("meshseg LSC off, trim_angle=None", dict(lsc=False, trim_angle=None), "sharp"),
            ("meshseg LSC off, stage 1 only", dict(lsc=False, region_angle=None, trim_angle=None), "sharp"),
            ("meshseg LSC on", dict(lsc=True), "patch"),
            ("meshseg LSC on, region_angle=None", dict(lsc=True, region_angle=None), "patch"),
        ]
        for label, kw, gt in configs:
            s, sec = run_meshseg(v, f, **kw)
            ref = sharp if gt == "sharp" else patch
            e = score(v, f, s.labels, [ref])
            if label in ("meshseg LSC off", "meshseg LSC on"):
                tally.add(f"clean CAD vs .{gt}.seg", label, e, ns if gt == "sharp" else np_)
            stages = " / ".join(str(c) for c in s.stage_region_counts.values())
            rows.append([name, len(f), label, f".{gt}.seg", ns if gt == "sharp" else np_, s.n_regions,
                         stages, *metric_cells(e), f"{sec:.3f}"])
        truths = (("sharp", sharp, ns), ("patch", patch, np_))
        for label, lab, sec in baselines(v, f):
            for gt, ref, n in truths:
                e = score(v, f, lab, [ref])
                tally.add(f"clean CAD vs .{gt}.seg", label, e, n)
                rows.append([name, len(f), label, f".{gt}.seg", n, int(e["n_regions"]), "",
                             *metric_cells(e), f"{sec:.3f}"])
        for gt, ref, n in truths:
            for label, lab, sec in oracle(v, f, n):
                e = score(v, f, lab, [ref])
                tally.add(f"clean CAD vs .{gt}.seg", label, e, n)
                rows.append([name, len(f), label, f".{gt}.seg", n, int(e["n_regions"]), "",
                             *metric_cells(e), f"{sec:.3f}"])
        log(f"cad {name}")
    head = ["model", "faces", "method", "truth", "truth regions", "regions", "regions per stage",
            *METRIC_HEADER, "seconds"]
    text = [
        "## 1. CAD B-rep ground truth (clean)",
        "",
        "Tessellated STEP parts from the data folder (`groundtruth/`). `.patch.seg` = the B-rep face "
        "of each triangle; `.sharp.seg` = patches merged across tangent (< 5 deg) boundaries, what a "
        "normal-based method can see. Default parameters (`tri_angle=20, region_angle=30, "
        "trim_angle=15, trim_order=3`) unless stated; `region_angle=None` skips stage 2, `trim_angle=None` "
        "skips stage 3 (boundary trimming). "
        "Regions per stage: after triangle merging / region merging / boundary trimming.",
        peers_note(),
        "",
        table(head, rows),
    ]
    return "\n".join(text)


def section_noisy(args, log, tally):
    xs = (0.0, 2.0, 5.0, 10.0)
    seeds = range(1 if args.quick else 3)
    target = 3.0 if args.quick else 1.5
    rows, summary, remeshes = [], [], []
    for name, off in cad_models(args.data):
        v0, f0, sharp0, patch0 = load_cad(off)
        t = time.perf_counter()
        v, f, idx, used, tried = faithful_remesh(v0, f0, target)
        t_remesh = time.perf_counter() - t
        sharp = np.asarray(sharp0)[idx]
        n_truth = len(np.unique(sharp))
        remeshes.append((name, len(f), used, tried))
        log(f"noisy {name}: remeshed {len(f0)} -> {len(f)} faces at {used:.3g}% in {t_remesh:.1f} s")
        for x in xs:
            runs = {}
            for seed in seeds if x > 0 else range(1):
                vn = add_noise(v, f, x, seed)
                s, sec = run_meshseg(vn, f, lsc=False)
                results = [("meshseg LSC off", s.labels, sec)]
                s, sec = run_meshseg(vn, f, **NOISY_CAD)
                results += [(NOISY_CAD_LABEL, s.labels, sec)]
                s, sec = run_meshseg(vn, f, **SHARP_CAD)
                results += [(SHARP_CAD_LABEL, s.labels, sec)] + list(baselines(vn, f))
                results += list(oracle(vn, f, n_truth))
                for label, lab, sec in results:
                    e = score(vn, f, lab, [sharp])
                    tally.add(f"noisy CAD X = {x:g} vs .sharp.seg", label, e, n_truth)
                    e["seconds"] = sec
                    runs.setdefault(label, []).append(e)
            for label, es in runs.items():
                n = np.array([e["n_regions"] for e in es], float)
                ri = np.array([e["rand_index_error"] for e in es])
                mean = {k: float(np.nanmean([e[k] for e in es])) if not all(np.isnan(e[k]) for e in es)
                        else float("nan") for k in MEASURES}
                cnt_err = abs(n.mean() - n_truth) / n_truth
                ok = ""
                if label.startswith("meshseg") and x in (5.0, 10.0):
                    ok = "yes" if (cnt_err <= 0.10 and ri.max() <= 0.01) else "**no**"
                    summary.append((name, x, label, n_truth, n.mean(), cnt_err, ri.mean(), ri.max(), ok))
                rng = f"{n.mean():.1f}" + (f" ({int(n.min())}-{int(n.max())})" if len(n) > 1 else "")
                rows.append([name, len(f), f"{x:g}", len(es), label, n_truth, rng, f"{100 * cnt_err:.1f}%",
                             *metric_cells(mean), pct(ri.max()), f"{np.mean([e['seconds'] for e in es]):.3f}", ok])
    head = ["model", "faces", "X %", "seeds", "method", "truth regions (.sharp.seg)", "regions mean (min-max)",
            "count error", *METRIC_HEADER, "RI error max", "seconds", "target met"]
    text = [
        f"## 2. Noisy CAD, remeshed with {remesher_name()}",
        "",
        f"Each model of section 1 remeshed to near-uniform triangles (target edge {target:g} % of the "
        "bounding-box diagonal, 10 iterations, feature angle 20 deg; refined where the remesh does "
        "not follow the part, see below), `.sharp.seg` carried over to "
        "each new face from the original triangle closest to its centroid (exact point-triangle "
        "distance; triangles within 1e-6 of the diagonal of the closest tie, and the one whose "
        "normal agrees best wins, so that where two bodies touch a face keeps its own side's "
        "label). Then isotropic Gaussian noise per coordinate with "
        "sigma = X % of the remeshed mean edge length; "
        f"{len(seeds)} seed(s) (X = 0 is deterministic: 1 run). meshseg with LSC off and otherwise "
        "default parameters, with the README's noisy-CAD setting "
        f"(`{NOISY_CAD_TEXT}`: bilateral normal filtering first) and with its setting for noisy parts "
        f"with sharp chamfers (`{SHARP_CAD_TEXT}`: guided normal filtering first), against the "
        "carried-over `.sharp.seg`. Truth regions = distinct "
        "`.sharp.seg` labels that survived the remesh. Measures are means over seeds. "
        "Target at X = 5 and 10: region count within 10 % and RI error <= 1 % "
        "(checked on the mean count and the worst seed's RI error).",
        "",
        "Remesh resolution. A target edge longer than a part's thinnest walls folds them, and the "
        "carried-over labels then describe a surface that is not there. The *unfaithful area* of a "
        "remesh is the fraction of its area whose face normals are more than the feature angle "
        "(20 deg) from the normal of the original triangle each face takes its label from. While it "
        f"is above {100 * FAITHFUL:g} %, the target edge is divided by sqrt 2 (at most "
        f"{REFINE_STEPS} times), and a refinement is kept only when it at least halves the unfaithful "
        "area (otherwise the deviation does not come from the resolution). The rule looks at the "
        "remesh and the original only, never at a segmentation. It sees folded triangles, not "
        "features the remesh dropped (those show as fewer truth regions).",
        "",
        table(["model", "faces", "target edge used", "unfaithful area at each target tried"],
              [[name, nf, f"{used:.3g} %", ", ".join(f"{t:.3g} %: {100 * b:.3f} %" for t, b in tried)]
               for name, nf, used, tried in remeshes]),
        peers_note(),
        "",
        table(head, rows),
    ]
    return "\n".join(text), summary


def section_icosahedron(args, log, tally):
    import meshseg

    xs = (0.0, 5.0, 10.0, 12.3, 20.0)
    seeds = range(2 if args.quick else 5)
    v0, f, truth = icosahedron_5120()
    rows = []
    for x in xs:
        per = {"meshseg": []}
        base = {}
        for seed in seeds if x > 0 else range(1):
            v = add_noise(v0, f, x, seed)
            s, sec = run_meshseg(v, f)
            counts = [s.stage_region_counts[k] for k in meshseg.STAGES]
            ris = [score(v, f, s.stage_labels[k], [truth])["rand_index_error"] for k in meshseg.STAGES]
            e = score(v, f, s.labels, [truth])
            tally.add(f"icosahedron X = {x:g}", "meshseg (default)", e, 20)
            per["meshseg"].append((counts, ris, e, sec))
            tuned, tsec = run_meshseg(v, f, **NOISY_CAD)
            for label, lab, bsec in [(NOISY_CAD_LABEL, tuned.labels, tsec), *baselines(v, f), *oracle(v, f, 20)]:
                be = score(v, f, lab, [truth])
                tally.add(f"icosahedron X = {x:g}", label, be, 20)
                base.setdefault(label, []).append((be, bsec))
        c = np.array([r[0] for r in per["meshseg"]], float)
        ri = np.array([r[1] for r in per["meshseg"]])
        paper = PAPER_ICOSAHEDRON.get(x)
        mean_e = {k: float(np.nanmean([r[2][k] for r in per["meshseg"]])) for k in MEASURES}
        rows.append([f"{x:g}", len(c), "meshseg (default)",
                     " / ".join(f"{m:.1f}" for m in c.mean(0)),
                     " / ".join(f"{int(lo)}-{int(hi)}" for lo, hi in zip(c.min(0), c.max(0))),
                     " / ".join(str(p) for p in paper) if paper else "not given",
                     " / ".join(pct(r) for r in ri.mean(0)),
                     *metric_cells(mean_e),
                     f"{np.mean([r[3] for r in per['meshseg']]):.3f}"])
        for label, es in base.items():
            n = np.array([e["n_regions"] for e, _ in es], float)
            mean_e = {k: float(np.nanmean([e[k] for e, _ in es])) if not all(np.isnan(e[k]) for e, _ in es)
                      else float("nan") for k in MEASURES}
            rows.append([f"{x:g}", len(es), label, f"{n.mean():.1f}", f"{int(n.min())}-{int(n.max())}", "",
                         pct(mean_e["rand_index_error"]), *metric_cells(mean_e), f"{np.mean([s for _, s in es]):.3f}"])
        log(f"icosahedron X={x}")
    head = ["X %", "seeds", "method", "regions mean: stage 1 / 2 / 3", "min-max", "paper (stage 1 / 2 / 3)",
            "RI error per stage (mean)", *METRIC_HEADER, "seconds"]
    text = [
        "## 3. The paper's icosahedron, per stage",
        "",
        "`trimesh.creation.icosahedron()` subdivided 4 times with `trimesh.remesh.subdivide` (flat, "
        "not projected: 5,120 triangles, 20 true planar faces). Gaussian vertex noise per coordinate, "
        "sigma = X % of the mean edge length; X = 0 is one run. meshseg with default parameters "
        "(LSC on), and the README's noisy-CAD setting "
        f"(`{NOISY_CAD_TEXT}`) as a row of its own. The measures score the final labels against the "
        "20 true faces. The paper "
        "(Kim, Yun & Lee 2002) gives stage counts for X = 10 only: 1,256 after triangle merging, "
        "54 after region merging, 22 after boundary trimming.",
        peers_note(),
        "",
        table(head, rows),
    ]
    return "\n".join(text)


def section_psb(args, log, tally):
    import meshseg

    rows = []
    models = psb_models(args.data)
    if args.quick:
        models = sorted(models, key=lambda m: os.path.getsize(m[1]))[:2]
    for name, off, segs in models:
        mesh = meshseg.read_mesh(off)
        v, f = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
        refs = [np.asarray(meshseg.read_labels(p), np.int64) for p in segs]
        if any(len(r) != len(f) for r in refs):
            raise ValueError(f"{off}: {len(f)} faces after welding, label counts {sorted({len(r) for r in refs})}")
        n_h = np.mean([len(np.unique(r)) for r in refs])
        results = []
        for label, kw in (("meshseg LSC on", {}), ("meshseg LSC off", dict(lsc=False))):
            s, sec = run_meshseg(v, f, **kw)
            results.append((label, s.labels, sec))
        results += list(baselines(v, f))
        results += list(oracle(v, f, round(n_h)))
        for label, lab, sec in results:
            e = score(v, f, lab, refs)
            tally.add("PSB vs all human segmentations", label, e, n_h)
            rows.append([name, len(f), len(refs), f"{n_h:.1f}", label, int(e["n_regions"]),
                         *metric_cells(e), f"{sec:.3f}"])
        # Human-vs-human reference: each human segmentation scored against the others.
        hh = [score(v, f, refs[i], refs[:i] + refs[i + 1:]) for i in range(len(refs))] if len(refs) > 1 else []
        if hh:
            mean_e = {k: float(np.nanmean([e[k] for e in hh])) for k in MEASURES}
            rows.append([name, len(f), len(refs), f"{n_h:.1f}", "*human vs other humans (mean)*", f"{n_h:.1f}",
                         *metric_cells(mean_e), ""])
        log(f"psb {name}")
    head = ["model", "faces", "human segs", "human regions (mean)", "method", "regions", *METRIC_HEADER, "seconds"]
    text = [
        "## 4. Princeton Segmentation Benchmark models",
        "",
        "Each labelling scored against every human segmentation of the model and averaged, as PSB "
        "does. PSB segmentations are semantic parts (limbs, handles), which a surface-normal method "
        "does not look for: meshseg over-segments smooth organic surfaces into many normal-cone "
        "regions, so its scores here are poor by design and are reported as they are. The "
        "*human vs other humans* row is the agreement of the human segmentations among themselves.",
        peers_note().replace("truth count", "mean human region count, rounded,"),
        "",
        table(head, rows),
    ]
    return "\n".join(text)


class Tally:
    """Scores per (group, method) across the tables, for the summary of section 5."""

    def __init__(self):
        self.cases = {}

    def add(self, group, method, e, n_truth):
        self.cases.setdefault(group, {}).setdefault(method, []).append((e, float(n_truth)))


def cgal_version():
    try:
        with open("/usr/include/CGAL/version.h") as fh:
            for line in fh:
                if line.startswith("#define CGAL_VERSION "):
                    return line.split()[2]
    except OSError:
        pass
    return "?"


def peers_note():
    if cgal_built():
        return (f" CGAL rows (section 5): *{RG_LABEL}* and *{VSA_LABEL}* take no ground truth; "
                f"*{ORACLE_LABEL}* is told the true number of regions, which no other method is.")
    return " CGAL rows skipped: `benchmarks/peers/cgal_segment` is not built (see section 5)."


def section_peers(tally):
    head = "## 5. CGAL peers\n\n"
    if not cgal_built():
        return head + (
            "Skipped: `benchmarks/peers/cgal_segment` is not built. To build it (CGAL is header-only; "
            "Debian 12 has 5.5.1): `apt-get install -y libcgal-dev libeigen3-dev && "
            "benchmarks/peers/build.sh`, then rerun this script.\n")
    text = [
        head.rstrip("\n"),
        "",
        f"`benchmarks/peers/cgal_segment` (CGAL {cgal_version()}, see `benchmarks/peers/README.md`) "
        "on the same vertices and triangles, written to an OFF file with exact coordinates; the "
        "program orients the triangle soup (`orient_polygon_soup`) into a `Surface_mesh`. Its "
        "seconds are the CGAL segmentation call alone, timed by the program itself (no file I/O, "
        "no halfedge-mesh building).",
        "",
        f"- *{RG_LABEL}*: `Shape_detection::Region_growing` over `Polygon_mesh::One_ring_neighbor_query` "
        f"with `Least_squares_plane_fit_region`, seeds in `Least_squares_plane_fit_sorting` order; "
        f"max_angle = {BASELINE_ANGLE:g} deg (meshseg's `tri_angle` and the dihedral baseline's angle), "
        f"max_distance = {100 * RG_MAX_DISTANCE_REL:g} % of the bounding-box diagonal, "
        "min_region_size = 1 (no face is left unassigned, so no singleton labels are added).",
        f"- *{VSA_LABEL}*: `Surface_mesh_approximation::approximate_triangle_mesh` (L2,1 metric), "
        f"hierarchical seeding (proxies doubled per round, {VSA_RELAXATIONS} relaxations each) until "
        f"the fitting error is at most {VSA_ERROR_DROP:g} of that of one proxy per connected component "
        f"(CGAL's default criterion), then {VSA_ITERATIONS} iterations; CGAL also caps the count at a third of the "
        "faces (24 on the 72-face MFCAD part). Hierarchical seeding is deterministic (only CGAL's "
        "random seeding uses `std::rand`): repeated runs give the same labels.",
        f"- *{ORACLE_LABEL}*: the same VSA with `max_number_of_proxies` = the number of ground-truth "
        "regions (PSB: the mean human count, rounded). An **oracle**: it is told the size of the "
        "answer, which no other method is. Hitting the count does not make it accurate: VSA's "
        "area-weighted L2,1 error lets small faces join large neighbours and its Lloyd iterations "
        "can settle with one proxy over two true faces and two proxies in another.",
        "",
        "Summary of the tables above: per group of cases, the mean over cases (models x noise seeds) "
        "of the relative region-count error |n - n_truth| / n_truth, the Hamming distance and the "
        "Rand index error, and the worst case's Rand index error. meshseg appears with its default "
        "parameters only (LSC off against `.sharp.seg`, LSC on against `.patch.seg`, both on PSB).",
        "",
    ]
    rows = []
    for group, methods in tally.cases.items():
        for method, cases in methods.items():
            n = np.array([e["n_regions"] for e, _ in cases], float)
            t = np.array([nt for _, nt in cases])
            hd = np.array([e["hamming"] for e, _ in cases])
            ri = np.array([e["rand_index_error"] for e, _ in cases])
            rows.append([group, method, len(cases), f"{n.mean():.1f}", f"{t.mean():.1f}",
                         f"{100 * np.mean(np.abs(n - t) / t):.1f}%", fmt(float(np.nanmean(hd))),
                         pct(float(np.nanmean(ri))), pct(float(np.nanmax(ri)))])
    text.append(table(["group", "method", "cases", "regions mean", "truth regions mean", "count error mean",
                       "HD mean", "RI error mean", "RI error max"], rows))
    return "\n".join(text)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--data", default=os.path.join(REPO, "..", "shared", "data"),
                   help="data folder with groundtruth/ (default: ../shared/data from the repo root)")
    p.add_argument("--out", default=os.path.join(REPO, "benchmarks", "QUALITY.md"))
    p.add_argument("--quick", action="store_true",
                   help="fewer seeds, coarser remeshing, two small PSB models")
    p.add_argument("--surfaces-only", action="store_true",
                   help="run section 6 (fitted surfaces, the CAD preset) alone and replace it in --out")
    p.add_argument("--noisy-preset", action="store_true", default=True,
                   help="section 6: also segment the noisy remeshes with PRESETS['cad'] (the default)")
    p.add_argument("--no-noisy-preset", dest="noisy_preset", action="store_false",
                   help="section 6: skip segmenting the noisy remeshes with PRESETS['cad'] (minutes per part)")
    args = p.parse_args(argv)
    args.data = os.path.abspath(args.data)
    if not os.path.isdir(os.path.join(args.data, "groundtruth")):
        p.error(f"--data {args.data!r} has no groundtruth/ folder")

    t0 = time.perf_counter()

    def log(msg):
        print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    # Warm up numba so no table's seconds include compilation.
    import meshseg
    import trimesh

    box = trimesh.creation.box()
    for lsc in (True, False):
        meshseg.segment(np.asarray(box.vertices), np.asarray(box.faces), lsc=lsc)
    meshseg.segment(np.asarray(box.vertices), np.asarray(box.faces), **NOISY_CAD)
    meshseg.segment(np.asarray(box.vertices), np.asarray(box.faces), **SHARP_CAD)
    log("warm-up done")
    import quality_surfaces

    if args.surfaces_only:
        text = quality_surfaces.replace_section(args.out, quality_surfaces.section(args, log, sys.modules[__name__]))
        with open(args.out, "w") as fh:
            fh.write(text)
        log(f"wrote section 6 of {args.out}")
        return 0

    if not cgal_built():
        log(f"{PEER} not built: CGAL rows skipped (benchmarks/peers/build.sh builds it)")
    tally = Tally()
    parts = [header_block(args)]
    parts.append(section_cad(args, log, tally))
    noisy, summary = section_noisy(args, log, tally)
    parts.append(section_icosahedron(args, log, tally))
    parts.append(section_psb(args, log, tally))
    parts.insert(1, targets_block(args, summary))
    parts.insert(3, noisy)
    parts.append(section_peers(tally))
    parts.append(quality_surfaces.section(args, log, sys.modules[__name__]))
    with open(args.out, "w") as fh:
        fh.write("\n".join(parts))
    log(f"wrote {args.out}")
    return 0


# The README's documented setting for clean CAD tessellations (stage 1 alone).
CLEAN_CAD = dict(region_angle=None, trim_angle=None)
# The README's documented setting for noisy CAD meshes (normal filtering first).
NOISY_CAD = dict(lsc=False, tri_angle=25.0, normal_smoothing=5)
NOISY_CAD_TEXT = "lsc=False, tri_angle=25, normal_smoothing=5"
NOISY_CAD_LABEL = "meshseg noisy-CAD setting"
# The README's setting for noisy parts with sharp chamfers (guided filtering).
SHARP_CAD = dict(lsc=False, tri_angle=25.0, normal_smoothing=3, normal_filter="guided")
SHARP_CAD_TEXT = 'lsc=False, tri_angle=25, normal_smoothing=3, normal_filter="guided"'
SHARP_CAD_LABEL = "meshseg sharp-noisy-CAD setting"


def targets_block(args, noisy_summary):
    """The quality targets, checked against the tables' numbers.

    Clean parts are scored with the default parameters and with the setting
    the README documents for clean CAD (stage 1 alone); a target counts as
    met when either meets it. Noisy parts use the defaults (LSC off).
    """
    lines = [
        "## Quality targets",
        "",
        "Clean parts: default parameters, and the README's setting for clean CAD tessellations "
        "(stage 1 alone: `region_angle=None, trim_angle=None`); met when either meets the target. "
        "MFCAD is checked in both modes (LSC off against `.sharp.seg`, LSC on against `.patch.seg`). "
        "Noisy parts: default parameters with LSC off, the README's setting for noisy CAD meshes "
        f"(`{NOISY_CAD_TEXT}`) and its setting for noisy parts with sharp chamfers "
        f"(`{SHARP_CAD_TEXT}`); met when one of them meets the target.",
        "",
    ]
    rows = []

    def measured(v, f, ref, **kw):
        s, _ = run_meshseg(v, f, **kw)
        e = score(v, f, s.labels, [ref])
        exact = all(np.isclose(e[k], 0) or np.isnan(e[k]) for k in MEASURES)
        return s.n_regions, e["rand_index_error"], exact

    for name, off in cad_models(args.data):
        v, f, sharp, patch = load_cad(off)
        if name.startswith("mfcad/"):
            checks = [("LSC off vs .sharp.seg", sharp, False), ("LSC on vs .patch.seg", patch, True)]
            goal = "exact (all errors 0)"
        elif name.startswith(("abc/", "brepnet_f360/")):
            checks = [("LSC off vs .sharp.seg", sharp, False)]
            goal = "RI error <= 0.1%"
        else:
            continue
        for label, ref, lsc in checks:
            cells, met = [], False
            for kw in ({}, CLEAN_CAD):
                n, ri, exact = measured(v, f, ref, lsc=lsc, **kw)
                ok = exact if goal.startswith("exact") else ri <= 0.001
                met = met or ok
                cells.append(f"{n} vs {len(np.unique(ref))} regions, RI error {pct(ri)}" + (" (met)" if ok else ""))
            rows.append([name, f"clean, {label}: {goal}", *cells, "", "yes" if met else "**no**"])
    noisy = {}
    for name, x, label, n_truth, n_mean, cnt_err, ri_mean, ri_max, ok in noisy_summary:
        cell = (f"{n_mean:.1f} vs {n_truth} regions ({100 * cnt_err:.1f}%), RI error mean {pct(ri_mean)}, "
                f"max {pct(ri_max)}" + (" (met)" if ok == "yes" else ""))
        noisy.setdefault((name, x), {})[label] = (cell, ok == "yes")
    for (name, x), cells in noisy.items():
        plain, tuned, sharp = cells["meshseg LSC off"], cells[NOISY_CAD_LABEL], cells[SHARP_CAD_LABEL]
        rows.append([name, f"noisy X={x:g}: count within 10%, RI error <= 1%", plain[0], tuned[0], sharp[0],
                     "yes" if plain[1] or tuned[1] or sharp[1] else "**no**"])
    met = sum(r[-1] == "yes" for r in rows if r[1].startswith("noisy"))
    n_noisy = sum(r[1].startswith("noisy") for r in rows)
    alone = sum(c[NOISY_CAD_LABEL][1] for c in noisy.values())
    sharp_alone = sum(c[SHARP_CAD_LABEL][1] for c in noisy.values())
    plain_met = sum(c["meshseg LSC off"][1] for c in noisy.values())
    lines.append(table(["model", "target", "defaults", "documented setting (clean: stage 1 alone; noisy: "
                        f"`{NOISY_CAD_TEXT}`)", f"sharp-noisy-CAD setting (`{SHARP_CAD_TEXT}`)", "met"],
                       rows))
    lines += ["", f"Noisy targets met: {met} of {n_noisy} (defaults with LSC off: {plain_met}; "
              f"noisy-CAD setting: {alone}; sharp-noisy-CAD setting: {sharp_alone}).", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
