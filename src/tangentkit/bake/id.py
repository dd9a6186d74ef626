"""The ``id`` map: a flat colour per part of the high mesh, the part of the face each ray hit.

Parts are what the readers keep (OBJ objects, groups and materials; glTF nodes and primitives; a file
without parts is one part named after the file: :meth:`tangentkit.Mesh.face_parts`). A part's colour
is a function of its name alone (:func:`part_color`), so the same name has the same colour in every
bake and every file. A texel's samples are averaged: texels on a border between parts mix their
colours, every other texel holds its part's colour exactly. Missed samples hold black (flagged in the
miss mask). Colours are multiples of 1/255, so an 8-bit file stores them exactly.
"""

from __future__ import annotations

import colorsys
import hashlib

import numpy as np


def part_color(name: str) -> tuple[float, float, float]:
    """The id colour of a part: hue, saturation and value from the BLAKE2b hash of its UTF-8 name.

    Hue uniform in [0, 1), saturation in [0.45, 0.95], value in [0.7, 1.0], each rounded to a multiple of
    1/255 (so the colour is never black, the miss colour, and never grey).

    Examples
    --------
    >>> from tangentkit.bake.id import part_color
    >>> part_color("bolt_high") == part_color("bolt_high"), part_color("bolt_high") != part_color("nut_high")
    (True, True)
    >>> all(round(c * 255) == c * 255 for c in part_color("bolt_high"))
    True
    """
    digest = int.from_bytes(hashlib.blake2b(name.encode("utf-8"), digest_size=8).digest(), "little")
    hue = (digest & 0xFFFF) / 65536.0
    saturation = 0.45 + 0.5 * ((digest >> 16) & 0xFF) / 255.0
    value = 0.7 + 0.3 * ((digest >> 24) & 0xFF) / 255.0
    return tuple(round(c * 255.0) / 255.0 for c in colorsys.hsv_to_rgb(hue, saturation, value))


class IdMap:
    """See the module notes."""

    name = "id"
    channels = 3
    unit = False
    background = (0.0, 0.0, 0.0)

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        parts, names = ctx.high.mesh.face_parts()
        self.names = names
        from .._validate import read_only

        # a colour per part and black last (a miss's triangle is -1: SampleHits); each face's row: one
        # compiled gather per chunk instead of a (m, 3) table of face colours
        self.colors = read_only(np.array([part_color(name) for name in names] + [(0.0, 0.0, 0.0)], dtype=np.float64), np.float64)
        self.face_rows = read_only(np.asarray(parts, dtype=np.int64), np.int64)

    def values(self, chunk, out: np.ndarray) -> int:
        from ._kernels import part_colors

        part_colors(self.colors, self.face_rows, chunk.hits.triangles, out)
        return 0
