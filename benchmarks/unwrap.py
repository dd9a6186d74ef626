"""Benchmark tangentkit.unwrap's presets against xatlas's defaults and Blender's Smart UV Project, on 1k-100k triangles.

    PYTHONPATH=src python benchmarks/unwrap.py [--sizes 1000 10000 100000] [--resolution 1024] [--padding 4]
                                               [--repeat 1]

For every mesh it prints, from the same run: xatlas with ``ChartOptions()`` and ``PackOptions()`` where only
``resolution`` and ``padding`` are set (the baseline), the same on the positions tangentkit hands xatlas,
each preset of ``tangentkit.unwrap``, and Blender's Smart UV Project (when ``TANGENTKIT_BLENDER_PYTHON``
names a Python with ``bpy``). Columns: wall time (best of ``--repeat``, Blender's too: the fastest of as many
Smart UV Projects in one Blender process), time relative to the baseline,
charts, seam length (3D length of the edges whose two faces have different UVs, over the square root of
the surface area; ``tangentkit.unwrapping.seam_length``) and relative to the baseline, atlas size,
utilization (total UV area over the atlas area, padding not counted) and relative to the baseline, area
and angle stretch (as defined in ``tangentkit.UnwrapResult``).

Blender's charts come packed by Blender (margin 0.004) into its own [0, 1] square; the row
"Blender packed" packs those same charts with ``tangentkit.unwrap(keep_uvs=True)`` (xatlas's packer,
preset "quality": its longest density search) into exactly resolution x resolution at the same padding, so
its utilization compares with the presets' like for like; its time is Blender's alone (the packing is not
counted). When Blender's charts cannot fit at that padding, the row says "no fit" (utilization 0, charts -1). The last lines say on which meshes the targets of issue 13 are met: ``balanced`` (the default)
at most 1.1x the seam length, at least 0.95x the utilization and at most 0.5x the time of xatlas's
defaults; ``fast`` at most 3x Smart UV Project's time, no more seam length and at least its packed
utilization.

Note: given a resolution but no texel density, xatlas estimates a density and grows the atlas past the
resolution (the "atlas" column), so its utilization is of a larger atlas than asked for; tangentkit always
returns exactly resolution x resolution. xatlas's tolerances are absolute, so its defaults give different
charts for the same mesh in other units; "xatlas same input" runs them on the positions tangentkit.unwrap
hands xatlas (centred, in units of the median edge length).

Meshes: a bumpy blob and a bumpy torus (benchmarks/_organic.py); a scan-like blob (irregular vertex jitter
and eight holes); a part with sharp features (a box and a capped cylinder, 90-degree edges); and Blender's
Suzanne subdivided (Catmull-Clark, triangulated, levels 0, 2, 3 for the sizes 1000, 10000, 100000) when
Blender is available.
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
from tangentkit.bench.peers import xatlas_pack  # noqa: E402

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
runs = []
for _ in range(request["repeat"]):  # as many runs as the presets get; the first is slower (a cold start)
    start = time.perf_counter()
    bpy.ops.uv.smart_project(island_margin=0.004)
    runs.append(time.perf_counter() - start)
seconds, first = min(runs), runs[0]
bpy.ops.object.mode_set(mode="OBJECT")
uvs = np.zeros((len(faces), 3, 2))
if mesh.uv_layers.active is not None:
    flat = np.zeros(2 * len(mesh.loops))
    mesh.uv_layers.active.data.foreach_get("uv", flat)
    starts = np.array([p.loop_start for p in mesh.polygons])
    uvs = flat.reshape(-1, 2)[starts[:, None] + np.arange(3)]
np.savez(request["output"], positions=positions, faces=faces, seconds=seconds, first=first, uvs=uvs)
"""


def blender(suzanne: int | None = None, mesh: tangentkit.Mesh | None = None, repeat: int = 1):
    """Run the Blender script; return (positions, faces, smart UV project seconds (the fastest of ``repeat`` runs in
    one Blender process), corner UVs (m, 3, 2), the first run's seconds) or None."""
    if not BLENDER:
        return None
    with tempfile.TemporaryDirectory() as folder:
        request = {"suzanne": suzanne, "input": f"{folder}/in.npz", "output": f"{folder}/out.npz", "repeat": int(repeat)}
        if mesh is not None:
            np.savez(request["input"], positions=mesh.positions, faces=mesh.faces)
        script = Path(folder) / "blender_unwrap.py"
        script.write_text(_BLENDER_SCRIPT)
        done = subprocess.run([BLENDER, str(script), json.dumps(request)], capture_output=True, text=True)
        if done.returncode != 0:
            sys.stderr.write(f"Blender failed: {done.stderr.strip().splitlines()[-1:]}\n")
            return None
        with np.load(request["output"]) as data:
            return data["positions"], data["faces"], float(data["seconds"]), data["uvs"], float(data["first"])


def scan(triangles: int, *, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A scan-like surface: a bumpy blob with every vertex jittered (irregular triangles) and eight holes."""
    positions, faces = _organic.blob(triangles, seed=seed)
    rng = np.random.default_rng(seed)
    edge = np.median(np.linalg.norm(positions[faces[:, 1]] - positions[faces[:, 0]], axis=1))
    positions = positions + rng.normal(0.0, 0.1 * edge, positions.shape)
    centroids = positions[faces].mean(axis=1)
    keep = np.ones(len(faces), dtype=bool)
    for center in centroids[rng.choice(len(faces), 8, replace=False)]:
        keep &= np.linalg.norm(centroids - center, axis=1) > 0.15
    return positions, faces[keep]


def sharp(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A part with sharp features: a box (1.3 x 1 x 0.7, a grid on each side) and a capped cylinder beside it."""
    n = max(2, int(round(np.sqrt(triangles / 2 / 12))))
    directions, box_faces = _organic._cube_sphere(n)
    box = directions / np.abs(directions).max(axis=1, keepdims=True) * [1.3, 1.0, 0.7]
    around = max(8, int(round(np.sqrt(triangles / 2))))
    rings = max(2, around // 4)
    angle = np.arange(around) * 2 * np.pi / around
    z = np.linspace(-0.5, 0.5, rings + 1)
    side = np.stack([np.repeat(0.4 * np.cos(angle)[None], rings + 1, 0), np.repeat(0.4 * np.sin(angle)[None], rings + 1, 0),
                     np.repeat(z[:, None], around, 1)], -1).reshape(-1, 3)
    index = np.arange((rings + 1) * around).reshape(rings + 1, around)
    a, b = index[:-1], np.roll(index[:-1], -1, axis=1)
    c, d = np.roll(index[1:], -1, axis=1), index[1:]
    tube = np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], 2).reshape(-1, 3)
    bottom, top = len(side), len(side) + 1
    caps = np.concatenate([np.stack([np.full(around, bottom), np.roll(index[0], -1), index[0]], 1),
                           np.stack([np.full(around, top), index[-1], np.roll(index[-1], -1)], 1)])
    cylinder = np.concatenate([side, [[0, 0, -0.5], [0, 0, 0.5]]]) + [2.2, 0.0, 0.0]
    return np.concatenate([box, cylinder]), np.concatenate([box_faces, np.concatenate([tube, caps]) + len(box)])


def figures(positions, faces, corner_uvs, texels_scale=1.0) -> dict:
    """Seam length, area and angle stretch of a layout given per corner."""
    flat_faces = np.arange(3 * len(faces)).reshape(-1, 3)
    area_stretch, angle_stretch = unwrapping._stretch(positions[faces].reshape(-1, 3), flat_faces, corner_uvs.reshape(-1, 2) * texels_scale)
    return {"seam": unwrapping.seam_length(positions, faces, corner_uvs), "area_stretch": area_stretch, "angle_stretch": angle_stretch}


def xatlas_defaults(mesh: tangentkit.Mesh, resolution: int, padding: int, *, same_input: bool = False) -> dict:
    """The baseline: xatlas's default chart and pack options with only resolution and padding set.

    ``same_input``: give xatlas the positions tangentkit.unwrap gives it (centred, in units of the median
    edge) instead of the mesh's own, so that only the options differ from the presets' runs.
    """
    positions = unwrapping._xatlas_positions(mesh.positions, mesh.faces)[2] if same_input else None
    seconds, atlas, _, _, corner_texels, utilization = xatlas_pack(mesh, resolution, padding, positions)
    return {
        "seconds": seconds,
        "charts": int(atlas.chart_count),
        "atlas": f"{atlas.width}x{atlas.height}" + (f" x{atlas.atlas_count}" if atlas.atlas_count > 1 else ""),
        "utilization": utilization,
        **figures(mesh.positions, mesh.faces, corner_texels),
    }


def preset_row(mesh, preset, resolution, padding) -> dict:
    result = tangentkit.unwrap(mesh, resolution=resolution, padding=padding, preset=preset)
    return {
        "seconds": result.seconds,
        "charts": result.charts,
        "seam": result.seam_length,
        "atlas": f"{resolution}x{resolution}",
        "utilization": result.utilization,
        "area_stretch": result.area_stretch,
        "angle_stretch": result.angle_stretch,
    }


def blender_rows(mesh, corner_uvs, seconds, resolution, padding) -> list:
    """Smart UV Project as Blender packed it, and its charts packed by tangentkit.unwrap(keep_uvs=True)."""
    # one vertex per (input vertex, UV): the charts are the UV-connected pieces
    corners = mesh.faces.reshape(-1)
    flat = corner_uvs.reshape(-1, 2)
    keys = np.concatenate([corners[:, None].astype(np.float64), flat], axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    split = tangentkit.Mesh(mesh.positions[unique[:, 0].astype(np.int64)], inverse.reshape(-1, 3), uvs=unique[:, 1:])
    try:
        packed = tangentkit.unwrap(split, resolution=resolution, padding=padding, keep_uvs=True, preset="quality")
    except tangentkit.OptionError:  # too many charts for this padding: the row says so, utilization 0
        packed = None
    own = {
        "seconds": seconds,
        "charts": packed.charts if packed else -1,  # counted by the pack, which did not fit
        "atlas": "1x1 square",
        "utilization": float(unwrapping._face_areas(corner_uvs).sum()),
        **figures(mesh.positions, mesh.faces, corner_uvs),
    }
    if packed is None:
        repacked = dict(own, atlas="no fit", utilization=0.0)
    else:
        repacked = dict(own, atlas=f"{resolution}x{resolution}", utilization=packed.utilization, seam=packed.seam_length)
    return [("Blender smart UV", own), ("Blender packed", repacked)]


def best_of(repeat: int, run) -> dict:
    rows = [run() for _ in range(repeat)]
    return min(rows, key=lambda row: row["seconds"])


def main() -> None:
    # Suzanne subdivided three times has a few zero-area faces; unwrap handles them, the table need not say so
    warnings.simplefilter("ignore", tangentkit.DegenerateGeometryWarning)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000], help="triangle counts")
    parser.add_argument("--meshes", nargs="+", default=["blob", "torus", "scan", "sharp", "suzanne"], help="which meshes")
    parser.add_argument("--resolution", type=int, default=1024, help="atlas size, texels")
    parser.add_argument("--padding", type=int, default=4, help="chart padding, texels")
    parser.add_argument("--repeat", type=int, default=1, help="runs per row; the fastest is shown")
    parser.add_argument("--skip", nargs="*", default=[], choices=["same-input", "quality"],
                        help="rows to leave out (on 100k triangles each takes minutes)")
    args = parser.parse_args()

    makers = {"blob": _organic.blob, "torus": _organic.bumpy_torus, "scan": scan, "sharp": sharp}
    meshes = []
    suzanne_level = {1000: 0, 10000: 2, 100000: 3}
    for size in args.sizes:
        for name in args.meshes:
            if name in makers:
                meshes.append((name, tangentkit.Mesh(*makers[name](size))))
            elif name == "suzanne" and BLENDER and size in suzanne_level:
                made = blender(suzanne=suzanne_level[size])
                if made:
                    meshes.append(("suzanne", tangentkit.Mesh(made[0], made[1])))
    if not BLENDER:
        print("(Suzanne and Blender's Smart UV Project skipped: set TANGENTKIT_BLENDER_PYTHON to a Python with bpy)")

    import xatlas

    # load the charting kernels from numba's cache before anything is timed (a process pays this once)
    tangentkit.unwrap(tangentkit.Mesh(*_organic.blob(200)), resolution=64, padding=1)
    print(f"resolution {args.resolution}, padding {args.padding}, xatlas {xatlas.__version__}, {time.strftime('%Y-%m-%d %H:%M')}")
    header = (
        f"{'mesh':8s} {'triangles':>9s} {'method':17s} {'seconds':>8s} {'x time':>7s} {'charts':>6s} {'seam':>6s} {'x seam':>6s} "
        f"{'atlas':>11s} {'util':>6s} {'x util':>6s} {'area str':>8s} {'angle str':>9s}"
    )
    print(header)
    print("-" * len(header))
    verdicts = []
    for name, mesh in meshes:
        base = best_of(args.repeat, lambda: xatlas_defaults(mesh, args.resolution, args.padding))
        rows = [("xatlas defaults", base)]
        if "same-input" not in args.skip:
            rows.append(("xatlas same input", best_of(args.repeat, lambda: xatlas_defaults(mesh, args.resolution, args.padding, same_input=True))))
        for preset in unwrapping.PRESETS:
            if preset in args.skip:
                continue
            rows.append((f"unwrap {preset}", best_of(args.repeat, lambda: preset_row(mesh, preset, args.resolution, args.padding))))
        smart = blender(mesh=mesh, repeat=args.repeat) if BLENDER else None
        if smart:
            rows += blender_rows(mesh, smart[3], smart[2], args.resolution, args.padding)
            blender_first = smart[4]
        for label, row in rows:
            print(
                f"{name:8s} {mesh.n_faces:9d} {label:17s} {row['seconds']:8.4f} {row['seconds'] / base['seconds']:7.2f} "
                f"{row['charts']:6d} {row['seam']:6.2f} {row['seam'] / base['seam']:6.2f} {row['atlas']:>11s} {100 * row['utilization']:5.1f}% "
                f"{row['utilization'] / base['utilization']:6.2f} {row['area_stretch']:8.3f} {row['angle_stretch']:9.3f}"
            )
        table = dict(rows)
        default, fast = table["unwrap balanced"], table["unwrap fast"]
        # the same seam edges summed over other vertex splits differ in the last bits: 1e-9 relative is equal
        balanced_ok = default["seam"] <= 1.1 * base["seam"] * (1 + 1e-9) and default["utilization"] >= 0.95 * base["utilization"] and default["seconds"] <= 0.5 * base["seconds"]
        like = table.get("unwrap quality")
        like_ok = None if like is None else default["utilization"] >= 0.95 * like["utilization"]
        fast_ok = first_ok = None
        if "Blender packed" in table:
            peer = table["Blender packed"]
            same = fast["seam"] <= peer["seam"] * (1 + 1e-9) and fast["utilization"] >= peer["utilization"]
            fast_ok = fast["seconds"] <= 3 * peer["seconds"] and same
            first_ok = fast["seconds"] <= 3 * blender_first and same
            print(f"{'':8s} {'':9s} {'(Blender first)':17s} {blender_first:8.4f} {blender_first / base['seconds']:7.2f}")
        verdicts.append((f"{name} {mesh.n_faces}", balanced_ok, fast_ok, like_ok, first_ok))
        sys.stdout.flush()
    print()
    print("targets (issue 13, unrounded; seams equal to 1e-9 relative count as equal):")
    for label, index in (("balanced: seam <= 1.1x, util >= 0.95x, time <= 0.5x of xatlas defaults", 1),
                         ("fast: time <= 3x, seam <= 1x, util >= 1x of Blender smart UV packed", 2),
                         ("fast, timed against Blender's first run in its process (as before 2026-12-17 18:15)", 4),
                         ("balanced: util >= 0.95x of unwrap quality (xatlas's charts in exactly resolution x resolution)", 3)):
        judged = [v for v in verdicts if v[index] is not None]
        missed = [v[0] for v in judged if not v[index]]
        print(f"  {label}: met on {len(judged) - len(missed)} of {len(judged)}" + (f"; missed: {', '.join(missed)}" if missed else ""))


if __name__ == "__main__":
    main()
