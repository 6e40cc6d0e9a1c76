"""Replacing a set of output files together, as far as the file system allows.

The command line writes each segmentation as a set of files (``STEM.seg``,
``STEM.ply``, ..., and the report ``STEM.json``). A set is replaced as a
whole:

1. Every file is written under a short temporary name in the output
   directory, ``.meshseg-PID-TOKEN-K.SUFFIX`` (the process id, a random
   token, the file's number, the target's suffix; short, so that a
   250-character stem still fits the 255-byte name limit), flushed and
   fsynced. Nothing visible changes yet; an error here (a full disk, ...)
   removes the temporary files and names the target file it was writing.
2. The report is written last, with each sibling's name, size and SHA-256
   (`OutputSet.manifest`), so a reader can tell a complete set:
   `verify_set` checks the siblings against it.
3. A journal ``.meshseg-PID-TOKEN.commit`` lists the renames; then every
   temporary file is renamed onto its target (the report last), the
   directory is fsynced and the journal removed. The renames take well
   under a millisecond; a process killed among them leaves the journal,
   and the next run in that directory completes them (`clean_stale`).

`clean_stale` removes temporary files of meshseg's own naming whose
process is gone (killed, power loss): the names above, the ``.NAME.*.tmp``
files of `meshseg.io.atomic_write` for them, and ``.NAME.XXXXXXXX.tmp``
files for the targets of the current run.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets

__all__ = ["OutputSet", "OutputError", "abandon_all", "clean_stale", "verify_set", "name_fields"]

_PREFIX = ".meshseg-"
_OWN = re.compile(r"^\.?\.meshseg-(\d+)-([0-9a-f]{6})(?:-\d+|)[.]")
_LEGACY = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.tmp$")


class OutputError(OSError):
    """Writing a set failed; ``str()`` is one line naming the target file."""

    def __init__(self, target, exc):
        super().__init__(exc.errno, exc.strerror or str(exc), os.fspath(target))

    def __str__(self):
        return f"{self.filename}: {self.strerror}"


def name_fields(key, path):
    """``{key: text}`` for a file name, lossless for any bytes.

    A name that is valid UTF-8 is stored as it is. Any other name (bytes
    that Python decoded with ``surrogateescape``) is stored with the bad
    bytes as ``\\xNN`` escapes, plus ``KEY_bytes_hex``: the name's bytes in
    hexadecimal, from which it can be rebuilt exactly. JSON written from
    these never holds lone surrogates.
    """
    if path is None:
        return {key: None}
    raw = os.fsencode(path)
    try:
        return {key: raw.decode("utf-8")}
    except UnicodeDecodeError:
        return {key: raw.decode("utf-8", "backslashreplace"), f"{key}_bytes_hex": raw.hex()}


def _alive(pid):
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _fsync_dir(directory):
    try:
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def file_digest(path):
    """``(size in bytes, sha256 hex)`` of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while True:
            block = fh.read(1 << 20)
            if not block:
                break
            size += len(block)
            h.update(block)
    return size, h.hexdigest()


_ACTIVE = []  # sets being written in this process (for `abandon_all`)


def abandon_all():
    """Leave the file system clean now (from a signal handler, before ``os._exit``).

    A set not yet committing loses its temporary files (the old set stays);
    a set that is renaming finishes its renames from its journal.
    """
    for out in list(_ACTIVE):
        if out._journal is not None and os.path.exists(out._journal):
            _roll_forward(out.directory, out._journal)
        else:
            out.abort()


class OutputSet:
    """Temporary names for a set of targets in one directory, renamed together.

    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> out = OutputSet(d)
    >>> tmp = out.temporary(os.path.join(d, "a.seg"))
    >>> _ = open(tmp, "w").write("0\\n")
    >>> out.commit()
    >>> sorted(os.listdir(d))
    ['a.seg']
    """

    def __init__(self, directory):
        self.directory = os.fspath(directory)
        self.token = f"{os.getpid()}-{secrets.token_hex(3)}"
        self._pairs = []  # (temporary, target)
        self._journal = None
        _ACTIVE.append(self)

    def temporary(self, target, suffix=None):
        """The temporary name to write `target` under (same suffix)."""
        target = os.fspath(target)
        if suffix is None:
            suffix = os.path.splitext(target)[1]
        tmp = os.path.join(self.directory, f"{_PREFIX}{self.token}-{len(self._pairs)}{suffix}")
        self._pairs.append((tmp, target))
        return tmp

    def manifest(self):
        """Name (lossless, see `name_fields`), size and SHA-256 of every file so far."""
        out = []
        for tmp, target in self._pairs:
            if not os.path.exists(tmp):
                continue
            try:
                size, digest = file_digest(tmp)
            except OSError as exc:
                raise OutputError(target, exc) from None
            out.append({**name_fields("file", os.path.basename(target)), "bytes": size, "sha256": digest})
        return out

    def commit(self):
        """Rename every temporary file onto its target, in order, via a journal."""
        journal = os.path.join(self.directory, f"{_PREFIX}{self.token}.commit")
        self._journal = journal
        pairs = [(os.path.basename(t), os.fsencode(os.path.basename(g)).hex()) for t, g in self._pairs]
        try:
            with open(journal, "w", encoding="ascii") as fh:
                json.dump(pairs, fh)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            self._unlink(journal)
            raise OutputError(journal, exc) from None
        _fsync_dir(self.directory)
        for tmp, target in self._pairs:
            try:
                os.replace(tmp, target)
            except OSError as exc:
                raise OutputError(target, exc) from None
        _fsync_dir(self.directory)
        self._unlink(journal)
        self._pairs = []
        self._journal = None
        self._forget()

    def abort(self):
        """Remove the temporary files written so far (the old set stays)."""
        for tmp, _ in self._pairs:
            self._unlink(tmp)
            # and what `meshseg.io.atomic_write` had open for it
            prefix = f".{os.path.basename(tmp)}."
            try:
                for name in os.listdir(self.directory):
                    if name.startswith(prefix) and name.endswith(".tmp"):
                        self._unlink(os.path.join(self.directory, name))
            except OSError:
                pass
        self._pairs = []
        if self._journal is not None:
            self._unlink(self._journal)
            self._journal = None
        self._forget()

    def _forget(self):
        if self in _ACTIVE:
            _ACTIVE.remove(self)

    @staticmethod
    def _unlink(path):
        try:
            os.unlink(path)
        except OSError:
            pass


def _roll_forward(directory, journal):
    try:
        with open(journal, encoding="ascii") as fh:
            pairs = json.load(fh)
        for tmp, target_hex in pairs:
            src = os.path.join(directory, tmp)
            if os.path.exists(src):
                os.replace(src, os.path.join(directory, os.fsdecode(bytes.fromhex(target_hex))))
        _fsync_dir(directory)
    except (OSError, ValueError, TypeError):
        pass
    OutputSet._unlink(journal)


def clean_stale(directory, targets=()):
    """Finish or remove what killed meshseg runs left in `directory`.

    A commit journal whose process is gone is completed (its remaining
    renames done), then every temporary file of meshseg's naming whose
    process is gone is removed, and so are ``.NAME.XXXXXXXX.tmp`` files
    (`meshseg.io.atomic_write`'s naming) for the names in `targets`.
    Returns the names removed or completed.
    """
    directory = os.fspath(directory)
    try:
        names = os.listdir(directory)
    except OSError:
        return []
    wanted = {os.path.basename(os.fspath(t)) for t in targets}
    done = []
    journals = [n for n in names if n.startswith(_PREFIX) and n.endswith(".commit")]
    for name in journals:
        m = _OWN.match(name)
        if m and not _alive(int(m.group(1))):
            _roll_forward(directory, os.path.join(directory, name))
            done.append(name)
    if journals:
        names = os.listdir(directory)
    for name in names:
        m = _OWN.match(name)
        stale = False
        if m:
            stale = not _alive(int(m.group(1)))
        else:
            legacy = _LEGACY.match(name)
            stale = bool(legacy) and legacy.group("name") in wanted
        if stale:
            path = os.path.join(directory, name)
            if os.path.isfile(path) and not os.path.islink(path):
                OutputSet._unlink(path)
                done.append(name)
    return done


def verify_set(json_path):
    """Problems of the set a report describes: ``[]`` when it is complete.

    Each sibling the report's ``outputs`` lists must exist beside it with
    the recorded size and SHA-256.
    """
    json_path = os.fspath(json_path)
    with open(json_path, encoding="utf-8") as fh:
        report = json.load(fh)
    directory = os.path.dirname(json_path)
    problems = []
    for entry in report.get("outputs") or []:
        if "file_bytes_hex" in entry:
            name = os.fsdecode(bytes.fromhex(entry["file_bytes_hex"]))
        else:
            name = entry["file"]
        path = os.path.join(directory, name)
        try:
            size, digest = file_digest(path)
        except OSError as exc:
            problems.append(f"{name}: {exc.strerror or exc}")
            continue
        if size != entry["bytes"] or digest != entry["sha256"]:
            problems.append(f"{name}: differs from the report")
    return problems


