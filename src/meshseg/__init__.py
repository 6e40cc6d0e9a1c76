"""meshseg: segment triangle meshes into regions of similar surface normal.

An implementation of Kim, Yun & Lee, "Triangular Mesh Segmentation Based On
Surface Normal" (ACCV 2002): iterative triangle merging with a local shape
constraint, iterative region merging and boundary trimming.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("meshseg")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
