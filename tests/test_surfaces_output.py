"""Surfaces in the outputs: STEM.json, STEM.surfaces.csv and the CLI summary."""

import csv
import json
import math

import numpy as np
import trimesh

import meshseg
from meshseg.cli import main
from meshseg.export import SURFACE_COLUMNS, write_surfaces_csv


def _cylinder_file(tmp_path):
    m = trimesh.creation.cylinder(radius=1.25, height=3.0, sections=48)
    path = tmp_path / "can.ply"
    m.export(path)
    return path


def test_cli_writes_surfaces_in_json_and_csv_and_names_them(capsys, tmp_path):
    path = _cylinder_file(tmp_path)
    out_dir = tmp_path / "out"
    code = main(["segment", str(path), "-o", str(out_dir), "--no-lsc", "--format", "json,surfaces"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "2 planes, 1 cylinder" in out
    report = json.loads((out_dir / "can.json").read_text())
    kinds = sorted(r["surface"]["kind"] for r in report["regions"])
    assert kinds == ["cylinder", "plane", "plane"]
    assert report["surfaces"]["counts"] == {"plane": 2, "cylinder": 1}
    cyl = next(r for r in report["regions"] if r["surface"]["kind"] == "cylinder")
    assert math.isclose(cyl["surface"]["parameters"]["radius"], 1.25, rel_tol=1e-6)  # float32 PLY
    assert abs(abs(cyl["surface"]["parameters"]["axis"][2]) - 1.0) < 1e-9
    with open(out_dir / "can.surfaces.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(SURFACE_COLUMNS)
    assert [r["kind"] for r in rows] == [r["surface"]["kind"] for r in report["regions"]]
    row = rows[cyl["id"]]
    assert float(row["radius"]) == cyl["surface"]["parameters"]["radius"]  # exact round trip
    assert row["normal_x"] == "" and int(row["faces"]) == cyl["faces"]
    plane = next(r for r in rows if r["kind"] == "plane")
    assert abs(abs(float(plane["normal_z"])) - 1.0) < 1e-9 and plane["radius"] == ""


def test_surfaces_csv_of_freeform_names_the_closest(tmp_path):
    x = np.linspace(-1, 1, 25)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    v = np.stack([xx.ravel(), yy.ravel(), (xx ** 3 + 0.5 * yy ** 2 * xx).ravel()], 1)
    idx = np.arange(v.shape[0]).reshape(25, 25)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    s = meshseg.fit_surfaces(v, f, np.zeros(len(f), dtype=np.int64))
    assert s.kind[0] == "freeform"
    write_surfaces_csv(tmp_path / "x.surfaces.csv", s)
    with open(tmp_path / "x.surfaces.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["kind"] == "freeform" and row["closest"] in ("plane", "cylinder", "sphere", "cone", "torus")
    assert float(row["rms_distance"]) > 0


def test_json_reports_surfaces_only_when_they_were_used_or_asked_for(capsys, tmp_path):
    path = _cylinder_file(tmp_path)
    assert main(["segment", str(path), "-o", str(tmp_path / "plain"), "--no-lsc", "--format", "json"]) == 0
    out = capsys.readouterr().out
    assert "cylinder" not in out  # the summary names no surfaces it did not fit
    plain = json.loads((tmp_path / "plain" / "can.json").read_text())
    assert plain["surfaces"] is None
    assert all(r["surface"] is None for r in plain["regions"])
    assert main(["segment", str(path), "-o", str(tmp_path / "merged"), "--no-lsc", "--surfaces", "--format", "json"]) == 0
    merged = json.loads((tmp_path / "merged" / "can.json").read_text())
    assert sorted(merged["surfaces"]["counts"]) == ["cylinder", "plane"]
    assert all(r["surface"] is not None for r in merged["regions"])


def test_surfaces_of_a_mesh_without_extent_are_an_answer_not_an_error(capsys, tmp_path):
    # every face degenerate (collinear vertices): the tolerances are zero
    path = tmp_path / "line.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 3 4\n")
    code = main(["segment", str(path), "-o", str(tmp_path / "out"), "--surfaces", "--format", "json,surfaces"])
    out, err = capsys.readouterr()
    assert code == 0, err
    report = json.loads((tmp_path / "out" / "line.json").read_text())
    assert report["n_regions"] >= 1
    assert all(r["surface"]["kind"] == "plane" for r in report["regions"])
