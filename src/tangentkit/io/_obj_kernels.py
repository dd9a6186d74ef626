"""numba kernels of the OBJ reader: one pass to count, one to parse (see _obj.py for the rules), run by
one kernel, :func:`read`, so that a process loads one compiled kernel from numba's cache, not three.

Numbers are converted exactly: a decimal whose digits fit in 2**53 and whose power of ten is at most
22 is ``digits * 10**e`` or ``digits / 10**-e`` in one correctly rounded float64 operation (Clinger's
fast path), which is what ``strtod`` returns. Any other token (more digits, a larger exponent, ``nan``,
a typo) is recorded and converted by Python's ``float`` afterwards.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SPACE, TAB, CR, LF, SLASH, HASH = 32, 9, 13, 10, 47, 35
MISSING = -1
ZERO_INDEX, BAD_INDEX, INDEX_BEFORE_START, TOO_FEW_VALUES, MORE_ROOM = 2, 3, 4, 5, 6

_POWERS = np.array([10.0**i for i in range(23)])


@njit(cache=True, inline="always")
def _blank(c):
    return c == SPACE or c == TAB or c == CR


@njit(cache=True)
def count_lines(buf):
    """(v, vt, vn, face lines, face corners) in ``buf``; corners counted as whitespace-separated tokens."""
    n = buf.shape[0]
    counts = np.zeros(5, np.int64)
    i = 0
    while i < n:
        while i < n and _blank(buf[i]):
            i += 1
        if i + 1 < n and buf[i] == 118:  # v
            c = buf[i + 1]
            if _blank(c):
                counts[0] += 1
            elif i + 2 < n and _blank(buf[i + 2]) and c == 116:  # vt
                counts[1] += 1
            elif i + 2 < n and _blank(buf[i + 2]) and c == 110:  # vn
                counts[2] += 1
        elif i + 1 < n and buf[i] == 102 and _blank(buf[i + 1]):  # f
            counts[3] += 1
            j = i + 1
            while j < n and buf[j] != LF:
                if not _blank(buf[j]) and _blank(buf[j - 1]):
                    counts[4] += 1
                j += 1
            i = j
        while i < n and buf[i] != LF:
            i += 1
        i += 1
    return counts


@njit(cache=True, inline="always")
def _number(buf, i, n, powers):
    """Parse the float token at ``i``: (value, next index, exact). ``exact`` False: let Python convert it."""
    negative = False
    if buf[i] == 45 or buf[i] == 43:
        negative = buf[i] == 45
        i += 1
    mantissa = 0
    exponent = 0
    exact = True
    seen = False
    while i < n and 48 <= buf[i] <= 57:
        seen = True
        grown = mantissa * 10 + (buf[i] - 48)
        if grown <= 9007199254740992:  # 2**53: every integer up to here is a float64
            mantissa = grown
        else:
            exact = False
        i += 1
    if i < n and buf[i] == 46:
        i += 1
        while i < n and 48 <= buf[i] <= 57:
            seen = True
            grown = mantissa * 10 + (buf[i] - 48)
            if grown <= 9007199254740992:
                mantissa = grown
                exponent -= 1
            else:
                exact = False
            i += 1
    if i < n and (buf[i] == 101 or buf[i] == 69):
        i += 1
        sign = 1
        if i < n and (buf[i] == 45 or buf[i] == 43):
            sign = -1 if buf[i] == 45 else 1
            i += 1
        value = 0
        any_digit = False
        while i < n and 48 <= buf[i] <= 57:
            any_digit = True
            if value < 100000:
                value = value * 10 + (buf[i] - 48)
            i += 1
        if not any_digit:
            exact = False
        exponent += sign * value
    if not seen:
        exact = False
    # anything else glued to the token (a letter, a second '.') makes it Python's to judge
    while i < n and not _blank(buf[i]) and buf[i] != LF:
        exact = False
        i += 1
    result = 0.0
    if exact:
        if exponent > 22 or exponent < -22:
            exact = False
        elif exponent >= 0:
            result = float(mantissa) * powers[exponent]
        else:
            result = float(mantissa) / powers[-exponent]
        if negative:
            result = -result
    return result, i, exact


@njit(cache=True, inline="always")
def _index(buf, i, n):
    """Parse an integer at ``i``: (value, next index, ok). Empty is ok with value 0 (``1//3``)."""
    negative = False
    if i < n and (buf[i] == 45 or buf[i] == 43):
        negative = buf[i] == 45
        i += 1
    value = 0
    ok = True
    while i < n and 48 <= buf[i] <= 57:
        if value < 100000000000000:
            value = value * 10 + (buf[i] - 48)
        else:
            ok = False
        i += 1
    if i < n and not (_blank(buf[i]) or buf[i] == LF or buf[i] == SLASH):
        ok = False
    return (-value if negative else value), i, ok


@njit(cache=True)
def parse(buf, v, vt, vn, corners, sizes, slow):
    """Fill ``v`` (nv, 6: x y z and the r g b of the colour extension), ``vt`` (nvt, 2), ``vn`` (nvn, 3),
    ``corners`` (k, 3) 0-based (-1 missing) and ``sizes`` (face lines); ``slow`` (s, 4) records tokens
    for Python: (array, row, column, offset).

    Returns (status, byte offset of the failing line, slow tokens, corners, faces, ``v`` lines with exactly
    six numbers). Negative OBJ indices are resolved against the elements read so far, as the format says.
    """
    n = buf.shape[0]
    powers = _POWERS
    counts = np.zeros(3, np.int64)  # v, vt, vn read so far
    face = 0
    corner = 0
    n_slow = 0
    colored = 0
    i = 0
    while i < n:
        while i < n and _blank(buf[i]):
            i += 1
        line = i
        kind = -1
        if i + 1 < n and buf[i] == 118:
            c = buf[i + 1]
            if _blank(c):
                kind, i = 0, i + 1
            elif i + 2 < n and _blank(buf[i + 2]) and c == 116:
                kind, i = 1, i + 2
            elif i + 2 < n and _blank(buf[i + 2]) and c == 110:
                kind, i = 2, i + 2
        elif i + 1 < n and buf[i] == 102 and _blank(buf[i + 1]):
            kind, i = 3, i + 1
        if kind >= 0 and kind <= 2:
            row = counts[kind]
            want = 3 if kind != 1 else 2
            keep = 6 if kind == 0 else want
            got = 0
            while True:
                while i < n and _blank(buf[i]):
                    i += 1
                if i >= n or buf[i] == LF or buf[i] == HASH:
                    break
                start = i
                value, i, exact = _number(buf, i, n, powers)
                if got < keep:
                    if not exact:
                        if n_slow == slow.shape[0]:
                            return MORE_ROOM, line, n_slow, corner, face, colored  # the caller retries with more room
                        slow[n_slow, 0] = kind
                        slow[n_slow, 1] = row
                        slow[n_slow, 2] = got
                        slow[n_slow, 3] = start
                        n_slow += 1
                    if kind == 0:
                        v[row, got] = value
                    elif kind == 1:
                        vt[row, got] = value
                    else:
                        vn[row, got] = value
                got += 1
            if got < want and not (kind == 1 and got == 1):
                return TOO_FEW_VALUES, line, n_slow, corner, face, colored
            if kind == 1 and got == 1:
                vt[row, 1] = 0.0
            if kind == 0 and got == 6:
                colored += 1
            counts[kind] += 1
        elif kind == 3:
            first = corner
            while True:
                while i < n and _blank(buf[i]):
                    i += 1
                if i >= n or buf[i] == LF or buf[i] == HASH:
                    break
                for slot in range(3):
                    value, i, ok = _index(buf, i, n)
                    if not ok:
                        return BAD_INDEX, line, n_slow, corner, face, colored
                    if slot > 0 and value == 0:
                        index = MISSING  # "1//3" or "1/2"
                    elif value == 0:
                        return ZERO_INDEX, line, n_slow, corner, face, colored
                    elif value < 0:
                        index = counts[slot] + value
                        if index < 0:
                            return INDEX_BEFORE_START, line, n_slow, corner, face, colored
                    else:
                        index = value - 1
                    corners[corner, slot] = index
                    if i < n and buf[i] == SLASH and slot < 2:
                        i += 1
                    else:
                        for rest in range(slot + 1, 3):
                            corners[corner, rest] = MISSING
                        break
                if i < n and buf[i] == SLASH:
                    return BAD_INDEX, line, n_slow, corner, face, colored
                corner += 1
            sizes[face] = corner - first  # fewer than 3 (an edge, a point): the reader drops it
            face += 1
        while i < n and buf[i] != LF:
            i += 1
        i += 1
    return 0, 0, n_slow, corner, face, colored


@njit(cache=True)
def faces_before(buf, offsets):
    """For each byte offset (sorted, each at a line start), the number of face lines that start before it."""
    n = buf.shape[0]
    out = np.zeros(offsets.shape[0], np.int64)
    faces = 0
    j = 0
    i = 0
    while i < n and j < offsets.shape[0]:
        while j < offsets.shape[0] and offsets[j] <= i:
            out[j] = faces
            j += 1
        start = i
        while i < n and _blank(buf[i]):
            i += 1
        if i + 1 < n and buf[i] == 102 and _blank(buf[i + 1]):
            faces += 1
        while i < n and buf[i] != LF:
            i += 1
        i += 1
        if start == i:
            break
    while j < offsets.shape[0]:
        out[j] = faces
        j += 1
    return out


@njit(cache=True)
def read(buf, offsets):
    """count_lines, then parse into arrays of those sizes, then faces_before ``offsets``: one dispatch.

    Returns (counts, parse's result tuple, v, vt, vn, corners, sizes, slow, faces before each offset);
    ``slow`` has room for 64 tokens, or for every number of the file when 64 were not enough.
    """
    counts = count_lines(buf)
    v = np.zeros((counts[0], 6))  # x y z r g b
    vt = np.zeros((counts[1], 2))
    vn = np.zeros((counts[2], 3))
    corners = np.empty((counts[4], 3), np.int64)
    sizes = np.empty(counts[3], np.int64)
    room = 64
    while True:
        slow = np.empty((room, 4), np.int64)
        result = parse(buf, v, vt, vn, corners, sizes, slow)
        if result[0] != MORE_ROOM:
            break
        room = 6 * counts[0] + 2 * counts[1] + 3 * counts[2] + 1
    return counts, result, v, vt, vn, corners, sizes, slow, faces_before(buf, offsets)
