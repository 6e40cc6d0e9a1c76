"""The bodies of the ``meshseg`` subcommands (`meshseg.cli` parses and reports errors).

``segment`` and ``batch`` (one file read, segmented and written as one set
of outputs), ``simplify``, ``info``, ``demo`` and ``evaluate``. Each reads,
calls the library and writes; exceptions are left to `meshseg.cli.main`,
which turns them into one-line messages.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

from .cli import (
    DEFAULT_FORMATS,
    DEMO_FORMATS,
    DEMO_PNG_SIZE,
    _STAGE_NUMBER,
    _STAGE_NUMBER_ALL,
    _STAGE_TITLE,
    CommandError,
    _progress_enabled,
    _Status,
)


# ----------------------------------------------------------------------------
# segment


def _segment_params(args):
    return {
        "tri_angle": args.tri_angle,
        "lsc": args.lsc,
        "region_angle": args.region_angle,
        "trim_angle": args.trim_angle,
        "trim_order": args.trim_order,
        "unoriented": args.unoriented,
        "normal_smoothing": args.normal_smoothing,
        "normal_filter": args.normal_filter,
        "surfaces": args.surfaces,
    }


def _cmd_segment(args):
    status = _Status(_progress_enabled(args))
    t0 = time.perf_counter()
    try:
        seg, written, outdir = _segment_and_write(args, status)
    finally:
        status.close()
    seconds = time.perf_counter() - t0
    _print(_summary(args.input, seg, seconds, written, outdir))
    return 0


def _segment_and_write(args, status):
    """Read ``args.input``, segment it with `args`' options and write the outputs.

    What ``meshseg segment`` does for one file, without the printing; ``meshseg
    batch`` calls it for every file with ``input``, ``outdir`` and ``force``
    replaced. Returns ``(seg, written paths, outdir)``.
    """
    formats = _dedupe(f for group in (args.formats or [DEFAULT_FORMATS]) for f in group)
    params = _segment_params(args)
    from .io import read_mesh

    status.set(f"reading {args.input}")
    mesh = read_mesh(args.input)
    stem = _stem(args.input)
    outdir = _prepare_outdir(args.outdir)
    stages = _stages_that_run(params) if args.stages else ()
    targets = _targets(outdir, stem, formats, stages)
    _clean_stale(outdir, targets)
    _check_targets(targets, [args.input], args.force)
    _start_compile_helper(params, formats)
    seg, stats = _segment_mesh(mesh, params, status)
    written = _write_set(outdir, targets, mesh.vertices, mesh.faces, seg, stats, status,
                         png_size=args.png_size, view=args.view, curved=getattr(args, "curved", "keep"),
                         project=getattr(args, "project", "planes"))
    return seg, written, outdir


def _print(text):
    """One line (escaped) on stdout; a closed stdout or a broken pipe is not an error."""
    from .terminal import escape, write_line

    write_line(sys.stdout, escape(text))


def _print_block(lines):
    """Lines on stdout, each escaped on its own."""
    from .terminal import escape, write_line

    write_line(sys.stdout, "\n".join(escape(line) for line in lines))


def _segment_mesh(mesh, params, status):
    from .pipeline import segment
    from .stats import mesh_statistics

    m = mesh.n_faces

    def progress(name, sec):
        title = f"stage {_STAGE_NUMBER_ALL[name]} {_STAGE_TITLE[name]}"
        if sec is None:
            status.set(f"{title} on {m:,} triangles")
        else:
            rate = f"{m / sec:,.0f} triangles/s" if sec > 0 else "-"
            status.note(f"{title}: {sec:.2f} s ({rate})")

    seg = segment(mesh.vertices, mesh.faces, progress=progress, **params)
    status.set("input statistics")
    # reuse the adjacency segment() built (same faces) instead of rebuilding it
    stats = _input_stats(mesh, mesh_statistics(mesh.vertices, mesh.faces, topology=seg.topology))
    return seg, stats


def _input_stats(mesh, stats):
    from .output_set import name_fields

    out = {
        **name_fields("path", mesh.path),
        "stored_vertices": mesh.n_stored_vertices,
        "welded": mesh.n_welded,
        "unreferenced_vertices": mesh.n_unreferenced,
        "source_faces": mesh.n_source_faces,
        "parts": mesh.n_parts,
    }
    out.update(stats)
    return out


def _start_compile_helper(params, formats=()):
    from .pipeline import _start_compile_helper as start

    start(params["region_angle"], params["trim_angle"], extra=_helper_groups(params, formats))


def _helper_groups(params, formats=()):
    """The `meshseg._warmup` groups a command needs beyond the stages it runs."""
    extra = ["reading", "statistics"]
    if params.get("surfaces") or "surfaces" in formats:
        extra.append("surfaces")
    if any(f in ("html", "png") for f in formats):
        extra.append("pictures")
    return extra


def _stages_that_run(params):
    names = ["triangle_merging"]
    if params["region_angle"] is not None:
        names.append("region_merging")
    if params["trim_angle"] is not None:
        names.append("boundary_trimming")
    if params.get("surfaces"):
        names.append("surface_merging")
    return tuple(names)


def _stem(path):
    return os.path.splitext(os.path.basename(os.fspath(path)))[0] or "mesh"


def _dedupe(items):
    seen = []
    for x in items:
        if x not in seen:
            seen.append(x)
    return seen


def _prepare_outdir(outdir):
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise CommandError(f"{outdir}: output directory is an existing file")
    try:
        os.makedirs(outdir, exist_ok=True)
    except OSError as exc:
        raise CommandError(f"{outdir}: cannot create output directory ({exc.strerror or exc})") from None
    if not os.access(outdir, os.W_OK | os.X_OK):
        raise CommandError(f"{outdir}: output directory is not writable")
    return outdir


def _targets(outdir, stem, formats, stages):
    """(path, stage or None) for every file to write, in writing order."""
    suffix = {"simplified": "simplified.ply"}
    out = [(os.path.join(outdir, f"{stem}.{suffix.get(fmt, fmt)}"), None) for fmt in formats]
    for name in stages:
        n = _STAGE_NUMBER_ALL[name]
        for fmt in ("seg", "ply") + (("png",) if "png" in formats else ()):
            out.append((os.path.join(outdir, f"{stem}.stage{n}.{fmt}"), name))
    return out


def _check_targets(targets, inputs, force):
    """Refuse before writing anything: never an input, never an existing file without force."""
    real_inputs = {os.path.realpath(p) for p in inputs}
    existing = []
    for path, _ in targets:
        real = os.path.realpath(path)
        if real in real_inputs or any(
            os.path.exists(path) and os.path.exists(p) and os.path.samefile(path, p) for p in inputs
        ):
            raise CommandError(
                f"{path}: output would overwrite the input file; choose another --outdir"
            )
        if os.path.isdir(path):
            raise CommandError(f"{path}: output name is an existing directory")
        if os.path.exists(path):
            existing.append(path)
    if existing and not force:
        if len(existing) == 1:
            raise CommandError(f"{existing[0]}: already exists (use --force to overwrite)")
        raise CommandError(
            f"{existing[0]}: already exists, and {len(existing) - 1} more of the "
            f"{len(targets)} output files (use --force to overwrite)"
        )


def _clean_stale(outdir, targets):
    from .output_set import clean_stale

    clean_stale(outdir, [p for p, _ in targets])


def _write_set(outdir, targets, vertices, faces, seg, stats, status, png_size=None, view=None, curved="keep",
               project="planes"):
    """Write `targets` as one set (`meshseg.output_set`): the report last, with its siblings' hashes."""
    from .export import _suffix, write_segmentation
    from .output_set import OutputError, OutputSet

    out = OutputSet(outdir)
    ordered = [t for t in targets if _suffix(t[0]) != ".json"] + [t for t in targets if _suffix(t[0]) == ".json"]
    try:
        for path, stage in ordered:
            status.set(f"writing {path}")
            suffix = _suffix(path)
            tmp = out.temporary(path, suffix)
            extra = {"outputs": out.manifest()} if suffix == ".json" else {}
            try:
                write_segmentation(tmp, vertices, faces, seg, stage=stage, mesh_stats=stats,
                                   png_size=png_size, view=view, curved=curved, project=project, **extra)
            except OutputError:
                raise
            except OSError as exc:
                raise OutputError(path, exc) from None
        out.commit()
    except BaseException:
        out.abort()
        raise
    return [p for p, _ in targets]


def _summary(label, seg, seconds, written, outdir):
    counts = ", ".join(
        f"stage {_STAGE_NUMBER_ALL[k]}: {v:,}" for k, v in seg.stage_region_counts.items()
    )
    names = ", ".join(os.path.basename(p) for p in written)
    where = os.path.normpath(outdir)
    # the surfaces are named when a written file needed them (json, surfaces.csv)
    surf = seg.__dict__.get("surfaces")
    kinds = f"; {surf.summary()}" if surf is not None else ""
    return (
        f"{label}: {seg.n_regions:,} regions ({counts}{kinds}) from {seg.n_faces:,} triangles "
        f"in {seconds:.2f} s; wrote {len(written)} file{'' if len(written) == 1 else 's'} "
        f"to {where}{os.sep}: {names}"
    )


def _cmd_batch(args):
    from .batching import run_command

    return run_command(args)


# ----------------------------------------------------------------------------
# simplify


def _cmd_simplify(args):
    from .export import MESH_SUFFIXES, write_mesh
    from .io import read_mesh
    from .simplify import simplify

    out = args.output
    suffix = os.path.splitext(out)[1].lower()
    if suffix not in MESH_SUFFIXES:
        raise CommandError(f"{out}: unsupported output format '{suffix}' (supported: {', '.join(MESH_SUFFIXES)})")
    status = _Status(_progress_enabled(args))
    t0 = time.perf_counter()
    try:
        status.set(f"reading {args.input}")
        mesh = read_mesh(args.input)
        outdir = os.path.dirname(os.path.abspath(out))
        if not os.path.isdir(outdir):
            raise CommandError(f"{out}: output directory {outdir} does not exist")
        _check_targets([(out, None)], [args.input], args.force)
        seg, _ = _segment_mesh(mesh, _segment_params(args), status)
        status.set(f"simplifying {seg.n_regions:,} regions")
        res = simplify(mesh.vertices, mesh.faces, seg, tolerance=args.tolerance, curved=args.curved,
                       project=args.project)
        status.set(f"writing {out}")
        write_mesh(out, res.vertices, res.faces, res.labels)
    finally:
        status.close()
    seconds = time.perf_counter() - t0
    kept = f", {res.n_untriangulable:,} kept as they were" if res.n_untriangulable else ""
    if args.curved == "decimate":
        kept += f", {res.decimated.size:,} decimated"
    if args.project == "surfaces":
        kept += f", {res.projected.size:,} projected"
    _print(
        f"{args.input}: {res.input_faces:,} -> {res.faces.shape[0]:,} triangles "
        f"({res.vertices.shape[0]:,} vertices), {res.n_regions:,} regions "
        f"({int(res.planar.sum()):,} planar{kept}), largest distance {res.max_distance:.3g} "
        f"(tolerance {res.tolerance:.3g}) in {seconds:.2f} s; wrote {out}"
    )
    return 0


# ----------------------------------------------------------------------------
# info


def _cmd_info(args):
    from .io import read_mesh
    from .stats import mesh_statistics

    mesh = read_mesh(args.input)
    stats = _input_stats(mesh, mesh_statistics(mesh.vertices, mesh.faces))
    if args.json:
        _print_block(json.dumps(_json_safe(stats), indent=1).split("\n"))
        return 0
    s = stats
    yes = lambda b: "yes" if b else "no"  # noqa: E731
    rows = [
        ("file", s["path"]),
        ("parts", f"{s['parts']:,}"),
        ("vertices stored", f"{s['stored_vertices']:,}"),
        ("vertices after welding", f"{s['vertices']:,} ({s['welded']:,} coincident merged, "
         f"{s['unreferenced_vertices']:,} unused dropped)"),
        ("faces in file", f"{s['source_faces']:,}"),
        ("triangles", f"{s['triangles']:,}"),
        ("edges", f"{s['edges']:,}"),
        ("boundary edges", f"{s['boundary_edges']:,}"),
        ("non-manifold edges", f"{s['non_manifold_edges']:,}"),
        ("watertight", yes(s["watertight"])),
        ("degenerate faces", f"{s['degenerate_faces']:,}"),
        ("components", f"{s['components']:,} (sharing a vertex); {s['edge_components']:,} (sharing an edge)"),
        ("consistently oriented", f"{yes(s['consistently_oriented'])} "
         f"({s['inconsistent_edges']:,} edges wound the same way by both faces)"),
        ("mean edge length", f"{s['mean_edge_length']:.6g}"),
        ("bounding box", f"{_vec(s['bbox_min'])} to {_vec(s['bbox_max'])}"),
        ("surface area", f"{s['surface_area']:.6g}"),
    ]
    width = max(len(k) for k, _ in rows)
    _print_block(f"{k:<{width}}  {v}" for k, v in rows)
    return 0


def _vec(x):
    return "(" + ", ".join(f"{c:.4g}" for c in x) + ")"


def _json_safe(x):
    from .export import _plain

    return _plain(x)


# ----------------------------------------------------------------------------
# demo


def _cmd_demo(args):
    from . import demo
    from .io import read_mesh
    from .stats import mesh_statistics

    status = _Status(_progress_enabled(args))
    t0 = time.perf_counter()
    params = {
        "tri_angle": 20.0, "lsc": True, "region_angle": 30.0,
        "trim_angle": 15.0, "trim_order": 3, "unoriented": False, "normal_smoothing": 0,
        "normal_filter": "bilateral",
    }
    stages = _stages_that_run(params)
    try:
        outdir = _prepare_outdir(args.outdir)
        status.set("building the noisy icosahedron")
        v, f = demo.noisy_icosahedron()
        cad = read_mesh(demo.bundled_model_path())
        models = [
            ("icosahedron_x10", "noisy icosahedron, X = 10", v, f, None),
            ("featuretype", "featuretype.STL (CAD, MIT)", cad.vertices, cad.faces, cad),
        ]
        targets = {
            key: _targets(outdir, key, DEMO_FORMATS, stages) for key, *_ in models
        }
        _clean_stale(outdir, [t for ts in targets.values() for t in ts])
        _check_targets([t for ts in targets.values() for t in ts], [], args.force)
        _start_compile_helper(params, DEMO_FORMATS)
        rows, written = [], []
        for key, title, vv, ff, mesh in models:
            status.set(f"segmenting {title}: {ff.shape[0]:,} triangles")
            from .pipeline import segment

            seg = segment(vv, ff, **params)
            stats = mesh_statistics(vv, ff)
            if mesh is not None:
                stats = _input_stats(mesh, stats)
            else:
                stats = {"path": None, "generator": "meshseg.demo.noisy_icosahedron()", **stats}
            written += _write_set(outdir, targets[key], vv, ff, seg, stats, status, png_size=DEMO_PNG_SIZE)
            rows.append((title, ff.shape[0], seg, sum(seg.stage_seconds.values())))
    finally:
        status.close()
    _print_block([
        *_demo_table(rows, demo.PAPER_ICOSAHEDRON_COUNTS).split("\n"),
        "(seconds: all three stages; the first run after installing also compiles the kernels, once)",
        "",
    ])
    _print(
        f"demo: segmented {len(rows)} models in {time.perf_counter() - t0:.2f} s; "
        f"wrote {len(written)} files to {os.path.normpath(outdir)}{os.sep} "
        "(open the .ply files in MeshLab or Blender; *.stageN.ply show each stage)"
    )
    _print_block([
        "pictures and viewers (open the .html files in a browser, offline):",
        *(f"  {path}" for path in written if path.endswith((".html", ".png"))),
    ])
    return 0


def _demo_table(rows, paper):
    head = ("model", "triangles", "stage 1", "stage 2", "stage 3", "seconds")
    lines = []
    for title, m, seg, sec in rows:
        c = seg.stage_region_counts
        lines.append((title, f"{m:,}", *(f"{c.get(k, 0):,}" for k in _STAGE_NUMBER), f"{sec:.2f}"))
        if title.startswith("noisy icosahedron"):
            lines.append(("  paper (Kim, Yun & Lee 2002)", f"{m:,}", *(f"{paper[k]:,}" for k in _STAGE_NUMBER), ""))
    widths = [max(len(r[i]) for r in [head, *lines]) for i in range(len(head))]

    def fmt(r):
        return "  ".join(
            r[i].ljust(widths[i]) if i == 0 else r[i].rjust(widths[i]) for i in range(len(r))
        ).rstrip()

    title = "regions after each stage (1 triangle merging, 2 region merging, 3 boundary trimming)"
    return "\n".join([title, fmt(head), *(fmt(r) for r in lines)])


# ----------------------------------------------------------------------------
# evaluate


_MEASURES = (
    ("cut_discrepancy", "cut discrepancy"),
    ("hamming", "Hamming distance"),
    ("hamming_rm", "  missing rate (Rm)"),
    ("hamming_rf", "  false alarm rate (Rf)"),
    ("rand_index_error", "Rand index error (1 - RI)"),
    ("gce", "global consistency error"),
    ("lce", "local consistency error"),
)
_DISTORTIONS = (
    ("l21_distortion", "L2,1 normal distortion"),
    ("l2_distortion", "L2 plane distortion"),
)


def _cmd_evaluate(args):
    from .io import read_labels, read_mesh
    from .metrics import evaluate

    mesh = read_mesh(args.mesh)
    labels = read_labels(args.labels, n_faces=mesh.n_faces)
    truths = [read_labels(p, n_faces=mesh.n_faces) for p in args.ground_truths]
    for path, lab in [(args.labels, labels)] + list(zip(args.ground_truths, truths)):
        if lab.size and lab.min() < 0:
            raise CommandError(f"{path}: labels must be >= 0, got {int(lab.min())}")
    scores = evaluate(mesh.vertices, mesh.faces, labels, truths)
    if args.json:
        _print_block(json.dumps(_json_safe(scores), indent=1).split("\n"))
        return 0
    rows = [("measure", "value")]
    for key, title in _MEASURES:
        value = scores[key]
        rows.append((title, "undefined" if not math.isfinite(value) else f"{value:.4f}"))
    rows.append(("regions in LABELS", f"{scores['n_regions']:,}"))
    rows.append((
        "regions in ground truth",
        f"{scores['n_regions_ground_truth']:.4g} (mean over {scores['n_ground_truths']})",
    ))
    # Distortions are in the mesh's units (area, length to the fourth):
    # LABELS' beside the ground truths' mean, to compare with.
    for key, title in _DISTORTIONS:
        rows.append((title, f"{scores[key]:.4g}"))
        rows.append(("  of the ground truth", f"{scores[key + '_ground_truth']:.4g} (mean)"))
    width = max(len(r[0]) for r in rows)
    _print_block([
        f"{args.labels} against {len(truths)} ground truth(s), {mesh.n_faces:,} triangles",
        *(f"{k:<{width}}  {v}" for k, v in rows),
    ])
    return 0
