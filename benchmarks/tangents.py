"""Time tangentkit's tangent methods against Blender's ``Mesh.calc_tangents`` on subdivided Suzanne.

Usage: ``PYTHONPATH=src python benchmarks/tangents.py [--levels 0,2,3,5] [--repeats 3]``

Blender (bpy 4.5, its own interpreter: ``$TANGENTKIT_BLENDER_PYTHON``, default
``/tmp/bpyvenv/bin/python``) makes Suzanne with UVs, subdivides it (Catmull-Clark, ``level`` times),
triangulates it, shades it smooth, times ``calc_tangents()`` alone and exports the per-corner positions,
normals, UVs and its tangents. tangentkit then runs on exactly those arrays: ``mikktspace`` and
``lengyel`` on the indexed mesh (corners welded where position, normal and UV are identical, as an
engine's index buffer has them; the welding is not timed) and ``mikktspace`` on the unindexed corners.
Every time is the best of ``--repeats`` runs of the public call, validation included, interleaved
with as many Blender processes (each times one ``calc_tangents()`` call on a freshly made mesh), so both
sides see the same machine; "faults" are the minor page faults of one indexed mikktspace call (fresh
memory the call touches). "max |diff|" compares our mikktspace with Blender's
tangents per component; "w differ" counts corners whose sign differs.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import tangentkit as tk

HERE = Path(__file__).parent
BLENDER = os.environ.get("TANGENTKIT_BLENDER_PYTHON", "/tmp/bpyvenv/bin/python")


def best_of(repeats, function, *args, **kwargs):
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, result


def suzanne(level, repeats, folder):
    """Blender's Suzanne at a subdivision level: per-corner arrays and Blender's tangents and time."""
    out = Path(folder) / f"suzanne_{level}.npz"
    subprocess.run([BLENDER, str(HERE / "_blender_suzanne.py"), str(level), str(out), str(repeats)], check=True, capture_output=True)
    with np.load(out) as data:
        return {key: data[key] for key in data.files}


def faults_of(function, *args):
    import resource

    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    function(*args)
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--levels", default="0,2,3,5", help="Suzanne subdivision levels (968 triangles times 4 per level)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per timing, interleaved with Blender's; the best is reported")
    args = parser.parse_args(argv)
    if not Path(BLENDER).exists():
        sys.exit(f"Blender's Python not found at {BLENDER} (set TANGENTKIT_BLENDER_PYTHON): this benchmark needs it to make Suzanne")
    warnings.simplefilter("ignore", tk.DegenerateGeometryWarning)
    tk.corner_tangents(np.eye(3), [[0, 0, 1]] * 3, [[0, 0], [1, 0], [0, 1]])  # compile / load the kernels
    tk.corner_tangents(np.eye(3), [[0, 0, 1]] * 3, [[0, 0], [1, 0], [0, 1]], method="lengyel")
    print(f"tangentkit {tk.__version__}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M')}")
    print()
    print("| triangles | Blender calc_tangents | mikktspace indexed | ratio | mikktspace unindexed | lengyel indexed | faults | max \\|diff\\| vs Blender | w differ |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    with tempfile.TemporaryDirectory() as folder:
        for level in (int(level) for level in args.levels.split(",")):
            data = suzanne(level, 1, folder)
            positions, normals, uvs = (data[key].astype(np.float64) for key in ("positions", "normals", "uvs"))
            corners = positions.shape[0]
            unwelded = tk.Mesh(positions, np.arange(corners).reshape(-1, 3), normals=normals, uvs=uvs)
            mesh = tk.weld(unwelded)
            indexed_args = (mesh.positions, mesh.normals, mesh.uvs, mesh.faces)
            blender = indexed = unindexed = lengyel = float("inf")
            for _ in range(args.repeats):  # interleaved: a Blender process, then our calls
                blender = min(blender, float(suzanne(level, 1, folder)["seconds"]))
                seconds, ours = best_of(1, tk.corner_tangents, *indexed_args)
                indexed = min(indexed, seconds)
                unindexed = min(unindexed, best_of(1, tk.corner_tangents, positions, normals, uvs)[0])
                lengyel = min(lengyel, best_of(1, tk.corner_tangents, *indexed_args, method="lengyel")[0])
            faults = faults_of(tk.corner_tangents, *indexed_args)
            reference = data["tangents"].astype(np.float64)
            diff = np.abs(ours[:, :3] - reference[:, :3]).max()
            w_differ = int((ours[:, 3] != reference[:, 3]).sum())
            print(
                f"| {corners // 3:,} | {blender:.3f} s | {indexed:.3f} s | {indexed / blender:.2f} | {unindexed:.3f} s | {lengyel:.3f} s | {faults:,} | {diff:.1e} | {w_differ} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
