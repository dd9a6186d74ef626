"""numba kernels of the UV layout picture (see _layout.py)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def fill_triangles(uvs, faces, colours, image):
    """Paint every face's colour on the pixels whose centre lies in its UV triangle (v up, row 0 = v 1)."""
    height, width = image.shape[0], image.shape[1]
    for f in range(faces.shape[0]):
        x0, y0 = uvs[faces[f, 0], 0] * width, (1.0 - uvs[faces[f, 0], 1]) * height
        x1, y1 = uvs[faces[f, 1], 0] * width, (1.0 - uvs[faces[f, 1], 1]) * height
        x2, y2 = uvs[faces[f, 2], 0] * width, (1.0 - uvs[faces[f, 2], 1]) * height
        area = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
        if area == 0.0:
            continue
        sign = 1.0 if area > 0.0 else -1.0
        left = max(int(math.floor(min(x0, x1, x2))), 0)
        right = min(int(math.ceil(max(x0, x1, x2))), width - 1)
        top = max(int(math.floor(min(y0, y1, y2))), 0)
        bottom = min(int(math.ceil(max(y0, y1, y2))), height - 1)
        for row in range(top, bottom + 1):
            py = row + 0.5
            for column in range(left, right + 1):
                px = column + 0.5
                w0 = sign * ((x2 - x1) * (py - y1) - (y2 - y1) * (px - x1))
                w1 = sign * ((x0 - x2) * (py - y2) - (y0 - y2) * (px - x2))
                w2 = sign * ((x1 - x0) * (py - y0) - (y1 - y0) * (px - x0))
                if w0 >= 0.0 and w1 >= 0.0 and w2 >= 0.0:
                    for k in range(3):
                        image[row, column, k] = colours[f, k]


@njit(cache=True)
def draw_edges(uvs, faces, colour, image):
    """Draw the three edges of every face, one pixel wide (a step per pixel along the longer axis)."""
    height, width = image.shape[0], image.shape[1]
    for f in range(faces.shape[0]):
        for k in range(3):
            a, b = faces[f, k], faces[f, (k + 1) % 3]
            xa, ya = uvs[a, 0] * width, (1.0 - uvs[a, 1]) * height
            xb, yb = uvs[b, 0] * width, (1.0 - uvs[b, 1]) * height
            steps = int(max(abs(xb - xa), abs(yb - ya))) + 1
            for step in range(steps + 1):
                t = step / steps
                column = min(int(xa + t * (xb - xa)), width - 1)  # an edge on u = 1 or v = 0 stays in the picture
                row = min(int(ya + t * (yb - ya)), height - 1)
                if 0 <= row < height and 0 <= column < width:
                    for j in range(3):
                        image[row, column, j] = colour[j]
