"""Bake groups: parts named X_high / X_low bake only against each other (tangentkit.bake, groups=...)."""

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.bake.rays import match_groups


def grid(origin, edge_u, edge_v, uv_origin, uv_size, cells, lift=None):
    """A grid over origin + s edge_u + t edge_v, uvs uv_origin + uv_size (s, t); ``lift(s, t)`` moves it along its normal."""
    s, t = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
    s, t = s.ravel(), t.ravel()
    edge_u, edge_v = np.asarray(edge_u, float), np.asarray(edge_v, float)
    normal = np.cross(edge_u, edge_v)
    normal /= np.linalg.norm(normal)
    positions = np.asarray(origin, float) + s[:, None] * edge_u + t[:, None] * edge_v
    if lift is not None:
        positions = positions + lift(s, t)[:, None] * normal
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + cells + 2]), np.column_stack([a, a + cells + 2, a + cells + 1])])
    uvs = np.asarray(uv_origin, float) + uv_size * np.column_stack([s, t])
    return tk.Mesh(positions, faces, normals=None if lift is not None else np.tile(normal, (len(s), 1)), uvs=uvs)


def joined(meshes, names):
    offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    parts = np.concatenate([np.full(m.n_faces, i) for i, m in enumerate(meshes)])
    normals = None if any(m.normals is None for m in meshes) else np.concatenate([m.normals for m in meshes])
    return tk.Mesh(np.concatenate([m.positions for m in meshes]), faces, normals=normals, uvs=np.concatenate([m.uvs for m in meshes]), parts=parts, part_names=tuple(names))


def bump(s, t):
    return 0.02 + 0.01 * np.sin(6 * s) * np.cos(5 * t)


@pytest.fixture(scope="module")
def pair():
    # A: the unit square at z = 0; B: a square tilted 45 degrees through A's middle (they interpenetrate)
    low_a = grid([0, 0, 0], [1, 0, 0], [0, 1, 0], [0.04, 0.04], 0.4, 4)
    low_b = grid([0.2, 0, -0.3], [0.6, 0, 0.6], [0, 1, 0], [0.56, 0.04], 0.4, 5)  # no vertex on A (5 cells)
    # the high parts: the same squares grown by a tenth on every side, bumped
    high_a = grid([-0.1, -0.1, 0], [1.2, 0, 0], [0, 1.2, 0], [0, 0], 1.0, 48, lift=bump)
    high_b = grid([0.14, -0.1, -0.36], [0.72, 0, 0.72], [0, 1.2, 0], [0, 0], 1.0, 48, lift=bump)
    return low_a, low_b, high_a, high_b


MAPS = ("normal", "height", "position", "id")


def test_two_interpenetrating_parts_bake_as_if_each_were_alone(pair):
    low_a, low_b, high_a, high_b = pair
    high = joined([high_a, high_b], ["A_high", "B_high_1"])
    low = joined([low_a, low_b], ["A_low", "B_low"])
    grouped = tk.bake(high, low, maps=MAPS, size=64, padding=2)
    assert set(grouped.groups) == {"A", "B"}
    for part, low_alone, high_alone, name in ((0, low_a, high_a, "A_high"), (1, low_b, high_b, "B_high_1")):
        # alone: the same part, its own high part (named as in the joined file, so its id colour is the same)
        alone = tk.bake(high_alone.replace(parts=np.zeros(high_alone.n_faces, np.int64), part_names=(name,)), low_alone, maps=MAPS, size=64, padding=2)
        assert grouped.groups["AB"[part]] == pytest.approx((alone.front, alone.rear), rel=1e-12)
        where = alone.padded
        for key in MAPS:
            np.testing.assert_allclose(grouped.maps[key][where], alone.maps[key][where], rtol=0, atol=1e-6, err_msg=f"{key} of part {part}")
        assert np.array_equal(grouped.miss_mask[where], alone.miss_mask[where]) and not grouped.miss_mask[where].any()
    # without groups, A's rays near B meet B's high surface first: the maps differ there
    ungrouped = tk.bake(high, low, maps=MAPS, size=64, padding=2, groups="off")
    assert ungrouped.groups == {}
    differs = np.abs(ungrouped.maps["height"] - grouped.maps["height"])[..., 0] > 1e-3
    assert differs[grouped.mask].mean() > 0.02


def test_parts_outside_every_group_bake_against_everything(pair):
    low_a, low_b, high_a, high_b = pair
    high = joined([high_a, high_b], ["A_high", "B_high"])
    low = joined([low_a, low_b], ["A_low", "plate"])  # B's low part is in no group
    # the same extents for both (measured ones differ: each group measures its own)
    grouped = tk.bake(high, low, maps=("height",), size=64, padding=2, front=0.05, rear=0.02)
    free = tk.bake(high, low, maps=("height",), size=64, padding=2, groups="off", front=0.05, rear=0.02)
    right = np.zeros((64, 64), bool)
    right[:, 32:] = True
    where = grouped.mask & right
    assert where.any() and set(grouped.groups) == {"A", "*"}
    np.testing.assert_allclose(grouped.maps["height"][where], free.maps["height"][where], rtol=0, atol=1e-6)
    # and B's rays do meet A's high part there (it is in the way of some)
    alone = tk.bake(high_b, low_b, maps=("height",), size=64, padding=2, front=0.05, rear=0.02)
    assert (np.abs(alone.maps["height"] - grouped.maps["height"])[where] > 1e-3).any()


def test_names_match_with_numbered_suffixes_and_object_material_parts():
    tri = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    faces = [[0, 1, 2], [0, 2, 3], [1, 2, 3]]
    high = tk.Mesh(tri, faces, parts=[0, 1, 2], part_names=("bolt_high_1", "bolt_high_2/steel", "nut_high"))
    low = tk.Mesh(tri, faces, parts=[0, 1, 2], part_names=("bolt_low/steel", "nut_low_3", "plate"))
    groups = match_groups(high, low)
    assert groups.names == ("bolt", "nut")
    assert groups.high.tolist() == [0, 0, 1] and groups.low.tolist() == [0, 1, -1]
    assert match_groups(tk.Mesh(tri, faces), tk.Mesh(tri, faces)) is None  # no suffixes: no groups


def test_groups_that_match_nothing_say_which_names_were_seen():
    tri = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    high = tk.Mesh(tri, [[0, 1, 2]], parts=[0], part_names=("bolt_high",))
    low = tk.Mesh(tri, [[0, 1, 2]], uvs=[[0, 0], [1, 0], [0, 1]], parts=[0], part_names=("nut_low",))
    with pytest.raises(tk.OptionError, match=r"bake groups match nothing.*high parts \['bolt_high'\], low parts \['nut_low'\]"):
        tk.bake(high, low, size=8)
    tk.bake(high, low, size=8, groups="off", front=0.1, rear=0.1)  # off: no matching, no error
    two = tk.Mesh(tri + [[0, 0, 1]], [[0, 1, 2], [0, 2, 3]], uvs=[[0, 0], [1, 0], [0, 1], [1, 1]], parts=[0, 1], part_names=("bolt_low", "nut_low"))
    with pytest.raises(tk.OptionError, match=r"bake group 'nut' has a low part but no nut_high part"):
        tk.bake(high, two, size=8)
    with pytest.raises(tk.OptionError, match=r"groups must be 'on' or 'off', got 'yes'"):
        tk.bake(high, low, size=8, groups="yes")
