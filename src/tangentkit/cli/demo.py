"""``tangentkit demo``: make a bumped torus high/low pair, bake it, write the map, a GLB and a picture."""

from __future__ import annotations

import argparse
from pathlib import Path

from .bake import positive_int


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="bake a generated high/low pair (a bumped torus) and write the map, a GLB and a picture",
        description=(
            "Generate a sine-bumped torus (high, ~0.5M triangles) and a plain coarse torus with UV charts "
            "(low), bake the high's normals into the low's MikkTSpace normal map, and write "
            "normal_map.png, torus.glb (low mesh + map, open it in any glTF viewer) and preview.png (the high "
            "mesh, the low mesh with and without the map, rendered; and the map's coverage). "
            "Prints the decoded map's angle error against the analytic normals."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("-o", "--output", type=Path, default=Path("tangentkit-demo"), help="folder to write into (created if missing)")
    parser.add_argument("--size", type=positive_int, default=1024, help="map size in texels (N x N)")
    parser.set_defaults(run=run)


def preview(image, miss_mask, padded):
    """A side-by-side picture: the map, and its coverage (grey: padding, white: baked, red: missed)."""
    import numpy as np

    coverage = np.zeros(image.shape[:2] + (3,), np.float32)
    coverage[padded] = 0.35
    coverage[padded & ~miss_mask] = 1.0
    coverage[miss_mask] = (1.0, 0.0, 0.0)
    gap = np.ones((image.shape[0], max(4, image.shape[1] // 64), 3), np.float32)
    return np.concatenate([image[..., :3], gap, coverage], axis=1)


def run(args) -> int:
    import time

    from ..bake import bake_normal_map, corner_mesh
    from ..io import save, write_image
    from ..scenes import bumped_torus, decode_errors

    start = time.perf_counter()
    folder = args.output
    folder.mkdir(parents=True, exist_ok=True)
    scene = bumped_torus()
    result = bake_normal_map(scene.high, scene.low, size=args.size, progress=True)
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
    camera), and the map's coverage (grey: padding, white: baked, red: missed)."""
    import numpy as np

    from ..shading import Camera, render

    camera = Camera.framing(scene.high, direction=(1.0, -1.4, 1.1))
    panels = [
        render(scene.high, camera=camera, size=size).image,
        render(scene.low, camera=camera, size=size, normal_map=result.image, tangents=result.tangents).image,
        render(scene.low, camera=camera, size=size).image,
    ]
    coverage = preview(result.image, result.miss_mask, result.padded)[:, -result.image.shape[1] :]
    rows = (np.arange(size) * coverage.shape[0]) // size
    columns = (np.arange(size) * coverage.shape[1]) // size
    panels.append(coverage[rows][:, columns])
    gap = np.ones((size, 6, 3), np.float32)
    return np.concatenate([part for panel in panels for part in (panel, gap)][:-1], axis=1)
