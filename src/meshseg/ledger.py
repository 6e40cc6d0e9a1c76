"""The batch ledger: one JSON record per input file, appended as results arrive.

``OUTDIR/meshseg-batch.jsonl`` holds one JSON object per line, written only
by the coordinating process. Each record is appended in one ``write`` of the
whole line, then flushed and fsynced, so a run killed at any moment leaves
complete lines and at most one torn last line. `read_ledger` skips a line
that is not a complete JSON object (a torn last line, or a line damaged by
hand), and `Ledger.open` with ``resume=True`` rewrites the file atomically
with the last record of every path it keeps, so the torn line and the
records of files about to run again are gone before anything is appended.

A record's fields (see the README's "Batches" section):

``path`` (absolute), ``size`` (bytes), ``sha256``, ``parameters`` (the
segment options), ``version`` (meshseg's), ``status`` (``ok``, ``error``,
``timeout``, ``crashed``), ``error`` (one line, or null), ``triangles``,
``regions`` (regions after each stage that ran, by stage name),
``n_regions``, ``seconds`` (the file's own time: reading, segmenting and
writing, or until the timeout or crash was seen), ``outputs`` (written
files, relative to OUTDIR), ``worker`` (address) and ``finished`` (UTC,
ISO 8601).
"""

from __future__ import annotations

import json
import os


__all__ = ["LEDGER_NAME", "SUMMARY_NAME", "STATUSES", "Ledger", "read_ledger", "last_records"]

LEDGER_NAME = "meshseg-batch.jsonl"
SUMMARY_NAME = "meshseg-batch-summary.json"
STATUSES = ("ok", "error", "timeout", "crashed")


def read_ledger(path):
    """The records of a ledger file in file order; damaged lines are skipped.

    A line counts when it is a JSON object with a string ``path`` and a
    known ``status``; anything else (the torn last line of a killed run)
    is left out. A missing file has no records.
    """
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except FileNotFoundError:
        return []
    out = []
    for line in data.split(b"\n"):
        if not line.strip():
            continue
        try:
            rec = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            continue
        if isinstance(rec, dict) and isinstance(rec.get("path"), str) and rec.get("status") in STATUSES:
            out.append(rec)
    return out


def last_records(records):
    """``{path: record}`` keeping the last record of every path."""
    out = {}
    for rec in records:
        out[rec["path"]] = rec
    return out


class Ledger:
    """The coordinator's append-only handle on ``OUTDIR/meshseg-batch.jsonl``."""

    def __init__(self, path, fh):
        self.path = path
        self._fh = fh

    @classmethod
    def open(cls, outdir, keep=()):
        """Start the ledger in `outdir` with the records `keep`, then append.

        The file is first replaced atomically by `keep` (one line each; an
        empty file when there is nothing to keep), so a crash during the
        rewrite leaves the previous ledger whole.
        """
        path = os.path.join(outdir, LEDGER_NAME)
        from .io import atomic_write

        with atomic_write(path, text=True) as fh:
            for rec in keep:
                fh.write(_line(rec))
        return cls(path, open(path, "a", encoding="utf-8", newline="\n"))

    def append(self, record):
        """Append one record as one line, flushed and fsynced before returning."""
        self._fh.write(_line(record))
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self):
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _line(record):
    # ensure_ascii: one line of plain ASCII whatever the file names hold
    return json.dumps(record, ensure_ascii=True, allow_nan=False, separators=(",", ":")) + "\n"
