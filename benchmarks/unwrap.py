"""Benchmark tangentkit.unwrap's presets against xatlas's default options, on organic meshes of 1k-100k triangles.

    PYTHONPATH=src python benchmarks/unwrap.py [--sizes 1000 10000 100000] [--resolution 1024] [--padding 4]
                                               [--repeat 1]

For every mesh it prints, from the same run: xatlas with ``ChartOptions()`` and ``PackOptions()`` where only
``resolution`` and ``padding`` are set (the baseline), then each preset of ``tangentkit.unwrap``. Columns:
wall time (best of ``--repeat``), time relative to the baseline, charts, atlas size, utilization (total UV
area over the atlas area, padding not counted) and relative to the baseline, area and angle stretch (as
defined in ``tangentkit.UnwrapResult``).

A second baseline, "xatlas same input", runs the same default options on the positions tangentkit.unwrap
hands xatlas (centred, in units of the median edge length). xatlas's tolerances are absolute, so its
defaults give different charts for the same mesh in other units (subdivided Suzanne at 63k triangles: 499
charts at 58% in Blender's units, 51 charts at 55% in median-edge units); the columns ``x time*`` and
``x util*`` are relative to this baseline, so that only the options differ. The last lines say on which
meshes the default preset meets the issue's target (at most half the time at 95% or more of the
utilization) against each baseline.

Note: given a resolution but no texel density, xatlas estimates a density and grows the atlas past the
resolution (the "atlas" column), so its utilization is of a larger atlas than asked for; tangentkit always
returns exactly resolution x resolution. The "quality" preset is xatlas's default chart options fitted into
that square, the like-for-like reference.

Meshes: a bumpy blob and a bumpy torus (benchmarks/_organic.py), and Blender's Suzanne subdivided
(Catmull-Clark, triangulated) when ``TANGENTKIT_BLENDER_PYTHON`` names a Python with ``bpy``; that
interpreter also times Blender's Smart UV Project on every mesh (its own packing, margin 0.004).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _organic  # noqa: E402

import tangentkit  # noqa: E402
from tangentkit import unwrapping  # noqa: E402

BLENDER = os.environ.get("TANGENTKIT_BLENDER_PYTHON")

# Blender side: make Suzanne (level >= 0) or read a mesh, time Smart UV Project, write positions and faces
_BLENDER_SCRIPT = r"""
import json, sys, time
import bpy
import bmesh
import numpy as np
request = json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
if request["suzanne"] is not None:
    bpy.ops.mesh.primitive_monkey_add()
    obj = bpy.context.active_object
    if request["suzanne"]:
        modifier = obj.modifiers.new("subdivision", "SUBSURF")
        modifier.levels = modifier.render_levels = request["suzanne"]
        bpy.ops.object.modifier_apply(modifier="subdivision")
    mesh = obj.data
    bm = bmesh.new(); bm.from_mesh(mesh); bmesh.ops.triangulate(bm, faces=bm.faces); bm.to_mesh(mesh); bm.free()
else:
    data = np.load(request["input"])
    mesh = bpy.data.meshes.new("mesh")
    mesh.from_pydata(data["positions"].tolist(), [], data["faces"].tolist())
    obj = bpy.data.objects.new("mesh", mesh)
    bpy.context.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
positions = np.array([v.co[:] for v in mesh.vertices], dtype=np.float64)
faces = np.array([p.vertices[:] for p in mesh.polygons], dtype=np.int64)
bpy.ops.object.mode_set(mode="EDIT")
bpy.ops.mesh.select_all(action="SELECT")
start = time.perf_counter()
bpy.ops.uv.smart_project(island_margin=0.004)
seconds = time.perf_counter() - start
bpy.ops.object.mode_set(mode="OBJECT")
np.savez(request["output"], positions=positions, faces=faces, seconds=seconds)
"""


def blender(suzanne: int | None = None, mesh: tangentkit.Mesh | None = None):
    """Run the Blender script; return (positions, faces, smart UV project seconds) or None."""
    if not BLENDER:
        return None
    with tempfile.TemporaryDirectory() as folder:
        request = {"suzanne": suzanne, "input": f"{folder}/in.npz", "output": f"{folder}/out.npz"}
        if mesh is not None:
            np.savez(request["input"], positions=mesh.positions, faces=mesh.faces)
        script = Path(folder) / "blender_unwrap.py"
        script.write_text(_BLENDER_SCRIPT)
        done = subprocess.run([BLENDER, str(script), json.dumps(request)], capture_output=True, text=True)
        if done.returncode != 0:
            sys.stderr.write(f"Blender failed: {done.stderr.strip().splitlines()[-1:]}\n")
            return None
        with np.load(request["output"]) as data:
            return data["positions"], data["faces"], float(data["seconds"])


def xatlas_defaults(mesh: tangentkit.Mesh, resolution: int, padding: int, *, same_input: bool = False) -> dict:
    """The baseline: xatlas's default chart and pack options with only resolution and padding set.

    ``same_input``: give xatlas the positions tangentkit.unwrap gives it (centred, in units of the median
    edge) instead of the mesh's own, so that only the options differ from the presets' runs.
    """
    import xatlas

    atlas = xatlas.Atlas()
    positions = unwrapping._xatlas_positions(mesh.positions, mesh.faces)[2] if same_input else mesh.positions.astype(np.float32)
    atlas.add_mesh(positions, mesh.faces.astype(np.uint32))
    pack = xatlas.PackOptions()
    pack.resolution = resolution
    pack.padding = padding
    start = time.perf_counter()
    atlas.generate(xatlas.ChartOptions(), pack)
    seconds = time.perf_counter() - start
    vertex_map, faces, uvs = atlas.get_mesh(0)
    texels = uvs.astype(np.float64) * (atlas.width, atlas.height)  # the binding divides by width and height
    t = texels[faces]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]).sum() / (atlas.width * atlas.height * atlas.atlas_count)
    area_stretch, angle_stretch = unwrapping._stretch(mesh.positions[vertex_map.astype(np.int64)], faces.astype(np.int64), texels)
    return {
        "seconds": seconds,
        "charts": int(atlas.chart_count),
        "atlas": f"{atlas.width}x{atlas.height}" + (f" x{atlas.atlas_count}" if atlas.atlas_count > 1 else ""),
        "utilization": float(area),
        "area_stretch": area_stretch,
        "angle_stretch": angle_stretch,
    }


def preset_row(mesh, preset, resolution, padding) -> dict:
    result = tangentkit.unwrap(mesh, resolution=resolution, padding=padding, preset=preset)
    return {
        "seconds": result.seconds,
        "charts": result.charts,
        "atlas": f"{resolution}x{resolution}",
        "utilization": result.utilization,
        "area_stretch": result.area_stretch,
        "angle_stretch": result.angle_stretch,
    }


def best_of(repeat: int, run) -> dict:
    rows = [run() for _ in range(repeat)]
    return min(rows, key=lambda row: row["seconds"])


def main() -> None:
    # Suzanne subdivided three times has a few zero-area faces; unwrap handles them, the table need not say so
    warnings.simplefilter("ignore", tangentkit.DegenerateGeometryWarning)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000], help="triangle counts")
    parser.add_argument("--resolution", type=int, default=1024, help="atlas size, texels")
    parser.add_argument("--padding", type=int, default=4, help="chart padding, texels")
    parser.add_argument("--repeat", type=int, default=1, help="runs per row; the fastest is shown")
    args = parser.parse_args()

    meshes = []
    suzanne_level = {1000: 0, 10000: 2, 100000: 3}
    for size in args.sizes:
        meshes.append(("blob", tangentkit.Mesh(*_organic.blob(size))))
        meshes.append(("torus", tangentkit.Mesh(*_organic.bumpy_torus(size))))
        if BLENDER and size in suzanne_level:
            made = blender(suzanne=suzanne_level[size])
            if made:
                meshes.append(("suzanne", tangentkit.Mesh(made[0], made[1])))
    if not BLENDER:
        print("(Suzanne and Blender's Smart UV Project skipped: set TANGENTKIT_BLENDER_PYTHON to a Python with bpy)")

    import xatlas

    print(f"resolution {args.resolution}, padding {args.padding}, xatlas {xatlas.__version__}, {time.strftime('%Y-%m-%d %H:%M')}")
    header = (
        f"{'mesh':8s} {'triangles':>9s} {'method':16s} {'seconds':>8s} {'x time':>7s} {'charts':>6s} {'atlas':>11s} {'util':>6s} {'x util':>7s} "
        f"{'area str':>8s} {'angle str':>9s} {'x time*':>7s} {'x util*':>7s}"
    )
    print(header)
    print("-" * len(header))
    verdicts = []
    for name, mesh in meshes:
        base = best_of(args.repeat, lambda: xatlas_defaults(mesh, args.resolution, args.padding))
        same = best_of(args.repeat, lambda: xatlas_defaults(mesh, args.resolution, args.padding, same_input=True))
        rows = [("xatlas defaults", base), ("xatlas same input", same)]
        for preset in unwrapping.PRESETS:
            rows.append((f"unwrap {preset}", best_of(args.repeat, lambda: preset_row(mesh, preset, args.resolution, args.padding))))
        for label, row in rows:
            print(
                f"{name:8s} {mesh.n_faces:9d} {label:17s}{row['seconds']:8.3f} {row['seconds'] / base['seconds']:7.2f} "
                f"{row['charts']:6d} {row['atlas']:>11s} {100 * row['utilization']:5.1f}% {row['utilization'] / base['utilization']:7.2f} "
                f"{row['area_stretch']:8.3f} {row['angle_stretch']:9.3f} {row['seconds'] / same['seconds']:7.2f} {row['utilization'] / same['utilization']:7.2f}"
            )
        default = dict(rows)["unwrap balanced"]
        verdicts.append(
            (name, mesh.n_faces, *(default["seconds"] <= 0.5 * b["seconds"] and default["utilization"] >= 0.95 * b["utilization"] for b in (base, same)))
        )
        smart = blender(mesh=mesh) if BLENDER else None
        if smart:
            print(f"{name:8s} {mesh.n_faces:9d} {'Blender smart UV':16s} {smart[2]:8.3f} {smart[2] / base['seconds']:7.2f}   (own packing, margin 0.004; not comparable in utilization)")
        sys.stdout.flush()
    print()
    print("target (the default preset, balanced: time <= 0.5x and utilization >= 0.95x of the baseline, unrounded):")
    for label, index in (("xatlas defaults", 2), ("xatlas same input", 3)):
        met = [f"{name} {faces}" for name, faces, *flags in verdicts if flags[index - 2]]
        missed = [f"{name} {faces}" for name, faces, *flags in verdicts if not flags[index - 2]]
        print(f"  vs {label}: met on {len(met)} of {len(verdicts)}" + (f"; missed: {', '.join(missed)}" if missed else ""))


if __name__ == "__main__":
    main()
