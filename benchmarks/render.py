"""Time the CPU shading pass and the full normal-map check.

Prints two tables:

1. shading: time per megapixel of ``tangentkit.render`` at 512 and 1024 pixel views, without a map,
   with a 2048 normal map (mip-mapped, MikkTSpace decode) and with 4 samples per pixel;
2. check: ``tangentkit.check_normal_map`` of a 2048 map against a ~1M-triangle high mesh, with the
   accuracy it reports for a right map and the verdict on a flipped-green one.

The meshes are UV spheres with analytic tangents (no dependence on the tangent code), the high mesh's
normals carry the procedural bump the map encodes. Usage::

    PYTHONPATH=src python benchmarks/render.py [--quick]

No peer column: there is no CPU Blinn-Phong reference renderer to call with the same ray model (Blender
renders through Cycles/EEVEE with a different shading model; its time would not compare like with like).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

import tangentkit as tk
from tangentkit.bump import bumped_normals


def uv_sphere(segments: int, rings: int):
    u = np.linspace(0.0, 1.0, segments + 1)
    v = np.linspace(0.0, 1.0, rings + 1)
    uu, vv = np.meshgrid(u, v)
    phi, theta = 2 * np.pi * uu, np.pi * (1.0 - vv)
    normals = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1).reshape(-1, 3)
    index = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    a, b, c, d = index[:-1, :-1], index[:-1, 1:], index[1:, 1:], index[1:, :-1]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    east = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1).reshape(-1, 3)
    tangents = np.column_stack([east, np.ones(len(east))])
    return tk.Mesh(normals.copy(), faces, normals=normals, uvs=np.column_stack([uu.ravel(), vv.ravel()]), tangents=tangents)


def best_of(repeats: int, function):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        value = function()
        times.append(time.perf_counter() - start)
    return min(times), value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smaller meshes and map (a smoke run)")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs for the shading rows")
    args = parser.parse_args()
    map_size = 512 if args.quick else 2048
    high_segments = (200, 100) if args.quick else (1000, 500)
    depth, width = 0.25, 8.0

    print(f"# tangentkit benchmarks/render.py  {time.strftime('%Y-%m-%d %H:%M')}  {platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    low = uv_sphere(64, 32)
    start = time.perf_counter()
    high = uv_sphere(*high_segments)
    high = high.replace(normals=bumped_normals(high.positions, high.normals, depth=depth, width=width), tangents=None)
    start = time.perf_counter()
    good = tk.procedural_bump(low, size=map_size, depth=depth, width=width, samples=1)
    bump_time = time.perf_counter() - start

    # ---- shading
    print()
    print("## shading (tangentkit.render, one directional light, Blinn-Phong)")
    print(f"{'mesh':>10} {'view':>6} {'map':>6} {'spp':>4} {'time s':>8} {'s / Mpx':>8} {'Msamples/s':>11}")
    start = time.perf_counter()
    chain = tk.normal_mipmaps(good)
    print(f"(the {map_size} map's mip chain is built once per map, {time.perf_counter() - start:.2f} s, and not counted below)")
    caster_low = tk.RayCaster(low)
    caster_high = tk.RayCaster(high)
    for name, mesh, caster in (("low 4k", low, caster_low), (f"high {high.n_faces // 1000}k", high, caster_high)):
        camera = tk.Camera.framing(mesh, direction=(1.0, 0.4, 0.3))
        for size in (512, 1024):
            for normal_map, samples in ((None, 1), (chain, 1), (chain, 2)):
                if normal_map is not None and mesh is high:
                    continue
                seconds, _ = best_of(args.repeats, lambda: tk.render(mesh, camera=camera, size=size, normal_map=normal_map, samples=samples, caster=caster))
                megapixels = size * size / 1e6
                label = "-" if normal_map is None else str(map_size)
                print(f"{name:>10} {size:>6} {label:>6} {samples * samples:>4} {seconds:8.3f} {seconds / megapixels:8.3f} {megapixels * samples * samples / seconds:11.2f}")

    # ---- check
    print()
    print(f"## check (tangentkit.check_normal_map, {map_size} map, 4 views of 256 px, high {high.n_faces:,} triangles, low {low.n_faces:,})")
    print(f"procedural_bump of the {map_size} map (samples=1): {bump_time:.2f} s")
    print(f"{'map':>14} {'time s':>8} {'verdict':>8} {'view mean':>10} {'view p95':>9} {'texel mean':>11} {'texel p95':>10} {'texels':>10}")
    for label, image in (("right", good), ("flipped green", good * [1, -1, 1] + [0, 1, 0])):
        start = time.perf_counter()
        result = tk.check_normal_map(high, low, image, views=4, size=256)
        seconds = time.perf_counter() - start
        texels = int(np.isfinite(result.texel_angles).sum())
        print(
            f"{label:>14} {seconds:8.2f} {'PASS' if result.passed else 'FAIL':>8} {result.view_mean_angle:9.2f}d {result.view_p95_angle:8.2f}d "
            f"{result.texel_mean_angle:10.2f}d {result.texel_p95_angle:9.2f}d {texels:>10,}"
        )


if __name__ == "__main__":
    main()
