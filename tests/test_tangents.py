"""corner_tangents / vertex_tangents / weld / the tangents CLI.

Reference MikkTSpace data (tests/data/*.npz: the shared reference set and three meshes made by
tests/data/make_npm_references.py with the npm port), extremes of scale and position, degenerate
geometry, properties that every method must have, and one test per validation branch.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tangentkit as tk
from conftest import DATA, load_reference

REFERENCES = sorted(path.stem for path in DATA.glob("*.npz"))
# meshes whose reference output involves degenerate geometry, and what the call's one warning says
DEGENERATE_REFERENCES = {
    "uv_sphere": "zero area, zero UV area or repeated corners",
    "degenerate": "zero area, zero UV area or repeated corners",
    "npm_shared_positions": "zero area, zero UV area or repeated corners",
    "npm_zero_normals": "^209 corners with a zero normal: nothing is projected",
    "blender_suzanne_fin": "; 2 corners with a zero normal: nothing is projected",
}
METHODS = ("mikktspace", "lengyel", "analytic")


def tangents(positions, normals, uvs, faces=None, **options):
    """corner_tangents, tolerating (only) the degenerate-geometry warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tk.DegenerateGeometryWarning)
        return tk.corner_tangents(positions, normals, uvs, faces, **options)


def reference_tangents(name):
    data = load_reference(name)
    if name in DEGENERATE_REFERENCES:
        with pytest.warns(tk.DegenerateGeometryWarning, match=DEGENERATE_REFERENCES[name]):
            out = tk.corner_tangents(data["positions"], data["normals"], data["uvs"])
    else:
        out = tk.corner_tangents(data["positions"], data["normals"], data["uvs"])
    return data, out


def frames_of(mesh, method="mikktspace", surface=None, faces=None):
    return tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces if faces is None else faces, method=method, surface=surface)


def noisy_torus(seed=0, segments=24, rings=12, noise=0.01):
    """A torus with jittered positions (normals and UVs of the exact surface): every triangle is healthy."""
    mesh = tk.torus(segments=segments, rings=rings)
    rng = np.random.default_rng(seed)
    positions = mesh.positions + noise * rng.standard_normal(mesh.positions.shape)
    # keep the split seam vertices coincident, as a real mesh has them
    first = np.unique(mesh.positions.round(12), axis=0, return_inverse=True)[1].reshape(-1)
    positions = positions[np.unique(first, return_index=True)[1]][first]
    return mesh.replace(positions=positions)


SURFACE_CASES = {
    "torus": (tk.Torus(), lambda: tk.torus(segments=24, rings=12)),
    "cylinder": (tk.Cylinder(), lambda: tk.cylinder(segments=16, rings=3)),
    "plane": (tk.Plane(2.0, 1.0), lambda: tk.plane(2.0, 1.0, segments=4, rings=3)),
    "uv_sphere": (tk.UVSphere(), lambda: tk.uv_sphere(segments=16, rings=8)),
}


def surface_and_mesh(method, name="torus", noisy=False):
    surface, make = SURFACE_CASES[name]
    mesh = noisy_torus() if noisy and name == "torus" and method != "analytic" else make()
    return (surface if method == "analytic" else None), mesh


# ----------------------------------------------------------------------------------------------------
# the reference


@pytest.mark.parametrize("name", REFERENCES)
def test_mikktspace_matches_the_reference(name):
    data, out = reference_tangents(name)
    reference = data["tangents"].astype(np.float64)
    assert out.shape == reference.shape
    assert np.abs(out[:, :3] - reference[:, :3]).max() <= 1e-4
    assert np.array_equal(out[:, 3], reference[:, 3])


@pytest.mark.parametrize("name", ["grid_mirrored", "npm_mirrored_torus", "cube_seams"])
def test_indexed_reference_input_gives_the_reference(name):
    """The same corners through an index (the welded vertices) give the same frames."""
    data = load_reference(name)
    rows = np.column_stack([data["positions"], data["normals"], data["uvs"]])
    unique, faces = np.unique(rows, axis=0, return_inverse=True)
    out = tk.corner_tangents(unique[:, :3], unique[:, 3:6], unique[:, 6:], faces.reshape(-1, 3))
    assert np.abs(out[:, :3] - data["tangents"][:, :3]).max() <= 1e-4
    assert np.array_equal(out[:, 3], data["tangents"][:, 3])


def test_known_quad_and_its_mirror():
    positions = [[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]]
    normals = [[0, 0, 1]] * 4
    faces = [[0, 1, 2], [0, 2, 3]]
    for method in ("mikktspace", "lengyel"):
        out = tk.corner_tangents(positions, normals, [[0, 0], [1, 0], [1, 1], [0, 1]], faces, method=method)
        assert np.allclose(out, [[1, 0, 0, 1]] * 6)
        mirrored = tk.corner_tangents(positions, normals, [[1, 0], [0, 0], [0, 1], [1, 1]], faces, method=method)
        assert np.allclose(mirrored, [[-1, 0, 0, -1]] * 6)


def test_mirrored_uvs_split_the_shared_vertex():
    """A vertex shared by a face and its UV mirror gets two frames with opposite w (the 4-rule split)."""
    positions = [[-1, 0, 0], [0, 0, 0], [0, 1, 0], [1, 0, 0]]
    uvs = [[0, 0], [1, 0], [1, 1], [0, 0]]  # the right face mirrors the left one about x = 0
    out = tk.corner_tangents(positions, [[0, 0, 1]] * 4, uvs, [[0, 1, 2], [1, 3, 2]])
    assert np.allclose(out[:3], [[1, 0, 0, 1]] * 3)
    assert np.allclose(out[3:], [[-1, 0, 0, -1]] * 3)


# ----------------------------------------------------------------------------------------------------
# extremes of scale and position


EXTREMES = [
    pytest.param(lambda p: p * 2.0**-30, id="scale 2^-30"),
    pytest.param(lambda p: p * 2.0**30, id="scale 2^30"),
    pytest.param(lambda p: p + 1e6, id="translate 1e6"),
    pytest.param(lambda p: p + [1234.5678, -98765.4321, 3.3], id="translate odd"),  # not a multiple of the anchor grid
]


# uv_sphere's poles are slivers 1e-16 wide, below what float64 can keep at 1e6 from the origin, so the
# reference there (which depends on those slivers) cannot survive the translation; the generated sphere
# with exact poles is tested instead.
@pytest.mark.parametrize("name", [name for name in REFERENCES if name != "uv_sphere"])
@pytest.mark.parametrize("transform", EXTREMES)
def test_extreme_scales_and_translation_give_the_same_frames(name, transform):
    data = load_reference(name)
    positions = data["positions"].astype(np.float64)
    base = tangents(positions, data["normals"], data["uvs"])
    moved = tangents(transform(positions), data["normals"], data["uvs"])
    assert np.abs(moved[:, :3] - base[:, :3]).max() <= 1e-4
    assert np.array_equal(moved[:, 3], base[:, 3])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("transform", EXTREMES)
def test_extremes_for_every_method_on_generated_surfaces(method, transform):
    for name in ("uv_sphere", "torus"):
        surface, mesh = surface_and_mesh(method, name)
        if method == "analytic":  # the surface keeps its parameters; the positions move
            base = frames_of(mesh, method, surface)
            moved = tangents(transform(mesh.positions), mesh.normals, mesh.uvs, mesh.faces, method=method, surface=surface)
        else:
            base = frames_of(mesh, method)
            moved = tangents(transform(mesh.positions), mesh.normals, mesh.uvs, mesh.faces, method=method)
        assert np.abs(moved - base).max() <= 1e-4


# ----------------------------------------------------------------------------------------------------
# degenerate geometry: never NaN, never zero length


def degenerate_mesh():
    """Healthy triangles around each kind of degenerate one, plus isolated vertices and a one-vertex UV pole."""
    positions, normals, uvs, faces = [], [], [], []

    def add(p, n, t):
        base = len(positions)
        positions.extend(p)
        normals.extend(n)
        uvs.extend(t)
        return base

    up = [[0.0, 0.0, 1.0]] * 3
    grid = tk.plane(segments=3, rings=3)
    offset = add(grid.positions.tolist(), grid.normals.tolist(), grid.uvs.tolist())
    faces.extend((grid.faces + offset).tolist())
    b = add([[0, 0, 0], [0, 0, 0], [1, 0, 0]], up, [[0, 0], [0.5, 0], [1, 0.5]])  # zero area (repeated position)
    faces.append([b, b + 1, b + 2])
    b = add([[2, 0, 0], [3, 0, 0], [2, 1, 0]], up, [[0.3, 0.3]] * 3)  # zero UV area (one UV point)
    faces.append([b, b + 1, b + 2])
    b = add([[4, 0, 0], [5, 0, 0], [4, 1, 0]], up, [[0, 0], [0.5, 0.5], [1, 1]])  # collinear UVs
    faces.append([b, b + 1, b + 2])
    b = add([[6, 0, 0], [7, 0, 0], [8, 0, 0]], up, [[0, 0], [1, 0], [0, 1]])  # collinear positions
    faces.append([b, b + 1, b + 2])
    b = add([[9, 0, 0], [10, 0, 0], [9.5, 1e-9, 0]], up, [[0, 0], [1, 0], [0.5, 1e-9]])  # sliver
    faces.append([b, b + 1, b + 2])
    b = add([[11, 0, 0], [12, 0, 0], [11, 1, 0]], up, [[0, 0], [1, 0], [0, 1]])  # repeated corner index
    faces.append([b, b, b + 2])
    b = add([[13, 0, 0], [14, 0, 0], [13, 1, 0]], [[1.0, 0.0, 0.0]] * 3, [[0, 0], [1, 0], [0, 1]])  # dP/du parallel to n
    faces.append([b, b + 1, b + 2])
    # a UV pole: one pole vertex shared by a fan whose tangents turn all the way round
    fan = 8
    angles = 2 * np.pi * np.arange(fan) / fan
    ring = np.column_stack([np.cos(angles), np.sin(angles), np.full(fan, -0.2)]) + [20, 0, 0]
    ring_uv = np.column_stack([np.arange(fan) / fan, np.full(fan, 0.1)])
    pole = add([[20, 0, 0]], [[0, 0, 1]], [[0.5, 0.0]])
    first = add(ring.tolist(), [[0, 0, 1]] * fan, ring_uv.tolist())
    faces.extend([[pole, first + i, first + (i + 1) % fan] for i in range(fan)])
    add([[50, 50, 50], [60, 60, 60]], [[0, 1, 0]] * 2, [[0, 0], [1, 1]])  # isolated vertices
    return np.array(positions, float), np.array(normals, float), np.array(uvs, float), np.array(faces)


@pytest.mark.parametrize("method", ["mikktspace", "lengyel"])
def test_degenerate_triangles_never_give_nan_or_zero_length(method):
    positions, normals, uvs, faces = degenerate_mesh()
    with pytest.warns(tk.DegenerateGeometryWarning):
        out = tk.corner_tangents(positions, normals, uvs, faces, method=method)
    assert np.isfinite(out).all()
    assert np.allclose(np.linalg.norm(out[:, :3], axis=1), 1.0, atol=1e-9)
    assert set(np.unique(out[:, 3])) <= {-1.0, 1.0}
    # the healthy plane triangles are untouched by their degenerate neighbours
    assert np.allclose(out[:54], [[1, 0, 0, 1]] * 54)
    # w is constant over every triangle that has a UV orientation of its own
    w = out[:, 3].reshape(-1, 3)
    healthy = np.r_[0:18, len(faces) - 8 : len(faces)]
    assert (w[healthy].min(axis=1) == w[healthy].max(axis=1)).all()
    if method == "lengyel":
        assert (w.min(axis=1) == w.max(axis=1)).all()


def test_tangent_parallel_to_the_normal_gets_a_perpendicular_fallback():
    with pytest.warns(tk.DegenerateGeometryWarning, match="parallel to the normal"):
        out = tk.corner_tangents([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[1, 0, 0]] * 3, [[0, 0], [1, 0], [0, 1]])
    assert np.allclose(np.linalg.norm(out[:, :3], axis=1), 1.0)
    assert np.allclose(out[:, 0], 0.0)  # perpendicular to the normal (1, 0, 0)


# zero normals (issue 10): the reference projects nothing out of the tangent where the normal is zero


@pytest.mark.parametrize("method", METHODS)
def test_zero_normals_project_nothing_and_are_counted(method):
    """dP/du = (1, 0, 1) / sqrt 2 in the triangle's own plane; with a zero normal nothing is removed from it."""
    positions, uvs = [[0, 0, 0], [1, 0, 1], [0, 1, 0]], [[0, 0], [1, 0], [0, 1]]
    surface = tk.Plane() if method == "analytic" else None  # the plane's dP/du is (1, 0, 0)
    expected = [1, 0, 0, 1] if method == "analytic" else [2**-0.5, 0, 2**-0.5, 1]
    with pytest.warns(tk.DegenerateGeometryWarning, match=r"^3 corners with a zero normal"):
        out = tk.corner_tangents(positions, np.zeros((3, 3)), uvs, method=method, surface=surface)
    assert np.allclose(out, [expected] * 3, atol=1e-7)
    # one zero normal among unit ones: only its corner is unprojected, and only it is counted
    normals = [[0, 0, 0], [0, 0, 1], [0, 0, 1]]
    with pytest.warns(tk.DegenerateGeometryWarning, match=r"^1 corners with a zero normal"):
        out = tk.corner_tangents([[0, 0, 0], [1, 0, 0], [0, 1, 0]], normals, uvs, method=method, surface=surface)
    assert np.allclose(out, [[1, 0, 0, 1]] * 3)


def test_blender_suzanne_with_zero_normal_corners_gets_blenders_tangents():
    """Blender's Suzanne with a fin (two triangles back to back): Blender's corner normals are exactly zero at
    two corners and Blender's calc_tangents still gives every corner a frame (tests/data/make_blender_suzanne.py)."""
    data = load_reference("blender_suzanne_fin")
    zero = ~data["normals"].any(axis=1)
    assert zero.sum() == 2
    with pytest.warns(tk.DegenerateGeometryWarning, match="2 corners with a zero normal"):
        out = tk.corner_tangents(data["positions"], data["normals"], data["uvs"])
    assert np.abs(out[:, :3] - data["tangents"][:, :3]).max() <= 1e-4
    assert np.array_equal(out[:, 3], data["tangents"][:, 3])
    assert np.abs(out[zero, :3] - data["tangents"][zero, :3]).max() <= 1e-4


# tiny and huge magnitudes (issue 15): every method scales before normalizing

MAGNITUDES = [1e-300, 1e-200, 1e200, 1e300]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("what", ["positions", "normals", "uvs"])
@pytest.mark.parametrize("magnitude", MAGNITUDES)
def test_tiny_and_huge_magnitudes_give_the_same_frames(method, what, magnitude):
    # analytic reads dP/du from the surface at each UV: UV magnitudes are meaningful only for the plane
    surface, mesh = surface_and_mesh(method, "plane" if what == "uvs" else "torus")
    arrays = {"positions": mesh.positions, "normals": mesh.normals, "uvs": mesh.uvs}
    base = tangents(*arrays.values(), mesh.faces, method=method, surface=surface)
    arrays[what] = arrays[what] * magnitude
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing degenerate: the same healthy mesh
        scaled = tk.corner_tangents(*arrays.values(), mesh.faces, method=method, surface=surface)
    assert np.isfinite(scaled).all()
    assert np.abs(scaled[:, :3] - base[:, :3]).max() <= 1e-6
    assert np.array_equal(scaled[:, 3], base[:, 3])


@pytest.mark.parametrize("method", ["mikktspace", "lengyel"])
@pytest.mark.parametrize("length", [1e-200, 1e-300, 1e300])
def test_a_tiny_or_huge_normal_is_a_direction(method, length):
    """The reproducer of issue 15: a normal 1e-200 long gave NaN tangents with lengyel."""
    out = tk.corner_tangents([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, length]] * 3, [[0, 0], [1, 0], [0, 1]], method=method)
    assert np.array_equal(out, [[1.0, 0.0, 0.0, 1.0]] * 3)


def test_analytic_is_defined_at_the_sphere_poles():
    mesh = tk.uv_sphere(segments=8, rings=4)
    out = frames_of(mesh, "analytic", tk.UVSphere())
    at_pole = np.flatnonzero(np.abs(mesh.corners("positions")[:, 2]) == 1.0)
    assert at_pole.size == 2 * 8
    phi = 2 * np.pi * mesh.corners("uvs")[at_pole, 0]
    assert np.allclose(out[at_pole, :3], np.column_stack([-np.sin(phi), np.cos(phi), 0 * phi]))


# ----------------------------------------------------------------------------------------------------
# properties of every method


def random_rotation(values):
    q = np.array(values, float)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


quaternions = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)
PROPERTY = settings(max_examples=12, deadline=None, derandomize=True)  # reproducible examples


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", ["torus", "uv_sphere", "cylinder"])
def test_unit_length_perpendicular_and_w_constant_per_triangle(method, name):
    surface, mesh = surface_and_mesh(method, name, noisy=True)
    out = frames_of(mesh, method, surface)
    normals = mesh.corners("normals")
    normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    assert np.allclose(np.linalg.norm(out[:, :3], axis=1), 1.0, atol=1e-12)
    assert np.abs(np.einsum("ij,ij->i", out[:, :3], normals)).max() < 1e-9
    w = out[:, 3].reshape(-1, 3)
    assert (w == 1.0).all()  # every generated surface is right-handed


@PROPERTY
@given(seed=st.integers(0, 2**16), quaternion=quaternions)
@pytest.mark.parametrize("method", ["mikktspace", "lengyel"])
def test_rotating_the_mesh_rotates_the_frames(method, seed, quaternion):
    mesh = noisy_torus(seed, segments=12, rings=6)
    rotation = random_rotation(quaternion)
    base = frames_of(mesh, method)
    turned = tangents(mesh.positions @ rotation.T, mesh.normals @ rotation.T, mesh.uvs, mesh.faces, method=method)
    assert np.abs(turned[:, :3] - base[:, :3] @ rotation.T).max() < 1e-5
    assert np.array_equal(turned[:, 3], base[:, 3])


@PROPERTY
@given(seed=st.integers(0, 2**16), exponent=st.floats(-20, 20))
@pytest.mark.parametrize("method", ["mikktspace", "lengyel"])
def test_uniform_scaling_changes_nothing(method, seed, exponent):
    mesh = noisy_torus(seed, segments=12, rings=6)
    base = frames_of(mesh, method)
    scaled = tangents(mesh.positions * 10.0**exponent, mesh.normals, mesh.uvs, mesh.faces, method=method)
    assert np.abs(scaled - base).max() < 1e-5


@PROPERTY
@given(seed=st.integers(0, 2**16))
@pytest.mark.parametrize("method", ["mikktspace", "lengyel"])
def test_flipping_u_flips_w_and_the_tangent(method, seed):
    mesh = noisy_torus(seed, segments=12, rings=6)
    base = frames_of(mesh, method)
    flipped_uvs = mesh.uvs * [-1.0, 1.0] + [1.0, 0.0]
    flipped = tangents(mesh.positions, mesh.normals, flipped_uvs, mesh.faces, method=method)
    assert np.array_equal(flipped[:, 3], -base[:, 3])
    assert np.abs(flipped[:, :3] + base[:, :3]).max() < 1e-5  # the bitangent w * cross(n, t) is unchanged


@PROPERTY
@given(seed=st.integers(0, 2**16), shift=st.integers(0, 2))
@pytest.mark.parametrize("method", METHODS)
def test_face_order_and_corner_rotation_do_not_matter(method, seed, shift):
    surface, mesh = surface_and_mesh(method, "torus")
    if method != "analytic":
        mesh = noisy_torus(seed, segments=12, rings=6)
    base = frames_of(mesh, method, surface).reshape(-1, 3, 4)
    order = np.random.default_rng(seed).permutation(mesh.n_faces)
    faces = np.roll(mesh.faces[order], shift, axis=1)  # also start each triangle at another corner
    shuffled = frames_of(mesh, method, surface, faces=faces).reshape(-1, 3, 4)
    expected = np.roll(base[order], shift, axis=1)
    assert np.abs(shuffled - expected).max() < 1e-6  # mikktspace rounds triangle derivatives as float32


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", ["torus", "uv_sphere"])
def test_indexed_and_unindexed_input_agree(method, name):
    surface, mesh = surface_and_mesh(method, name, noisy=True)
    indexed = frames_of(mesh, method, surface)
    corners = mesh.faces.reshape(-1)
    unindexed = tangents(mesh.positions[corners], mesh.normals[corners], mesh.uvs[corners], method=method, surface=surface)
    assert np.abs(indexed - unindexed).max() < 1e-12


def test_analytic_frames_are_exact_and_the_others_converge_to_them():
    surface, mesh = tk.Torus(), tk.torus(segments=96, rings=48)
    exact = surface.tangents(mesh.corners("uvs"))
    assert np.abs(frames_of(mesh, "analytic", surface) - exact).max() < 1e-12
    u = mesh.corners("uvs")[:, 0]
    interior = (u > 0) & (u < 1)  # the split seam's corners see faces on one side only
    for method in ("mikktspace", "lengyel"):
        out = frames_of(mesh, method)
        assert np.abs(out[interior] - exact[interior]).max() < 1e-3


# ----------------------------------------------------------------------------------------------------
# vertex_tangents and weld


def mirrored_plane():
    mesh = tk.plane(2.0, 1.0, segments=4, rings=2)
    uvs = mesh.uvs.copy()
    uvs[:, 0] = 1.0 - np.abs(2.0 * uvs[:, 0] - 1.0)  # mirrored about x = 0: 3 vertices on the mirror line
    return mesh.replace(uvs=uvs)


def test_vertex_tangents_splits_mirror_seams_and_keeps_the_corner_frames():
    mesh = mirrored_plane()
    result = tk.vertex_tangents(mesh)
    assert result.n_vertices == mesh.n_vertices + 3
    assert result.n_faces == mesh.n_faces
    expected = frames_of(mesh)
    assert np.array_equal(result.corners("tangents"), expected)
    assert np.array_equal(result.corners("positions"), mesh.corners("positions"))
    assert np.array_equal(result.corners("uvs"), mesh.corners("uvs"))
    assert tk.weld(result).n_vertices == result.n_vertices  # nothing left to merge


def test_vertex_tangents_shares_vertices_where_everything_agrees():
    mesh = tk.plane(segments=3, rings=3)
    corners = mesh.faces.reshape(-1)
    unindexed = tk.Mesh(mesh.positions[corners], np.arange(corners.size).reshape(-1, 3), normals=mesh.normals[corners], uvs=mesh.uvs[corners])
    result = tk.vertex_tangents(unindexed)
    assert result.n_vertices == mesh.n_vertices == 16
    assert np.allclose(result.tangents, [[1, 0, 0, 1]] * 16)


def test_vertex_tangents_equals_welding_the_unwelded_corners():
    """The re-weld keys on the input vertex's weld class; welding every corner's full attributes is the definition."""
    data = load_reference("npm_mirrored_torus")
    corners = data["positions"].shape[0]
    unwelded = tk.Mesh(data["positions"], np.arange(corners).reshape(-1, 3), normals=data["normals"], uvs=data["uvs"])
    mesh = tk.weld(unwelded)
    copied = np.unique(mesh.faces[:4])  # the vertices of four faces again, bit for bit, used by the last faces
    remap = np.full(mesh.n_vertices, -1)
    remap[copied] = mesh.n_vertices + np.arange(copied.size)
    mesh = mesh.replace(
        positions=np.vstack([mesh.positions, mesh.positions[copied]]),
        normals=np.vstack([mesh.normals, mesh.normals[copied]]),
        uvs=np.vstack([mesh.uvs, mesh.uvs[copied]]),
        faces=np.vstack([mesh.faces, remap[mesh.faces[:4]]]),
    )
    result = tk.vertex_tangents(mesh)
    frames = tk.corner_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces)
    by_definition = tk.weld(tk.Mesh(mesh.corners("positions"), np.arange(3 * mesh.n_faces).reshape(-1, 3), normals=mesh.corners("normals"),
                                    uvs=mesh.corners("uvs"), tangents=frames))
    for name in ("positions", "faces", "normals", "uvs", "tangents"):
        assert np.array_equal(getattr(result, name), getattr(by_definition, name)), name
    assert result.n_vertices > mesh.n_vertices - copied.size  # the copies merged, the mirror seam split vertices


def test_weld_merges_only_bit_identical_vertices():
    positions = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [-0.0, 0, 0], [1, 0, 0], [0, 1, 0], [9, 9, 9]]
    uvs = [[0, 0], [1, 0], [0, 1], [0, 0], [1, 0], [0, 1.0 + 2**-40], [0, 0]]
    mesh = tk.Mesh(positions, [[0, 1, 2], [3, 4, 5]], uvs=uvs)
    welded = tk.weld(mesh)
    assert welded.n_vertices == 4  # -0.0 == 0.0; the UV that differs in its last bits stays; 9,9,9 is unused
    assert welded.faces.tolist() == [[0, 1, 2], [0, 1, 3]]
    assert np.array_equal(welded.corners("uvs"), mesh.corners("uvs"))


# ----------------------------------------------------------------------------------------------------
# bad input: one test per branch


GOOD = {"positions": np.eye(3), "normals": [[0, 0, 1]] * 3, "uvs": [[0, 0], [1, 0], [0, 1]], "faces": [[0, 1, 2]]}


@pytest.mark.parametrize(
    "change, error, message",
    [
        ({"positions": np.zeros((3, 2))}, tk.MeshError, r"positions must be a numeric array of shape \(n, 3\), got float64 \(3, 2\)"),
        ({"normals": [[0, 0, 1]] * 2}, tk.MeshError, "normals must have 3 rows"),
        ({"uvs": np.zeros((3, 3))}, tk.MeshError, r"uvs must be a numeric array of shape \(3, 2\)"),
        ({"faces": [[0, 1, 3]]}, tk.MeshError, "faces refer to vertex 3 but there are 3 positions"),
        ({"faces": [[0, -1, 2]]}, tk.MeshError, "faces contain negative index -1"),
        ({"faces": [[0, 1]]}, tk.MeshError, r"faces must have shape \(m, 3\), got \(1, 2\)"),
        ({"positions": [[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]]}, tk.MeshError, r"positions contain NaN at rows \[1\]"),
        ({"uvs": [[0, 0], [1, np.inf], [0, 1]]}, tk.MeshError, r"uvs contain Inf at rows \[1\]"),
        ({"normals": None}, tk.MeshError, "normals are missing"),
        ({"uvs": None}, tk.MeshError, "uvs are missing"),
        ({"normals": [[0, 0, 1], [np.nan, 0, 0], [0, 0, 1]]}, tk.MeshError, r"normals contain NaN at rows \[1\]"),
        ({"normals": [[0, 0, 1], [0, 0, 1], [0, -np.inf, 0]]}, tk.MeshError, r"normals contain Inf at rows \[2\]"),
        ({"faces": None, "positions": np.eye(4, 3), "normals": [[0, 0, 1]] * 4, "uvs": np.zeros((4, 2))}, tk.MeshError, "3 rows per triangle, got 4"),
        ({"method": "mikk"}, tk.OptionError, "method must be one of mikktspace, lengyel, analytic, got 'mikk'"),
        ({"method": "analytic"}, tk.OptionError, "method 'analytic' needs surface="),
        ({"surface": "torus", "method": "analytic"}, tk.OptionError, "got str"),
        ({"surface": tk.Torus()}, tk.OptionError, "surface is only used by method 'analytic'"),
    ],
)
def test_bad_input_names_the_problem(change, error, message):
    arguments = {**GOOD, **change}
    positional = [arguments.pop(name) for name in ("positions", "normals", "uvs", "faces")]
    with pytest.raises(error, match=message):
        tk.corner_tangents(*positional, **arguments)


def test_vertex_tangents_and_weld_need_a_mesh_with_normals_and_uvs():
    with pytest.raises(tk.MeshError, match="mesh has no uvs"):
        tk.vertex_tangents(tk.Mesh(np.eye(3), [[0, 1, 2]], normals=[[0, 0, 1]] * 3))
    with pytest.raises(tk.MeshError, match="mesh has no normals"):
        tk.vertex_tangents(tk.Mesh(np.eye(3), [[0, 1, 2]], uvs=np.zeros((3, 2))))
    with pytest.raises(tk.MeshError, match="vertex_tangents needs a tangentkit.Mesh, got dict"):
        tk.vertex_tangents({})
    with pytest.raises(tk.MeshError, match="weld needs a tangentkit.Mesh, got list"):
        tk.weld([])


# ----------------------------------------------------------------------------------------------------
# the CLI


def run_cli(*argv):
    from tangentkit.cli.main import main

    return main(list(argv))


def test_cli_writes_gltf_with_the_mikktspace_tangents(tmp_path, capsys):
    mesh = mirrored_plane()
    source, target = tmp_path / "in.glb", tmp_path / "out.glb"
    tk.save(mesh, source)
    assert run_cli("tangents", str(source), "-o", str(target)) == 0
    assert "wrote" in capsys.readouterr().out
    written = tk.load(target)
    loaded = tk.load(source)
    expected = tk.corner_tangents(loaded.positions, loaded.normals, loaded.uvs, loaded.faces)
    assert np.abs(written.corners("tangents") - expected).max() < 1e-6  # stored as float32
    assert written.n_vertices == mesh.n_vertices + 3


def test_cli_computes_smooth_normals_when_the_file_has_none(tmp_path, capsys):
    mesh = tk.cylinder(segments=12)
    source, target = tmp_path / "in.obj", tmp_path / "out.glb"
    tk.save(mesh.replace(normals=None), source)
    assert run_cli("tangents", str(source), "-o", str(target)) == 0
    assert "smooth normals computed" in capsys.readouterr().out
    written = tk.load(target)
    # smooth across the split seam: the two vertices at one seam position get the same normal
    at_seam = np.flatnonzero(np.isin(written.uvs[:, 0], (0.0, 1.0)))
    _, pair = np.unique(written.positions[at_seam], axis=0, return_inverse=True)
    for k in range(pair.max() + 1):
        normals = written.normals[at_seam[pair.reshape(-1) == k]]
        assert len(normals) >= 2 and np.array_equal(normals[0], normals[1])
    # and close to the cylinder's own normals (area weighting over an asymmetric triangulation tilts them)
    assert np.einsum("ij,ij->i", written.normals, tk.Cylinder().normals(written.uvs)).min() > np.cos(np.radians(10))


def test_cli_without_uvs_fails_with_one_line_and_no_output(tmp_path, capsys):
    mesh = tk.cylinder(segments=12)
    source, target = tmp_path / "in.obj", tmp_path / "out.glb"
    tk.save(mesh.replace(uvs=None), source)
    assert run_cli("tangents", str(source), "-o", str(target)) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "has no UVs" in error and "tangentkit unwrap" in error
    assert not target.exists() and list(tmp_path.iterdir()) == [source]


def test_cli_refuses_an_output_that_cannot_hold_tangents(tmp_path, capsys):
    source = tmp_path / "in.glb"
    tk.save(tk.plane(), source)
    assert run_cli("tangents", str(source), "-o", str(tmp_path / "out.obj")) == 2
    assert "only glTF stores tangents" in capsys.readouterr().err


def test_cli_reports_an_unreadable_file(tmp_path, capsys):
    broken = tmp_path / "broken.glb"
    broken.write_bytes(b"glTF\x02\x00\x00\x00")
    assert run_cli("tangents", str(broken), "-o", str(tmp_path / "out.glb")) == 2
    assert "broken.glb" in capsys.readouterr().err
    assert not (tmp_path / "out.glb").exists()
