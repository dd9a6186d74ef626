"""The examples run end to end on the data they generate (STYLE: CI runs them)."""

import subprocess
import sys
from pathlib import Path

import numpy as np

import tangentkit as tk

ROOT = Path(__file__).resolve().parents[1]


def test_demo_bake_example_writes_a_map_that_decodes_to_the_analytic_normals(tmp_path):
    run = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "demo_bake.py"), str(tmp_path), "32"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    image = tk.read_image(tmp_path / "normal_map.png")
    assert image.shape == (32, 32, 3)
    covered = tk.read_image(tmp_path / "miss_mask.png")[..., 0] == 0
    # a tangent-space map of bumps on a torus: blue-dominant, unit vectors once decoded
    decoded = 2.0 * image[covered] - 1.0
    assert np.allclose(np.linalg.norm(decoded, axis=1), 1.0, atol=0.01)
    assert decoded[:, 2].min() > 0.5
    glb = tk.load(tmp_path / "torus.glb")
    assert glb.tangents is not None and glb.uvs is not None
    assert "decoded against the analytic normals" in run.stdout
