"""The ``ao`` map: ambient occlusion of the high surface at each hit, 1 = open, 0 = closed.

The cosine-weighted fraction of the hemisphere about the high shading normal from which a ray leaves
without meeting the high mesh within ``max_distance`` (default unlimited): ``rays`` occlusion rays per
sample with early exit (Embree's occlusion query); self-intersection as in
:mod:`tangentkit.bake.hemisphere`. Missed samples hold 1 (flagged in the miss mask). Files store the
value as it is (8/16-bit: [0, 1]; linear, never sRGB).
"""

from __future__ import annotations

import numpy as np

from .hemisphere import occlusion


class AOMap:
    """See the module notes."""

    name = "ao"
    channels = 1
    unit = False
    background = (1.0,)

    def __init__(self, ctx) -> None:
        self.ctx = ctx

    def values(self, chunk, out: np.ndarray) -> int:
        rows, fraction, _ = occlusion(self.ctx, chunk)
        out[0] = 1.0
        out[0, rows] = fraction
        return 0
