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
# the fixed "sub" row filter instead of OpenImageIO's default (level 6 and libpng's adaptive filter
# choice, which tries every filter on every row): about 3x faster for a 2048 x 2048 16-bit map, files
# about 15% larger. EXR: zip at zlib level 1, lossless, files within 1% of the default's, a little
# faster; the much faster EXR settings cost much more disk ("rle" about 45%, "none" about 70%).
# TIFF keeps zip. JPEG quality 95 (JPEG is lossy).
PNG_COMPRESSION_LEVEL = 1
PNG_FILTER_SUB = 0x10  # libpng's PNG_FILTER_SUB
EXR_COMPRESSION = "zip:1"
JPEG_QUALITY = 95


def read_image(path) -> np.ndarray:
    """Read an image as float32 ``(h, w, c)``, row 0 = top, values as stored (linear, never sRGB-decoded).

    8- and 16-bit integer files are scaled to [0, 1]. What the decoder prints (libpng's
    ``libpng error: ...``) is captured and becomes part of the error message.
    """
    import OpenImageIO as oiio

    path = existing_file(path)
    source, pixels, error = None, None, ""
    with captured_stderr() as printed:
        try:
            source = oiio.ImageInput.open(str(path))
            if source is not None:
                try:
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
    return pixels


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
        finite = np.isfinite(array)
        if not finite.all():
            row, column, _ = np.argwhere(~finite)[0]
            kind = "NaN" if np.isnan(array).any() else "Inf"
            count = int((~finite).any(axis=2).sum())
            raise FileFormatError(f"image contains {kind} ({count} pixels, first at row {row}, column {column}); no file format here stores it")
        if np.abs(array).max() > np.finfo(np.float32).max:
            raise FileFormatError("image values exceed float32's range (3.4e38)")
    return np.asarray(array, dtype=np.float32)


def write_image(path, image, *, bits: int | None = None) -> None:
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

    Notes
    -----
    PNG is written with zlib level 1 and one fixed row filter (about 3x faster than OpenImageIO's
    default for files about 15% larger), EXR with lossless zip at level 1 (``benchmarks/results/io.txt``). Everything is written
    linear (never sRGB-encoded).
    """
    import OpenImageIO as oiio

    suffix = suffix_of(path, IMAGE_FORMATS, "image")
    image = _checked(image)
    if suffix == ".exr":
        if bits is not None:
            raise FileFormatError(f"EXR files are float; bits={bits} applies to PNG and TIFF only")
        fmt, pixels = oiio.FLOAT, np.ascontiguousarray(image)
    else:
        if suffix in _EIGHT_BIT_ONLY:
            if bits not in (None, 8):
                raise FileFormatError(f"{suffix[1:].upper()} files are 8 bit here, got bits={bits}")
            bits = 8
        bits = 16 if bits is None else bits
        if bits not in (8, 16):
            raise FileFormatError(f"bits must be 8 or 16, got {bits}")
        if suffix in (".jpg", ".jpeg") and image.shape[2] not in (1, 3):
            raise FileFormatError(f"JPEG stores 1 or 3 channels, got {image.shape[2]} (use PNG or TGA for alpha)")
        top = 255 if bits == 8 else 65535
        pixels = np.rint(np.clip(image, 0.0, 1.0) * top).astype(np.uint8 if bits == 8 else np.uint16)
        fmt = oiio.UINT8 if bits == 8 else oiio.UINT16
    height, width, channels = image.shape
    with atomic_path(path) as temporary:
        with captured_stderr() as printed:
            output = oiio.ImageOutput.create(str(temporary))
            ok, error = False, oiio.geterror()
            if output is not None:
                spec = oiio.ImageSpec(width, height, channels, fmt)
                _settings(spec, suffix)
                ok = output.open(str(temporary), spec) and output.write_image(pixels)
                error = output.geterror()
                ok = output.close() and ok
        if not ok:
            detail = "; ".join(dict.fromkeys([*_lines(error or "unknown error"), *printed]))
            raise FileFormatError(f"{path}: cannot write image ({detail[:300]})")


def _settings(spec, suffix: str) -> None:
    spec.attribute("oiio:ColorSpace", "Linear" if suffix == ".exr" else "linear")
    if suffix == ".exr":
        spec.attribute("compression", EXR_COMPRESSION)
    elif suffix == ".png":
        spec.attribute("png:compressionLevel", PNG_COMPRESSION_LEVEL)
        spec.attribute("png:filter", PNG_FILTER_SUB)
    elif suffix in (".tif", ".tiff"):
        spec.attribute("compression", "zip")
    elif suffix in (".jpg", ".jpeg"):
        spec.attribute("Compression", f"jpeg:{JPEG_QUALITY}")
    elif suffix == ".tga":
        spec.attribute("compression", "rle")


def png_bytes(image) -> bytes:
    """A texture for glTF: PNG bytes from a file or from a float image in [0, 1] (8-bit)."""
    import tempfile

    if isinstance(image, (str, Path)):
        image = read_image(image)
    with tempfile.TemporaryDirectory() as folder:
        target = Path(folder) / "texture.png"
        write_image(target, image, bits=8)
        return target.read_bytes()
