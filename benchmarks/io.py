"""Mesh readers and image writers, timed in fresh processes on files written by Blender and trimesh.

Usage: TANGENTKIT_BLENDER_PYTHON=/path/to/python-with-bpy python benchmarks/io.py [LEVEL]
       python benchmarks/io.py --images MAP.png [MAP.png ...]

Makes Suzanne subdivided LEVEL times (default 5: 1,007,616 triangles) with Blender's OBJ and PLY
exporters (benchmarks/_blender_export.py), a binary PLY with normals written by trimesh from the
same data, then times each reader in its own fresh process: the seconds to import the reader and
the seconds of the load call (numba's first-call setup included). trimesh and libigl are the peers;
they are needed only here (``pip install trimesh libigl``). The last table times image writes of a
2048 x 2048 RGB normal map for each compression setting. ``--images`` times only the 16-bit PNG writes
of the given maps (baked ones: ``benchmarks/cli.py`` leaves its maps in ``~/.cache/tangentkit-benchmarks/out``)
with tangentkit's setting (zlib level 1, the up filter) against the zlib strategies OpenImageIO offers.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent

CHILD = r"""
import json, sys, time
reader, path = sys.argv[1], sys.argv[2]
start = time.perf_counter()
if reader == "tangentkit":
    import tangentkit.io as io
    imported = time.perf_counter()
    mesh = io.load(path)
    loaded = time.perf_counter()
    io.load(path)
    again = time.perf_counter() - loaded
    got = dict(vertices=mesh.n_vertices, faces=mesh.n_faces, uvs=mesh.uvs is not None, normals=mesh.normals is not None)
elif reader == "trimesh":
    from trimesh.exchange import obj, ply
    imported = time.perf_counter()
    with open(path, "rb") as file:
        result = obj.load_obj(file) if path.endswith(".obj") else ply.load_ply(file)
    loaded = time.perf_counter()
    again = float("nan")
    parts = list(result["geometry"].values()) if "geometry" in result else [result]
    part = parts[0]
    visual = part.get("visual")
    got = dict(vertices=sum(len(p["vertices"]) for p in parts), faces=sum(len(p["faces"]) for p in parts),
               uvs=getattr(visual, "uv", None) is not None, normals=part.get("vertex_normals") is not None)
else:
    import igl
    imported = time.perf_counter()
    if path.endswith(".obj"):
        v, tc, n, f, ftc, fn = igl.readOBJ(path)
        got = dict(vertices=len(v), faces=len(f), uvs=len(tc) > 0, normals=len(n) > 0)
    else:
        v, f = igl.read_triangle_mesh(path)
        got = dict(vertices=len(v), faces=len(f), uvs=False, normals=False)
    loaded = time.perf_counter()
    again = float("nan")
mods = sorted(m for m in ("scipy", "trimesh", "numba") if m in sys.modules)
print(json.dumps(dict(imported=imported - start, load=loaded - imported, again=again, modules=mods, **got)))
"""

IMAGE_CHILD = r"""
import json, sys, time, tempfile
import numpy as np
import OpenImageIO as oiio
suffix, attribute, value, bits = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
# like a bake: a smooth normal field over most of the map, flat padding colour over the rest
y, x = np.mgrid[0:2048, 0:2048] / 2048.0
n = np.stack([0.3 * np.sin(40 * x) * np.cos(23 * y), 0.3 * np.cos(31 * y + 5 * x), np.ones_like(x)], axis=-1)
n /= np.linalg.norm(n, axis=-1, keepdims=True)
image = ((n + 1) / 2).astype(np.float32)
image[:, 1400:] = (0.5, 0.5, 1.0)
if suffix == ".exr":
    pixels, fmt = image, oiio.FLOAT
else:
    top = 255 if bits == 8 else 65535
    pixels = np.rint(image * top).astype(np.uint8 if bits == 8 else np.uint16)
    fmt = oiio.UINT8 if bits == 8 else oiio.UINT16
best = float("inf")
with tempfile.TemporaryDirectory() as folder:
    target = folder + "/image" + suffix
    for _ in range(3):
        start = time.perf_counter()
        out = oiio.ImageOutput.create(target)
        spec = oiio.ImageSpec(2048, 2048, 3, fmt)
        if attribute != "-":
            for key, item in zip(attribute.split(","), value.split(",")):
                spec.attribute(key, int(item) if item.isdigit() else item)
        out.open(target, spec)
        out.write_image(pixels)
        out.close()
        best = min(best, time.perf_counter() - start)
    import os
    size = os.path.getsize(target)
    back = oiio.ImageInput.open(target).read_image(format=oiio.FLOAT)
print(json.dumps(dict(seconds=best, bytes=size, error=float(np.abs(np.asarray(back) - image).max()))))
"""


NORMALS_CHILD = r"""
import json, sys, time
import numpy as np
import tangentkit as tk
from tangentkit.tangents import _weld_first

def numpy_normals(mesh):  # Mesh.vertex_normals as it was before (commit a47a3ce): bincount per axis
    first = _weld_first(mesh.positions)
    faces = first[mesh.faces]
    p = mesh.positions[mesh.faces]
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    cross = cross / np.abs(cross).max()
    n = mesh.n_vertices
    corners = faces.reshape(-1)
    normals = np.column_stack([np.bincount(corners, weights=np.repeat(cross[:, a], 3), minlength=n) for a in range(3)])[first]
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    normals[length[:, 0] == 0] = (0.0, 0.0, 1.0)
    return normals

mesh = tk.load(sys.argv[1])
mesh = mesh.replace(normals=None)
start = time.perf_counter(); new = mesh.vertex_normals(); first_call = time.perf_counter() - start
old = numpy_normals(mesh)
times = {"kernel": [], "numpy": []}
for _ in range(3):
    for name, f in (("kernel", mesh.vertex_normals), ("numpy", lambda: numpy_normals(mesh))):
        start = time.perf_counter(); f(); times[name].append(time.perf_counter() - start)
print(json.dumps(dict(vertices=mesh.n_vertices, first=first_call, kernel=min(times["kernel"]), numpy=min(times["numpy"]),
                      diff=float(np.abs(new - old).max()))))
"""


def run(reader: str, path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, reader, str(path)], capture_output=True, text=True)
    if out.returncode:
        return {"error": out.stderr.strip().splitlines()[-1][:60]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def make_files(level: int, folder: Path) -> list[Path]:
    blender = os.environ.get("TANGENTKIT_BLENDER_PYTHON")
    if not blender:
        sys.exit("set TANGENTKIT_BLENDER_PYTHON to a Python with bpy (Blender 4.5)")
    subprocess.run([blender, str(HERE / "_blender_export.py"), str(level), str(folder)], check=True, capture_output=True)
    import numpy as np
    import trimesh

    import tangentkit as tk

    mesh = tk.load(folder / "suzanne.ply")
    soup = trimesh.Trimesh(mesh.positions, mesh.faces, vertex_normals=mesh.with_normals().normals, process=False)
    (folder / "trimesh.ply").write_bytes(trimesh.exchange.ply.export_ply(soup, encoding="binary", include_attributes=False))
    del np
    return [folder / "suzanne.ply", folder / "trimesh.ply", folder / "suzanne.obj"]


def png_strategies(paths: list[str]) -> None:
    """16-bit PNG writes of each map in ``paths``: tangentkit's setting against OpenImageIO's zlib strategies
    (its ``compression`` attribute: ``rle``, ``huffman``, ``filtered``), best of 5, the same process."""
    import numpy as np
    import OpenImageIO as oiio

    import tangentkit
    from tangentkit.io._images import PNG_COMPRESSION_LEVEL, PNG_FILTER_UP, _quantized

    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, python benchmarks/io.py --images ...")
    print("\n| map | size | setting | seconds | MB | x tangentkit's time | x tangentkit's bytes |")
    print("| --- | --- | --- | ---: | ---: | ---: | ---: |")
    for path in paths:
        pixels = _quantized(tangentkit.read_image(path), 16)
        height, width, channels = pixels.shape
        first = None
        with tempfile.TemporaryDirectory() as folder:
            target = folder + "/map.png"
            for label, strategy in (("zlib 1, up filter (tangentkit)", None), ("zlib 1, up filter, rle", "rle"),
                                    ("zlib 1, up filter, huffman", "huffman"), ("zlib 1, up filter, filtered", "filtered")):
                best = float("inf")
                for _ in range(5):
                    start = time.perf_counter()
                    out = oiio.ImageOutput.create(target)
                    spec = oiio.ImageSpec(width, height, channels, oiio.UINT16)
                    spec.attribute("png:compressionLevel", PNG_COMPRESSION_LEVEL)
                    spec.attribute("png:filter", PNG_FILTER_UP)
                    if strategy:
                        spec.attribute("compression", strategy)
                    out.open(target, spec)
                    out.write_image(pixels)
                    out.close()
                    best = min(best, time.perf_counter() - start)
                size = Path(target).stat().st_size
                back = np.rint(tangentkit.read_image(target) * 65535).astype(np.uint16)
                assert np.array_equal(back, pixels), label  # lossless, every setting
                first = first or (best, size)
                print(f"| {Path(path).name} | {width}x{height} | {label} | {best:.3f} | {size / 1e6:.2f} | {best / first[0]:.2f} | {size / first[1]:.2f} |")


def main() -> None:
    if "--images" in sys.argv:
        png_strategies(sys.argv[sys.argv.index("--images") + 1 :])
        return
    level = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    import tangentkit

    print(f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, {platform.processor() or platform.machine()}, python benchmarks/io.py {level}")
    print(f"tangentkit {tangentkit.__version__}, Python {platform.python_version()}; each cell a fresh process; "
          f"load average at start {os.getloadavg()[0]:.1f} (compare ratios within one run)\n")
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        files = make_files(level, folder)
        print("| file | MB | reader | import s | load s | warm load s | vertices | faces | uvs | normals | modules loaded |")
        print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | --- | --- | --- |")
        for path in files:
            size = path.stat().st_size / 1e6
            for reader in ("tangentkit", "trimesh", "libigl"):
                r = run(reader, path)
                if "error" in r:
                    print(f"| {path.name} | {size:.1f} | {reader} | | | | | | | | failed: {r['error']} |")
                    continue
                warm = "" if r["again"] != r["again"] else f"{r['again']:.2f}"
                print(
                    f"| {path.name} | {size:.1f} | {reader} | {r['imported']:.2f} | {r['load']:.2f} | {warm} | {r['vertices']:,} | {r['faces']:,} "
                    f"| {'yes' if r['uvs'] else 'no'} | {'yes' if r['normals'] else 'no'} | {', '.join(r['modules']) or '-'} |"
                )
        out = subprocess.run([sys.executable, "-c", NORMALS_CHILD, str(files[0])], capture_output=True, text=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"\nMesh.vertex_normals on {files[0].name} ({r['vertices']:,} vertices), warm, best of 3 interleaved\n")
        print("| version | seconds | max abs difference |")
        print("| --- | ---: | ---: |")
        print(f"| one compiled pass (tangentkit now; first call in the process {r['first']:.2f} s) | {r['kernel']:.3f} | {r['diff']:.1e} |")
        print(f"| NumPy bincount per axis (before) | {r['numpy']:.3f} | |")
    print("\nImage writes, 2048 x 2048 x 3, best of 3 in one process each (OpenImageIO)\n")
    print("| format | setting | seconds | MB | max abs error |")
    print("| --- | --- | ---: | ---: | ---: |")
    cases = [
        (".png", "-", "-", 16, "16-bit, OpenImageIO default (zlib 6, adaptive filter)"),
        (".png", "png:compressionLevel", "1", 16, "16-bit, zlib 1, adaptive filter"),
        (".png", "png:compressionLevel,png:filter", "1,16", 16, "16-bit, zlib 1, sub filter"),
        (".png", "png:compressionLevel,png:filter", "1,32", 16, "16-bit, zlib 1, up filter (tangentkit)"),
        (".png", "png:compressionLevel,png:filter", "0,8", 16, "16-bit, uncompressed"),
        (".png", "-", "-", 8, "8-bit, OpenImageIO default"),
        (".png", "png:compressionLevel,png:filter", "1,32", 8, "8-bit, zlib 1, up filter (tangentkit)"),
        (".tif", "compression", "zip", 16, "16-bit, zip (tangentkit)"),
        (".exr", "compression", "zip", 32, "float, zip"),
        (".exr", "compression", "zip:1", 32, "float, zip level 1 (tangentkit)"),
        (".exr", "compression", "zips", 32, "float, zips"),
        (".exr", "compression", "rle", 32, "float, rle"),
        (".exr", "compression", "piz", 32, "float, piz"),
        (".exr", "compression", "none", 32, "float, none"),
        (".tga", "compression", "rle", 8, "8-bit, rle (tangentkit)"),
        (".jpg", "Compression", "jpeg:95", 8, "8-bit, quality 95 (tangentkit; lossy)"),
    ]
    for suffix, attribute, value, bits, label in cases:
        out = subprocess.run([sys.executable, "-c", IMAGE_CHILD, suffix, attribute, value, str(bits)], capture_output=True, text=True)
        if out.returncode:
            print(f"| {suffix} | {label} | failed: {out.stderr.strip().splitlines()[-1][:60]} | | |")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"| {suffix} | {label} | {r['seconds']:.2f} | {r['bytes'] / 1e6:.1f} | {r['error']:.1e} |")


if __name__ == "__main__":
    main()
