"""The ``meshseg`` command line: ``segment``, ``simplify``, ``info``, ``demo``, ``evaluate``, ``batch``.

Thin by design: each subcommand reads, calls the library, and writes. This
is the only place where exceptions become messages: one line on stderr
naming the file and the problem, exit status 2 for usage errors, 1 for
input/output errors, 130 when interrupted (Ctrl-C, quietly), and a
traceback only with ``--debug``. Every message is escaped
(`meshseg.terminal`), warnings of other libraries are not shown, a closed
or broken stdout is not an error (status 0 once the files are written), and
each input's outputs are replaced as one set (`meshseg.output_set`).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
import traceback
import warnings

# `meshseg.normal_filter.METHODS`, spelled out so that `--help` does not import numba.
NORMAL_FILTERS = ("bilateral", "guided")
# `meshseg._validate.TRIM_ORDER_MAX` and `SMOOTHING_MAX`, spelled out likewise.
TRIM_ORDER_MAX = 100
SMOOTHING_MAX = 10000

__all__ = ["main", "run", "build_parser"]

FORMATS = ("seg", "ply", "json", "obj", "glb", "npz", "edges.obj", "edges.ply", "simplified", "html", "png",
           "surfaces.csv")
DEFAULT_FORMATS = ("seg", "ply", "json")
DEMO_FORMATS = DEFAULT_FORMATS + ("html", "png")
DEMO_PNG_SIZE = (800, 600)
# "all" is every format of the segmentation itself; the surface table is asked for by name
_FORMAT_ALIASES = {"edges": ("edges.obj", "edges.ply"), "surfaces": ("surfaces.csv",),
                   "all": tuple(f for f in FORMATS if f != "surfaces.csv")}
_STAGE_NUMBER = {"triangle_merging": 1, "region_merging": 2, "boundary_trimming": 3}
_STAGE_TITLE = {
    "triangle_merging": "triangle merging",
    "region_merging": "region merging",
    "boundary_trimming": "boundary trimming",
    "surface_merging": "surface merging",
}
# the paper's three stages, then surface merging (--surfaces) as stage 4
_STAGE_NUMBER_ALL = {**_STAGE_NUMBER, "surface_merging": 4}


class CommandError(Exception):
    """A user-facing failure: the message is printed as is, exit status 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # one line instead of argparse's usage block plus message
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


# ----------------------------------------------------------------------------
# argument types


def _angle(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an angle in degrees, got {text!r}") from None
    if not math.isfinite(value) or not 0.0 < value < 180.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 180) degrees, got {text}")
    return value


def _whole_number(minimum, maximum=None):
    """An argparse type: a whole number >= `minimum` (and <= `maximum`)."""
    bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number {bound}, got {text[:40]!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            shown = text if len(text) <= 40 else f"{text[:20]}... ({len(text)} digits)"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {shown}")
        return value

    return parse


def _png_size(text):
    from .render import parse_size

    try:
        return parse_size(text)
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _view(text):
    from .render import parse_view

    try:
        parse_view(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _formats(text):
    out = []
    for name in text.lower().replace(" ", "").split(","):
        if not name:
            continue
        if name in _FORMAT_ALIASES:
            out.extend(_FORMAT_ALIASES[name])
        elif name in FORMATS:
            out.append(name)
        else:
            choices = ", ".join(FORMATS + tuple(_FORMAT_ALIASES))
            raise argparse.ArgumentTypeError(f"unknown format {name!r} (choose from {choices})")
    if not out:
        raise argparse.ArgumentTypeError("give at least one format")
    return out


def _distance(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a distance, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite distance >= 0, got {text}")
    return value


# ----------------------------------------------------------------------------
# parser


def build_parser():
    """The argument parser of ``meshseg`` (subcommands with their handlers)."""
    from . import cli_commands as _commands

    from . import __version__

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS,
        help="show the full traceback when something fails",
    )
    parser = _Parser(
        prog="meshseg",
        description=(
            "Segment triangle meshes into regions of similar surface normal "
            "(Kim, Yun & Lee, ACCV 2002)."
        ),
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"meshseg {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser(
        "segment", parents=[common],
        help="segment a mesh file and write labels, a coloured mesh and a report",
        description=(
            "Segment INPUT and write STEM.seg (one label per triangle), STEM.ply "
            "(face colours per region) and STEM.json (report) into OUTDIR. "
            "Existing files are kept unless --force is given."
        ),
    )
    _add_segment_args(p)
    p.set_defaults(handler=_commands._cmd_segment)

    p = sub.add_parser(
        "simplify", parents=[common],
        help="segment a mesh and write a light mesh whose planar regions are few large triangles",
        description=(
            "Segment INPUT, replace every planar region by a triangulation of its "
            "boundary corners (non-planar regions keep their triangles) and write "
            "OUTPUT (.ply .obj .stl .glb, region colours where the format has them)."
        ),
    )
    _add_segment_args(p, outputs=False)
    p.add_argument("-o", "--output", required=True, metavar="OUTPUT",
                   help="output mesh file (.ply .obj .stl .glb)")
    p.add_argument(
        "--tolerance", type=_distance, default=None, metavar="D",
        help="largest plane-fit distance of a planar region and largest vertex move "
        "(default: from the mesh's measured noise, see docs/ALGORITHM.md)",
    )
    _add_curved(p)
    p.set_defaults(handler=_commands._cmd_simplify)

    p = sub.add_parser(
        "info", parents=[common],
        help="what meshseg sees in a mesh file (no segmentation)",
        description=(
            "Counts, welding, manifoldness, boundary edges, degenerate faces, "
            "components, orientation and mean edge length of INPUT."
        ),
    )
    p.add_argument("input", metavar="INPUT", help="mesh file (.obj .ply .stl .off .glb .gltf)")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON")
    p.set_defaults(handler=_commands._cmd_info)

    p = sub.add_parser(
        "demo", parents=[common],
        help="segment the paper's noisy icosahedron and a bundled CAD part",
        description=(
            "Works offline: builds the paper's icosahedron (5,120 triangles, "
            "Gaussian vertex noise X = 10 %% of the mean edge length, fixed seed), "
            "segments it and the bundled featuretype.STL (MIT, trimesh) with the "
            "default parameters, prints the regions per stage beside the paper's "
            "and writes each model's outputs and per-stage meshes into OUTDIR."
        ),
    )
    p.add_argument(
        "-o", "--outdir", default="meshseg-demo",
        help="directory for the outputs (default: ./meshseg-demo)",
    )
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--quiet", action="store_true", help="no progress display on stderr")
    p.set_defaults(handler=_commands._cmd_demo)

    p = sub.add_parser(
        "evaluate", parents=[common],
        help="score a labelling against ground-truth labellings (PSB measures)",
        description=(
            "Score LABELS (a .seg file for MESH) against one or more GROUNDTRUTH "
            ".seg files with the Princeton Segmentation Benchmark measures, "
            "averaged over the ground truths. Lower is better for every error."
        ),
    )
    p.add_argument("mesh", metavar="MESH", help="mesh file the labels belong to")
    p.add_argument("labels", metavar="LABELS", help=".seg file to score")
    p.add_argument("ground_truths", metavar="GROUNDTRUTH", nargs="+", help="reference .seg file(s)")
    p.add_argument("--json", action="store_true", help="print the scores as JSON")
    p.set_defaults(handler=_commands._cmd_evaluate)

    p = sub.add_parser(
        "batch", parents=[common],
        help="segment every mesh of folders, patterns or lists, on a local or Dask cluster",
        description=(
            "Segment every INPUT file as 'meshseg segment' would, with the same options, "
            "writing each file's outputs under OUTDIR in its relative folder, on a local "
            "cluster of -j single-threaded worker processes or the Dask cluster at "
            "--scheduler. One record per file goes to OUTDIR/meshseg-batch.jsonl as it "
            "ends (ok, error, timeout or crashed); --resume finishes an interrupted batch. "
            "Exit status 1 when some file is not ok."
        ),
    )
    _add_segment_args(p)
    from .batching import add_arguments as _add_batch_args

    _add_batch_args(p)
    p.set_defaults(handler=_commands._cmd_batch)
    return parser


class _Default:
    """An option's default, told apart from the same value given explicitly
    (so that `--preset` fills in only the options not given)."""

    def __init__(self, value):
        self.value = value

    def __repr__(self):
        return repr(self.value)


# the `segment` keyword arguments the segment options set
_SEGMENT_KEYS = ("tri_angle", "lsc", "region_angle", "trim_angle", "trim_order", "unoriented",
                 "normal_smoothing", "normal_filter", "surfaces")


def _resolve_segment_args(args):
    """Replace every option left at its default by the preset's value (when
    `--preset` is given) or by the default, in place."""
    from .presets import PRESETS

    preset = PRESETS[args.preset] if getattr(args, "preset", None) else {}
    for key in _SEGMENT_KEYS:
        val = getattr(args, key, None)
        if isinstance(val, _Default):
            setattr(args, key, preset.get(key, val.value))


def _add_curved(p, what=""):
    p.add_argument(
        "--curved", choices=("keep", "decimate"), default="keep",
        help=f"non-planar regions{what}: keep their triangles, or decimate them within the "
        "tolerance with their boundaries locked (default: keep)",
    )
    p.add_argument(
        "--project", choices=("planes", "surfaces"), default="planes",
        help=f"vertex projection{what}: planes (planar regions onto their planes), or "
        "surfaces (fit every region's surface; flatten only planes, and move the vertices of "
        "cylinders, cones, spheres and tori onto them) (default: planes)",
    )


def _add_segment_args(p, *, outputs=True):
    """The segment options; with `outputs`, also ``--outdir``, ``--format`` and ``--stages``."""
    from .presets import PRESETS

    p.add_argument("input", metavar="INPUT", help="mesh file (.obj .ply .stl .off .glb .gltf); never modified")
    if outputs:
        p.add_argument("-o", "--outdir", default=".",
                       help="directory for the outputs, created if needed (default: .)")
    p.add_argument(
        "--preset", choices=sorted(PRESETS), default=None,
        help="start from a named setting (meshseg.PRESETS): paper (the defaults) or cad "
        "(CAD tessellations: stage 1 alone at 10 degrees, then surface merging); "
        "options given explicitly override it",
    )
    g = p.add_argument_group("noisy input")
    g.add_argument(
        "--normal-smoothing", type=_whole_number(0, SMOOTHING_MAX), default=_Default(0), metavar="K",
        help="K iterations of normal filtering (--normal-filter) before stage 1, for noisy "
        "meshes; the stages compare the filtered normals (default: 0, the paper's "
        "plain face normals)",
    )
    g.add_argument(
        "--normal-filter", choices=NORMAL_FILTERS, default=_Default("bilateral"),
        help="the filter of --normal-smoothing: bilateral, or guided (keeps 45-degree "
        "chamfers under stronger noise, merges faint creases and thin faces) "
        "(default: bilateral)",
    )
    g = p.add_argument_group("stage 1: triangle merging (paper 3.1)")
    g.add_argument(
        "--tri-angle", type=_angle, default=_Default(20.0), metavar="DEG",
        help="δTri: largest normal angle inside a stage-1 region, degrees in (0, 180) (default: 20)",
    )
    g.add_argument(
        "--no-lsc", dest="lsc", action="store_false", default=_Default(True),
        help="turn off LSC, the local shape constraint (Eq. 1); compare neighbours only "
        "(Eq. 2), so smooth curved surfaces merge (default: LSC on)",
    )
    g = p.add_argument_group("stage 2: region merging (paper 3.2)")
    x = g.add_mutually_exclusive_group()
    x.add_argument(
        "--region-angle", type=_angle, default=_Default(30.0), metavar="DEG",
        help="δRgn: merge adjacent regions whose mean normals are within this, "
        "degrees in (0, 180) (default: 30)",
    )
    x.add_argument(
        "--no-region-merging", dest="region_angle", action="store_const", const=None,
        help="skip stage 2",
    )
    g = p.add_argument_group("stage 3: boundary trimming (paper 3.3)")
    x = g.add_mutually_exclusive_group()
    x.add_argument(
        "--trim-angle", type=_angle, default=_Default(15.0), metavar="DEG",
        help="δB: straightness tolerance of region boundaries (Eq. 3, 4), "
        "degrees in (0, 180); the paper uses 10-20 (default: 15)",
    )
    x.add_argument(
        "--no-trimming", dest="trim_angle", action="store_const", const=None,
        help="skip stage 3",
    )
    g.add_argument(
        "--trim-order", type=_whole_number(1, TRIM_ORDER_MAX), default=_Default(3), metavar="N",
        help="N: noisy boundary parts are looked for within N mesh edges of a "
        "segment-vertex, N >= 1 (default: 3)",
    )
    g = p.add_argument_group("stage 4: surface merging")
    g.add_argument(
        "--surfaces", action="store_true", default=_Default(False),
        help="after the paper's stages, merge adjacent regions while one plane, cylinder, "
        "cone, sphere or torus fits their union within the tolerance measured from the "
        "mesh's noise (default: off; on in --preset cad)",
    )
    g = p.add_argument_group("input and output")
    g.add_argument(
        "--unoriented", action="store_true", default=_Default(False),
        help="treat normals as lines (|cos|), for inconsistently wound meshes",
    )
    if outputs:
        g.add_argument(
            "--format", dest="formats", action="append", type=_formats, metavar="LIST",
            help="comma-separated outputs, repeatable: seg, ply, json, obj (a 'g region_K' "
            "group per region), glb, npz (labels of every stage), edges (boundary "
            "polylines: edges.obj and edges.ply), simplified (STEM.simplified.ply, see "
            "'meshseg simplify'), html (interactive viewer, one offline "
            "page), png (picture), surfaces (STEM.surfaces.csv: the fitted surface of every "
            "region), or all (all but surfaces) (default: seg,ply,json)",
        )
        _add_curved(g, " (with --format simplified)")
        g.add_argument(
            "--stages", action="store_true",
            help="also write each stage's labels and coloured mesh (STEM.stage1.seg, STEM.stage1.ply, ...; "
            "and STEM.stageN.png with --format png)",
        )
        g.add_argument(
            "--png-size", type=_png_size, default=(1600, 1200), metavar="WxH",
            help="size of the .png pictures in pixels (default: 1600x1200)",
        )
        g.add_argument(
            "--view", type=_view, default="iso", metavar="VIEW",
            help="direction from the mesh to the eye for the .png pictures: iso, front, back, "
            "left, right, top, bottom or X,Y,Z, written --view=-1,-1,1 when it starts with a "
        "minus (default: iso, i.e. 1,1,1)",
        )
    g.add_argument("--force", action="store_true", help="overwrite existing output files")
    g.add_argument("--quiet", action="store_true", help="no progress display on stderr (the summary line stays)")


# ----------------------------------------------------------------------------
# entry point


def run():
    """The ``meshseg`` command: `main` on ``sys.argv``, then exit the process.

    Everything the command writes is complete when `main` returns (output
    files are fsynced and renamed, the streams are flushed here), so the
    process ends with ``os._exit`` instead of tearing the interpreter down:
    freeing every module and numba's compiled code takes about 0.25 s, as
    long as segmenting a 200k-triangle mesh.
    """
    from .terminal import open_missing_std_streams

    open_missing_std_streams()
    _exit_on_interrupt()
    code = main()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # closed or broken: nothing to lose
            pass
    os._exit(code)


def _exit_on_interrupt():
    """Ctrl-C ends the command at once, quietly, with status 130.

    Python raises KeyboardInterrupt wherever the main thread happens to be:
    inside numba's compiler (which may swallow it), or on the return of a
    compiled kernel (where it surfaces as a SystemError). The command
    instead handles SIGINT itself: it leaves the output directory as it
    was (`meshseg.output_set.abandon_all`) and exits. A kernel that is
    running finishes first; nothing runs Python code before it returns.
    Left alone when SIGINT is ignored (a background job).
    """
    import signal

    def on_interrupt(signum, frame):
        try:
            # nothing is imported here: the signal may come in the middle of an import
            output_set = sys.modules.get(f"{__package__}.output_set")
            if output_set is not None:  # (no output set was begun without it)
                output_set.abandon_all()
        finally:
            os._exit(130)

    try:
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, on_interrupt)
    except (ValueError, OSError):  # not the main thread
        pass


class _HideScipyLinalg:
    """Import hook that reports ``scipy.linalg`` (and its submodules) missing."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy.linalg" or name.startswith("scipy.linalg."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


def _start_numba_without_blas():
    """Load numba's array-math registry without probing SciPy's BLAS.

    The first compiled call of a process loads ``numba.np.arraymath``, which
    imports ``scipy.linalg`` (when SciPy is installed) only to learn whether
    ``np.dot`` can be compiled: 0.2-0.4 s, a large part of a command's run on
    a mid-sized mesh. meshseg's compiled code uses no BLAS, so the command
    process loads that module with ``scipy.linalg`` hidden: numba then holds
    that no BLAS is available, in this process only. Done only when `main`
    runs as the command (no `argv`), never when called from a program, whose
    own numba code may need BLAS.
    """
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    hook = _HideScipyLinalg()
    sys.meta_path.insert(0, hook)
    try:
        import numba.np.arraymath  # noqa: F401
    except Exception:  # a numba that imports differently: start as usual
        pass
    finally:
        sys.meta_path.remove(hook)


def main(argv=None):
    """Run ``meshseg`` with `argv` (default ``sys.argv[1:]``); return the exit status."""
    if argv is None:
        _start_numba_without_blas()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if hasattr(args, "tri_angle"):
            _resolve_segment_args(args)
        if getattr(args, "normal_filter", "bilateral") != "bilateral" and args.normal_smoothing == 0:
            parser.error(f"argument --normal-filter: {args.normal_filter} filtering needs "
                         "--normal-smoothing K with K >= 1")
    except SystemExit as exc:  # --help, --version and usage errors
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    debug = getattr(args, "debug", False)
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stderr)
        return 2
    with warnings.catch_warnings():
        # one line per problem: numpy's RuntimeWarnings and other libraries'
        # warnings are not shown (they are with --debug); meshseg's own
        # warnings (e.g. no writable kernel cache) become one line each
        warnings.showwarning = _warning_line
        if not debug:
            warnings.simplefilter("ignore")
            warnings.filterwarnings("always", category=_meshseg_warning())
        with _compile_notice():
            return _run_handler(args, debug)


def _run_handler(args, debug):
    from .io import ReadError

    try:
        return args.handler(args)
    except KeyboardInterrupt:
        return _interrupted(debug)
    except (ReadError, CommandError) as exc:
        _fail(str(exc), debug)
        return 1
    except OSError as exc:
        where = exc.filename if exc.filename is not None else "output"
        _fail(f"{where}: {exc.strerror or exc}", debug)
        return 1
    except Exception as exc:  # a bug: say so in one line, details with --debug
        if _caused_by_interrupt(exc):
            return _interrupted(debug)
        export = sys.modules.get("meshseg.export")  # loaded if it raised
        if export is not None and isinstance(exc, export.FormatError):
            _fail(str(exc), debug)
            return 1
        text = " ".join(str(exc).split())
        _fail(
            f"internal error: {type(exc).__name__}: {text} (rerun with --debug for the traceback)",
            debug,
        )
        return 1


def _caused_by_interrupt(exc):
    """Ctrl-C inside a compiled kernel surfaces as the SystemError of its return."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupted(debug):
    """Ctrl-C: exit status 130, quietly (the temporary files are already removed)."""
    if debug:
        traceback.print_exc(file=sys.stderr)
    return 130


def _fail(message, debug):
    from .terminal import escape, write_line

    if debug:
        traceback.print_exc(file=sys.stderr)
    write_line(sys.stderr, f"meshseg: error: {escape(message)}")


def _meshseg_warning():
    from ._jit import MeshsegWarning

    return MeshsegWarning


def _warning_line(message, category, filename, lineno, file=None, line=None):
    from .terminal import escape, write_line

    write_line(sys.stderr, f"meshseg: warning: {escape(' '.join(str(message).split()))}")


class _compile_notice:
    """While a command runs, meshseg's "compiling kernels" log record goes to stderr once."""

    def __enter__(self):
        import logging

        self.logger = logging.getLogger("meshseg")
        self.handler = _StderrNotice()
        self.logger.addHandler(self.handler)
        self.level = self.logger.level
        if self.logger.getEffectiveLevel() > logging.INFO:
            self.logger.setLevel(logging.INFO)
        return self

    def __exit__(self, *exc):
        self.logger.removeHandler(self.handler)
        self.logger.setLevel(self.level)
        return False


def _stderr_notice_class():
    import logging

    class StderrNotice(logging.Handler):
        def emit(self, record):
            from .terminal import escape, write_line

            try:
                text = escape(record.getMessage())
            except Exception:  # a malformed record: not worth failing the command
                return
            prefix = "\r\x1b[K" if _isatty(sys.stderr) else ""
            write_line(sys.stderr, f"{prefix}meshseg: {text}")

    return StderrNotice


def _StderrNotice():
    return _stderr_notice_class()()


def _isatty(stream):
    try:
        return stream.isatty()
    except (AttributeError, ValueError, OSError):
        return False


# ----------------------------------------------------------------------------
# progress display


class _Status:
    """A one-line status on stderr, redrawn by a thread; silent when disabled."""

    _SPIN = "|/-\\"

    def __init__(self, enabled):
        self.enabled = bool(enabled)
        self._text = ""
        self._t0 = time.perf_counter()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    def set(self, text):
        if not self.enabled:
            return
        from .terminal import escape

        with self._lock:
            self._text = escape(text)
            self._t0 = time.perf_counter()
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, daemon=True)
            self._thread.start()
        self._draw(0)

    def note(self, line):
        """Print a permanent line above the status line."""
        if not self.enabled:
            return
        from .terminal import escape

        with self._lock:
            sys.stderr.write(f"\r\x1b[K{escape(line)}\n")
            sys.stderr.flush()

    def close(self):
        if not self.enabled:
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        sys.stderr.write("\r\x1b[K")
        sys.stderr.flush()

    def _run(self):
        i = 0
        while not self._stop.wait(0.1):
            i += 1
            self._draw(i)

    def _draw(self, i):
        with self._lock:
            dt = time.perf_counter() - self._t0
            sys.stderr.write(f"\r\x1b[K{self._SPIN[i % 4]} {self._text} {dt:.1f} s")
            sys.stderr.flush()


def _progress_enabled(args):
    if getattr(args, "quiet", False):
        return False
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False
