"""The GLB/glTF reader of `meshseg.read_mesh` (through ``trimesh.load``).

The container and its JSON are checked here first, with every buffer, view
and accessor length compared with the bytes of the file (or the regular
files a ``.gltf`` names), so trimesh never allocates from a hostile size.
Errors are `meshseg.ReadError` naming the file.
"""

from __future__ import annotations

import io as _stdio
import json
import os
import stat

import numpy as np

from .io import ReadError

__all__ = ["read_gltf"]


_GLB_MAGIC = b"glTF"
_GLB_JSON = 0x4E4F534A
_GLB_BIN = 0x004E4942
_GLTF_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_GLTF_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _glb_document(name, data):
    """The JSON document and binary chunk length of a GLB container, checked."""
    if len(data) < 20 or data[:4] != _GLB_MAGIC:
        raise ReadError(f"{name}: not a GLB file (no 'glTF' magic)")
    version, length = (int.from_bytes(data[i : i + 4], "little") for i in (4, 8))
    if version != 2:
        raise ReadError(f"{name}: unsupported GLB version {version} (only 2 is read)")
    if length > len(data):
        raise ReadError(f"{name}: file is truncated (GLB header declares {length:,} bytes, found {len(data):,})")
    chunk_len, chunk_type = (int.from_bytes(data[i : i + 4], "little") for i in (12, 16))
    if chunk_type != _GLB_JSON:
        raise ReadError(f"{name}: malformed GLB (its first chunk is not JSON)")
    if 20 + chunk_len > length:
        raise ReadError(f"{name}: file is truncated (GLB JSON chunk of {chunk_len:,} bytes)")
    doc = _gltf_json(name, data[20 : 20 + chunk_len])
    pos = 20 + chunk_len + (-chunk_len % 4)
    bin_len = 0
    if pos + 8 <= length:
        bl, bt = (int.from_bytes(data[i : i + 4], "little") for i in (pos, pos + 4))
        if bt == _GLB_BIN:
            if pos + 8 + bl > length:
                raise ReadError(f"{name}: file is truncated (GLB binary chunk of {bl:,} bytes)")
            bin_len = bl
    return doc, bin_len


def _gltf_json(name, text):
    try:
        doc = json.loads(text.decode("utf-8-sig") if isinstance(text, bytes) else text)
    except UnicodeDecodeError:
        raise ReadError(f"{name}: malformed glTF (its JSON is not UTF-8 text)") from None
    except (ValueError, RecursionError):
        raise ReadError(f"{name}: not a glTF file (it is not JSON text)") from None
    if not isinstance(doc, dict):
        raise ReadError(f"{name}: malformed glTF (its JSON is not an object)")
    return doc


def _gltf_check_sizes(name, doc, bin_len, folder):
    """Declared buffer, view and accessor sizes against each other and the
    file (or the files a .gltf names), before trimesh allocates anything."""
    def items(key):
        value = doc.get(key, [])
        if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
            raise ReadError(f"{name}: malformed glTF ('{key}' is not a list of objects)")
        return value

    def count(obj, key, default=None):
        value = obj.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ReadError(f"{name}: malformed glTF ({key} {str(value)[:30]!r} is not a count)")
        return value

    sizes = []
    for i, buf in enumerate(items("buffers")):
        n = count(buf, "byteLength")
        uri = buf.get("uri")
        if uri is None:
            have = bin_len
        elif not isinstance(uri, str):
            raise ReadError(f"{name}: malformed glTF (buffer {i} uri is not a string)")
        elif uri.startswith("data:"):
            have = len(uri)  # base64: at least as long as what it holds
        else:
            have = _gltf_external_size(name, folder, uri)
        if n > have:
            raise ReadError(f"{name}: glTF buffer {i} declares {n:,} bytes, only {have:,} are there")
        sizes.append(n)
    views = []
    for i, view in enumerate(items("bufferViews")):
        b = count(view, "buffer")
        if b >= len(sizes):
            raise ReadError(f"{name}: glTF bufferView {i} names buffer {b}, which does not exist")
        off, n = count(view, "byteOffset", 0), count(view, "byteLength")
        if off + n > sizes[b]:
            raise ReadError(f"{name}: glTF bufferView {i} ({off:,} + {n:,} bytes) runs past its buffer")
        views.append((n, count(view, "byteStride", 0)))
    for i, acc in enumerate(items("accessors")):
        n = count(acc, "count")
        size = _GLTF_COMPONENT_BYTES.get(acc.get("componentType"), 4) * _GLTF_TYPE_SIZE.get(acc.get("type"), 1)
        if "bufferView" not in acc:
            if n > 1 << 28:
                raise ReadError(f"{name}: glTF accessor {i} declares {n:,} elements without data")
            continue
        v = count(acc, "bufferView")
        if v >= len(views):
            raise ReadError(f"{name}: glTF accessor {i} names bufferView {v}, which does not exist")
        off = count(acc, "byteOffset", 0)
        length, stride = views[v]
        need = 0 if n == 0 else off + (n - 1) * max(stride, size) + size
        if need > length:
            raise ReadError(f"{name}: glTF accessor {i} needs {need:,} bytes, its bufferView has {length:,}")
    for i, image in enumerate(items("images")):
        uri = image.get("uri")
        if isinstance(uri, str) and not uri.startswith("data:"):
            _gltf_external_size(name, folder, uri)


def _gltf_external_size(name, folder, uri):
    """The size of the regular file a .gltf's relative `uri` names."""
    from urllib.parse import unquote

    if folder is None:
        raise ReadError(f"{name}: a GLB cannot reference the external file {uri[:60]!r}")
    path = os.path.join(folder, unquote(uri))
    try:
        st = os.stat(path)
    except OSError:
        raise ReadError(f"{name}: glTF references {uri[:60]!r}, which cannot be read") from None
    if not stat.S_ISREG(st.st_mode):
        raise ReadError(f"{name}: glTF references {uri[:60]!r}, which is not a regular file")
    return st.st_size


def read_gltf(name, data):
    suffix = os.path.splitext(name)[1].lower()
    if suffix == ".glb":
        doc, bin_len = _glb_document(name, data)
        _gltf_check_sizes(name, doc, bin_len, None)
    else:
        doc = _gltf_json(name, data)
        _gltf_check_sizes(name, doc, 0, os.path.dirname(os.path.abspath(name)))
    import trimesh

    if suffix == ".glb":
        scene = trimesh.load(
            _stdio.BytesIO(data), file_type="glb", process=False, force="scene"
        )
    else:
        # a .gltf may reference buffers next to it: load by path for the resolver
        scene = trimesh.load(name, file_type="gltf", process=False, force="scene")
    graph = scene.graph
    verts, faces, offset, n_parts = [], [], 0, 0
    for node in sorted(graph.nodes_geometry):
        transform, geom_name = graph[node]
        geom = scene.geometry[geom_name]
        if not hasattr(geom, "faces"):
            continue  # point clouds and paths carry no triangles
        v = np.asarray(geom.vertices, dtype=np.float64).reshape(-1, 3)
        v = v @ transform[:3, :3].T + transform[:3, 3]
        verts.append(v)
        faces.append(np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3) + offset)
        offset += v.shape[0]
        n_parts += 1
    if not n_parts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), 0, 0
    faces = np.concatenate(faces)
    return np.concatenate(verts), faces, faces.shape[0], n_parts
