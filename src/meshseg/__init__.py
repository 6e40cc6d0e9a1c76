"""meshseg: segment triangle meshes into regions of similar surface normal.

An implementation of Kim, Yun & Lee, "Triangular Mesh Segmentation Based On
Surface Normal" (ACCV 2002): iterative triangle merging with a local shape
constraint, iterative region merging and boundary trimming.

>>> import meshseg, trimesh
>>> box = trimesh.creation.box()
>>> meshseg.segment(box.vertices, box.faces).n_regions
6
"""

import importlib
import os
import sys
import types

# The names of the package, each loaded from its module on first use (PEP 562):
# ``import meshseg`` itself loads nothing (not even numpy), so ``meshseg --help``
# answers at once and the command handles Ctrl-C from its first moment.
_EXPORTS = {
    "batch": "batching",
    "Mesh": "io",
    "ReadError": "io",
    "read_labels": "io",
    "read_mesh": "io",
    "weld_vertices": "io",
    "write_labels": "io",
    "filter_normals": "normal_filter",
    "STAGES": "pipeline",
    "Segmentation": "pipeline",
    "segment": "pipeline",
    "PRESETS": "presets",
    "RegionHierarchy": "region_merging",
    "Simplification": "simplify",
    "simplify": "simplify",
    "show": "html_viewer",
    "Surfaces": "surfaces",
    "fit_surfaces": "surfaces",
}


def _version():
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("meshseg")
    except PackageNotFoundError:  # running from a source tree without installing
        return "0.0.0+unknown"


def __getattr__(name):
    if name == "__version__":
        value = globals()["__version__"] = _version()
        return value
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value
        return value
    if not name.startswith("__") and os.path.exists(os.path.join(os.path.dirname(__file__), f"{name}.py")):
        return importlib.import_module(f".{name}", __name__)  # a submodule: meshseg.io, ...
    raise AttributeError(f"module 'meshseg' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))


class _Package(types.ModuleType):
    """The package's module type: ``meshseg.simplify`` stays the function.

    Importing a submodule binds its name on the package; for ``simplify``,
    a module and the function it defines, the name keeps the function (the
    module is ``sys.modules["meshseg.simplify"]``).
    """

    def __setattr__(self, name, value):
        if isinstance(value, types.ModuleType) and _EXPORTS.get(name) == name:
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


__all__ = [
    "Mesh",
    "PRESETS",
    "ReadError",
    "RegionHierarchy",
    "STAGES",
    "Segmentation",
    "Simplification",
    "Surfaces",
    "__version__",
    "batch",
    "filter_normals",
    "fit_surfaces",
    "read_labels",
    "read_mesh",
    "segment",
    "simplify",
    "show",
    "weld_vertices",
    "write_labels",
]
