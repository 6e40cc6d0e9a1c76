"""The PLY reader of `meshseg.read_mesh` (ASCII and binary, any element layout).

The header is parsed in full before anything is allocated, and every
declared element count is checked against the bytes that follow; list
properties may vary in length (polygons are fan-triangulated in place),
float vertex indices must be whole numbers. Errors are `meshseg.ReadError`
naming the file.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .io import ReadError, _fan

__all__ = ["read_ply"]


#: PLY scalar types (names of PLY 1.0 and their sized aliases) -> numpy codes
_PLY_TYPES = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}

_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


@dataclass(frozen=True)
class _PlyProperty:
    """One property: a scalar (`count` None) or a list (`count` its length type)."""

    name: str
    dtype: np.dtype
    count: np.dtype | None = None


@dataclass(frozen=True)
class _PlyElement:
    name: str
    length: int
    properties: tuple


@dataclass(frozen=True)
class _PlyHeader:
    """A parsed PLY header: `endian` is None for ASCII, else '<' or '>'."""

    endian: str | None
    elements: tuple
    body: int  # offset of the first body byte
    n_lines: int  # header lines, for body line numbers


def _ply_header(name, data):
    """Parse the header of a PLY file (format 1.0)."""
    # The header may be long (comments), but it is text before the body:
    # look for its end in the whole file (what is read is the file anyway).
    end = re.search(rb"^[ \t]*end_header[ \t]*\r?$", data, flags=re.MULTILINE)
    first = data[: data.find(b"\n")] if b"\n" in data else data[:40]
    if first.strip() != b"ply":
        shown = first.strip()[:20].decode("latin-1")
        raise ReadError(f"{name}: not a PLY file (first line is {shown!r}, expected 'ply')")
    if end is None:
        raise ReadError(f"{name}: PLY header is not terminated (no 'end_header' line)")
    nl = data.find(b"\n", end.end())
    body = len(data) if nl < 0 else nl + 1
    lines = data[: end.start()].split(b"\n")
    endian = fmt = None
    elements = []  # [name, length, [properties]]
    for lineno, raw_bytes in enumerate(lines[1:], start=2):
        raw = raw_bytes.decode("latin-1")
        tokens = [t.decode("latin-1") for t in raw_bytes.split()]  # ASCII blanks only
        if not tokens or tokens[0] in ("comment", "obj_info"):
            continue
        key = tokens[0]
        where = f"{name}: line {lineno}"
        if key == "format":
            if len(tokens) != 3 or tokens[1] not in _PLY_FORMATS:
                raise ReadError(
                    f"{where}: bad PLY format line {raw.strip()[:60]!r} (expected 'format "
                    "ascii|binary_little_endian|binary_big_endian 1.0')"
                )
            if tokens[2] not in ("1.0", "1"):
                raise ReadError(f"{where}: unsupported PLY version {tokens[2][:20]!r} (only 1.0 is read)")
            if fmt is not None:
                raise ReadError(f"{where}: second PLY format line")
            fmt = tokens[1]
            endian = _PLY_FORMATS[fmt]
        elif key == "element":
            if fmt is None:
                raise ReadError(f"{where}: PLY element before the format line")
            try:
                if len(tokens) != 3:
                    raise ValueError
                length = int(tokens[2])
                if length < 0:
                    raise ValueError
            except ValueError:
                raise ReadError(
                    f"{where}: bad PLY element line {raw.strip()[:60]!r} (expected 'element NAME COUNT')"
                ) from None
            elements.append((tokens[1], length, []))
        elif key == "property":
            if not elements:
                raise ReadError(f"{where}: PLY property before any element")
            if len(tokens) == 3 and tokens[1] != "list":
                types, prop = tokens[1:2], tokens[2]
            elif len(tokens) == 5 and tokens[1] == "list":
                types, prop = tokens[2:4], tokens[4]
            else:
                raise ReadError(
                    f"{where}: bad PLY property line {raw.strip()[:60]!r} (expected 'property TYPE "
                    "NAME' or 'property list COUNTTYPE ITEMTYPE NAME')"
                )
            unknown = [t for t in types if t not in _PLY_TYPES]
            if unknown:
                raise ReadError(f"{where}: unknown PLY property type {unknown[0][:20]!r}")
            dts = [np.dtype((endian or "=") + _PLY_TYPES[t]) for t in types]
            if len(dts) == 2 and dts[0].kind not in "iu":
                raise ReadError(f"{where}: PLY list count type {types[0]!r} is not an integer type")
            if any(p.name == prop for p in elements[-1][2]):
                raise ReadError(f"{where}: PLY property {prop[:40]!r} declared twice")
            if len(dts) == 1:
                elements[-1][2].append(_PlyProperty(prop, dts[0]))
            else:
                elements[-1][2].append(_PlyProperty(prop, dts[1], dts[0]))
        else:
            raise ReadError(f"{where}: unknown PLY header line {raw.strip()[:60]!r}")
    if fmt is None:
        raise ReadError(f"{name}: PLY header has no format line")
    if len({e[0] for e in elements}) != len(elements):
        raise ReadError(f"{name}: PLY header declares an element twice")
    # Declared counts against the file, before anything is allocated: a
    # binary record takes at least its scalars' and list counts' bytes, an
    # ASCII one at least one value and a separator.
    room = len(data) - body
    for ename, length, props in elements:
        least = 2 if endian is None else sum((p.count or p.dtype).itemsize for p in props)
        if length and least and length > room // least:
            raise ReadError(
                f"{name}: file is truncated (expected {length} {ename[:40]} records, "
                f"found {room // least})"
            )
    return _PlyHeader(
        endian=endian,
        elements=tuple(_PlyElement(n, k, tuple(p)) for n, k, p in elements),
        body=body,
        n_lines=data[:body].count(b"\n"),
    )


def read_ply(name, data):
    header = _ply_header(name, data)
    if header.endian is None:
        elements = _ply_ascii_elements(name, data, header)
    else:
        elements = _ply_binary_elements(name, data, header)
    by_name = {e.name: e for e in header.elements}
    if "vertex" not in elements:
        raise ReadError(f"{name}: PLY file has no vertex element")
    vd = elements["vertex"]
    for c in "xyz":
        prop = next((p for p in by_name["vertex"].properties if p.name == c), None)
        if prop is None or prop.count is not None:
            raise ReadError(f"{name}: PLY vertex element has no scalar property {c!r}")
    vertices = np.column_stack([np.asarray(vd[c], dtype=np.float64).reshape(-1) for c in "xyz"])
    if "face" not in elements:
        return vertices, np.zeros((0, 3), dtype=np.int64), 0, 1
    lists = [p.name for p in by_name["face"].properties if p.count is not None]
    key = next((k for k in ("vertex_indices", "vertex_index") if k in lists), None)
    if key is None:
        if not lists:
            raise ReadError(f"{name}: PLY face element has no 'vertex_indices' list")
        key = lists[0]
    flat, counts = elements["face"][key]
    if flat.dtype.kind == "f":
        # Float indices: whole numbers are indices, anything else is an error
        # (a cast would truncate 1.7 to 1 without a word).
        with np.errstate(invalid="ignore"):
            bad = ~np.isfinite(flat) | (flat != np.floor(flat))
        if bad.any():
            raise ReadError(f"{name}: PLY face index {float(flat[np.flatnonzero(bad)[0]])!r} is not a whole number")
        if flat.size and np.abs(flat).max() >= 2.0**63:
            raise ReadError(f"{name}: PLY face index {float(np.abs(flat).max())!r} is out of range")
    return vertices, _fan(flat.astype(np.int64), counts.astype(np.int64), name), counts.size, 1


def _ply_ascii_elements(name, data, header):
    """Read the ASCII body: one record per non-blank line, element after element.

    Returns ``{element: {property: values}}``, a list property as
    ``(flat items, counts)``. Values are read as float64 and cast to the
    declared type, as a PLY reader that honours the header does.
    """
    body = data[header.body :]
    u = np.frombuffer(body, dtype=np.uint8)
    ws = (u == 32) | (u == 9) | (u == 10) | (u == 13) | (u == 11) | (u == 12)
    starts = ~ws
    starts[1:] &= ws[:-1]
    newlines = np.flatnonzero(u == 10)
    line_of_token = np.searchsorted(newlines, np.flatnonzero(starts))
    per_line = np.bincount(line_of_token, minlength=newlines.size + 1)
    records = np.flatnonzero(per_line)  # body line index of each record
    widths = per_line[records]
    offsets = np.concatenate(([0], np.cumsum(widths)))
    tokens = body.decode("latin-1").split()
    # only the records the header declares are read; anything after is ignored
    n_records = min(sum(e.length for e in header.elements), records.size)
    used = int(offsets[n_records])
    try:
        values = np.array(tokens[:used], dtype=np.float64)
    except ValueError:
        for i, tok in enumerate(tokens[:used]):
            try:
                float(tok)
            except ValueError:
                rec = int(np.searchsorted(offsets, i, side="right")) - 1
                raise ReadError(
                    f"{name}: line {header.n_lines + 1 + int(records[rec])}: "
                    f"expected a number, got {tok[:20]!r}"
                ) from None
        raise
    out = {}
    row = 0
    for element in header.elements:
        n = element.length
        if n == 0:
            out[element.name] = {p.name: _ply_empty(p) for p in element.properties}
            continue
        if row + n > records.size:
            raise ReadError(
                f"{name}: file is truncated (expected {n} {element.name} records, "
                f"found {records.size - row})"
            )
        rows = slice(row, row + n)
        lineno = header.n_lines + 1 + records[rows]
        out[element.name] = _ply_ascii_element(
            name, element, values, offsets[row : row + n], widths[rows], lineno
        )
        row += n
    return out


def _ply_empty(prop):
    if prop.count is None:
        return np.zeros(0, dtype=prop.dtype)
    return np.zeros(0, dtype=prop.dtype), np.zeros(0, dtype=np.int64)


def _ply_ascii_element(name, element, values, start, width, lineno):
    """Columns of one ASCII element, `start`/`width` its records' token spans."""
    props = element.properties

    def bad_width(i, expected):
        raise ReadError(
            f"{name}: line {int(lineno[i])}: {element.name} record has {int(width[i])} values, "
            f"expected {int(expected)}"
        )

    n_lists = sum(p.count is not None for p in props)
    if n_lists <= 1:
        # one list at most: its count sits at a fixed column, so every
        # record's layout follows from that count (vectorised, any lengths)
        at = next((i for i, p in enumerate(props) if p.count is not None), len(props))
        after = len(props) - at - 1 if n_lists else 0
        if n_lists:
            if (width < at + 1).any():
                bad_width(np.flatnonzero(width < at + 1)[0], at + 1)
            raw = values[start + at]
            with np.errstate(invalid="ignore", over="ignore"):
                counts = raw.astype(props[at].count).astype(np.int64)
            if (counts != raw).any() or (counts < 0).any():
                i = int(np.flatnonzero((counts != raw) | (counts < 0))[0])
                raise ReadError(
                    f"{name}: line {int(lineno[i])}: bad list length {float(raw[i])!r} in {element.name} record"
                )
        else:
            counts = np.zeros(start.size, dtype=np.int64)
        expected = len(props) + counts  # a list's count is one value too
        wrong = np.flatnonzero(width != expected)
        if wrong.size:
            bad_width(wrong[0], expected[wrong[0]])
        columns = {}
        for i, p in enumerate(props[:at]):
            columns[p.name] = values[start + i].astype(p.dtype)
        if n_lists:
            first = start + at + 1
            if counts.size and (counts == counts[0]).all():
                items = values[first[:, None] + np.arange(counts[0])].reshape(-1)
            else:
                total = int(counts.sum())
                base = np.repeat(first - np.concatenate(([0], np.cumsum(counts)[:-1])), counts)
                items = values[base + np.arange(total)]
            columns[props[at].name] = (items.astype(props[at].dtype), counts)
            tail = first + counts
            for i, p in enumerate(props[at + 1 :]):
                columns[p.name] = values[tail + i].astype(p.dtype)
        return columns
    # several lists: record by record
    columns = {p.name: [] for p in props}
    for r in range(start.size):
        pos = int(start[r])
        end = pos + int(width[r])
        for p in props:
            count = 1
            if p.count is not None:
                raw = values[pos] if pos < end else np.nan
                with np.errstate(invalid="ignore", over="ignore"):
                    count = int(np.asarray(raw).astype(p.count))
                if count != raw or count < 0:
                    raise ReadError(
                        f"{name}: line {int(lineno[r])}: bad list length {float(raw)!r} in {element.name} record"
                    )
                pos += 1
            if pos + count > end:
                raise ReadError(
                    f"{name}: line {int(lineno[r])}: {element.name} record is too short "
                    f"({int(width[r])} values)"
                )
            columns[p.name].append(values[pos : pos + count].astype(p.dtype))
            pos += count
        if pos != end:
            bad_width(r, pos - int(start[r]))
    out = {}
    for p in props:
        parts = columns[p.name]
        if p.count is None:
            out[p.name] = np.concatenate(parts)
        else:
            counts = np.array([a.size for a in parts], dtype=np.int64)
            out[p.name] = (np.concatenate(parts), counts)
    return out


def _ply_binary_elements(name, data, header):
    """Read a binary PLY body; same result layout as `_ply_ascii_elements`."""
    pos = header.body
    out = {}
    for element in header.elements:
        key, n, props = element.name, element.length, element.properties
        if not any(p.count is not None for p in props):
            dtype = np.dtype([(p.name, p.dtype) for p in props])
            if pos + n * dtype.itemsize > len(data):
                found = (len(data) - pos) // max(dtype.itemsize, 1)
                raise ReadError(
                    f"{name}: file is truncated (expected {n} {key} records, found {found})"
                )
            arr = np.frombuffer(data, dtype=dtype, count=n, offset=pos)
            pos += n * dtype.itemsize
            out[key] = {p.name: arr[p.name] for p in props}
            continue
        fixed = _ply_constant_lists(data, pos, n, props)
        if fixed is not None:
            arr, size = fixed
            pos += size
            columns = {}
            for p in props:
                if p.count is None:
                    columns[p.name] = arr[p.name]
                else:
                    items = arr[p.name]
                    counts = np.full(n, items.shape[1], dtype=np.int64)
                    columns[p.name] = (items.reshape(-1), counts)
            out[key] = columns
            continue
        columns = {p.name: [] for p in props}
        for row in range(n):
            for p in props:
                count = 1
                if p.count is not None:
                    if pos + p.count.itemsize > len(data):
                        raise ReadError(
                            f"{name}: file is truncated (expected {n} {key} records, found {row})"
                        )
                    count = int(np.frombuffer(data, dtype=p.count, count=1, offset=pos)[0])
                    pos += p.count.itemsize
                if pos + count * p.dtype.itemsize > len(data):
                    raise ReadError(
                        f"{name}: file is truncated (expected {n} {key} records, found {row})"
                    )
                columns[p.name].append(np.frombuffer(data, dtype=p.dtype, count=count, offset=pos))
                pos += count * p.dtype.itemsize
        result = {}
        for p in props:
            parts = columns[p.name]
            if p.count is None:
                result[p.name] = np.concatenate(parts) if parts else _ply_empty(p)
            elif parts:
                counts = np.array([a.size for a in parts], dtype=np.int64)
                result[p.name] = (np.concatenate(parts), counts)
            else:
                result[p.name] = _ply_empty(p)
        out[key] = result
    return out


def _ply_constant_lists(data, pos, n, props):
    """Read all rows at once if every list has the length of the first row's.

    Returns ``(records, n_bytes)`` or None when the lengths vary.
    """
    fields = []
    offset = pos
    for p in props:
        if p.count is None:
            fields.append((p.name, p.dtype))
            offset += p.dtype.itemsize
            continue
        if offset + p.count.itemsize > len(data):
            return None
        count = int(np.frombuffer(data, dtype=p.count, count=1, offset=offset)[0])
        fields.append((p.name + "\0count", p.count))
        fields.append((p.name, p.dtype, (count,)))
        offset += p.count.itemsize + count * p.dtype.itemsize
    dtype = np.dtype(fields)
    if n == 0 or pos + n * dtype.itemsize > len(data):
        return None
    arr = np.frombuffer(data, dtype=dtype, count=n, offset=pos)
    for p in props:
        if p.count is not None and not (arr[p.name + "\0count"] == arr[p.name].shape[1]).all():
            return None
    return arr, n * dtype.itemsize
