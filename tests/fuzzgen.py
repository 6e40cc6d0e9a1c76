"""Generated hostile inputs for the fuzz tests and `benchmarks/fuzz_corpus.py`.

Files are made here, at test time, from a few small meshes written in every
format meshseg reads, then mutated (nothing binary is committed). A
*worker* (``python fuzzgen.py worker``) reads cases on stdin, one JSON
line each, runs them under a memory bound (``RLIMIT_AS``) with a per-case
alarm, and writes one JSON line of outcome per case; the parent kills it
when it stops answering (a hang) and counts a worker that dies (a crash)
against the case it was running.

Outcomes: ``ok``, ``documented`` (ReadError for files; ValueError or
TypeError for arrays), ``undocumented`` (any other exception), ``timeout``,
``memory`` (MemoryError under the bound), ``wrong`` (an equivalence check
failed), ``crash`` (the worker died), ``hang`` (no answer in time).
"""

from __future__ import annotations

import json
import os
import random
import resource
import signal
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np

FILE_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf")


# --------------------------------------------------------------------------
# seed meshes and their files


def seed_meshes():
    """Small meshes: a box, a subdivided box, an open fan, a non-manifold fin."""
    import trimesh

    out = []
    b = trimesh.creation.box()
    out.append((np.asarray(b.vertices, float), np.asarray(b.faces, np.int64)))
    b2 = b.subdivide()
    out.append((np.asarray(b2.vertices, float), np.asarray(b2.faces, np.int64)))
    t = np.linspace(0, 2 * np.pi, 9)[:-1]
    v = np.vstack([[0, 0, 0], np.c_[np.cos(t), np.sin(t), 0.2 * np.cos(3 * t)]])
    f = np.array([[0, 1 + i, 1 + (i + 1) % 8] for i in range(8)])
    out.append((v, f))
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], float)
    out.append((v, np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])))
    return out


def _num(x):
    return repr(float(x))


def write_obj(v, f, quads=False):
    lines = ["# seed"] + [f"v {_num(a)} {_num(b)} {_num(c)}" for a, b, c in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    return ("\n".join(lines) + "\n").encode()


def write_off(v, f):
    lines = ["OFF", f"{len(v)} {len(f)} 0"] + [" ".join(_num(x) for x in row) for row in v]
    lines += [f"3 {a} {b} {c}" for a, b, c in f]
    return ("\n".join(lines) + "\n").encode()


def write_ply(v, f, fmt="ascii"):
    head = ["ply", f"format {fmt} 1.0", "comment fuzz seed", f"element vertex {len(v)}",
            "property double x", "property double y", "property double z",
            f"element face {len(f)}", "property list uchar int vertex_indices", "end_header"]
    data = ("\n".join(head) + "\n").encode()
    if fmt == "ascii":
        body = [" ".join(_num(x) for x in row) for row in v] + [f"3 {a} {b} {c}" for a, b, c in f]
        return data + ("\n".join(body) + "\n").encode()
    e = "<" if fmt == "binary_little_endian" else ">"
    data += np.asarray(v, dtype=e + "f8").tobytes()
    rec = np.zeros(len(f), dtype=[("n", "u1"), ("i", e + "i4", (3,))])
    rec["n"] = 3
    rec["i"] = f
    return data + rec.tobytes()


def write_stl(v, f, binary=True):
    tri = np.asarray(v, dtype=np.float32)[np.asarray(f)]
    if binary:
        rec = np.zeros(len(f), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
        rec["v"] = tri
        return b"fuzz".ljust(80, b" ") + struct.pack("<I", len(f)) + rec.tobytes()
    out = ["solid fuzz"]
    for t in tri:
        out += ["facet normal 0 0 0", " outer loop"] + [f"  vertex {_num(a)} {_num(b)} {_num(c)}" for a, b, c in t]
        out += [" endloop", "endfacet"]
    return ("\n".join(out + ["endsolid fuzz"]) + "\n").encode()


def write_glb(v, f, as_gltf=False):
    pos = np.asarray(v, dtype="<f4").tobytes()
    idx = np.asarray(f, dtype="<u4").tobytes()
    binary = pos + idx
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": [{"buffer": 0, "byteLength": len(pos)},
                        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": len(v), "type": "VEC3",
             "min": np.min(v, axis=0).tolist(), "max": np.max(v, axis=0).tolist()},
            {"bufferView": 1, "componentType": 5125, "count": 3 * len(f), "type": "SCALAR"},
        ],
    }
    if as_gltf:
        import base64

        doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(binary).decode()
        return json.dumps(doc).encode()
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(binary), 0x004E4942) + binary
    return b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks


def seed_files():
    """``[(suffix, bytes)]``: every seed mesh in every format."""
    out = []
    for v, f in seed_meshes():
        out += [(".obj", write_obj(v, f)), (".off", write_off(v, f)), (".ply", write_ply(v, f)),
                (".ply", write_ply(v, f, "binary_little_endian")), (".ply", write_ply(v, f, "binary_big_endian")),
                (".stl", write_stl(v, f)), (".stl", write_stl(v, f, binary=False)),
                (".glb", write_glb(v, f)), (".gltf", write_glb(v, f, as_gltf=True))]
    return out


# --------------------------------------------------------------------------
# mutations

ODD_TEXT = ["\x0b", "\x0c", "\x1c", "\x1e", "\x85", "\u2028", "\u2029", "\ufeff", "\r", "\r\n", "\t", "\x00",
            "#", "\\", "/", "-", "nan", "inf", "-inf", "1e309", "-0", str(2**63), str(2**64 + 7), "1" * 400,
            "0.5", "1.7", "-1", "0", "99999999999", "é", "\ud7ff"]
NUMBER = __import__("re").compile(rb"-?\d+(\.\d+)?(e[-+]?\d+)?")


def mutate(data, rng):
    """One random mutation of `data` (bytes)."""
    kind = rng.randrange(12)
    n = len(data)
    if n == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
    i = rng.randrange(n)
    if kind == 0:  # truncate
        return data[:i]
    if kind == 1:  # flip bytes
        b = bytearray(data)
        for _ in range(rng.randrange(1, 8)):
            b[rng.randrange(n)] = rng.randrange(256)
        return bytes(b)
    if kind == 2:  # insert odd text
        return data[:i] + rng.choice(ODD_TEXT).encode("utf-8", "surrogatepass") + data[i:]
    if kind == 3:  # replace a number
        found = list(NUMBER.finditer(data))
        if not found:
            return data[:i]
        m = rng.choice(found)
        return data[: m.start()] + rng.choice(ODD_TEXT[13:]).encode() + data[m.end():]
    if kind == 4:  # multiply a number (counts, lengths, indices)
        found = list(NUMBER.finditer(data))
        if not found:
            return data + data
        m = rng.choice(found)
        try:
            x = int(float(m.group()))
        except (ValueError, OverflowError):
            x = 1
        new = str(x * rng.choice([2, 10, 1000, 10**9, 2**32, -1]) + rng.choice([0, 1, -1])).encode()
        return data[: m.start()] + new + data[m.end():]
    if kind == 5:  # duplicate a slice
        j = rng.randrange(i, min(n, i + 4096) + 1)
        return data[:j] + data[i:j] * rng.randrange(1, 5) + data[j:]
    if kind == 6:  # delete a slice
        return data[:i] + data[i + rng.randrange(1, 64):]
    if kind == 7:  # BOM / newline conventions
        return rng.choice([b"\xef\xbb\xbf" + data, data.replace(b"\n", b"\r\n"), data.replace(b"\n", b"\r")])
    if kind == 8:  # overwrite a 4-byte word with an extreme integer (binary counts and lengths)
        word = struct.pack("<I", rng.choice([0, 1, 2**31 - 1, 2**32 - 1, n, 10 * n]))
        return data[:i] + word + data[i + 4:]
    if kind == 9:  # random garbage after the header
        return data[:i] + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 256)))
    if kind == 10:  # repeat a polygon's corners
        return data + b"\nf " + b" ".join([b"1 2 3 4"] * rng.randrange(10, 2000)) + b"\n"
    return data[:i] + data[i:][::-1][:64] + data[i + 64:]  # scramble a window


def file_cases(n, seed=0):
    """`n` mutated files as ``(case id, suffix, bytes)``; a seed's suffix is
    sometimes swapped for another format's."""
    rng = random.Random(seed)
    seeds = seed_files()
    out = []
    for k in range(n):
        suffix, data = seeds[k % len(seeds)] if k < len(seeds) else rng.choice(seeds)
        if k >= len(seeds):
            for _ in range(rng.choice([1, 1, 1, 2, 3])):
                data = mutate(data, rng)
            if rng.random() < 0.05:
                suffix = rng.choice(FILE_SUFFIXES)
        out.append((f"file-{seed}-{k}", suffix, data))
    return out


# --------------------------------------------------------------------------
# array cases for `segment`


def array_case(rng):
    """``(vertices, faces, kwargs, note)``: odd arrays and parameters."""
    v, f = seed_meshes()[rng.randrange(4)]
    kind = rng.randrange(10)
    kw = {}
    if kind == 0:
        v = v * rng.choice([1e-300, 1e-200, 2.0**-600, 1e150, 1e300, 2.0**900])
    elif kind == 1:
        v = v.astype(rng.choice([">f8", "<f4", "f2", "i8", "u1", "m8[s]", "M8[s]", "c16", "O", "?"]))
    elif kind == 2:
        f = f.astype(rng.choice([">i8", "u2", "i1", "u8", "f8", "m8[s]", "O", "?"]))
    elif kind == 3:
        v = v.copy()
        v[rng.randrange(len(v)), rng.randrange(3)] = rng.choice([np.nan, np.inf, -np.inf, 1e308])
    elif kind == 4:
        f = f.copy()
        f[rng.randrange(len(f)), rng.randrange(3)] = rng.choice([-1, len(v), 2**62, -(2**63)])
    elif kind == 5:
        f = np.vstack([f, np.tile(f[:1], (rng.randrange(1, 3000), 1))])
    elif kind == 6:
        k = rng.randrange(FAN + 1, 3000)
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)
        v = np.vstack([[0, 0, 0], [0, 0, 1], np.c_[np.cos(t), np.sin(t), np.zeros(k) + rng.random()]])
        f = np.c_[np.zeros(k, int), np.ones(k, int), np.arange(2, k + 2)]
    elif kind == 7:
        name = rng.choice(["tri_angle", "region_angle", "trim_angle", "trim_order", "normal_smoothing",
                           "lsc", "unoriented", "normal_filter", "progress"])
        kw[name] = rng.choice([0, -1, 1, 3, 2**62, 2**63, 10**400, -(10**400), 1.5, 3.0, 179.9, 180, float("nan"),
                               float("inf"), True, False, np.bool_(True), "20", None, np.int8(3), np.float32(20),
                               1j, [1], lambda s: None, print, "guided"])
    elif kind == 8:
        v = np.lib.stride_tricks.as_strided(v, v.shape, v.strides)  # read-only view
        v.setflags(write=False)
        f = np.asfortranarray(f)
    else:
        v = v.reshape(-1) if rng.random() < 0.5 else v[:, :2]
    return v, f, kw


FAN = 16


# --------------------------------------------------------------------------
# worker


class _Timeout(BaseException):
    pass


def _alarm(signum, frame):
    raise _Timeout()


def _equivalent_labels(v, f, seg, rng):
    """A random equivalent input must give the same labels: faces rotated,
    vertices renumbered (stages 1-2), a power-of-two rescaling."""
    from meshseg import segment

    kind = rng.randrange(3)
    what = ("rotated faces", "renumbered vertices", "power-of-two scale")[kind]
    same = _check_equivalent(kind, v, f, seg, rng)
    return same, what


def _check_equivalent(kind, v, f, seg, rng):
    from meshseg import segment

    if kind == 0:
        r = np.array([rng.randrange(3) for _ in range(len(f))])
        rot = np.stack([f[np.arange(len(f)), (r + k) % 3] for k in range(3)], axis=1)
        return np.array_equal(segment(v, rot, **_params(seg)).labels, seg.labels)
    if kind == 1:
        perm = np.random.default_rng(rng.randrange(2**32)).permutation(len(v))
        inv = np.argsort(perm)
        other = segment(v[perm], inv[f], **_params(seg))
        return all(np.array_equal(other.stage_labels[s], seg.stage_labels[s])
                   for s in ("triangle_merging", "region_merging") if s in seg.stage_labels)
    top = np.frexp(np.abs(v).max())[1] if v.size and np.abs(v).max() > 0 else 0
    smallest = np.abs(v[v != 0]).min() if (v != 0).any() else 1.0
    low = -1000 - int(np.frexp(smallest)[1])  # keep every coordinate normal
    lo, hi = max(-900, low), min(900, 1020 - top)
    scaled = segment(np.ldexp(v, rng.randrange(lo, hi + 1) if lo <= hi else 0), f, **_params(seg))
    return np.array_equal(scaled.labels, seg.labels)


def _params(seg):
    return {k: seg.parameters[k] for k in ("tri_angle", "lsc", "region_angle", "trim_angle", "trim_order",
                                           "unoriented", "normal_smoothing", "normal_filter")}


def run_case(case, rng):
    """Run one case; returns the outcome and a detail."""
    from meshseg import ReadError, read_mesh, segment

    if case["kind"] == "file":
        try:
            mesh = read_mesh(case["path"])
        except ReadError:
            return "documented", ""
        if mesh.faces.shape[0] > 20000:
            return "ok", "large"
        try:
            seg = segment(mesh.vertices, mesh.faces)
        except (ValueError, TypeError) as exc:
            return "undocumented", f"segment of a read mesh: {type(exc).__name__}: {exc}"
        same, what = _equivalent_labels(mesh.vertices, mesh.faces, seg, rng)
        if not same:
            return "wrong", f"{what}: other labels"
        return "ok", ""
    if case["kind"] == "cli":
        from meshseg.cli import main

        import contextlib
        import io

        out = tempfile.mkdtemp(prefix="fuzzcli")
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            code = main(["segment", case["path"], "-o", out, *case.get("args", [])])
        text = err.getvalue()
        if "internal error" in text or "Traceback" in text:
            return "undocumented", f"exit {code}: {text.strip()[-200:]}"
        return ("ok" if code == 0 else "documented" if code in (1, 2) else "undocumented"), f"exit {code}"
    r = random.Random(case["seed"])
    v, f, kw = array_case(r)
    try:
        seg = segment(v, f, **kw)
    except (ValueError, TypeError):
        return "documented", ""
    if isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim == 2 and not kw:
        same, what = _equivalent_labels(np.array(v), np.asarray(f, dtype=np.int64), seg, rng)
        if not same:
            return "wrong", f"{what}: other labels"
    return "ok", ""


def worker(memory_mb, seconds):
    import warnings

    # The answers go to the original stdout; whatever a case prints (the
    # CLI, a `progress=print`) goes to stderr.
    answers = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr

    import meshseg

    # Load (or compile) the kernels before the bounds: not a case's time.
    v, f = seed_meshes()[1]
    meshseg.segment(v, f, normal_smoothing=1)
    meshseg.segment(v, f, unoriented=True, lsc=False)
    # Degenerate faces, some and all (their kernels are compiled only then).
    meshseg.segment(np.vstack([v, v[:1]]), np.vstack([f, [[0, 0, 1], [0, 1, len(v)]]]))
    meshseg.segment(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]), np.array([[0, 1, 2], [0, 2, 1]]))
    meshseg.segment(v, f, normal_smoothing=1, normal_filter="guided")
    from meshseg.cli import main

    folder = tempfile.mkdtemp(prefix="fuzzwarm")
    with open(os.path.join(folder, "warm.obj"), "wb") as fh:
        fh.write(write_obj(v, f))
    main(["segment", os.path.join(folder, "warm.obj"), "-o", folder])
    warnings.simplefilter("error", RuntimeWarning)  # a numpy warning is a fault too
    soft = resource.getrlimit(resource.RLIMIT_AS)[1]
    used = _address_space()
    limit = used + memory_mb * 2**20
    resource.setrlimit(resource.RLIMIT_AS, (limit, soft))
    signal.signal(signal.SIGALRM, _alarm)
    print(json.dumps({"ready": True}), file=answers, flush=True)
    for line in sys.stdin:
        case = json.loads(line)
        rng = random.Random(case["id"])
        t0 = time.perf_counter()
        signal.alarm(seconds)
        try:
            outcome, detail = run_case(case, rng)
        except _Timeout:
            outcome, detail = "timeout", ""
        except MemoryError:
            outcome, detail = "memory", ""
        except Exception as exc:  # noqa: BLE001 - what the fuzzing looks for (a RuntimeWarning too)
            import traceback

            where = traceback.extract_tb(exc.__traceback__)[-1]
            outcome = "undocumented"
            detail = f"{type(exc).__name__}: {str(exc)[:200]} ({os.path.basename(where.filename)}:{where.lineno})"
        finally:
            signal.alarm(0)
        print(json.dumps({"id": case["id"], "outcome": outcome, "detail": detail,
                          "seconds": time.perf_counter() - t0}), file=answers, flush=True)


def _address_space():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


def run_cases(cases, *, memory_mb=512, seconds=10, grace=20, log=None):
    """Run `cases` (dicts with ``id`` and ``kind``) in worker subprocesses;
    returns ``{id: (outcome, detail)}``. A worker that dies or stops
    answering is replaced and its case counted as a crash or hang."""
    results = {}
    pending = list(cases)
    env = dict(os.environ, PYTHONHASHSEED="0")
    while pending:
        proc = subprocess.Popen([sys.executable, __file__, "worker", str(memory_mb), str(seconds)],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True, env=env, cwd=os.path.dirname(os.path.abspath(__file__)))
        ready = _answer(proc, 600)
        if ready is None:
            proc.kill()
            raise RuntimeError("the fuzz worker did not start")
        while pending:
            case = pending[0]
            try:
                proc.stdin.write(json.dumps(case) + "\n")
                proc.stdin.flush()
            except BrokenPipeError:
                proc.kill()
                proc.wait()
                results[case["id"]] = ("crash", f"exit {proc.returncode}")
                pending.pop(0)
                break
            answer = _answer(proc, seconds + grace)
            pending.pop(0)
            if answer is None:
                alive = proc.poll() is None
                proc.kill()
                proc.wait()
                results[case["id"]] = ("hang" if alive else "crash", f"exit {proc.returncode}")
                if log:
                    log(case, results[case["id"]])
                break
            results[case["id"]] = (answer["outcome"], answer["detail"])
            if log:
                log(case, results[case["id"]])
        if proc.poll() is None:
            proc.stdin.close()
            proc.wait(timeout=60)
        for pipe in (proc.stdin, proc.stdout):
            if not pipe.closed:
                pipe.close()
    return results


def _answer(proc, seconds):
    import selectors

    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(seconds):
            return None
    line = proc.stdout.readline()
    if not line:
        return None
    return json.loads(line)


def write_file_cases(folder, n, seed=0):
    """Write `n` mutated files into `folder`; returns the cases."""
    cases = []
    for cid, suffix, data in file_cases(n, seed):
        path = os.path.join(folder, cid + suffix)
        with open(path, "wb") as fh:
            fh.write(data)
        cases.append({"id": cid, "kind": "file", "path": path})
    return cases


if __name__ == "__main__":
    if sys.argv[1:2] == ["worker"]:
        worker(int(sys.argv[2]), int(sys.argv[3]))
