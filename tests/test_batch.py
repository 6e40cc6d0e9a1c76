"""meshseg batch: inputs, ledger, outputs, timeouts, crashes, resume, a real Dask cluster.

One local cluster of two single-threaded worker processes serves the module
(as ``meshseg batch`` starts it: processes, allowed-failures 0); the
coordinator-kill test runs the command in a subprocess with its own
cluster, and the scheduler test starts ``dask scheduler`` and two ``dask
worker`` processes on 127.0.0.1.
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import trimesh

import meshseg
from meshseg.cli import main
from meshseg.ledger import LEDGER_NAME, SUMMARY_NAME, read_ledger

distributed = pytest.importorskip("distributed")  # a dependency: present wherever meshseg installs

DATA = pathlib.Path(__file__).parent / "data"
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")


def _generated(rng, kind):
    if kind == 0:
        m = trimesh.creation.icosphere(subdivisions=int(rng.integers(1, 4)))
    elif kind == 1:
        m = trimesh.creation.box(extents=rng.uniform(0.5, 2.0, 3))
        for _ in range(int(rng.integers(0, 3))):
            m = m.subdivide()
    elif kind == 2:
        m = trimesh.creation.cylinder(radius=1.0, height=rng.uniform(0.5, 3), sections=int(rng.integers(8, 40)))
    else:
        m = trimesh.creation.capsule(height=1.0, radius=0.5, count=[int(rng.integers(6, 16))] * 2)
    v = np.asarray(m.vertices) + rng.normal(scale=0.002, size=m.vertices.shape)
    return trimesh.Trimesh(v, m.faces, process=False)


def make_dataset(root, n, seed=0):
    """`n` generated meshes in three folders and four formats, two named alike."""
    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n):
        folder = root / ("a", "b", "b/deep")[i % 3]
        folder.mkdir(parents=True, exist_ok=True)
        suffix = (".stl", ".ply", ".obj", ".off")[i % 4]
        name = "part" if i < 2 else f"mesh{i:03d}"
        path = folder / f"{name}{suffix}"
        _generated(rng, i % 4).export(path)
        paths.append(path)
    return paths


def big_mesh(path):
    """A 327,680-triangle sphere: seconds of work, long enough to be caught mid-file."""
    trimesh.creation.icosphere(subdivisions=7).export(path)
    return path


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    from meshseg.batching import local_cluster

    cluster = local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("dataset")
    make_dataset(root / "generated", 14)
    shutil.copytree(DATA, root / "data", ignore=shutil.ignore_patterns("*.seg", "*.md", "LICENSES"))
    bad = root / "bad"
    bad.mkdir()
    (bad / "empty.stl").write_bytes(b"")
    whole = (DATA / "featuretype.STL").read_bytes()
    (bad / "truncated.stl").write_bytes(whole[: len(whole) // 3])
    (bad / "not_a_mesh.ply").write_text("this is a text file, not a PLY mesh\n")
    (bad / "notes.txt").write_text("not a mesh suffix: never taken from a folder\n")
    return root


def _records(outdir):
    recs = read_ledger(outdir / LEDGER_NAME)
    lines = (outdir / LEDGER_NAME).read_text().splitlines()
    assert len(recs) == len(lines)  # every line is a whole record
    return recs


def _mesh_files(root):
    return sorted(str(p) for p in root.rglob("*") if p.suffix.lower() in MESH_SUFFIXES)


def _no_seconds(x):
    if isinstance(x, dict):
        return {k: _no_seconds(v) for k, v in x.items() if k != "seconds"}
    if isinstance(x, list):
        return [_no_seconds(v) for v in x]
    return x


def _wait_workers(client, n, seconds=60):
    t0 = time.monotonic()
    while len(client.scheduler_info()["workers"]) < n:
        assert time.monotonic() - t0 < seconds, "the cluster did not get its workers back"
        time.sleep(0.2)


# ----------------------------------------------------------------------------


def test_batch_records_every_file_and_writes_what_segment_writes(client, dataset, tmp_path, capsys):
    out = tmp_path / "out"
    summary = meshseg.batch(dataset, out, client=client, formats="seg,json", stages=True)
    recs = _records(out)
    expected = _mesh_files(dataset)
    assert sorted(r["path"] for r in recs) == expected  # each input exactly once, notes.txt not taken
    by_name = {pathlib.Path(r["path"]).relative_to(dataset).as_posix(): r for r in recs}
    bad = {"bad/empty.stl": "file is empty", "bad/truncated.stl": "truncated",
           "bad/not_a_mesh.ply": "not_a_mesh.ply"}
    for name, rec in by_name.items():
        path = pathlib.Path(rec["path"])
        data = path.read_bytes()
        assert rec["size"] == len(data)
        import hashlib

        assert rec["sha256"] == hashlib.sha256(data).hexdigest()
        assert rec["version"] == meshseg.__version__
        assert rec["parameters"]["formats"] == ["seg", "json"] and rec["parameters"]["stages"] is True
        assert rec["parameters"]["tri_angle"] == 20.0 and rec["parameters"]["lsc"] is True
        if name in bad:
            assert rec["status"] == "error", rec
            assert bad[name] in rec["error"] and str(path) in rec["error"]
            assert rec["outputs"] == []
            continue
        assert rec["status"] == "ok", rec
        assert rec["error"] is None and rec["compiled"] == 0  # the warm-up loaded every kernel
        # outputs: those of `meshseg segment` with the same options, in the relative folder
        ref = tmp_path / "ref" / name
        code = main(["segment", str(path), "-o", str(ref), "--format", "seg,json", "--stages"])
        assert code == 0
        capsys.readouterr()
        sub = pathlib.Path(name).parent
        assert sorted(rec["outputs"]) == sorted((sub / p).as_posix() for p in os.listdir(ref))
        for p in os.listdir(ref):
            got = out / sub / p
            if p.endswith(".json"):  # the same report but for the seconds measured
                assert _no_seconds(json.loads(got.read_text())) == _no_seconds(json.loads((ref / p).read_text()))
            else:
                assert got.read_bytes() == (ref / p).read_bytes()
        report = json.loads((ref / f"{path.stem}.json").read_text())
        assert rec["triangles"] == report["n_faces"] and rec["n_regions"] == report["n_regions"]
        assert rec["regions"] == {st["name"]: st["regions"] for st in report["stages"]}
        assert rec["seconds"] > 0 and rec["worker"].startswith("tcp://")
    # two part.* in different folders never collide
    assert (out / "generated/a/part.seg").exists() and (out / "generated/b/part.seg").exists()
    assert {r["worker"] for r in recs} <= set(client.scheduler_info()["workers"])
    ok = [r for r in recs if r["status"] == "ok"]
    assert summary["files"] == len(expected) and summary["ok"] == len(ok)
    assert summary["error"] == 3 and summary["timeout"] == summary["crashed"] == 0
    assert summary["triangles"] == sum(r["triangles"] for r in ok)
    slow = sorted((r["seconds"] for r in recs), reverse=True)[: len(summary["slowest"])]
    assert [s["seconds"] for s in summary["slowest"]] == slow
    assert json.loads((out / SUMMARY_NAME).read_text()) == summary
    # a second run into the same folder is refused, --resume runs nothing
    with pytest.raises(meshseg.cli.CommandError, match="--resume"):
        meshseg.batch(dataset, out, client=client)
    again = meshseg.batch(dataset, out, client=client, formats="seg,json", stages=True, resume=True)
    assert again["resumed"] == len(ok) and again["ok"] == len(ok) and again["error"] == 3
    assert sorted(r["path"] for r in _records(out)) == expected


def test_timeout_record_and_worker_replaced(client, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    big_mesh(folder / "big.stl")
    shutil.copy(DATA / "nut.ply", folder / "nut.ply")
    shutil.copy(DATA / "soup.stl", folder / "soup.stl")
    before = set(client.scheduler_info()["workers"])
    out = tmp_path / "out"
    # 300 filter passes keep the 327k-triangle file busy for several seconds on
    # any machine, while the two small files still take milliseconds
    summary = meshseg.batch(folder, out, client=client, timeout=1.5, normal_smoothing=300)
    recs = {pathlib.Path(r["path"]).name: r for r in _records(out)}
    assert recs["big.stl"]["status"] == "timeout" and "1.5 s timeout" in recs["big.stl"]["error"]
    assert recs["big.stl"]["outputs"] == [] and recs["big.stl"]["sha256"] is not None
    assert recs["nut.ply"]["status"] == recs["soup.stl"]["status"] == "ok"
    assert summary["timeout"] == 1 and summary["ok"] == 2
    _wait_workers(client, 2)
    after = set(client.scheduler_info()["workers"])
    assert recs["big.stl"]["worker"] in before and recs["big.stl"]["worker"] not in after  # replaced


def test_worker_killed_mid_file_is_crashed_for_that_file_only(client, tmp_path):
    folder = tmp_path / "in"
    make_dataset(folder, 6, seed=3)
    big_mesh(folder / "big.stl")
    out = tmp_path / "out"
    result = {}
    runner = threading.Thread(target=lambda: result.update(meshseg.batch(folder, out, client=client)))
    runner.start()
    killed = None
    t0 = time.monotonic()
    while killed is None and time.monotonic() - t0 < 120:
        for address, keys in client.processing().items():
            if any("meshseg-file-big.stl" in str(k) for k in keys):
                pid = client.run(os.getpid, workers=[address])[address]
                time.sleep(0.3)  # inside the file: reading and segmenting take seconds
                os.kill(pid, signal.SIGKILL)
                killed = address
        time.sleep(0.05)
    runner.join(180)
    assert killed is not None and not runner.is_alive()
    recs = {pathlib.Path(r["path"]).name: r for r in _records(out)}
    assert len(recs) == 7
    assert recs["big.stl"]["status"] == "crashed" and recs["big.stl"]["worker"] == killed
    assert "died" in recs["big.stl"]["error"]
    assert all(r["status"] == "ok" for n, r in recs.items() if n != "big.stl")
    assert result["crashed"] == 1 and result["ok"] == 6
    _wait_workers(client, 2)


def test_coordinator_killed_then_resume_does_every_file_once(client, tmp_path):
    folder = tmp_path / "in"
    make_dataset(folder, 40, seed=5)
    big_mesh(folder / "b" / "big.stl")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "meshseg", "batch", str(folder), "-o", str(out), "-j", "2", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        t0 = time.monotonic()
        while len(read_ledger(out / LEDGER_NAME)) < 5:
            assert proc.poll() is None, "the batch ended before it could be killed"
            assert time.monotonic() - t0 < 180
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        try:  # the killed coordinator's worker processes
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    before = read_ledger(out / LEDGER_NAME)
    n_inputs = len(_mesh_files(folder))
    assert 5 <= len(before) < n_inputs
    with open(out / LEDGER_NAME, "a") as fh:  # what a kill inside a write would leave
        fh.write('{"path": "' + str(folder) + '/a/mesh003.stl", "status": "o')
    summary = meshseg.batch(folder, out, client=client, resume=True)
    recs = _records(out)
    assert sorted(r["path"] for r in recs) == _mesh_files(folder)  # every file exactly once
    assert all(r["status"] == "ok" for r in recs)
    kept = {r["path"]: r for r in before if r["status"] == "ok"}
    assert summary["resumed"] == len(kept) and summary["ok"] == n_inputs
    for r in recs:
        if r["path"] in kept:
            assert r == kept[r["path"]]  # not run again
        for p in r["outputs"]:
            assert (out / p).is_file()


def test_ledger_torn_line_and_changed_input_rerun(client, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("nut.ply", "soup.stl", "wallhole.obj"):
        shutil.copy(DATA / name, folder / name)
    out = tmp_path / "out"
    meshseg.batch(folder, out, client=client)
    first = {pathlib.Path(r["path"]).name: r for r in _records(out)}
    shutil.copy(DATA / "joined_tetrahedra.obj", folder / "wallhole.obj")  # new content
    (out / "soup.ply").unlink()  # a missing output
    summary = meshseg.batch(folder, out, client=client, resume=True, formats="seg,ply,json")
    second = {pathlib.Path(r["path"]).name: r for r in _records(out)}
    assert summary["resumed"] == 1 and second["nut.ply"] == first["nut.ply"]
    assert second["wallhole.obj"]["sha256"] != first["wallhole.obj"]["sha256"]
    assert second["soup.stl"]["finished"] != first["soup.stl"]["finished"] and (out / "soup.ply").exists()
    # other parameters: everything runs again
    third = meshseg.batch(folder, out, client=client, resume=True, tri_angle=25.0)
    assert third["resumed"] == 0 and third["ok"] == 3
    assert {r["parameters"]["tri_angle"] for r in _records(out)} == {25.0}
    with pytest.raises(TypeError, match="unknown segment option"):
        meshseg.batch(folder, out, client=client, resume=True, tri_angel=25.0)
    with pytest.raises(ValueError, match="tri_angle"):
        meshseg.batch(folder, tmp_path / "out2", client=client, tri_angle=500.0)


def test_discover_roots_patterns_and_collisions(tmp_path):
    from meshseg.batching import discover

    make_dataset(tmp_path / "d", 8)
    (tmp_path / "d" / "a" / "mesh000.stl").write_bytes((DATA / "soup.stl").read_bytes())
    files = dict(discover([tmp_path / "d" / "a", tmp_path / "d" / "b"]))
    assert files[str(tmp_path / "d/a/part.stl")] == "a"
    assert files[str(tmp_path / "d/b/deep/mesh002.obj")] == "b/deep"
    pattern = dict(discover([str(tmp_path / "d" / "**" / "*.ply")]))
    assert set(pattern) == {str(p) for p in (tmp_path / "d").rglob("*.ply")}
    assert all(sub in ("a", "b", "b/deep") for sub in pattern.values())
    one = discover([tmp_path / "d" / "a" / "part.stl", tmp_path / "d" / "a"])
    assert len([p for p, _ in one if p.endswith("part.stl")]) == 1  # reached twice, taken once
    with pytest.raises(meshseg.cli.CommandError, match="no such file"):
        discover([tmp_path / "missing"])
    # outputs inside an input folder are never taken back as inputs
    assert not any("out" in p for p, _ in discover([tmp_path / "d"], tmp_path / "d" / "out"))


def test_batch_against_dask_scheduler_and_workers_started_here(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    for name in ("nut.ply", "soup.stl", "wallhole.obj", "featuretype.STL", "0-0-1-2-4-23.off"):
        shutil.copy(DATA / name, folder / name)
    make_dataset(folder / "gen", 6, seed=9)
    sched_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                      "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        t0 = time.monotonic()
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert time.monotonic() - t0 < 60 and procs[0].poll() is None
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                dask + ["worker", address, "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
            workers = set(c.scheduler_info()["workers"])
        out = tmp_path / "out"
        run = subprocess.run([sys.executable, "-m", "meshseg", "batch", str(folder), "-o", str(out),
                              "--scheduler", address, "--quiet"], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        recs = _records(out)
        assert sorted(r["path"] for r in recs) == _mesh_files(folder)
        assert all(r["status"] == "ok" for r in recs)
        assert {r["worker"] for r in recs} <= workers  # (the second may still be warming up at the end)
        assert f"{len(recs)} files: {len(recs)} ok" in run.stdout
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_command_errors_are_one_line(tmp_path, capsys):
    folder = tmp_path / "in"
    folder.mkdir()
    shutil.copy(DATA / "nut.ply", folder / "nut.ply")
    out = tmp_path / "out"
    out.mkdir()
    (out / LEDGER_NAME).write_text("")

    def run(*argv):
        code = main([str(a) for a in argv])
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "Traceback" not in err[0]
        return code, err[0]

    code, err = run("batch", tmp_path / "missing", "-o", out)
    assert code == 1 and "missing: no such file or folder" in err
    code, err = run("batch", folder, "-o", out)
    assert code == 1 and "--resume" in err and LEDGER_NAME in err
    code, err = run("batch", tmp_path / "empty_pattern_*.stl", "-o", out)
    assert code == 1 and "no file or folder matches" in err
    code, err = run("batch", folder, "-o", out, "-j", "2", "--scheduler", "tcp://127.0.0.1:1")
    assert code == 1 and "not both" in err
    code, err = run("batch", folder, "-o", out, "--timeout", "0")
    assert code == 2 and "--timeout" in err
    code, err = run("batch", folder)
    assert code == 2 and "-o/--outdir" in err
    code, err = run("batch", folder, "-o", out, "--tri-angle", "200")
    assert code == 2 and "--tri-angle" in err
    assert (out / LEDGER_NAME).read_text() == ""  # untouched


def test_memory_estimate_from_headers(tmp_path):
    from meshseg.dask_runner import BYTES_PER_TRIANGLE, estimate_triangles

    stl = DATA / "featuretype.STL"  # binary: the header's count, exactly
    assert estimate_triangles(str(stl), stl.stat().st_size) == meshseg.read_mesh(stl).n_faces == 3476
    m = trimesh.creation.icosphere(subdivisions=3)
    for suffix in (".ply", ".off", ".obj", ".stl"):
        p = tmp_path / f"s{suffix}"
        m.export(p)
        n = estimate_triangles(str(p), p.stat().st_size)
        assert len(m.faces) <= n <= 4 * len(m.faces), (suffix, n)  # never below, within 4x
    assert BYTES_PER_TRIANGLE == 400
