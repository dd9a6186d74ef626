"""Bake a normal map end to end with the public API, on a scene whose answer is known.

A sine-bumped torus (the high mesh) is baked into the MikkTSpace normal map of a plain, coarse torus with
eight UV charts (the low mesh). The map is written as a 16-bit PNG, the low mesh with its tangents and the
map as a GLB (open it in any glTF viewer), and the map is decoded back the way a renderer would to
measure its angle error against the analytic normals.

Run:  PYTHONPATH=src python examples/demo_bake.py [OUT_DIR] [SIZE]
"""

import sys
from pathlib import Path

import tangentkit as tk
from tangentkit.bake import corner_mesh
from tangentkit.scenes import bumped_torus, decode_errors


def main(folder: Path, size: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    scene = bumped_torus()  # high: 518400 triangles; low: 2304 triangles, 8 charts

    # MikkTSpace tangents of the low mesh: what the renderer will compute from it
    tangents = tk.corner_tangents(scene.low.positions, scene.low.normals, scene.low.uvs, scene.low.faces)
    result = tk.bake_normal_map(scene.high, scene.low, size=size, tangents=tangents, progress=True)
    print(result.summary())
    print(f"rays from {result.front:.4f} outside to {result.rear:.4f} inside the low surface")

    tk.write_image(folder / "normal_map.png", result.image)  # 16-bit PNG, linear
    tk.write_image(folder / "miss_mask.png", result.miss_mask.astype("float32"), bits=8)
    tk.save(corner_mesh(scene.low, tangents), folder / "torus.glb", normal_map=result.image)

    errors = decode_errors(scene, result.image, tangents=tangents)
    print(f"decoded against the analytic normals: {errors}")
    print(f"wrote {folder / 'normal_map.png'}, {folder / 'miss_mask.png'}, {folder / 'torus.glb'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("tangentkit-demo"), int(sys.argv[2]) if len(sys.argv) > 2 else 1024)
