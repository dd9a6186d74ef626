"""The ``color`` map: the high mesh's colour at each hit, moved into the low mesh's UV layout.

The source is the high mesh's base-colour texture (OBJ ``map_Kd``, glTF ``baseColorTexture``) read
through its own UVs at the hit, bilinear with wrap-around (texel centres at ``(i + 0.5) / w``, the
README's image convention), or, for a high mesh without a texture, its vertex colours interpolated
at the hit. A high mesh whose materials have textures of their own (``Mesh.face_textures``: a scan's
texture pages) reads each hit face's own texture; a face whose material has none gives its vertex
colours where the mesh has them, else black. Textures in another colour space than the most used
one's are converted to it. Values stay in the source's colour space (an sRGB texture gives an sRGB map; nothing is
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
        self.texture = self.pages = None
        self.colors = None if mesh.colors is None else mesh.colors[:, :3]
        if mesh.texture is not None and mesh.uvs is not None and mesh.face_textures is not None:
            # each face its own material's texture (each page decoded once), in the main texture's colour space
            decoded = [read_texture(t) for t in mesh.textures]  # FileFormatError names the file
            main = next((i for i, t in enumerate(mesh.textures) if (t.path, t.data) == (mesh.texture.path, mesh.texture.data)), 0)
            self.color_space = decoded[main][1]
            self.pages = [_rgb(pixels, space, self.color_space)[0] for pixels, space in decoded]
            self.uvs, self.face_textures, self.vertex_color_space = mesh.uvs, mesh.face_textures, mesh.color_space
        elif mesh.texture is not None and mesh.uvs is not None:
            self.texture, self.color_space = _rgb(*read_texture(mesh.texture))  # FileFormatError names the file
            self.uvs = mesh.uvs
        else:
            self.color_space = mesh.color_space

    def values(self, chunk, out: np.ndarray) -> int:
        from ..shading import _bilinear

        hits, high = chunk.hits, self.ctx.high
        corners = high.faces[np.where(hits.found, hits.triangles, 0)]
        if self.pages is not None:
            faces = self.face_textures[np.where(hits.found, hits.triangles, 0)]
            uvs = np.einsum("kc,kcj->kj", hits.barycentrics, self.uvs[corners])
            colors = np.zeros((len(faces), 3))
            for page in np.unique(faces).tolist():
                rows = np.flatnonzero(faces == page)
                if page >= 0:
                    colors[rows] = _bilinear(self.pages[page], uvs[rows])
                elif self.colors is not None:  # no texture on this face's material: its vertex colours
                    colors[rows] = _in_space(np.einsum("kc,kcj->kj", hits.barycentrics[rows], self.colors[corners[rows]]), self.vertex_color_space, self.color_space)
        elif self.texture is not None:
            colors = _bilinear(self.texture, np.einsum("kc,kcj->kj", hits.barycentrics, self.uvs[corners]))
        else:
            colors = np.einsum("kc,kcj->kj", hits.barycentrics, self.colors[corners])
        colors[~hits.found] = 0.0
        out[:] = colors.T
        return 0


def _rgb(pixels: np.ndarray, space: str, wanted: str | None = None) -> tuple[np.ndarray, str]:
    """A decoded texture as contiguous RGB (grey spread to RGB, alpha dropped), in ``wanted`` space if given."""
    if pixels.shape[2] in (1, 2):  # grey (and alpha)
        pixels = np.repeat(pixels[..., :1], 3, axis=2)
    pixels = pixels[..., :3]
    if wanted is not None and wanted != space:
        pixels, space = _in_space(pixels, space, wanted).astype(np.float32), wanted
    return np.ascontiguousarray(pixels), space


def _in_space(values: np.ndarray, space: str, wanted: str) -> np.ndarray:
    """Colour ``values`` in [0, 1] encoded in ``space`` re-encoded in ``wanted`` ("sRGB" or "linear")."""
    from .. import _srgb

    if space == wanted:
        return values
    values = np.clip(values.astype(np.float64), 0.0, 1.0)
    return _srgb.encode(values) if wanted == "sRGB" else _srgb.decode(values)
