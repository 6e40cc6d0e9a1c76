"""Named settings of `segment`: ``PRESETS["paper"]`` and ``PRESETS["cad"]``.

``paper`` is the paper's setting, the defaults of `segment`. ``cad`` is
the setting for CAD parts that needs no tuning (docs/ALGORITHM.md,
section "Surfaces", S8-S13). It is made for tessellations (clean or with
noise well below the tessellation's own facets): on a noisy fine remesh,
stage 1 at 10 degrees leaves tens of thousands of tiny regions, which
surface merging takes minutes to merge, and not into the part's surfaces
(QUALITY.md section 6).

* stage 1 alone with LSC on and ``tri_angle=10``: regions within 10
  degrees, so a plane and a cylinder meeting at a few degrees, or two
  planes at a shallow draft, are apart before anything is merged (stages 2
  and 3 merge and move boundaries by normals alone, which is what loses
  such creases, so they are off);
* no normal smoothing: filtering blurs a 3-degree crease before stage 1
  sees it;
* surface merging: the regions merge back, best fit first, while one
  plane, cylinder, cone, sphere or torus fits their union within the
  tolerance derived from the mesh's measured noise.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["PRESETS"]

_PAPER = {
    "tri_angle": 20.0,
    "lsc": True,
    "region_angle": 30.0,
    "trim_angle": 15.0,
    "trim_order": 3,
    "unoriented": False,
    "normal_smoothing": 0,
    "normal_filter": "bilateral",
    "surfaces": False,
}

_CAD = {
    **_PAPER,
    "tri_angle": 10.0,
    "region_angle": None,
    "trim_angle": None,
    "surfaces": True,
}

#: Named keyword arguments of `meshseg.segment` (read-only; copy with dict()).
PRESETS = MappingProxyType({
    "paper": MappingProxyType(_PAPER),
    "cad": MappingProxyType(_CAD),
})
