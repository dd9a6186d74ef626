"""corner_tangents / vertex_tangents / weld: reference MikkTSpace data, extremes, properties, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import tangentkit as tk
from conftest import DATA, load_reference

REFERENCES = sorted(path.stem for path in DATA.glob("*.npz"))
DEGENERATE_REFERENCES = {"uv_sphere", "degenerate", "npm_degenerate_quads"}


def reference_tangents(name):
    data = load_reference(name)
    if name in DEGENERATE_REFERENCES:
        with pytest.warns(tk.DegenerateGeometryWarning):
            out = tk.corner_tangents(data["positions"], data["normals"], data["uvs"])
    else:
        out = tk.corner_tangents(data["positions"], data["normals"], data["uvs"])
    return data, out


@pytest.mark.parametrize("name", REFERENCES)
def test_mikktspace_matches_the_reference(name):
    data, out = reference_tangents(name)
    reference = data["tangents"].astype(np.float64)
    assert out.shape == reference.shape
    assert np.abs(out[:, :3] - reference[:, :3]).max() <= 1e-4
    assert np.array_equal(out[:, 3], reference[:, 3])
