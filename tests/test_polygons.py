"""Polygons of more than four corners, as the OBJ and PLY readers fill them: every triangle inside the
polygon, facing its way, covering it once (closed-form areas), whatever corner the file starts at."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import tangentkit as tk


def _obj(path, points, order):
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in points] + ["f " + " ".join(str(i + 1) for i in order)]
    path.write_text("\n".join(lines) + "\n")


def _ply(path, points, order):
    header = ["ply", "format ascii 1.0", f"element vertex {len(points)}", "property double x", "property double y",
              "property double z", "element face 1", "property list uchar int vertex_indices", "end_header"]
    rows = [f"{float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in points] + [" ".join(map(str, [len(order), *order]))]
    path.write_text("\n".join(header + rows) + "\n")


def _signed_areas(mesh, normal):
    p = mesh.positions[mesh.faces]
    return 0.5 * np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) @ normal


def _shoelace(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _star(points=7, inner=0.35):
    angle = np.pi * np.arange(2 * points) / points
    radius = np.where(np.arange(2 * points) % 2 == 0, 1.0, inner)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


L_SHAPE = np.array([[2, 0], [2, 1], [1, 1], [1, 2], [0, 2], [0, 0]], dtype=float)  # area 3
POLYGONS = {
    "L": L_SHAPE,
    "star": _star(),  # 14 corners, 7 reflex
    "comb": np.array([[0, 0], [5, 0], [5, 3], [4, 3], [4, 1], [3, 1], [3, 3], [2, 3], [2, 1], [1, 1], [1, 3], [0, 3]], float),
    "L with a corner on a straight edge": np.array([[2, 0], [2, 1], [1.5, 1], [1, 1], [1, 2], [0, 2], [0, 0], [1, 0]], float),
}


@pytest.mark.parametrize("writer", [_obj, _ply], ids=["obj", "ply"])
@pytest.mark.parametrize("name", POLYGONS)
@pytest.mark.parametrize("reverse", [False, True], ids=["ccw", "cw"])
def test_a_concave_polygon_is_covered_once_from_every_starting_corner(tmp_path, writer, name, reverse):
    xy = POLYGONS[name]
    # in a tilted plane, so that the reader must find the plane itself
    tilt = np.linalg.qr(np.array([[1.0, 0.2, 0.4], [0.3, 1.0, -0.5], [-0.2, 0.6, 1.0]]))[0]
    points = np.column_stack([xy, np.zeros(len(xy))]) @ tilt.T + [3.0, -1.0, 2.0]
    normal = tilt[:, 2] * (-1 if reverse else 1)
    area = abs(_shoelace(xy))
    for start in range(len(xy)):
        order = np.roll(np.arange(len(xy)), -start)
        order = order[::-1] if reverse else order
        path = tmp_path / f"polygon{start}{'.obj' if writer is _obj else '.ply'}"
        writer(path, points, order)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a simple polygon is not degenerate
            mesh = tk.load(path)
        areas = _signed_areas(mesh, normal)
        assert len(areas) == len(xy) - 2
        assert (areas >= -1e-12).all(), (start, areas)  # no triangle turned over (outside the polygon)
        assert np.isclose(areas.sum(), area, rtol=1e-12), (start, areas.sum(), area)  # covered exactly once


def test_a_convex_polygon_stays_a_fan_from_its_first_corner(tmp_path):
    angle = 2 * np.pi * np.arange(7) / 7
    points = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(7)])
    _obj(tmp_path / "heptagon.obj", points, np.arange(7))
    mesh = tk.load(tmp_path / "heptagon.obj")
    fan = [[0, k, k + 1] for k in range(1, 6)]
    assert np.array_equal(mesh.positions[mesh.faces], points[np.array(fan)])


def test_a_self_intersecting_polygon_is_a_fan_counted_in_one_warning(tmp_path):
    # a pentagram drawn as one closed line through its five tips: every corner turns the same way but
    # the edges cross, and no ear can be cut without containing another corner
    angle = np.pi / 2 + 4 * np.pi * np.arange(5) / 5
    points = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(5)])
    bowtie = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0], [1, -1, 0], [1, 2, 0]], float)
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in np.vstack([points, bowtie])]
    lines += ["f 1 2 3 4 5", "f 6 7 9 8 10 11"]
    (tmp_path / "crossing.obj").write_text("\n".join(lines) + "\n")
    with pytest.warns(tk.DegenerateGeometryWarning) as caught:
        mesh = tk.load(tmp_path / "crossing.obj")
    assert len(caught) == 1
    assert mesh.n_faces == 3 + 4
