"""QUALITY.md section 6: fitted surfaces and the CAD preset (`meshseg.PRESETS["cad"]`).

* Fitting accuracy on the ground-truth patches themselves (`fit_surfaces`
  with the `.patch.seg` labels): the share of the patch area given the
  patch's B-rep kind (bspline patches left out: any kind may fit them),
  the cylinder radius and axis errors and the plane normal errors against
  `.patches.json`; clean parts and the remeshes of section 2 with noise
  X = 5 (patch labels carried over the same way).
* Segmentation with `PRESETS["cad"]` against `.surface.seg`: clean parts
  (targets: mean RI error <= 0.1 %, each <= 0.5 %, region counts within
  5 %) and remeshed noisy parts at X = 5 and 10 (count within 10 %, RI
  error <= 1 % in every case).
* Beside meshseg in the segmentation table, when ``benchmarks/peers/cgal_shapes``
  is built (``benchmarks/peers/build.sh``): CGAL's efficient RANSAC on the
  mesh vertices (a face takes the shape of two of its three vertices) and
  on the face centroids, and CGAL's region growing of planes, cylinders and
  spheres, each with its region count, Rand index error against
  `.surface.seg`, share of patch area given the patch's B-rep kind and
  seconds; skipped with a note when the program is not built.

Run through `quality.py` (the whole file) or alone: ``python
benchmarks/quality.py --surfaces-only [--quick]`` replaces section 6 of
QUALITY.md and keeps the rest.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import tempfile
import time

import numpy as np

TITLE = "## 6. Fitted surfaces and the CAD preset"
PRIMITIVES = ("plane", "cylinder", "cone", "sphere", "torus")
SHAPES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peers", "cgal_shapes")
SHAPES_SEED = 0
MESHSEG_LABEL = 'meshseg PRESETS["cad"]'
# (column label, cgal_shapes arguments)
PEERS = (("CGAL RANSAC (vertices)", ("ransac", "--points", "vertices")),
         ("CGAL RANSAC (centroids)", ("ransac", "--points", "centroids")),
         ("CGAL region growing", ("rg",)))


def shapes_built():
    return os.access(SHAPES, os.X_OK)


def run_shapes(q, v, f, method, *options):
    """One run of ``cgal_shapes``: (labels, kind of each face, the program's JSON report)."""
    with tempfile.TemporaryDirectory() as tmp:
        off, seg = os.path.join(tmp, "mesh.off"), os.path.join(tmp, "labels.seg")
        q.write_off(off, v, f)
        run = subprocess.run([SHAPES, method, off, seg, *options, "--seed", str(SHAPES_SEED)],
                             capture_output=True, text=True)
        if run.returncode != 0:
            raise RuntimeError(f"{SHAPES} {method} failed ({run.returncode}): {run.stderr.strip()}")
        labels = np.loadtxt(seg, dtype=np.int64, ndmin=1)
    info = json.loads(run.stdout.strip().splitlines()[-1])
    if len(labels) != len(f) or len(info["kinds"]) != info["labels"]:
        raise RuntimeError(f"{SHAPES} wrote {len(labels)} labels for {len(f)} faces")
    return labels, np.asarray(info.pop("kinds"))[labels], info


def kind_share(v, f, face_kind, patch, meta):
    """Share of the area of primitive patches (bspline left out) whose faces are given the patch's kind."""
    gt = {p["patch"]: p["surface"] for p in meta}
    face_gt = np.array([gt.get(int(p), "") for p in patch])
    keep = np.isin(face_gt, PRIMITIVES)
    a = _areas(v, f)
    tot = a[keep].sum()
    return float(a[keep & (face_kind == face_gt)].sum() / tot) if tot else float("nan")


def peer_cells(q, v, f, surf, patch, meta, tally):
    """One cell per CGAL peer: regions (and the unassigned share of the area), RI error, right kind, seconds."""
    if not shapes_built():
        return []
    cells = []
    a = _areas(v, f)
    for label, args in PEERS:
        labels, kinds, info = run_shapes(q, v, f, *args)
        ri = q.score(v, f, labels, [surf])["rand_index_error"]
        share = kind_share(v, f, kinds, patch, meta)
        un = a[kinds == "unassigned"].sum() / a.sum()
        nt = len(np.unique(surf))
        tally.setdefault(label, []).append((ri, share, abs(info["shapes"] - nt) / nt, un))
        regions = f"{info['shapes']} (+{100 * un:.1f}% unassigned)" if un else str(info["shapes"])
        cells.append(f"{regions}; {q.pct(ri)}; {100 * share:.2f}%; {info['detect_seconds']:.2f} s")
    return cells


def peer_header():
    if not shapes_built():
        return []
    return [f"{label}: regions; RI error; right kind (area); seconds" for label, _ in PEERS]


def _areas(v, f):
    from meshseg.geometry import face_geometry

    return face_geometry(v, f)[1]


def fitting_row(name, v, f, patch, meta, label):
    from meshseg import fit_surfaces

    t = time.perf_counter()
    s = fit_surfaces(v, f, patch)
    sec = time.perf_counter() - t
    area = np.bincount(patch, weights=_areas(v, f), minlength=len(s))
    ok = tot = 0.0
    rad, ax, nrm, wrong = [], [], [], []
    for p in meta:
        r, gt = p["patch"], p["surface"]
        if r >= len(s) or s.kind[r] == "empty" or gt not in ("plane", "cylinder", "cone", "sphere", "torus"):
            continue
        tot += area[r]
        if s.kind[r] == gt:
            ok += area[r]
        else:
            wrong.append(f"{gt}->{s.kind[r]}")
        par = s.parameters(r)
        if gt == "cylinder" and s.kind[r] == "cylinder" and "radius" in p:
            rad.append(abs(par["radius"] - p["radius"]) / p["radius"])
            ax.append(math.degrees(math.acos(min(1.0, abs(float(np.dot(par["axis"], p["axis_dir"])))))))
        if gt == "plane" and s.kind[r] == "plane" and "normal" in p:
            nrm.append(math.degrees(math.acos(min(1.0, abs(float(np.dot(par["normal"], p["normal"])))))))
    share = ok / tot if tot else float("nan")

    def mx(x, scale=1.0, fmt="{:.3f}"):
        return fmt.format(scale * max(x)) if x else ""

    kinds = ", ".join(f"{n} {k}" for k, n in s.counts().items())
    mist = ", ".join(f"{n}x {w}" for w, n in sorted({w: wrong.count(w) for w in wrong}.items()))
    return [name, label, len(f), f"{100 * share:.2f}%", mx(rad, 100, "{:.3f}%"), mx(ax), mx(nrm, 1, "{:.4f}"),
            f"{s.noise / s.diagonal:.2e}", kinds, mist, f"{sec:.2f}"], share


def section(args, log, q):
    """(markdown, summary rows) of section 6; `q` is the quality module."""
    import meshseg

    cad = dict(meshseg.PRESETS["cad"])
    fit_rows, seg_rows, targets = [], [], []
    seeds = range(1 if args.quick else 3)
    target = 3.0 if args.quick else 1.5
    clean_ri, clean_ok = [], []
    peer_tally = {}  # case group -> peer label -> [(RI error, right kind, count error, unassigned)]
    for name, off in q.cad_models(args.data):
        v0, f0, _, patch0 = q.load_cad(off)
        meta = json.load(open(off[:-4] + ".patches.json"))["patches"]
        surf0 = np.asarray(meshseg.read_labels(off[:-4] + ".surface.seg"), dtype=np.int64)
        row, share = fitting_row(name, v0, f0, patch0, meta, "clean")
        fit_rows.append(row)
        targets.append((name, "fitting, clean: right kind >= 98% of area", share >= 0.98, row[3]))
        s, sec = q.run_meshseg(v0, f0, **cad)
        e = q.score(v0, f0, s.labels, [surf0])
        nt = len(np.unique(surf0))
        cnt = abs(s.n_regions - nt) / nt
        ri = e["rand_index_error"]
        clean_ri.append(ri)
        ok = ri <= 0.005 and cnt <= 0.05
        clean_ok.append(ok)
        kind = kind_share(v0, f0, s.surfaces.kind[s.labels], patch0, meta)
        peer_tally.setdefault("clean", {}).setdefault(MESHSEG_LABEL, []).append((ri, kind, cnt, 0.0))
        seg_rows.append([name, "clean", 1, nt, s.n_regions, f"{100 * cnt:.1f}%", q.pct(ri), q.pct(ri),
                         s.surfaces.summary(), f"{sec:.2f}", "yes" if ok else "**no**", f"{100 * kind:.2f}%",
                         *peer_cells(q, v0, f0, surf0, patch0, meta, peer_tally.setdefault("clean", {}))])
        log(f"surfaces clean {name}")
        if name.startswith("mfcad/"):
            continue  # 72-100 triangles: the remesh of section 2 is not made for them here
        v, f, idx, used, _ = q.faithful_remesh(v0, f0, target)
        patch, surf = patch0[idx], surf0[idx]
        nt = len(np.unique(surf))
        vn = q.add_noise(v, f, 5.0, 0)
        row, share = fitting_row(name, vn, f, patch, meta, "remeshed, X = 5")
        fit_rows.append(row)
        targets.append((name, "fitting, X = 5: right kind >= 95% of area", share >= 0.95, row[3]))
        for x in (5.0, 10.0):
            if not args.noisy_preset:
                # surface merging from stage 1's regions of a noisy remesh is
                # not run by default: its region count says why
                vn = q.add_noise(v, f, x, 0)
                s1 = meshseg.segment(vn, f, **{**cad, "surfaces": False})
                seg_rows.append([name, f"remeshed, X = {x:g}", 0, nt, f"not run (stage 1: {s1.n_regions:,} regions)",
                                 "", "", "", "", "", "**no** (not run)", "",
                                 *peer_cells(q, vn, f, surf, patch, meta, peer_tally.setdefault(f"X = {x:g}", {}))])
                targets.append((name, f"CAD preset, X = {x:g}: count within 10%, RI error <= 1%", False, "not run"))
                continue
            ns, ris, secs, summ, kinds = [], [], [], "", []
            for seed in seeds:
                vn = q.add_noise(v, f, x, seed)
                s, sec = q.run_meshseg(vn, f, **cad)
                e = q.score(vn, f, s.labels, [surf])
                ns.append(s.n_regions)
                ris.append(e["rand_index_error"])
                secs.append(sec)
                summ = s.surfaces.summary()
                kinds.append(kind_share(vn, f, s.surfaces.kind[s.labels], patch, meta))
            vn = q.add_noise(v, f, x, 0)
            cnt = abs(np.mean(ns) - nt) / nt
            ok = cnt <= 0.10 and max(ris) <= 0.01
            peer_tally.setdefault(f"X = {x:g}", {}).setdefault(MESHSEG_LABEL, []).append(
                (np.mean(ris), np.mean(kinds), cnt, 0.0))
            seg_rows.append([name, f"remeshed, X = {x:g}", len(ns), nt, f"{np.mean(ns):.1f}", f"{100 * cnt:.1f}%",
                             q.pct(np.mean(ris)), q.pct(max(ris)), summ, f"{np.mean(secs):.2f}",
                             "yes" if ok else "**no**", f"{100 * np.mean(kinds):.2f}%",
                             *peer_cells(q, vn, f, surf, patch, meta, peer_tally.setdefault(f"X = {x:g}", {}))])
            targets.append((name, f"CAD preset, X = {x:g}: count within 10%, RI error <= 1%", ok,
                            f"{np.mean(ns):.1f} vs {nt}, RI max {q.pct(max(ris))}"))
            log(f"surfaces noisy {name} X={x:g}")
    mean_ok = float(np.mean(clean_ri)) <= 0.001
    text = [
        TITLE,
        "",
        "`meshseg.fit_surfaces` on the ground-truth patches (`.patch.seg` labels): the share of patch area "
        "whose fitted kind is the B-rep kind of `.patches.json` (bspline patches left out), the largest "
        "cylinder radius error, cylinder axis error (degrees) and plane normal error (degrees) among "
        "patches of the right kind, the measured noise (relative to the bounding-box diagonal), the kinds "
        "found and the misses. Remeshed rows: the remesh of section 2 "
        f"(target edge {target:g} %), patch labels carried over, Gaussian noise X = 5 (seed 0).",
        "",
        q.table(["model", "mesh", "faces", "right kind (area)", "cylinder radius err max", "axis err max (deg)",
                 "plane normal err max (deg)", "noise / diagonal", "kinds", "misses", "seconds"], fit_rows),
        "",
        "Segmentation with `PRESETS[\"cad\"]` (`"
        + ", ".join(f"{k}={v!r}" for k, v in cad.items()) + "`) against `.surface.seg` "
        f"(carried over to the remeshes like `.sharp.seg` in section 2; {len(seeds)} seed(s) per noise level). "
        "Targets: clean, RI error <= 0.5 % on every part, <= 0.1 % on average, counts within 5 %; "
        "noisy X = 5 and 10, mean count within 10 % and RI error <= 1 % for every seed.",
        "",
        peers_text(),
        "",
        q.table(["model", "mesh", "runs", "truth regions (.surface.seg)", "regions", "count error", "RI error mean",
                 "RI error max", "surfaces (last run)", "seconds", "target met", "right kind (area)",
                 *peer_header()], seg_rows),
        "",
        peers_summary(q, peer_tally),
        f"Clean mean RI error: {q.pct(float(np.mean(clean_ri)))} (target <= 0.1 %: "
        f"{'met' if mean_ok else '**not met**'}); clean parts meeting their own target: "
        f"{sum(clean_ok)} of {len(clean_ok)}; noisy cases met: "
        f"{sum(ok for n, t, ok, _ in targets if t.startswith('CAD preset'))} of "
        f"{sum(t.startswith('CAD preset') for n, t, ok, _ in targets)}; fitting targets met: "
        f"{sum(ok for n, t, ok, _ in targets if t.startswith('fitting'))} of "
        f"{sum(t.startswith('fitting') for n, t, ok, _ in targets)}.",
        "",
    ]
    return "\n".join(text)


def peers_text():
    """What the CGAL columns of the segmentation table are."""
    if not shapes_built():
        return ("CGAL shape-detection columns skipped: `benchmarks/peers/cgal_shapes` is not built "
                "(`benchmarks/peers/build.sh`, needs Debian's `libcgal-dev`).")
    return (
        "*right kind (area)*: the share of the area of the primitive patches (bspline left out) whose faces get "
        "their patch's B-rep kind, from the kind of their region. CGAL columns: `benchmarks/peers/cgal_shapes` "
        "(see `benchmarks/peers/README.md`) on the same mesh (the noisy rows: seed 0; run there even when meshseg "
        "is not), parameters derived from the mesh alone: epsilon = max(1 % of the bounding-box diagonal, 3 x its "
        "noise estimate), cluster_epsilon = max(1 % of the diagonal, the mean edge length), normal threshold 0.9, "
        "at least max(3, 1 % of the points) points per shape, seed "
        f"{SHAPES_SEED}. *RANSAC (vertices)*: `Efficient_RANSAC` (planes, cylinders, cones, spheres, tori) on the "
        "vertices with area-weighted normals, a face taking the shape of at least two of its vertices; "
        "*RANSAC (centroids)*: the same on the face centroids with the face normals; *region growing*: "
        "planes grown over the mesh (`Polygon_mesh::Least_squares_plane_fit_region`), cylinders and spheres over "
        "the face centroids (`Point_set::Least_squares_cylinder_fit_region`, `..._sphere_fit_region`), larger "
        "area first. Faces no shape takes are unassigned: each is a region of its own for the Rand index and "
        "counts as a wrong kind; *regions* counts the shapes only. Seconds: the CGAL detection alone, timed by "
        "the program. RANSAC depends on its seed: over seeds 0-4 on the four larger clean parts, its RI error "
        "moved by up to 1.9 points and its right-kind share by up to 46 points (abc, centroids: 4.5-50.1 %); "
        "region growing shuffles only inside its cylinder fits (identical results for seeds 0-4 there). RANSAC's score is the number of inliers, with no "
        "preference for the simpler kind: within epsilon, flat cones and tori take plane patches, and vertices on "
        "sharp edges, whose normal averages two surfaces, fit no shape (on the MFCAD parts, every vertex lies on "
        "a sharp edge)."
    )


def peers_summary(q, tally):
    """Means per case group and CGAL peer (empty when the peer is not built)."""
    if not shapes_built() or not tally:
        return ""
    rows = []
    for group, methods in tally.items():
        for label in (MESHSEG_LABEL, *(label for label, _ in PEERS)):
            r = np.array(methods.get(label, []), dtype=float).reshape(-1, 4)
            if len(r):
                rows.append([group, label, len(r), q.pct(r[:, 0].mean()), q.pct(r[:, 0].max()),
                             f"{100 * r[:, 1].mean():.2f}%", f"{100 * r[:, 2].mean():.1f}%",
                             f"{100 * r[:, 3].mean():.1f}%"])
    return "Means over the rows above (meshseg: the rows it was run on):\n\n" + q.table(
        ["cases", "method", "rows", "RI error mean", "RI error max", "right kind (area) mean", "count error mean",
         "unassigned area mean"], rows)


def replace_section(path, new_text):
    """QUALITY.md with section 6 replaced by (or, when absent, followed by) `new_text`."""
    try:
        with open(path) as fh:
            old = fh.read()
    except FileNotFoundError:
        old = ""
    i = old.find(TITLE)
    head = old[:i] if i >= 0 else old
    if head and not head.endswith("\n\n"):
        head = head.rstrip("\n") + "\n\n"
    return head + new_text
