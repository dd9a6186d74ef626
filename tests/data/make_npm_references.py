"""Make extra MikkTSpace reference meshes with the npm package ``mikktspace`` 1.1.1 (offline, once).

Run: ``python tests/data/make_npm_references.py [NAME ...]`` (needs node and the package; the folder holding
``node_modules/mikktspace`` is ``$TANGENTKIT_NPM_MODULES``, default ``/tmp/npmtools/node_modules``).
Writes ``npm_<name>.npz`` beside this script in the format of the shared reference data: float32
``positions (3m, 3)``, ``normals (3m, 3)``, ``uvs (3m, 2)``, ``tangents (3m, 4)``, unindexed (face k is
rows 3k .. 3k+2). The package (a port of mikktspace.c to Rust/WebAssembly) takes unindexed triangles.
The tests never run this script; they read the committed .npz files.
"""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
MODULES = Path(os.environ.get("TANGENTKIT_NPM_MODULES", "/tmp/npmtools/node_modules"))

NODE = """
const { generateTangents } = require(process.argv[2]);
const fs = require('fs');
const read = (name) => new Float32Array(new Uint8Array(fs.readFileSync(name)).buffer);
const dir = process.argv[3];
const out = generateTangents(read(dir + '/p.bin'), read(dir + '/n.bin'), read(dir + '/t.bin'));
fs.writeFileSync(dir + '/out.bin', Buffer.from(out.buffer));
"""


def npm_tangents(positions, normals, uvs):
    with tempfile.TemporaryDirectory() as folder:
        for name, array in (("p", positions), ("n", normals), ("t", uvs)):
            np.ascontiguousarray(array, dtype="<f4").tofile(f"{folder}/{name}.bin")
        script = Path(folder) / "run.js"
        script.write_text(NODE)
        subprocess.run(["node", str(script), str(MODULES / "mikktspace"), folder], check=True)
        return np.fromfile(f"{folder}/out.bin", dtype="<f4").reshape(-1, 4)


def unit(vectors):
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def grid(segments, rings):
    """Quad grid indices (rings x segments quads) over a (rings + 1) x (segments + 1) vertex lattice."""
    index = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    return index[:-1, :-1].ravel(), index[:-1, 1:].ravel(), index[1:, 1:].ravel(), index[1:, :-1].ravel()


def mirrored_torus():
    """A torus whose u runs 0 -> 1 -> 0 around the axis: the two halves mirror each other in UV."""
    segments, rings, major, minor = 24, 12, 1.0, 0.35
    s, r = np.meshgrid(np.arange(segments + 1) / segments, np.arange(rings + 1) / rings)
    s, r = s.ravel(), r.ravel()
    phi, theta = 2 * np.pi * s, 2 * np.pi * r
    normals = np.column_stack([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)])
    positions = np.column_stack([(major + minor * np.cos(theta)) * np.cos(phi), (major + minor * np.cos(theta)) * np.sin(phi), minor * np.sin(theta)])
    uvs = np.column_stack([1.0 - np.abs(2.0 * s - 1.0), r])  # mirrored about u = 1 at phi = pi
    a, b, c, d = grid(segments, rings)
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return positions, normals, uvs, faces


def split_quads():
    """A bumpy height field of quads, each split along its shorter UV diagonal (MikkTSpace's quad rule), UVs sheared."""
    rng = np.random.default_rng(7)
    segments = rings = 16
    x, y = np.meshgrid(np.linspace(-1, 1, segments + 1), np.linspace(-1, 1, rings + 1))
    x, y = x.ravel(), y.ravel()
    z = 0.2 * np.sin(3 * x) * np.cos(2 * y) + 0.02 * rng.standard_normal(x.size)
    positions = np.column_stack([x, y, z])
    gx, gy = 0.6 * np.cos(3 * x) * np.cos(2 * y), -0.4 * np.sin(3 * x) * np.sin(2 * y)
    normals = unit(np.column_stack([-gx, -gy, np.ones_like(x)]))
    uvs = np.column_stack([0.5 + 0.4 * x + 0.15 * y, 0.5 + 0.3 * y + 0.05 * rng.standard_normal(x.size)])
    a, b, c, d = grid(segments, rings)
    d02 = np.sum((uvs[c] - uvs[a]) ** 2, axis=1)
    d13 = np.sum((uvs[d] - uvs[b]) ** 2, axis=1)
    use02 = d02 < d13
    first = np.where(use02[:, None], np.column_stack([a, b, c]), np.column_stack([a, b, d]))
    second = np.where(use02[:, None], np.column_stack([a, c, d]), np.column_stack([b, c, d]))
    return positions, normals, uvs, np.concatenate([first, second])


def shared_positions():
    """A noisy sphere-like blob where every face is its own UV island: many corners share a position but not a UV.

    Half the faces share UVs with a neighbour (so welding across faces matters), a few have zero UV area.
    """
    rng = np.random.default_rng(11)
    segments, rings = 16, 10
    s, r = np.meshgrid(np.arange(segments) / segments, np.arange(1, rings) / rings)
    phi, theta = 2 * np.pi * s.ravel(), np.pi * r.ravel()
    normals = np.column_stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), -np.cos(theta)])
    positions = normals * (1.0 + 0.05 * rng.standard_normal((normals.shape[0], 1)))
    index = np.arange(normals.shape[0]).reshape(rings - 1, segments)
    a, b = index[:-1, :].ravel(), np.roll(index[:-1, :], -1, axis=1).ravel()
    c, d = np.roll(index[1:, :], -1, axis=1).ravel(), index[1:, :].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    corner_uvs = np.column_stack([s.ravel(), r.ravel()])[faces.reshape(-1)]
    islands = rng.random(faces.shape[0]) < 0.5  # these faces get their own jittered, possibly mirrored UVs
    jitter = np.repeat(islands, 3)[:, None] * 0.01 * rng.standard_normal(corner_uvs.shape)
    corner_uvs = corner_uvs + jitter
    mirror = np.repeat(islands & (rng.random(faces.shape[0]) < 0.3), 3)
    corner_uvs[mirror, 0] = 1.0 - corner_uvs[mirror, 0]
    flat = np.flatnonzero(rng.random(faces.shape[0]) < 0.03)
    for face in flat:
        corner_uvs[3 * face + 2] = 0.5 * (corner_uvs[3 * face] + corner_uvs[3 * face + 1])  # zero UV area
    corners = faces.reshape(-1)
    return positions[corners], normals[corners], corner_uvs


def zero_normals():
    """The mirrored torus with the normals of some vertices exactly zero (the reference projects nothing
    out of their tangents): whole fans, vertices on the mirror seam and on the UV border among them."""
    positions, normals, uvs, faces = mirrored_torus()
    rng = np.random.default_rng(5)
    zero = rng.random(positions.shape[0]) < 0.08
    zero[[0, 12, 30, 37, 162]] = True  # a UV-border corner, the mirror seam (u = 1), interior vertices
    normals = normals.copy()
    normals[zero] = 0.0
    return positions, normals, uvs, faces


def main(names=None):
    cases = {"mirrored_torus": mirrored_torus(), "split_quads": split_quads(), "zero_normals": zero_normals()}
    made = {}
    for name, (positions, normals, uvs, faces) in cases.items():
        corners = faces.reshape(-1)
        made[name] = positions[corners], normals[corners], uvs[corners]
    made["shared_positions"] = shared_positions()
    for name, (positions, normals, uvs) in made.items():
        if names and name not in names:
            continue
        positions, normals, uvs = (np.asarray(a, dtype=np.float32) for a in (positions, normals, uvs))
        tangents = npm_tangents(positions, normals, uvs)
        np.savez_compressed(HERE / f"npm_{name}.npz", positions=positions, normals=normals, uvs=uvs, tangents=tangents)
        print(f"npm_{name}.npz: {positions.shape[0] // 3} triangles, w = -1 at {int((tangents[:, 3] < 0).sum())} corners")
    print(json.dumps({"generator": "mikktspace@1.1.1 (npm)"}))


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])  # names of the cases to make (default: all)
