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
- **Helpers** (``njit(cache=True, helper=True)``): a kernel that only
  other kernels call, never Python, is compiled without numba's Python
  wrapper (the code that unboxes the arguments and boxes the result; it
  is a large part of a small kernel's compile time). Calling a helper from
  Python raises `TypeError` instead of entering the missing wrapper; tests
  reach a helper through the kernel that calls it.
- **What numba compiles besides the kernels**: each distinct call of one of
  its own functions (``np.empty(n)`` and ``np.empty(n, dtype=np.float64)``
  are two) is compiled once per process and never cached. The kernels
  therefore allocate float arrays without a dtype and the others with
  ``dtype=np.<type>`` and an ``int64`` size, copy arrays by loops rather
  than by slice assignment (whose shape check formats an error message),
  and sort with `meshseg.stable_sort` rather than numba's sorts.
"""

from __future__ import annotations

import logging
import os
import threading
import warnings

import numba
from numba.core import event as _numba_event
from numba.core import sigutils
from numba.core import types as _types
from numba.core.registry import CPUDispatcher

__all__ = ["MeshsegWarning", "njit", "HelperDispatcher", "COLD_START_SECONDS"]

logger = logging.getLogger("meshseg")

#: The cold ``meshseg demo`` as measured by ``benchmarks/bench_cold_start.py``
#: (rounded up): what the first-use notice announces.
COLD_START_SECONDS = 40

_state = {"no_cache_warned": False, "notice": False}
_lock = threading.Lock()


class MeshsegWarning(UserWarning):
    """A condition meshseg works around but the user should know of."""


def njit(*args, helper=False, **kwargs):
    """``numba.njit``, falling back to no cache where none can be written.

    ``helper=True`` marks a kernel that is called only from other kernels:
    it is compiled without a Python wrapper and refuses calls from Python
    (`TypeError`); see the module's docstring.
    """
    if args and callable(args[0]) and len(args) == 1:
        return _decorate(args[0], (), kwargs, helper)

    def wrap(func):
        return _decorate(func, args, kwargs, helper)

    return wrap


class HelperDispatcher(CPUDispatcher):
    """A kernel compiled without a Python wrapper: only kernels may call it."""

    def __call__(self, *args, **kwargs):
        raise TypeError(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is a helper of other "
            "kernels (compiled without a Python wrapper): call the kernel that uses it"
        )


def _decorate(func, args, kwargs, helper=False):
    # No kernel is handed to C code or passed as a first-class function
    # value, so none needs numba's C-callable ("cfunc") wrapper: compiling
    # it costs about 2 CPU s of the first run, for nothing.
    kwargs = dict(kwargs)
    kwargs.setdefault("no_cfunc_wrapper", True)
    if helper:
        kwargs["no_cpython_wrapper"] = True
    try:
        dispatcher = numba.njit(*args, **kwargs)(func)
    except RuntimeError as exc:
        if not kwargs.get("cache") or "no locator available" not in str(exc):
            raise
        _warn_no_cache()
        kwargs = dict(kwargs, cache=False)
        dispatcher = numba.njit(*args, **kwargs)(func)
    if helper:
        # numba would call the (missing) wrapper's null address: a crash
        dispatcher.__class__ = HelperDispatcher
    _compile_once_per_type(dispatcher)
    if kwargs.get("cache"):
        _compile_under_lock(dispatcher)
    return dispatcher


_held = {}  # lock path -> depth, in this process (the locks are re-entrant here)


def lock_path(dispatcher):
    """The lock file that serialises compiling `dispatcher` between processes."""
    cache = dispatcher._cache
    return os.path.join(cache._cache_path, f"{dispatcher.py_func.__qualname__}.compile-lock")


def _compile_under_lock(dispatcher):
    """One process at a time compiles a kernel; the other then loads it from the cache.

    On the first run, `meshseg._warmup` compiles the later stages in a
    second process. Compiling a kernel holds an advisory lock
    (``fcntl.flock``) on a file beside its cache entry, so a process that
    needs a kernel the other one is compiling waits for it and then loads
    it instead of compiling it a second time. Kernels call kernels only
    downwards (no recursion), and a process takes the locks of a caller
    before its callees', so two processes cannot wait for each other.
    Where locks are not available the kernel compiles without one.
    """
    try:
        import fcntl

        path = lock_path(dispatcher)
    except Exception:  # no fcntl, or numba's cache internals moved
        return
    original = dispatcher.compile

    def compile(sig):
        if path in _held or tuple(sigutils.normalize_signature(sig)[0]) in dispatcher.overloads:
            _held[path] = _held.get(path, 0) + 1
            try:
                return original(sig)
            finally:
                _release_depth(path)
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            return original(sig)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)
            except OSError:
                pass
            _held[path] = 1
            try:
                return original(sig)
            finally:
                _held.pop(path, None)
        finally:
            os.close(fd)  # releases the lock

    dispatcher.compile = compile


def _release_depth(path):
    depth = _held.get(path, 0) - 1
    if depth <= 0:
        _held.pop(path, None)
    else:
        _held[path] = depth


def _compile_once_per_type(dispatcher):
    """Calls from other kernels compile one version per argument *type*.

    numba types a constant argument (``f(a, 0)``) as ``Literal[int](0)``
    and compiles the callee once for it and once more for ``int64``: a
    third of meshseg's helpers were compiled two to four times. Typing the
    callee on the plain types (``types.unliteral``) gives one version; the
    call with a constant converts to it, as a call with a variable does.

    Likewise a signed integer narrower than 64 bits (an ``int32`` read from
    an index array) is passed as ``int64``: the conversion is exact, and
    numba computes with integers narrower than 64 bits in 64 bits anyway,
    so the callee's results are the same, but it is compiled once instead
    of once per mix of ``int32``/``int64`` arguments. Unsigned integers
    (whose arithmetic wraps differently) and booleans keep their types.
    """
    original = dispatcher.get_call_template

    def get_call_template(args, kws):
        return original(
            tuple(_plain(a) for a in args),
            {k: _plain(v) for k, v in kws.items()},
        )

    dispatcher.get_call_template = get_call_template


def _share_overloads_with_helpers():
    """numba's own functions (``np.empty``, ``np.full``, ...) compile once per argument types.

    numba keeps the implementations of its overloads per argument types
    *and flags of the calling function*, so a helper (compiled without the
    Python wrapper) would compile every overload it uses a second time,
    beside the one compiled for the kernels that have the wrapper, and an
    overload used inside another overload (``np.empty`` inside
    ``np.zeros``) once more. Only the flags an overload inherits from its
    caller (`INHERITED_FLAGS`) change its code; the others concern the
    caller's own compilation (its wrappers, loop lifting, ...). So the
    overload is looked up, and compiled if new, under flags that hold the
    caller's inherited ones and nothing else: one compile per argument
    types and inherited flags.

    The answer is also remembered under a key of plain values: numba types
    every call and operator by asking each of its overload templates in
    turn (about 100,000 questions in a cold ``meshseg demo``, nearly all
    answered from its cache), and its cache key compares the flags by
    building a dictionary of all of their options each time, which cost
    seconds of the first run. This holds for every numba function of the
    process (their overloads are the same, found sooner); where numba's
    internals differ, nothing changes but the time.
    """
    try:
        from numba.core import targetconfig
        from numba.core.compiler import Flags
        from numba.core.typing import templates

        template = templates._OverloadFunctionTemplate
        original = template._get_impl
        stack = targetconfig.ConfigStack
    except Exception:  # numba's internals moved: overloads compile per flags, as numba does
        return
    found = {}  # (template, context, argument types, inherited flags) -> numba's answer

    def _get_impl(self, args, kws):
        flags = stack.top_or_none()
        if flags is None:
            return original(self, args, kws)
        inherited = []
        for name in INHERITED_FLAGS:
            if flags.is_set(name):
                value = getattr(flags, name)
                if not isinstance(value, (bool, int, str)):  # fastmath's option object
                    value = (type(value).__name__, frozenset(getattr(value, "flags", ())))
                inherited.append((name, value))
        key = (type(self), self.context, tuple(args), tuple(kws.items()), tuple(inherited))
        try:
            return found[key]
        except KeyError:  # new
            pass
        except TypeError:  # a type that cannot be hashed: numba's own lookup only
            key = None
        canonical = Flags()
        for name in INHERITED_FLAGS:
            if flags.is_set(name):
                setattr(canonical, name, getattr(flags, name))
        with stack().enter(canonical):
            result = original(self, args, kws)
        if key is not None:
            found[key] = result
        return result

    template._get_impl = _get_impl


#: The flags numba's overloads inherit from the function that calls them
#: (``Flags.inherit_if_not_set`` in numba's CPU target options).
INHERITED_FLAGS = ("nrt", "fastmath", "error_model", "forceinline")

_share_overloads_with_helpers()


def _plain(t):
    t = _types.unliteral(t)
    if isinstance(t, _types.Integer) and t.signed and t.bitwidth < 64:
        return _types.int64
    return t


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
