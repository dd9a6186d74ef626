"""numba kernel of the PLY reader: the byte offset of every field of rows whose lists vary in length."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def walk_rows(buf, at, layout, signed, big_endian, offsets, lengths):
    """Fill ``offsets`` (rows, fields) and ``lengths`` (list lengths); return the end offset, or -1.

    ``layout[j]`` is (0, size, 0) for a scalar field, (1, count size, item size) for a list. -1 means a
    row runs past the end of ``buf`` or a signed list length is negative.
    """
    n = buf.shape[0]
    for row in range(offsets.shape[0]):
        for j in range(layout.shape[0]):
            offsets[row, j] = at
            size = layout[j, 1]
            if at + size > n:
                return -1
            if layout[j, 0] == 0:
                at += size
                continue
            value = 0
            for b in range(size):
                byte = buf[at + (b if big_endian else size - 1 - b)]
                value = value * 256 + byte
            if signed[j] and value >= 1 << (8 * size - 1):
                return -1
            lengths[row, j] = value
            at += size + value * layout[j, 2]
            if at > n:
                return -1
    return at
