"""The baker's accuracy against closed forms: the normal map's precision chain and AO near edges."""

import numpy as np
import pytest

import tangentkit as tk
from shading_meshes import merged, quad
from tangentkit.bake import ray_directions
from tangentkit.scenes import sample_bilinear
from tangentkit.tangentspace import decode_normals, encode_at, from_rgb, interpolate_frames


def angles(a, b):
    """Degrees between the rows of a and b."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("kj,kj->k", a, b)))


# ----------------------------------------------------------------------------------------------------
# a bumped sphere with closed-form normals: r(u) = 1 + A sum_i sin(k_i . u + c_i) over unit directions u

WAVES = np.array([[4.0, 1.0, -2.0], [-1.0, 3.5, 2.5], [2.0, -3.0, 3.0]])
PHASES = np.array([0.3, 1.7, 4.1])
AMPLITUDE = 0.01


def radius(u):
    return 1.0 + AMPLITUDE * np.sin(u @ WAVES.T + PHASES).sum(axis=1)


def true_normals(points):
    """The bumped sphere's exact normal at points on it: for p = r(u) u, n ~ u - grad_S r / r."""
    u = points / np.linalg.norm(points, axis=1, keepdims=True)
    gradient = AMPLITUDE * np.cos(u @ WAVES.T + PHASES) @ WAVES
    tangential = gradient - np.einsum("kj,kj->k", gradient, u)[:, None] * u
    n = u - tangential / radius(u)[:, None]
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def bumped_sphere(segments, rings, offset):
    sphere = tk.uv_sphere(1.0, segments=segments, rings=rings)
    unit = sphere.positions / np.linalg.norm(sphere.positions, axis=1, keepdims=True)
    points = unit * radius(unit)[:, None]
    return sphere.replace(positions=points + offset, normals=true_normals(points))


@pytest.fixture(scope="module")
def far_sphere():
    """The bumped sphere 1000 radii from the origin (float32 keeps 1e-4 of a radius there, in world
    coordinates), baked at 128 onto a 24 x 12 UV sphere."""
    offset = np.array([1000.0, -700.0, 300.0])
    high = bumped_sphere(192, 96, offset)
    low = tk.uv_sphere(1.0, segments=24, rings=12)
    low = low.replace(positions=low.positions + offset)
    result = tk.bake_normal_map(high, low, size=128, front=0.05, rear=0.05)
    return high, low, offset, result


def test_the_normal_map_is_its_ray_model_evaluated_in_float64(far_sphere):
    """Every texel equals the ray model recomputed here in float64 (the ray, its exact intersection with
    the high triangle Embree reported, the interpolated high normal, the inverse-frame encode): what
    float32 in Embree's unit box, its barycentrics and the float32 image add is far below the map's own
    error (16-bit quantization alone is 1e-3 degrees)."""
    high, low, offset, result = far_sphere
    raster = tk.rasterize_uv(low.uvs, low.faces, 128, 128)
    keep = ~raster.conservative
    texels, triangles, weights = raster.texels[keep], raster.triangles[keep], raster.barycentrics[keep]
    corners = low.faces[triangles]
    points = np.einsum("kc,kcj->kj", weights, low.positions[corners])
    directions = np.einsum("kc,kcj->kj", weights, ray_directions(low, low.normals)[corners])
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    origins = points + result.front * directions
    hits = tk.RayCaster(high).first_hit(origins, -directions, max_distance=result.front + result.rear)
    assert hits.hit.all()
    a, b, c = (high.positions[high.faces[hits.triangles, i]] for i in range(3))
    # Moller-Trumbore in float64 against the reported triangle
    e1, e2 = b - a, c - a
    p = np.cross(-directions, e2)
    det = np.einsum("kj,kj->k", e1, p)
    s = origins - a
    u = np.einsum("kj,kj->k", s, p) / det
    v = np.einsum("kj,kj->k", -directions, np.cross(s, e1)) / det
    exact = np.column_stack([1 - u - v, u, v])
    normals = np.einsum("kc,kcj->kj", exact, high.normals[high.faces[hits.triangles]])
    expected, _ = encode_at(normals, result.tangents, low.corners("normals"), triangles, weights)
    stored = 2.0 * result.image.reshape(-1, 3)[texels].astype(np.float64) - 1.0
    error = angles(stored, expected)
    assert error.max() < 2e-4, error.max()  # degrees; float32 storage alone is ~1e-5


def test_the_decoded_map_is_as_close_to_the_closed_form_as_the_high_mesh_is(far_sphere):
    """Decoded as a MikkTSpace renderer does (bilinear lookup, interpolated frames), the map's error
    against the closed form is the high mesh's own interpolation error plus the bilinear reconstruction
    error of the texels, and no tail beyond: each is measured here on the same points."""
    high, low, offset, result = far_sphere
    rng = np.random.default_rng(3)
    raster = tk.rasterize_uv(low.uvs, low.faces, 128, 128)
    interior = raster.triangles[~raster.conservative]
    triangles = rng.choice(np.unique(interior), 40000)
    weights = rng.dirichlet([4, 4, 4], 40000)  # away from the chart borders
    corners = low.faces[triangles]
    points = np.einsum("kc,kcj->kj", weights, low.positions[corners])
    uv = np.einsum("kc,kcj->kj", weights, low.uvs[corners])
    normal = np.einsum("kc,kcj->kj", weights, low.normals[corners])
    hits = tk.RayCaster(high).nearest_hit(points, normal / np.linalg.norm(normal, axis=1, keepdims=True))
    assert hits.hit.all()
    on_high = np.einsum("kc,kcj->kj", hits.barycentrics, high.positions[high.faces[hits.triangles]])
    truth = true_normals(on_high - offset)
    interpolated = np.einsum("kc,kcj->kj", hits.barycentrics, high.normals[high.faces[hits.triangles]])
    frames = interpolate_frames(result.tangents, low.corners("normals"), triangles, weights)
    decoded = decode_normals(from_rgb(sample_bilinear(result.image, uv)), frames)
    own = angles(interpolated / np.linalg.norm(interpolated, axis=1, keepdims=True), truth)
    error = angles(decoded, truth)
    # the bilinear reconstruction error of a field sampled at 128 texels: h^2 / 8 |n''| with the
    # bumps' |n''| <= A |k|^3 ~ 1.4 rad per unit^2 and h = 2 pi / 128: about 0.02 degrees at most
    assert np.percentile(error, 99) < np.percentile(own, 99) + 0.03, (np.percentile(error, 99), np.percentile(own, 99))
    assert error.mean() < own.mean() + 0.01, (error.mean(), own.mean())


def test_a_16_bit_file_moves_a_decoded_normal_by_at_most_half_a_step(far_sphere, tmp_path):
    """16-bit PNG (OpenImageIO): each channel rounds to the nearest of 65536 levels, so a stored unit
    coefficient vector moves by at most sqrt(3) / 65535 and its direction by no more (in radians)."""
    _, _, _, result = far_sphere
    tk.write_image(tmp_path / "map.png", result.image)
    read = tk.read_image(tmp_path / "map.png")[..., :3].astype(np.float64)
    assert np.abs(read - result.image).max() <= 0.5 / 65535 + 1e-7
    baked = 2.0 * result.image[result.mask].astype(np.float64) - 1.0
    again = 2.0 * read[result.mask] - 1.0
    assert np.radians(angles(baked, again).max()) <= np.sqrt(3) / 65535


# ----------------------------------------------------------------------------------------------------
# AO next to edges


def cube(smooth: bool):
    """The cube [-1, 1]^3 as six 4 x 4 grids; ``smooth``: every vertex's normal the mean of the normals of
    the faces at its position (edges and corners lean 45 and 55 degrees past their faces)."""
    sides = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = side
            u, v = np.eye(3)[(axis + 1) % 3] * 2, np.eye(3)[(axis + 2) % 3] * 2
            if side < 0:
                u, v = v, u
            corner = -np.ones(3)
            corner[axis] = side
            sides.append(quad(corner, u, v, normal, cells=4))
    mesh = merged(*sides)
    if smooth:
        normals = np.where(np.isclose(np.abs(mesh.positions), 1.0), np.sign(mesh.positions), 0.0)
        mesh = mesh.replace(normals=normals / np.linalg.norm(normals, axis=1, keepdims=True))
    return mesh


@pytest.mark.parametrize("smooth", [False, True])
def test_ao_right_up_to_a_convex_edge_of_a_cube_is_exactly_one(smooth):
    """A strip of the top face 0.01 wide along its edge x = 1: the cube is convex, so every ray leaves it
    (rays start off the hit face's own plane and never below it, whatever the shading normal), at the
    texels nearest the edge too, and in the extension rings past it."""
    high = cube(smooth)
    low = quad([0.99, -0.5, 1.0], [0.01, 0, 0], [0, 1.0, 0], [0, 0, 1])
    result = tk.bake(high, low, maps=("ao",), size=32, rays=128, front=1e-3, rear=1e-3, padding=2)
    assert result.misses == 0
    ao = result.maps["ao"][..., 0]
    assert np.all(ao[result.padded] == 1.0), ao[result.padded].min()


@pytest.mark.parametrize("degrees", [45.0, 90.0, 150.0])
def test_ao_up_to_the_crease_of_a_concave_wedge_has_no_bias_beyond_the_noise(degrees):
    """A wedge of opening angle a (faces 1 x 2), baked on a strip of face A from the crease out to 0.02:
    at distance x from the crease the open directions are those whose angle across the crease stays
    below the one to face B's far rim, phi(x) (a for an unbounded wedge), so AO = (1 - cos phi) / 2.
    Column means over 32 texels of 1024 stratified rays each agree to 0.002 (a binomial standard error
    would be 0.0014-0.0028), also in the column a third of a texel (2e-4) from the crease, where an
    offset of the rays' origins large against that distance would show.
    """
    a = np.radians(degrees)
    face_a = quad([0, 0, -1], [1, 0, 0], [0, 0, 2], [0, 1, 0])
    face_b = quad([0, 0, -1], [np.cos(a), np.sin(a), 0], [0, 0, 2], [np.sin(a), -np.cos(a), 0])
    strip, size, rays = 0.02, 32, 1024
    low = quad([0, 0, -strip / 2], [strip, 0, 0], [0, 0, strip], [0, 1, 0])
    result = tk.bake(merged(face_a, face_b), low, maps=("ao",), size=size, rays=rays, front=1e-3, rear=1e-3, padding=0)
    assert result.misses == 0
    columns = result.maps["ao"][..., 0].mean(axis=0).astype(np.float64)
    x = (np.arange(size) + 0.5) / size * strip
    phi = np.arctan2(np.sin(a), np.cos(a) - x)
    expected = (1 - np.cos(phi)) / 2
    # the faces end at z = +-1: rays from the strip that pass an end first escape; they leave at more than
    # atan(1 / 1) from the cross-section, a cosine-weighted share below 4 x (1 - expected) x 0.0025 here
    ends = 0.01 * (1 - expected)
    error = columns - expected
    assert np.all(error > -0.002), error.min()
    assert np.all(error < 0.002 + ends), error.max()
