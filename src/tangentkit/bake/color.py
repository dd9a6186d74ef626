"""The ``color`` map: the high mesh's colour at each hit, moved into the low mesh's UV layout.

The source is the high mesh's base-colour texture (OBJ ``map_Kd``, glTF ``baseColorTexture``) read
through its own UVs at the hit, bilinear with wrap-around (texel centres at ``(i + 0.5) / w``, the
README's image convention), or, for a high mesh without a texture, its vertex colours interpolated
at the hit. Values stay in the source's colour space (an sRGB texture gives an sRGB map; nothing is
converted), which the map's file says in its metadata where the format has a place for it. RGB only
(alpha is not moved; a grey texture gives R = G = B). A texel's samples are averaged; missed samples
hold black (flagged in the miss mask).
"""

from __future__ import annotations

import numpy as np

from .._errors import MeshError


class ColorMap:
    """See the module notes."""

    name = "color"
    channels = 3
    unit = False
    background = (0.0, 0.0, 0.0)

    @staticmethod
    def check(high) -> None:
        """Refuse a high mesh with nothing to transfer (before any work)."""
        label = f"the high mesh {high.name!r}" if high.name else "the high mesh"
        if high.colors is None and high.texture is not None and high.uvs is None:
            raise MeshError(f"{label} has a base-colour texture but no UVs to read it through, and no vertex colours; the color map needs one of them")
        if high.colors is None and high.texture is None:
            raise MeshError(f"{label} has neither vertex colours nor a base-colour texture (OBJ map_Kd, glTF baseColorTexture); the color map needs one")

    def __init__(self, ctx) -> None:
        from ..io import read_texture

        self.ctx = ctx
        mesh = ctx.high.mesh
        self.check(mesh)
        self.texture = None
        if mesh.texture is not None and mesh.uvs is not None:
            pixels, self.color_space = read_texture(mesh.texture)  # FileFormatError names the file
            if pixels.shape[2] in (1, 2):  # grey (and alpha)
                pixels = np.repeat(pixels[..., :1], 3, axis=2)
            self.texture = np.ascontiguousarray(pixels[..., :3])
            self.uvs = mesh.uvs
        else:
            self.colors = mesh.colors[:, :3]
            self.color_space = mesh.color_space

    def values(self, chunk, out: np.ndarray) -> int:
        from ..shading import _bilinear

        hits, high = chunk.hits, self.ctx.high
        corners = high.faces[np.where(hits.found, hits.triangles, 0)]
        if self.texture is not None:
            colors = _bilinear(self.texture, np.einsum("kc,kcj->kj", hits.barycentrics, self.uvs[corners]))
        else:
            colors = np.einsum("kc,kcj->kj", hits.barycentrics, self.colors[corners])
        colors[~hits.found] = 0.0
        out[:] = colors.T
        return 0
