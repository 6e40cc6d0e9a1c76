"""Compiling meshseg's kernels: the on-disk cache, its absence, the first-use notice.

Every kernel is ``numba.njit(cache=True)``: compiled on its first call and
kept in numba's file cache (``__pycache__`` beside the module, or
``NUMBA_CACHE_DIR``), so later processes load it in milliseconds.

- **No writable cache location** (``NUMBA_CACHE_DIR`` read-only, a
  read-only installation): numba refuses ``cache=True`` at decoration
  time ("cannot cache function ...: no locator available"). `njit` then
  decorates without the cache and warns once (`MeshsegWarning`): meshseg
  works, but every process compiles the kernels it uses again.
- **The first use** of a kernel that is not in the cache logs, once per
  process, ``compiling kernels on first use (once, about N s)...`` at INFO
  level on the ``"meshseg"`` logger; the command line shows it on stderr.
"""

from __future__ import annotations

import logging
import threading
import warnings

import numba
from numba.core import event as _numba_event
from numba.core import types as _types

__all__ = ["MeshsegWarning", "njit", "COLD_START_SECONDS"]

logger = logging.getLogger("meshseg")

#: The cold ``meshseg demo`` as measured by ``benchmarks/bench_cold_start.py``
#: (rounded up): what the first-use notice announces.
COLD_START_SECONDS = 30

_state = {"no_cache_warned": False, "notice": False}
_lock = threading.Lock()


class MeshsegWarning(UserWarning):
    """A condition meshseg works around but the user should know of."""


def njit(*args, **kwargs):
    """``numba.njit``, falling back to no cache where none can be written."""
    if args and callable(args[0]) and len(args) == 1:
        return _decorate(args[0], (), kwargs)

    def wrap(func):
        return _decorate(func, args, kwargs)

    return wrap


def _decorate(func, args, kwargs):
    try:
        dispatcher = numba.njit(*args, **kwargs)(func)
    except RuntimeError as exc:
        if not kwargs.get("cache") or "no locator available" not in str(exc):
            raise
        _warn_no_cache()
        kwargs = dict(kwargs, cache=False)
        dispatcher = numba.njit(*args, **kwargs)(func)
    _compile_once_per_type(dispatcher)
    return dispatcher


def _compile_once_per_type(dispatcher):
    """Calls from other kernels compile one version per argument *type*.

    numba types a constant argument (``f(a, 0)``) as ``Literal[int](0)``
    and compiles the callee once for it and once more for ``int64``: a
    third of meshseg's helpers were compiled two to four times. Typing the
    callee on the plain types (``types.unliteral``) gives one version; the
    call with a constant converts to it, as a call with a variable does.
    """
    original = dispatcher.get_call_template

    def get_call_template(args, kws):
        return original(
            tuple(_types.unliteral(a) for a in args),
            {k: _types.unliteral(v) for k, v in kws.items()},
        )

    dispatcher.get_call_template = get_call_template


def _warn_no_cache():
    with _lock:
        if _state["no_cache_warned"]:
            return
        _state["no_cache_warned"] = True
    warnings.warn(
        "no writable cache location for the compiled kernels (set NUMBA_CACHE_DIR to a "
        "writable directory): every process compiles them again",
        MeshsegWarning,
        stacklevel=4,
    )


def cache_available():
    """False when `njit` had to decorate without the file cache."""
    return not _state["no_cache_warned"]


class _CompileListener(_numba_event.Listener):
    """Logs the first compilation of a meshseg kernel in this process."""

    def on_start(self, event):
        if _state["notice"]:
            return
        dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if not module.startswith("meshseg"):
            return
        with _lock:
            if _state["notice"]:
                return
            _state["notice"] = True
        logger.info(f"compiling kernels on first use (once, about {COLD_START_SECONDS} s)...")

    def on_end(self, event):
        pass


_numba_event.register("numba:compile", _CompileListener())
