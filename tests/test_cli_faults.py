"""The command line under faults: kills, full disks, closed streams, hostile names.

Each test runs ``meshseg`` as a real process (``python -m meshseg``) where
the fault needs one: a signal, a closed file descriptor, a small file
system. ``MESHSEG_TEST_KILLS`` sets how many ``kill -9`` the rewrite test
makes (default 8; the fault study used 40).
"""

from __future__ import annotations

import json
import os
import pty
import random
import resource
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from meshseg import cli
from meshseg.output_set import OutputSet, clean_stale, name_fields, verify_set

DATA = Path(__file__).parent / "data"
PART = DATA / "featuretype.STL"
HIDDEN = (".meshseg-",)


def command(*args, **kwargs):
    env = dict(os.environ, **kwargs.pop("env", {}))
    return subprocess.run([sys.executable, "-m", "meshseg", *map(os.fspath, args)], env=env, **kwargs)


def without_notice(err):
    """stderr without the one-time "compiling kernels on first use" line (cold caches only)."""
    if isinstance(err, bytes):
        err = err.decode("utf-8", "replace")
    return "".join(ln for ln in err.splitlines(True) if not ln.startswith("meshseg: compiling kernels"))


def leftovers(directory):
    return sorted(n for n in os.listdir(directory) if n.startswith(".") and n not in (".", ".."))


def dead_pid():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def box_stl(path, scale=1.0, subdivisions=0):
    mesh = trimesh.creation.box()
    v, f = mesh.vertices * scale, mesh.faces
    for _ in range(subdivisions):
        v, f = trimesh.remesh.subdivide(v, f)
    trimesh.Trimesh(v, f, process=False).export(path)
    return path


# ----------------------------------------------------------------------------
# sets of outputs


def test_the_report_lists_every_sibling_with_size_and_sha256(capsys, tmp_path):
    code = cli.main(["segment", str(PART), "-o", str(tmp_path), "--format", "seg,ply,json,obj", "--stages"])
    assert code == 0, capsys.readouterr().err
    report = json.loads((tmp_path / "featuretype.json").read_text())
    listed = {e["file"]: e for e in report["outputs"]}
    on_disk = {p.name for p in tmp_path.iterdir()} - {"featuretype.json"}
    assert set(listed) == on_disk and len(on_disk) == 9
    import hashlib

    for name, entry in listed.items():
        data = (tmp_path / name).read_bytes()
        assert entry["bytes"] == len(data)
        assert entry["sha256"] == hashlib.sha256(data).hexdigest()
    assert verify_set(tmp_path / "featuretype.json") == []
    (tmp_path / "featuretype.stage1.seg").write_text("0\n")
    assert verify_set(tmp_path / "featuretype.json") == ["featuretype.stage1.seg: differs from the report"]
    assert leftovers(tmp_path) == []


def test_kill_9_during_force_rewrites_leaves_complete_old_or_new_sets(tmp_path):
    """Every set that survives a kill -9 is complete by its report's hashes."""
    kills = int(os.environ.get("MESHSEG_TEST_KILLS", "8"))
    src = tmp_path / "in"
    src.mkdir()
    out = tmp_path / "out"
    mesh = src / "part.stl"
    shutil.copy(PART, mesh)
    args = ["segment", str(mesh), "-o", str(out), "--force", "--format", "seg,ply,json,obj,glb,npz,edges",
            "--stages"]

    def rewrite(angle):
        """A forked copy of this process (kernels loaded) runs the command: its pid."""
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            os._exit(cli.main([*args, "--tri-angle", angle]))
        return pid

    t0 = time.perf_counter()
    _, status = os.waitpid(rewrite("20"), 0)
    assert os.waitstatus_to_exitcode(status) == 0
    full = time.perf_counter() - t0
    rng = random.Random(13)
    outcomes = {"old": 0, "new": 0, "journal": 0}
    previous = (out / "part.json").read_bytes()
    for i in range(kills):
        pid = rewrite("25" if i % 2 == 0 else "20")  # alternate, so that the new set differs
        # mostly within the run; every fourth after it (a complete rewrite)
        time.sleep(rng.uniform(0.3, 1.05) * full if i % 4 != 3 else 3.0 * full)
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        journals = [n for n in os.listdir(out) if n.endswith(".commit")]
        if journals:  # killed among the renames: the next run completes them
            outcomes["journal"] += 1
            clean_stale(out)
        assert verify_set(out / "part.json") == []
        now = (out / "part.json").read_bytes()
        outcomes["old" if now == previous else "new"] += 1
        previous = now
    # a later run removes what the killed ones left, and leaves nothing itself
    assert command(*args, capture_output=True).returncode == 0
    assert outcomes["new"] > 0  # some kills came after a complete rewrite
    assert leftovers(out) == []
    assert verify_set(out / "part.json") == []
    assert sum(outcomes.values()) - outcomes["journal"] == kills


def test_stale_temporary_files_of_dead_runs_are_removed(capsys, tmp_path):
    dead = dead_pid()
    stale = [
        f".meshseg-{dead}-a1b2c3-0.ply",
        f"..meshseg-{dead}-a1b2c3-0.ply.k2j4h5g6.tmp",
        ".featuretype.ply.ab12cd34.tmp",  # meshseg.io.atomic_write's naming, for a target
    ]
    kept = [
        f".meshseg-{os.getpid()}-d4e5f6-0.ply",  # a live process's
        ".other.ply.ab12cd34.tmp",  # not a target of this run
        ".meshseg-notes.txt",
    ]
    for name in stale + kept:
        (tmp_path / name).write_text("x")
    assert cli.main(["segment", str(PART), "-o", str(tmp_path)]) == 0
    capsys.readouterr()
    assert leftovers(tmp_path) == sorted(kept)


def test_a_journal_left_by_a_kill_is_completed(tmp_path):
    old = OutputSet(tmp_path)
    for name in ("m.seg", "m.json"):
        (tmp_path / name).write_text("old\n")
    # what a process killed after writing its journal leaves behind
    token = f"{dead_pid()}-0a0b0c"
    pairs = []
    for k, name in enumerate(("m.seg", "m.json")):
        tmp = f".meshseg-{token}-{k}.{name.split('.')[-1]}"
        (tmp_path / tmp).write_text("new\n")
        pairs.append([tmp, os.fsencode(name).hex()])
    os.replace(tmp_path / pairs[0][0], tmp_path / "m.seg")  # the first rename happened
    (tmp_path / f".meshseg-{token}.commit").write_text(json.dumps(pairs))
    clean_stale(tmp_path)
    assert (tmp_path / "m.seg").read_text() == "new\n"
    assert (tmp_path / "m.json").read_text() == "new\n"
    assert leftovers(tmp_path) == []
    old.abort()


def _mount_small_tmpfs(path, size):
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", os.fspath(path)],
                          capture_output=True)
    return done.returncode == 0


def test_a_full_disk_names_the_file_and_keeps_the_old_set(tmp_path):
    out = tmp_path / "out"
    src = tmp_path / "part.stl"
    box_stl(src)  # a small old set that fits
    mounted = _mount_small_tmpfs(out, "96k")
    try:
        assert command("segment", src, "-o", out, capture_output=True).returncode == 0
        assert verify_set(out / "part.json") == []
        old = {p.name: p.read_bytes() for p in out.iterdir()}
        box_stl(src, subdivisions=5)  # 12,288 triangles: its .ply alone is larger than the disk
        limit = None
        if not mounted:  # no mount permission: a file size limit gives the same kind of failure
            limit = 64 * 1024

        def preexec():
            if limit is not None:
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

        done = command("segment", src, "-o", out, "--force", capture_output=True, text=True,
                       preexec_fn=preexec)
        assert done.returncode == 1
        lines = without_notice(done.stderr).splitlines()
        assert len(lines) == 1, done.stderr
        reason = "No space left on device" if mounted else "File too large"
        assert lines[0].startswith(f"meshseg: error: {out}{os.sep}part.") and lines[0].endswith(reason), lines
        assert {p.name: p.read_bytes() for p in out.iterdir()} == old
        assert leftovers(out) == []
    finally:
        if mounted:
            subprocess.run(["umount", os.fspath(out)], check=False)


def test_a_250_character_stem_works(capsys, tmp_path):
    stem = "s" * 250
    src = tmp_path / f"{stem}.stl"
    box_stl(src)
    out = tmp_path / "out"
    assert cli.main(["segment", str(src), "-o", str(out)]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == sorted(f"{stem}.{s}" for s in ("seg", "ply", "json"))
    assert verify_set(out / f"{stem}.json") == []


# ----------------------------------------------------------------------------
# signals and streams


def test_ctrl_c_inside_a_kernel_is_a_quiet_exit_130(tmp_path):
    src = tmp_path / "sphere.ply"
    trimesh.creation.icosphere(6).export(src)
    out = tmp_path / "out"
    master, slave = pty.openpty()  # the progress display says when stage 1 runs
    p = subprocess.Popen(
        [sys.executable, "-m", "meshseg", "segment", os.fspath(src), "-o", os.fspath(out),
         "--normal-smoothing", "1000"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave,
    )
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + 240
    while b"stage 1" not in seen and time.monotonic() < deadline:
        ready, _, _ = select.select([master], [], [], 1.0)
        if ready:
            try:
                seen += os.read(master, 65536)
            except OSError:  # the command ended (EIO on the closed terminal)
                break
    assert b"stage 1" in seen, (p.wait(), seen)
    time.sleep(0.5)  # inside the smoothing kernel (1,000 passes over 81,920 faces)
    p.send_signal(signal.SIGINT)
    stdout, _ = p.communicate(timeout=120)
    try:
        while select.select([master], [], [], 0.2)[0]:
            chunk = os.read(master, 65536)
            if not chunk:
                break
            seen += chunk
    except OSError:
        pass
    os.close(master)
    assert p.returncode == 130
    assert stdout == b""
    text = seen.decode("utf-8", "replace")
    assert "error" not in text and "Traceback" not in text and "Interrupt" not in text
    assert not out.exists() or leftovers(out) == [] and not any(out.iterdir())


def _maps(pid):
    try:
        with open(f"/proc/{pid}/maps") as fh:
            return fh.read()
    except OSError:
        return ""


@pytest.mark.skipif(not os.path.exists("/proc/self/maps"), reason="needs Linux's /proc to see the imports")
def test_ctrl_c_while_the_command_imports_numba_is_a_quiet_exit_130(tmp_path):
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "meshseg", "demo", "-o", os.fspath(out)],
                         stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while "llvmlite" not in _maps(p.pid) and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    assert p.poll() is None, "the command ended before it loaded numba"
    p.send_signal(signal.SIGINT)  # numba is being imported: its library is loaded, the command not started
    stdout, stderr = p.communicate(timeout=120)
    assert p.returncode == 130, stderr
    assert stdout == b""
    assert b"Traceback" not in stderr and b"Interrupt" not in stderr and b"error" not in stderr
    assert not out.exists() or not any(out.iterdir())


def test_the_package_imports_nothing_heavy_until_used():
    code = ("import sys, meshseg, meshseg.cli; heavy = [m for m in ('numpy', 'numba', 'trimesh') if m in sys.modules]; "
            "print(heavy); print(meshseg.segment.__module__, meshseg.simplify.__module__, meshseg.__version__ != '')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["[]", "meshseg.pipeline meshseg.simplify True"]


def test_closed_stdout_still_writes_the_files_and_exits_0(tmp_path):
    def close_stdout():
        os.close(1)

    done = command("segment", PART, "-o", tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                   preexec_fn=close_stdout)
    assert done.returncode == 0
    assert without_notice(done.stderr) == ""
    assert verify_set(tmp_path / "featuretype.json") == []


def test_a_broken_pipe_on_stdout_is_not_an_error(tmp_path):
    r, w = os.pipe()
    os.close(r)  # the reader is gone before anything is written: EPIPE
    try:
        done = command("segment", PART, "-o", tmp_path, stdout=w, stderr=subprocess.PIPE)
    finally:
        os.close(w)
    assert done.returncode == 0
    assert without_notice(done.stderr) == ""
    assert verify_set(tmp_path / "featuretype.json") == []


def test_numpy_runtime_warnings_never_reach_stderr(capsys, tmp_path):
    # a box at 1e200: its cross products overflow in numpy (RuntimeWarning)
    src = tmp_path / "huge.obj"
    box = trimesh.creation.box()
    src.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in (box.vertices * 1e200).tolist())
                   + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in box.faces.tolist()))
    with np.errstate(all="warn"):
        code = cli.main(["segment", str(src), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 0
    assert without_notice(err) == ""


# ----------------------------------------------------------------------------
# names


HOSTILE = "a\x1b[31mred\x1b[0m\r\x07b\u202ec\nd\x7f"


def test_hostile_names_reach_the_terminal_escaped_on_one_line(capsys, tmp_path):
    src = tmp_path / f"{HOSTILE}.obj"
    src.write_text("this is not a mesh\n")
    code = cli.main(["segment", str(src), "-o", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    err = without_notice(err)
    assert code == 1
    assert err.count("\n") == 1 and err.endswith("\n")
    for raw in ("\x1b", "\r", "\x07", "\u202e", "\x7f"):
        assert raw not in err
    assert "a\\x1b[31mred\\x1b[0m\\r\\x07b\\u202ec\\nd\\x7f.obj" in err


def test_hostile_names_in_the_summary_are_escaped(capsys, tmp_path):
    src = tmp_path / f"{HOSTILE}.stl"
    box_stl(src)
    code = cli.main(["segment", str(src), "-o", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert out.count("\n") == 1
    assert "\x1b" not in out and "\u202e" not in out and "\r" not in out
    report = json.loads((tmp_path / "out" / f"{HOSTILE}.json").read_text())
    assert report["input"]["path"] == str(src)  # valid UTF-8: stored as it is


def test_a_non_utf8_name_gives_escapes_and_hex_in_the_report(tmp_path):
    raw = os.fsencode(tmp_path) + b"/m\xff\xfe.stl"
    box_stl(os.fsdecode(raw))
    out = tmp_path / "out"
    done = subprocess.run([os.fsencode(sys.executable), b"-m", b"meshseg", b"segment", raw, b"-o",
                           os.fsencode(out)], capture_output=True)
    assert done.returncode == 0, done.stderr
    done.stdout.decode("utf-8")  # the summary is valid UTF-8 (escaped)
    assert b"m\\xff\\xfe.stl" in done.stdout
    text = (out / os.fsdecode(b"m\xff\xfe.json")).read_bytes().decode("utf-8")
    assert "\\udc" not in text  # no lone surrogates, escaped or raw
    report = json.loads(text)
    assert report["input"]["path"].endswith("m\\xff\\xfe.stl")
    assert bytes.fromhex(report["input"]["path_bytes_hex"]) == raw
    names = {bytes.fromhex(e["file_bytes_hex"]) for e in report["outputs"]}
    assert names == {b"m\xff\xfe.seg", b"m\xff\xfe.ply"}
    assert verify_set(out / os.fsdecode(b"m\xff\xfe.json")) == []


def test_name_fields_are_lossless():
    assert name_fields("path", "plain/ü.obj") == {"path": "plain/ü.obj"}
    odd = os.fsdecode(b"x\x80y")
    fields = name_fields("path", odd)
    assert fields["path"] == "x\\x80y"
    assert os.fsdecode(bytes.fromhex(fields["path_bytes_hex"])) == odd
