"""meshseg: segment triangle meshes into regions of similar surface normal.

An implementation of Kim, Yun & Lee, "Triangular Mesh Segmentation Based On
Surface Normal" (ACCV 2002): iterative triangle merging with a local shape
constraint, iterative region merging and boundary trimming.

>>> import meshseg, trimesh
>>> box = trimesh.creation.box()
>>> meshseg.segment(box.vertices, box.faces).n_regions
6
"""

from importlib.metadata import PackageNotFoundError, version

from .batching import batch
from .io import Mesh, ReadError, read_labels, read_mesh, weld_vertices, write_labels
from .normal_filter import filter_normals
from .pipeline import STAGES, Segmentation, segment
from .presets import PRESETS
from .region_merging import RegionHierarchy
from .simplify import Simplification, simplify
from .html_viewer import show
from .surfaces import Surfaces, fit_surfaces

try:
    __version__ = version("meshseg")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0+unknown"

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
