"""What the command line puts on the terminal: escaped text, safe streams.

File names come from the user's file system and may hold anything but
``/`` and NUL: ANSI escape sequences that recolour or clear the terminal,
carriage returns that overwrite a line, U+202E that reverses what follows,
newlines that make one message two lines, bytes that are not UTF-8.
`escape` turns every such character into a visible escape, so a message
stays one line and shows the name as it is.
"""

from __future__ import annotations

import os
import sys
import unicodedata

__all__ = ["escape", "open_missing_std_streams", "write_line"]

# Bidirectional controls and the other invisible format characters that
# change how a terminal shows the text around them.
_FORMAT = {0x061C, 0x200B, 0x200C, 0x200D, 0x200E, 0x200F, 0x2028, 0x2029, 0x2060, 0xFEFF}
_FORMAT.update(range(0x202A, 0x202F))
_FORMAT.update(range(0x2066, 0x206A))


def _escape_char(ch):
    o = ord(ch)
    if 0xDC80 <= o <= 0xDCFF:  # a byte that was not UTF-8 (surrogateescape)
        return f"\\x{o - 0xDC00:02x}"
    if ch == "\\":
        return "\\\\"
    if ch == "\n":
        return "\\n"
    if ch == "\r":
        return "\\r"
    if ch == "\t":
        return "\\t"
    if o < 0x20 or o == 0x7F or 0x80 <= o < 0xA0:
        return f"\\x{o:02x}"
    if o in _FORMAT or 0xD800 <= o <= 0xDFFF or unicodedata.category(ch) in ("Cc", "Cs"):
        return f"\\u{o:04x}"
    return ch


def escape(text):
    """`text` with control, bidirectional and undecodable characters escaped.

    Backslashes are doubled, so the escaped text maps back to one name.

    >>> escape("a\\x1b[31mb\\nc\\u202e.obj")
    'a\\\\x1b[31mb\\\\nc\\\\u202e.obj'
    """
    text = str(text)
    if text.isprintable() and "\\" not in text:
        return text
    return "".join(_escape_char(ch) for ch in text)


def open_missing_std_streams():
    """Point closed file descriptors 0-2 at ``/dev/null``.

    A command started with ``>&-`` has no fd 1: Python then sets
    ``sys.stdout`` to None, and the next file the command opens would get
    fd 1, so that a later write to "stdout" (by any library) lands in an
    output file. Filling the gaps first prevents both.
    """
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                new = os.open(os.devnull, os.O_RDWR)
            except OSError:
                return
            if new != fd:  # a lower fd was free too: it was filled first
                os.dup2(new, fd)
                os.close(new)
    for name, fd in (("stdout", 1), ("stderr", 2)):
        if getattr(sys, name) is None:
            try:
                setattr(sys, name, open(fd, "w", encoding="utf-8", errors="backslashreplace", closefd=False))
            except OSError:
                pass


def write_line(stream, text):
    """Write one line to `stream`; False when the reader is gone.

    A closed stream or a broken pipe (``meshseg ... | head -0``) is not an
    error of the command: what it wrote to files is complete. The stream
    is then replaced by ``/dev/null``, so that Python's own flush at exit
    cannot print an error either.
    """
    if stream is None:
        return False
    try:
        stream.write(text + "\n")
        stream.flush()
        return True
    except (BrokenPipeError, ValueError, OSError):
        _silence(stream)
        return False


def _silence(stream):
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass
