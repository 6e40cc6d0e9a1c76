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

Run through `quality.py` (the whole file) or alone: ``python
benchmarks/quality.py --surfaces-only [--quick]`` replaces section 6 of
QUALITY.md and keeps the rest.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

TITLE = "## 6. Fitted surfaces and the CAD preset"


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
        seg_rows.append([name, "clean", 1, nt, s.n_regions, f"{100 * cnt:.1f}%", q.pct(ri), q.pct(ri),
                         s.surfaces.summary(), f"{sec:.2f}", "yes" if ok else "**no**"])
        log(f"surfaces clean {name}: {' | '.join(map(str, seg_rows[-1]))}")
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
                                 "", "", "", "", "", "**no** (not run)"])
                targets.append((name, f"CAD preset, X = {x:g}: count within 10%, RI error <= 1%", False, "not run"))
                continue
            ns, ris, secs, summ = [], [], [], ""
            for seed in seeds:
                vn = q.add_noise(v, f, x, seed)
                s, sec = q.run_meshseg(vn, f, **cad)
                e = q.score(vn, f, s.labels, [surf])
                ns.append(s.n_regions)
                ris.append(e["rand_index_error"])
                secs.append(sec)
                summ = s.surfaces.summary()
            cnt = abs(np.mean(ns) - nt) / nt
            ok = cnt <= 0.10 and max(ris) <= 0.01
            seg_rows.append([name, f"remeshed, X = {x:g}", len(ns), nt, f"{np.mean(ns):.1f}", f"{100 * cnt:.1f}%",
                             q.pct(np.mean(ris)), q.pct(max(ris)), summ, f"{np.mean(secs):.2f}",
                             "yes" if ok else "**no**"])
            targets.append((name, f"CAD preset, X = {x:g}: count within 10%, RI error <= 1%", ok,
                            f"{np.mean(ns):.1f} vs {nt}, RI max {q.pct(max(ris))}"))
            log(f"surfaces noisy {name} X={x:g}: {' | '.join(map(str, seg_rows[-1]))}")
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
        q.table(["model", "mesh", "runs", "truth regions (.surface.seg)", "regions", "count error", "RI error mean",
                 "RI error max", "surfaces (last run)", "seconds", "target met"], seg_rows),
        "",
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
