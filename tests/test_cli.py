"""The meshseg command line, through main([...]) and the installed script."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest
import trimesh

import meshseg
from meshseg.cli import main
from meshseg.stats import mesh_statistics

DATA = pathlib.Path(__file__).parent / "data"
PART = DATA / "featuretype.STL"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def script():
    exe = shutil.which("meshseg")
    return [exe] if exe else [sys.executable, "-m", "meshseg"]


@pytest.fixture(scope="module")
def part_seg():
    mesh = meshseg.read_mesh(PART)
    return mesh, meshseg.segment(mesh.vertices, mesh.faces)


# ----------------------------------------------------------------------------
# segment


def test_segment_writes_seg_ply_json_matching_segment(capsys, tmp_path, part_seg):
    mesh, seg = part_seg
    code, out, err = run(capsys, "segment", PART, "-o", tmp_path)
    assert code == 0, err
    assert err == ""  # no progress display when stderr is not a terminal
    assert sorted(os.listdir(tmp_path)) == ["featuretype.json", "featuretype.ply", "featuretype.seg"]
    (summary,) = out.strip().splitlines()
    assert f"{seg.n_regions} regions" in summary and "wrote 3 files" in summary
    labels = [int(x) for x in (tmp_path / "featuretype.seg").read_text().splitlines()]
    assert labels == seg.labels.tolist()
    ply = trimesh.load(tmp_path / "featuretype.ply", process=False)
    colors = ply.visual.face_colors
    for r in range(seg.n_regions):
        assert np.unique(colors[seg.labels == r], axis=0).shape[0] == 1
    pairs = seg.boundaries.region_pairs
    first = {r: colors[np.flatnonzero(seg.labels == r)[0]] for r in range(seg.n_regions)}
    assert all((first[a] != first[b]).any() for a, b in pairs.tolist())
    rep = json.loads((tmp_path / "featuretype.json").read_text())
    assert rep["n_regions"] == seg.n_regions
    assert [r["faces"] for r in rep["regions"]] == seg.region_face_counts.tolist()
    stats = mesh_statistics(mesh.vertices, mesh.faces)
    for key in ("vertices", "triangles", "non_manifold_edges", "degenerate_faces", "components"):
        assert rep["input"][key] == stats[key]
    assert rep["input"]["welded"] == mesh.n_welded == 10428 - 1722


def test_segment_parameters_reach_segment(capsys, tmp_path):
    mesh = meshseg.read_mesh(DATA / "nut.ply")
    seg = meshseg.segment(
        mesh.vertices, mesh.faces, tri_angle=12.5, lsc=False, region_angle=None, trim_angle=10.0, trim_order=2
    )
    code, _, err = run(
        capsys, "segment", DATA / "nut.ply", "-o", tmp_path, "--tri-angle", "12.5", "--no-lsc",
        "--no-region-merging", "--trim-angle", "10", "--trim-order", "2", "--format", "seg,json",
    )
    assert code == 0, err
    assert [int(x) for x in (tmp_path / "nut.seg").read_text().split()] == seg.labels.tolist()
    rep = json.loads((tmp_path / "nut.json").read_text())
    assert rep["parameters"] == dict(seg.parameters)
    assert [s["name"] for s in rep["stages"]] == ["triangle_merging", "boundary_trimming"]
    assert sorted(os.listdir(tmp_path)) == ["nut.json", "nut.seg"]


def test_segment_every_format_and_stage(capsys, tmp_path, part_seg):
    mesh, seg = part_seg
    code, out, err = run(capsys, "segment", PART, "-o", tmp_path, "--format", "all", "--stages")
    assert code == 0, err
    names = set(os.listdir(tmp_path))
    expected = {f"featuretype.{s}" for s in ("seg", "ply", "json", "obj", "glb", "npz", "edges.obj", "edges.ply",
                                             "simplified.ply", "html", "png")}
    expected |= {f"featuretype.stage{n}.{s}" for n in (1, 2, 3) for s in ("seg", "ply", "png")}
    assert names == expected
    assert "wrote 20 files" in out
    for n, name in enumerate(seg.stage_labels, start=1):
        lab = [int(x) for x in (tmp_path / f"featuretype.stage{n}.seg").read_text().split()]
        assert lab == seg.stage_labels[name].tolist()
        colors = trimesh.load(tmp_path / f"featuretype.stage{n}.ply", process=False).visual.face_colors
        k = seg.stage_region_counts[name]
        assert np.unique(colors, axis=0).shape[0] <= k
    with np.load(tmp_path / "featuretype.npz") as z:
        np.testing.assert_array_equal(z["labels"], seg.labels)
        for name, lab in seg.stage_labels.items():
            np.testing.assert_array_equal(z[name], lab)
    groups = [ln.split()[1] for ln in (tmp_path / "featuretype.obj").read_text().splitlines() if ln.startswith("g ")]
    assert groups == [f"region_{r}" for r in range(seg.n_regions)]
    lines = [ln for ln in (tmp_path / "featuretype.edges.obj").read_text().splitlines() if ln.startswith("l ")]
    assert len(lines) == seg.boundaries.n_chains


@pytest.mark.parametrize("name", ["soup.stl", "wallhole.obj", "joined_tetrahedra.obj", "0-0-1-2-4-23.off"])
def test_segment_awkward_and_cad_files(capsys, tmp_path, name):
    mesh = meshseg.read_mesh(DATA / name)
    seg = meshseg.segment(mesh.vertices, mesh.faces)
    code, out, err = run(capsys, "segment", DATA / name, "-o", tmp_path, "--quiet")
    assert code == 0, err
    stem = pathlib.Path(name).stem
    assert [int(x) for x in (tmp_path / f"{stem}.seg").read_text().split()] == seg.labels.tolist()
    assert f"{seg.n_regions} regions" in out


def test_existing_outputs_need_force(capsys, tmp_path):
    assert run(capsys, "segment", PART, "-o", tmp_path)[0] == 0
    (tmp_path / "featuretype.seg").write_text("mine\n")
    before = {p: (tmp_path / p).read_bytes() for p in os.listdir(tmp_path)}
    code, out, err = run(capsys, "segment", PART, "-o", tmp_path)
    assert code == 1 and out == ""
    line = one_error_line(err)
    assert "featuretype.seg: already exists" in line and "--force" in line
    assert {p: (tmp_path / p).read_bytes() for p in os.listdir(tmp_path)} == before
    # nothing is written when any one target exists
    only_json = tmp_path / "sub"
    only_json.mkdir()
    (only_json / "featuretype.json").write_text("{}")
    assert run(capsys, "segment", PART, "-o", only_json)[0] == 1
    assert os.listdir(only_json) == ["featuretype.json"]
    code, _, err = run(capsys, "segment", PART, "-o", tmp_path, "--force")
    assert code == 0, err
    assert (tmp_path / "featuretype.seg").read_text() != "mine\n"


def test_the_input_is_never_overwritten(capsys, tmp_path):
    src = tmp_path / "nut.ply"
    shutil.copy(DATA / "nut.ply", src)
    data = src.read_bytes()
    for extra in ([], ["--force"]):
        code, _, err = run(capsys, "segment", src, "-o", tmp_path, *extra)
        assert code == 1
        assert "would overwrite the input" in one_error_line(err)
    assert src.read_bytes() == data
    assert os.listdir(tmp_path) == ["nut.ply"]


@pytest.mark.parametrize(
    "content, message",
    [
        (None, "file not found"),
        (b"", "file is empty"),
        (b"solid\x00\x01garbage" * 7, "truncated"),
    ],
)
def test_unreadable_input_is_one_line_and_exit_1(capsys, tmp_path, content, message):
    path = tmp_path / "bad.stl"
    if content is not None:
        path.write_bytes(content)
    code, out, err = run(capsys, "segment", path, "-o", tmp_path / "out")
    assert code == 1 and out == ""
    line = one_error_line(err)
    assert str(path) in line and message in line
    assert not (tmp_path / "out").exists() or os.listdir(tmp_path / "out") == []


def test_garbage_text_and_unsupported_suffix(capsys, tmp_path):
    path = tmp_path / "junk.obj"
    path.write_text("v 1 2\nf 1 2 x\n")
    code, _, err = run(capsys, "info", path)
    assert code == 1 and str(path) in one_error_line(err)
    other = tmp_path / "mesh.xyz"
    other.write_text("1 2 3\n")
    code, _, err = run(capsys, "segment", other)
    assert code == 1 and "unsupported format '.xyz'" in one_error_line(err)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--tri-angle", "200"], "argument --tri-angle: must be in (0, 180) degrees, got 200"),
        (["--region-angle", "0"], "argument --region-angle: must be in (0, 180) degrees"),
        (["--trim-angle", "nan"], "argument --trim-angle: must be in (0, 180) degrees"),
        (["--tri-angle", "wide"], "expected an angle in degrees, got 'wide'"),
        (["--trim-order", "0"], "argument --trim-order: must be in [1, 100], got 0"),
        (["--format", "seg,stl"], "unknown format 'stl'"),
        (["--region-angle", "20", "--no-region-merging"], "not allowed with argument"),
        (["--no-trimming", "--trim-angle", "12"], "not allowed with argument"),
    ],
)
def test_bad_parameters_are_usage_errors(capsys, tmp_path, args, message):
    code, out, err = run(capsys, "segment", PART, "-o", tmp_path, *args)
    assert code == 2 and out == ""
    line = one_error_line(err)
    assert line.startswith("meshseg segment: error:") and message in line
    assert os.listdir(tmp_path) == []


def test_unwritable_outdir(capsys, tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code, _, err = run(capsys, "segment", PART, "-o", blocker)
    assert code == 1 and "output directory is an existing file" in one_error_line(err)
    code, _, err = run(capsys, "segment", PART, "-o", blocker / "sub")
    assert code == 1 and "cannot create output directory" in one_error_line(err)


def test_debug_shows_the_traceback(capsys, tmp_path):
    code, _, err = run(capsys, "segment", tmp_path / "missing.stl", "--debug")
    assert code == 1
    assert "Traceback" in err and "ReadError" in err
    assert err.strip().splitlines()[-1].endswith("missing.stl: file not found")


def test_help_names_the_paper_symbols_and_defaults(capsys):
    code, out, _ = run(capsys, "segment", "--help")
    assert code == 0
    flat = " ".join(out.split())
    for text in ("δTri", "(default: 20)", "LSC", "δRgn", "(default: 30)", "δB", "(default: 15)",
                 "N >= 1 (default: 3)", "--no-region-merging", "--no-trimming", "--stages"):
        assert text in flat, text
    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"meshseg {meshseg.__version__}"
    code, _, err = run(capsys)
    assert code == 2 and "usage: meshseg" in err


# ----------------------------------------------------------------------------
# info, demo, evaluate


@pytest.mark.parametrize("name", ["featuretype.STL", "nut.ply", "soup.stl", "wallhole.obj", "joined_tetrahedra.obj"])
def test_info_reports_what_mesh_statistics_sees(capsys, name):
    mesh = meshseg.read_mesh(DATA / name)
    stats = mesh_statistics(mesh.vertices, mesh.faces)
    code, out, err = run(capsys, "info", DATA / name, "--json")
    assert code == 0, err
    rep = json.loads(out)
    for key, value in stats.items():
        assert rep[key] == value, key
    assert rep["stored_vertices"] == mesh.n_stored_vertices
    assert rep["welded"] == mesh.n_welded
    code, out, _ = run(capsys, "info", DATA / name)
    assert code == 0
    assert f"triangles               {stats['triangles']:,}" in out
    assert "non-manifold edges" in out and "consistently oriented" in out and "mean edge length" in out


def test_info_numbers_on_known_files(capsys):
    rep = json.loads(run(capsys, "info", DATA / "joined_tetrahedra.obj", "--json")[1])
    assert (rep["triangles"], rep["vertices"], rep["non_manifold_edges"], rep["watertight"]) == (8, 5, 3, False)
    rep = json.loads(run(capsys, "info", DATA / "soup.stl", "--json")[1])
    assert (rep["components"], rep["boundary_edges"]) == (100, 300)
    rep = json.loads(run(capsys, "info", DATA / "wallhole.obj", "--json")[1])
    assert (rep["degenerate_faces"], rep["source_faces"], rep["triangles"]) == (11, 13, 66)


def test_demo_segments_the_icosahedron_and_the_bundled_part(capsys, tmp_path):
    out_dir = tmp_path / "demo"
    code, out, err = run(capsys, "demo", "-o", out_dir)
    assert code == 0, err
    assert "paper (Kim, Yun & Lee 2002)" in out and "1,256" in out and "54" in out and "22" in out
    assert "noisy icosahedron, X = 10" in out and "featuretype.STL" in out
    names = set(os.listdir(out_dir))
    for stem in ("icosahedron_x10", "featuretype"):
        assert {f"{stem}.seg", f"{stem}.ply", f"{stem}.json", f"{stem}.stage1.ply"} <= names
        pictures = {f"{stem}.html", f"{stem}.png"} | {f"{stem}.stage{n}.png" for n in (1, 2, 3)}
        assert pictures <= names
        for name in pictures:
            assert f"  {out_dir / name}\n" in out
    ico = trimesh.load(out_dir / "icosahedron_x10.ply", process=False)
    assert ico.faces.shape == (5120, 3)
    rep = json.loads((out_dir / "icosahedron_x10.json").read_text())
    row = next(ln for ln in out.splitlines() if ln.startswith("noisy icosahedron"))
    assert [f"{s['regions']:,}" for s in rep["stages"]] == row.split()[-4:-1]
    # reruns keep the files unless forced
    assert run(capsys, "demo", "-o", out_dir)[0] == 1
    assert run(capsys, "demo", "-o", out_dir, "--force")[0] == 0


def test_evaluate_prints_the_psb_measures(capsys, tmp_path):
    off = DATA / "0-0-1-2-4-23.off"
    patch = DATA / "0-0-1-2-4-23.patch.seg"
    code, out, err = run(capsys, "evaluate", off, patch, patch, DATA / "0-0-1-2-4-23.sharp.seg")
    assert code == 0, err
    assert "Rand index error (1 - RI)  0.0000" in out and "mean over 2" in out
    # The part's true faces are planes: no distortion, for LABELS (= the truth) or the truth.
    lines = out.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("L2,1 normal distortion"))
    assert float(lines[i].split()[-1]) < 1e-9 and lines[i + 1].split()[:4] == ["of", "the", "ground", "truth"]
    assert float(lines[i + 1].split()[-2]) < 1e-9
    mine = tmp_path / "one.seg"
    mine.write_text("0\n" * 72)
    code, out, _ = run(capsys, "evaluate", off, mine, patch, "--json")
    assert code == 0
    got = json.loads(out)
    mesh = meshseg.read_mesh(off)
    want = meshseg.metrics.evaluate(mesh.vertices, mesh.faces, np.zeros(72, int), meshseg.read_labels(patch))
    assert got.keys() == want.keys()
    for key, value in want.items():
        assert got[key] == (None if isinstance(value, float) and np.isnan(value) else pytest.approx(value))
    # One region for a part with 18 planes: the normals scatter, the truth's do not.
    assert got["l21_distortion"] > 1.0 and got["l21_distortion_ground_truth"] < 1e-9
    short = tmp_path / "short.seg"
    short.write_text("0\n1\n")
    code, _, err = run(capsys, "evaluate", off, short, patch)
    assert code == 1 and "has 2 labels but the mesh has 72 faces" in one_error_line(err)


# ----------------------------------------------------------------------------
# the installed command


_BLAS_PROBE = """
import sys
from meshseg.cli import main
sys.argv = ["meshseg", *sys.argv[1:]] if {as_command} else sys.argv
code = main() if {as_command} else main(sys.argv[1:])
import numba.np.arraymath as am
print(code, "scipy.linalg" in sys.modules, am._HAVE_BLAS)
"""


@pytest.mark.parametrize("as_command", [True, False])
def test_the_command_starts_numba_without_the_blas_probe(tmp_path, as_command):
    # As the command (no argv), numba's BLAS probe must not import
    # scipy.linalg; called from a program, numba must start as usual.
    try:
        import scipy.linalg  # noqa: F401

        have_scipy = True
    except ImportError:
        have_scipy = False
    done = subprocess.run(
        [sys.executable, "-c", _BLAS_PROBE.format(as_command=as_command), "segment",
         str(DATA / "nut.ply"), "-o", str(tmp_path), "--format", "seg", "--quiet"],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    code, linalg, blas = done.stdout.split()[-3:]
    assert code == "0"
    if as_command:
        assert (linalg, blas) == ("False", "False")
    else:
        assert (linalg, blas) == (str(have_scipy), str(have_scipy))
    mesh = meshseg.read_mesh(DATA / "nut.ply")
    seg = meshseg.segment(mesh.vertices, mesh.faces)
    assert [int(x) for x in (tmp_path / "nut.seg").read_text().split()] == seg.labels.tolist()


def test_console_script_in_a_subprocess(tmp_path):
    env = dict(os.environ, PYTHONWARNINGS="error")
    done = subprocess.run(
        [*script(), "segment", str(DATA / "nut.ply"), "-o", str(tmp_path), "--format", "seg,ply"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert "regions" in done.stdout and "wrote 2 files" in done.stdout
    mesh = meshseg.read_mesh(DATA / "nut.ply")
    seg = meshseg.segment(mesh.vertices, mesh.faces)
    assert [int(x) for x in (tmp_path / "nut.seg").read_text().split()] == seg.labels.tolist()
    done = subprocess.run(
        [sys.executable, "-m", "meshseg", "segment", str(tmp_path / "nope.off")],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert done.returncode == 1
    assert done.stderr.strip() == f"meshseg: error: {tmp_path / 'nope.off'}: file not found"
    done = subprocess.run(
        [*script(), "segment", str(DATA / "nut.ply"), "--tri-angle", "200"],
        capture_output=True, text=True, env=env, timeout=120,
    )
    assert done.returncode == 2 and "--tri-angle" in done.stderr
