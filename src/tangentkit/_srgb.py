"""The sRGB transfer function (IEC 61966-2-1) both ways, for colour values in [0, 1]."""

from __future__ import annotations

import numpy as np


def encode(linear: np.ndarray) -> np.ndarray:
    """Linear values to sRGB-encoded ones."""
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def decode(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded values to linear ones."""
    return np.where(encoded <= 0.04045, encoded / 12.92, ((encoded + 0.055) / 1.055) ** 2.4)


def base_color(pixels: np.ndarray, space: str) -> np.ndarray:
    """Colour ``pixels`` (h, w, c) in ``space`` ("sRGB" or "linear") as glTF's baseColorTexture wants them:
    float64 RGB(A) in [0, 1], sRGB-encoded (a linear source is encoded here; grey is spread to RGB)."""
    pixels = np.clip(pixels[..., :4].astype(np.float64), 0.0, 1.0)
    if pixels.shape[2] < 3:  # grey (and alpha)
        grey = np.repeat(pixels[..., :1], 3, axis=2)
        pixels = np.concatenate([grey, pixels[..., 1:2]], axis=2) if pixels.shape[2] == 2 else grey
    return encode(pixels) if space == "linear" else pixels
