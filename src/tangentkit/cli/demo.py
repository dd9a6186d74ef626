"""``tangentkit demo``: make a bumped torus high/low pair, bake it, write the map, a GLB and a picture."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ._types import count


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="bake a generated high/low pair (a bumped torus) and write the map, a GLB and a picture",
        description=(
            "Generate a sine-bumped torus (high, ~0.5M triangles) and a plain coarse torus with UV charts "
            "(low), bake the high's normals into the low's MikkTSpace normal map, and write "
            "normal_map.png, torus.glb (low mesh + map, open it in any glTF viewer) and preview.png (the high "
            "mesh, the low mesh with and without the map, rendered; and the map itself, its padding tinted orange, "
            "texels no chart reaches dark grey and missed texels red). "
            "Prints the decoded map's angle error against the analytic normals."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("-o", "--output", type=Path, default=Path("tangentkit-demo"), help="folder to write into (created if missing)")
    parser.add_argument("--size", type=count(16, 8192), default=1024, help="map size in texels, N x N (16 to 8192)")
    parser.set_defaults(run=run)


# the coverage panel: the map where baked, tinted where padding, dark where no chart reaches, red where missed
_PADDING_TINT = np.array([1.0, 0.55, 0.1])
_EMPTY = 0.18


def coverage_picture(image, miss_mask, padded, baked):
    """The map with its coverage shown: baked texels as they are, padding mixed half with orange, texels
    outside every chart and its padding dark grey, texels whose rays missed red. (h, w, 3) float32."""
    picture = np.full(image.shape[:2] + (3,), _EMPTY, np.float32)
    grown = padded & ~baked
    picture[baked] = image[baked][:, :3]
    picture[grown] = 0.5 * image[grown][:, :3] + 0.5 * _PADDING_TINT
    picture[miss_mask] = (1.0, 0.0, 0.0)
    return picture


def preview(image, miss_mask, padded, baked):
    """A side-by-side picture: the map, and its coverage (see ``coverage_picture``)."""
    gap = np.ones((image.shape[0], max(4, image.shape[1] // 64), 3), np.float32)
    return np.concatenate([image[..., :3], gap, coverage_picture(image, miss_mask, padded, baked)], axis=1)


def run(args) -> int:
    import time

    from .. import _atomic
    from .._errors import FileFormatError
    from .._progress import wanted
    from ..bake import bake_normal_map, corner_mesh
    from ..io import save, write_image
    from ..scenes import bumped_torus, decode_errors

    start = time.perf_counter()
    folder = args.output
    if folder.exists() and not folder.is_dir():
        raise FileFormatError(f"-o {folder}: exists and is not a folder")
    scene = bumped_torus()
    result = bake_normal_map(scene.high, scene.low, size=args.size, progress=wanted())
    _atomic.make_folders(folder)
    errors = decode_errors(scene, result.image, tangents=result.tangents)
    write_image(folder / "normal_map.png", result.image)
    save(corner_mesh(scene.low, result.tangents), folder / "torus.glb", normal_map=result.image)
    picture = _render(scene, result)
    write_image(folder / "preview.png", picture, bits=8)
    print(
        f"demo: {scene.high.n_faces} -> {scene.low.n_faces} triangles, {result.summary()}; decoded error {errors}; "
        f"wrote {folder}/normal_map.png, torus.glb, preview.png in {time.perf_counter() - start:.1f} s"
    )
    return 0


def _render(scene, result, size: int = 384):
    """preview.png: the high mesh, the low mesh with the map, the low mesh without it (Blinn-Phong, one
    camera), and the map with its coverage (``coverage_picture``), each under a label."""
    from .._glyphs import draw_text
    from ..shading import Camera, render

    camera = Camera.framing(scene.high, direction=(1.0, -1.4, 1.1))
    panels = [
        render(scene.high, camera=camera, size=size).image,
        render(scene.low, camera=camera, size=size, normal_map=result.image, tangents=result.tangents).image,
        render(scene.low, camera=camera, size=size).image,
    ]
    coverage = coverage_picture(result.image, result.miss_mask, result.padded, result.mask | ~np.isnan(result.distances))
    rows = (np.arange(size) * coverage.shape[0]) // size
    columns = (np.arange(size) * coverage.shape[1]) // size
    panels.append(coverage[rows][:, columns])
    labels = ("high", "low + map", "low", "map: baked, padding orange, missed red")
    header = 24
    gap = np.ones((size + header, 6, 3), np.float32)
    parts = []
    for panel, label in zip(panels, labels):
        labelled = np.ones((size + header, size, 3), np.float32)
        labelled[header:] = panel
        draw_text(labelled, label, 5, 6, scale=2 if len(label) <= 28 else 1)
        parts += [labelled, gap]
    return np.concatenate(parts[:-1], axis=1)
