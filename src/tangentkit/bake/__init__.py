"""Baking: maps of a high-poly mesh in the UV layout of a low-poly one, from one pass of rays.

For every texel sample of the low mesh's UV layout (:func:`tangentkit.rasterize_uv`) a ray starts at
``p + front * d`` (``p`` the low surface point, ``d`` the smooth ray direction there) and runs back
along ``-d`` for at most ``front + rear``; the first high-poly hit (the one nearest the cage) is what
every map reads (:mod:`tangentkit.bake.rays`). The package:

* :mod:`~tangentkit.bake.rays`: the ray model (directions, extents, cage, the cast), shared with the checker;
* :mod:`~tangentkit.bake.driver`: rasterize once, cast once, hand every map its hits, pad once per map;
* one module per map type (:mod:`~tangentkit.bake.normal`, ...), listed in :data:`MAPS`;
* :mod:`~tangentkit.bake.padding`: chart extension and dilation; :mod:`~tangentkit.bake._kernels`: numba.

The Embree scene of the high mesh is built once and rays are cast in coherent batches (raster order)
on several threads; the per-sample work around the rays runs in the same threads on the same batches.

``tangentkit.bake`` is both this package and the function :func:`bake`: calling the module calls the
function (``tangentkit.bake(high, low, maps=("normal", "ao"), size=1024)``).
"""

from __future__ import annotations

import sys
import types

from .api import MAPS, AxesWarning, BakedMaps, BakeResult, BakeWarning, EmptyMapWarning, bake, bake_normal_map, corner_mesh
from .padding import DEFAULT_PADDING, dilate
from .rays import default_ray_extents, ray_directions

__all__ = [
    "bake",
    "BakedMaps",
    "MAPS",
    "bake_normal_map",
    "BakeResult",
    "AxesWarning",
    "BakeWarning",
    "EmptyMapWarning",
    "dilate",
    "DEFAULT_PADDING",
    "ray_directions",
    "corner_mesh",
    "default_ray_extents",
]


class _CallableModule(types.ModuleType):
    """``tangentkit.bake`` is a package, and ``import tangentkit.bake`` makes it the attribute
    ``tangentkit.bake``, hiding the function of that name: so the package itself calls :func:`bake`."""

    def __call__(self, *args, **kwargs):
        return bake(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
