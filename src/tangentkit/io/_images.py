"""Images through OpenImageIO: float32 (h, w, c) in memory, row 0 = top, always linear."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from .._errors import FileFormatError
from ._files import captured_stderr, existing_file, suffix_of

IMAGE_FORMATS = (".png", ".tif", ".tiff", ".exr", ".tga", ".jpg", ".jpeg")
_EIGHT_BIT_ONLY = (".tga", ".jpg", ".jpeg")

# Write settings (benchmarks/io.py measures them, benchmarks/results/io.txt). PNG: zlib level 1 and
# the fixed "up" row filter instead of OpenImageIO's default (level 6 and libpng's adaptive filter
# choice, which tries every filter on every row): about 3x faster for a 2048 x 2048 16-bit map, files
# about 15% larger. Of the fixed filters, "up" (each row less the row above) gave the smallest files and
# the fastest 16-bit writes on the baked maps of benchmarks/cli.py's three scenes (2026-12-17: 0.50 s
# against "sub"'s 0.53 s for Suzanne's 2048 map, 0.35 against 0.43 for the sphere's; "none" and "paeth"
# no faster and larger). EXR: zip at zlib level 1, lossless, files within 1% of the default's, a little
# faster; the much faster EXR settings cost much more disk ("rle" about 45%, "none" about 70%).
# TIFF keeps zip. JPEG quality 95 (JPEG is lossy).
PNG_COMPRESSION_LEVEL = 1
PNG_FILTER_UP = 0x20  # libpng's PNG_FILTER_UP
EXR_COMPRESSION = "zip:1"
JPEG_QUALITY = 95


def read_image(path) -> np.ndarray:
    """Read an image as float32 ``(h, w, c)``, row 0 = top, values as stored (linear, never sRGB-decoded).

    8- and 16-bit integer files are scaled to [0, 1]. What the decoder prints (libpng's
    ``libpng error: ...``) is captured and becomes part of the error message.
    """
    return _read(existing_file(path))[0]


def read_texture(texture) -> tuple[np.ndarray, str]:
    """Decode a :class:`tangentkit.mesh.Texture`: float32 ``(h, w, c)`` pixels as stored (never converted
    between colour spaces) and their colour space, ``"sRGB"`` or ``"linear"``.

    The colour space is the texture's own when it has one (glTF: sRGB), else what the image file says
    (OpenImageIO's ``oiio:ColorSpace``: linear when it names a linear space, as float EXR files do),
    else sRGB. An embedded image (GLB) is decoded from its bytes.
    """
    import tempfile

    if texture.refused:
        raise FileFormatError(texture.refused)
    if texture.data is None:
        try:
            path = existing_file(texture.path)
        except FileFormatError as exc:
            raise FileFormatError(f"texture {exc}") from None
        pixels, space = _read(path)
    else:
        suffix = {"image/png": ".png", "image/jpeg": ".jpg"}.get(texture.mime_type, ".png")
        with tempfile.TemporaryDirectory() as folder:
            embedded = Path(folder) / f"embedded{suffix}"
            embedded.write_bytes(texture.data)
            try:
                pixels, space = _read(embedded)
            except FileFormatError as exc:
                raise FileFormatError(f"{texture.path}: its embedded base-colour image {str(exc).partition(': ')[2]}") from None
    return pixels, texture.color_space or space


def _read(path: Path) -> tuple[np.ndarray, str]:
    """Pixels of an existing file and the colour space its metadata names (sRGB unless linear)."""
    import OpenImageIO as oiio

    source, pixels, error, space = None, None, "", "sRGB"
    with captured_stderr() as printed:
        try:
            source = oiio.ImageInput.open(str(path))
            if source is not None:
                try:
                    named = source.spec().get_string_attribute("oiio:ColorSpace").lower()
                    space = "linear" if "lin" in named else "sRGB"
                    pixels = source.read_image(format=oiio.FLOAT)
                    error = source.geterror()
                finally:
                    source.close()
            else:
                error = oiio.geterror() or "unknown format"
        except Exception as exc:  # the binding can fail on a corrupt header (a non-UTF-8 attribute string)
            source, error = None, f"{type(exc).__name__}: {exc}"
    if source is None or pixels is None or error:
        detail = "; ".join(dict.fromkeys([*_lines(error or "no pixels"), *printed]))
        raise FileFormatError(f"{path}: cannot read image ({detail[:300]})")
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels, space


def _lines(text: str) -> list[str]:
    return [line.strip() for line in str(text).splitlines() if line.strip()]


def _checked(image) -> np.ndarray:
    """``image`` as float32 (h, w, c), refusing what no file format can hold."""
    array = np.asarray(image)
    if array.dtype.kind not in "biuf":
        raise FileFormatError(f"image must be a numeric array, got dtype {array.dtype}")
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] not in (1, 2, 3, 4) or array.shape[0] == 0 or array.shape[1] == 0:
        raise FileFormatError(f"image must have shape (h, w, c) with 1 to 4 channels, got {array.shape}")
    if array.dtype.kind == "f":
        # two reductions, no temporaries: a NaN makes both NaN, an Inf one of them infinite
        low, high = (float(array.min()), float(array.max())) if array.size else (0.0, 0.0)
        if not (np.isfinite(low) and np.isfinite(high)):
            finite = np.isfinite(array)
            row, column, _ = np.argwhere(~finite)[0]
            kind = "NaN" if np.isnan(array).any() else "Inf"
            count = int((~finite).any(axis=2).sum())
            raise FileFormatError(f"image contains {kind} ({count} pixels, first at row {row}, column {column}); no file format here stores it")
        if max(-low, high) > float(np.finfo(np.float32).max):
            raise FileFormatError("image values exceed float32's range (3.4e38)")
    return np.asarray(array, dtype=np.float32)


def _quantized(image: np.ndarray, bits: int) -> np.ndarray:
    """``rint(clip(image, 0, 1) * (2^bits - 1))`` as uint8 or uint16, in float32 as numpy computes it, a block
    of rows at a time (one scratch block that stays in cache, instead of three image-sized temporaries)."""
    top = np.float32(255 if bits == 8 else 65535)
    pixels = np.empty(image.shape, dtype=np.uint8 if bits == 8 else np.uint16)
    rows = max(1, (1 << 18) // max(1, image.shape[1] * image.shape[2]))  # about 1 MB of float32 a block
    scratch = np.empty((min(rows, image.shape[0]),) + image.shape[1:], dtype=np.float32)
    for first in range(0, image.shape[0], rows):
        block = image[first : first + rows]
        part = scratch[: block.shape[0]]
        np.clip(block, 0.0, 1.0, out=part)
        np.multiply(part, top, out=part)
        np.rint(part, out=part)
        pixels[first : first + rows] = part
    return pixels


def image_bits(path, bits: int | None = None) -> int | None:
    """The bit depth ``write_image`` writes ``path`` with: None for EXR (float; ``bits`` must be None), 8 for
    TGA and JPEG (``bits`` None or 8), else ``bits`` (8 or 16; default 16). Commands call it before their
    work, so a ``--bits`` that the output's format cannot hold is refused before anything is computed."""
    suffix = suffix_of(path, IMAGE_FORMATS, "image")
    if suffix == ".exr":
        if bits is not None:
            raise FileFormatError(f"EXR files are float; bits={bits} applies to PNG and TIFF only")
        return None
    if suffix in _EIGHT_BIT_ONLY:
        if bits not in (None, 8):
            raise FileFormatError(f"{path}: {suffix[1:].upper()} files are 8 bit here, got bits={bits}")
        return 8
    bits = 16 if bits is None else bits
    if bits not in (8, 16):
        raise FileFormatError(f"bits must be 8 or 16, got {bits}")
    return bits


def write_image(path, image, *, bits: int | None = None, color_space: str = "linear") -> None:
    """Write a float image ``(h, w, c)`` (or ``(h, w)``) atomically through OpenImageIO.

    Parameters
    ----------
    path : str or Path
        ``.png`` and ``.tif``/``.tiff`` (8 or 16 bit, default 16), ``.exr`` (float32, lossless zip),
        ``.tga`` (8 bit) and ``.jpg``/``.jpeg`` (8 bit, quality 95: JPEG is lossy, so a normal map
        stored as JPEG decodes to slightly different normals; 1 or 3 channels).
    image : (h, w, c) or (h, w) numeric array
        Row 0 is the top of the picture. Integer formats clip to [0, 1] and round to nearest.
        NaN and Inf are refused (no file format here stores them faithfully), as are non-numeric arrays.
    bits : {8, 16}, optional
        Bit depth of PNG and TIFF files; TGA and JPEG are 8 bit only.
    color_space : {'linear', 'sRGB'}
        What the values are, written to the file's metadata where the format has a place for it
        (PNG's sRGB/gAMA chunk, EXR and TIFF attributes); the values are written as they are, never
        converted. Every map is linear except ``color``, which keeps its source's space.

    Notes
    -----
    PNG is written with zlib level 1 and one fixed row filter (about 3x faster than OpenImageIO's
    default for files about 15% larger), EXR with lossless zip at level 1 (``benchmarks/results/io.txt``). Everything is written
    linear (never sRGB-encoded).
    """
    import OpenImageIO as oiio

    suffix = suffix_of(path, IMAGE_FORMATS, "image")
    if color_space not in ("linear", "sRGB"):
        raise FileFormatError(f"color_space must be 'linear' or 'sRGB', got {color_space!r}")
    image = _checked(image)
    bits = image_bits(path, bits)  # None: EXR, float
    if bits is None:
        fmt, pixels = oiio.FLOAT, np.ascontiguousarray(image)
    else:
        if suffix in (".jpg", ".jpeg") and image.shape[2] not in (1, 3):
            raise FileFormatError(f"JPEG stores 1 or 3 channels, got {image.shape[2]} (use PNG or TGA for alpha)")
        pixels = _quantized(image, bits)
        fmt = oiio.UINT8 if bits == 8 else oiio.UINT16
    height, width, channels = image.shape
    with atomic_path(path) as temporary:
        with captured_stderr() as printed:
            output = oiio.ImageOutput.create(str(temporary))
            ok, error = False, oiio.geterror()
            if output is not None:
                spec = oiio.ImageSpec(width, height, channels, fmt)
                _settings(spec, suffix, color_space)
                ok = output.open(str(temporary), spec) and output.write_image(pixels)
                error = output.geterror()
                ok = output.close() and ok
        if not ok:
            detail = "; ".join(dict.fromkeys([*_lines(error or "unknown error"), *printed]))
            raise FileFormatError(f"{path}: cannot write image ({detail[:300]})")


def _settings(spec, suffix: str, color_space: str = "linear") -> None:
    if color_space == "sRGB":
        spec.attribute("oiio:ColorSpace", "sRGB")
    else:
        spec.attribute("oiio:ColorSpace", "Linear" if suffix == ".exr" else "linear")
    if suffix == ".exr":
        spec.attribute("compression", EXR_COMPRESSION)
    elif suffix == ".png":
        spec.attribute("png:compressionLevel", PNG_COMPRESSION_LEVEL)
        spec.attribute("png:filter", PNG_FILTER_UP)
    elif suffix in (".tif", ".tiff"):
        spec.attribute("compression", "zip")
    elif suffix in (".jpg", ".jpeg"):
        spec.attribute("Compression", f"jpeg:{JPEG_QUALITY}")
    elif suffix == ".tga":
        spec.attribute("compression", "rle")


def png_bytes(image, color_space: str = "linear") -> bytes:
    """A texture for glTF: PNG bytes from a file or from a float image in [0, 1] (8-bit), tagged ``color_space``."""
    import tempfile

    if isinstance(image, (str, Path)):
        image = read_image(image)
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "texture.png"
        write_image(target, image, bits=8, color_space=color_space)
        return target.read_bytes()
