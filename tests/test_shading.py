import numpy as np
import pytest
from shading_meshes import flat_quad, quad_tangents, uv_sphere

import tangentkit as tk
from tangentkit.cli.main import main


@pytest.fixture(scope="module")
def sphere():
    return uv_sphere(160, 80)


def pixel_rays(camera, size):
    """Pixel-centre ray directions worked out independently of the renderer (vertical fov, row 0 on top)."""
    forward = camera.forward
    right = np.cross(forward, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    half = np.tan(np.radians(camera.fov) / 2)
    centres = (np.arange(size) + 0.5) / size
    x = (2 * centres - 1) * half
    y = (1 - 2 * centres) * half
    directions = forward + x[None, :, None] * right + y[:, None, None] * up
    return directions / np.linalg.norm(directions, axis=2, keepdims=True)


def hit_unit_sphere(origin, directions):
    """Analytic first intersection of rays with the unit sphere: points (h, w, 3) and a hit mask."""
    b = directions @ origin
    c = origin @ origin - 1.0
    disc = b * b - c
    t = -b - np.sqrt(np.clip(disc, 0, None))
    return origin + t[..., None] * directions, disc > 0


@pytest.mark.parametrize("kind", ["directional", "point"])
def test_lit_sphere_matches_blinn_phong_by_hand(sphere, kind):
    mesh, _ = sphere
    camera = tk.Camera(position=(5.0, 0.0, 0.0), target=(0, 0, 0), up=(0, 0, 1), fov=30)
    if kind == "directional":
        light = tk.Light(direction=(0.5, 0.0, np.sqrt(3) / 2), ambient=(0.05, 0.1, 0.0), diffuse=(1.0, 0.9, 0.8), specular=(1.0, 1.0, 0.5))
    else:
        light = tk.Light(kind="point", position=(3.0, 2.0, 1.0), ambient=(0.05, 0.1, 0.0), diffuse=(1.0, 0.9, 0.8), specular=(1.0, 1.0, 0.5))
    material = tk.Material(ambient=(0.2, 0.3, 0.4), diffuse=(0.7, 0.6, 0.5), specular=(0.3, 0.2, 0.4), shininess=20)
    size = 65
    picture = tk.render(mesh, camera=camera, light=light, material=material, size=size, global_ambient=0.1)

    directions = pixel_rays(camera, size)
    points, hit = hit_unit_sphere(camera.position, directions)
    normals = points  # unit sphere: the normal is the point
    to_eye = -directions
    if kind == "directional":
        to_light = np.broadcast_to(light.direction, points.shape)
    else:
        to_light = light.position - points
        to_light = to_light / np.linalg.norm(to_light, axis=2, keepdims=True)
    half = to_light + to_eye
    half /= np.linalg.norm(half, axis=2, keepdims=True)
    n_l = np.sum(normals * to_light, axis=2)
    n_h = np.clip(np.sum(normals * half, axis=2), 0, None)
    ambient = (0.1 + np.array([0.05, 0.1, 0.0])) * [0.2, 0.3, 0.4]
    diffuse = np.clip(n_l, 0, None)[..., None] * np.multiply([1.0, 0.9, 0.8], [0.7, 0.6, 0.5])
    specular = np.where(n_l > 0, n_h**20, 0.0)[..., None] * np.multiply([1.0, 1.0, 0.5], [0.3, 0.2, 0.4])
    expected = np.clip(ambient + diffuse + specular, 0, 1)

    inside = hit & (np.sum(normals * to_eye, axis=2) > 0.3)  # away from the silhouette
    assert inside.sum() > 1000
    assert np.abs(picture.image[inside] - expected[inside]).max() < 3e-3
    assert (picture.coverage[inside] == 1).all()
    assert np.allclose(picture.image[~hit], 0.0)
    assert np.allclose(picture.depth[inside], np.linalg.norm(points - camera.position, axis=2)[inside], atol=2e-3)


def test_centre_pixel_at_known_angles(sphere):
    # light 60 degrees from the view axis, which hits the sphere head on: N.L = cos 60, N.H = cos 30
    mesh, _ = sphere
    camera = tk.Camera(position=(5.0, 0.0, 0.0), up=(0, 0, 1))
    light = tk.Light(direction=(0.5, 0.0, np.sqrt(3) / 2))
    picture = tk.render(mesh, camera=camera, light=light, size=33)
    expected = 0.2 * 0.2 + 0.8 * 0.5 + 0.3 * np.cos(np.radians(30)) ** 32
    assert picture.image[16, 16] == pytest.approx(np.full(3, expected), abs=1e-6)
    assert np.allclose(picture.normals[16, 16], [1, 0, 0], atol=1e-9)


@pytest.mark.parametrize("y", ["+", "-"])
@pytest.mark.parametrize("mipmaps", [True, False])
def test_flat_map_renders_like_no_map(sphere, y, mipmaps):
    mesh, tangents = sphere
    camera = tk.Camera.framing(mesh, direction=(1.0, 0.6, 0.4))
    plain = tk.render(mesh, camera=camera, size=48)
    flat = np.tile(np.float32([0.5, 0.5, 1.0]), (32, 64, 1))
    mapped = tk.render(mesh, camera=camera, size=48, normal_map=flat, tangents=tangents, y=y, mipmaps=mipmaps)
    assert np.abs(mapped.image - plain.image).max() < 1e-6
    assert np.abs(mapped.normals - plain.normals).max() < 1e-9


def test_constant_map_tilts_the_normal_in_the_tangent_frame():
    # tangent +x, bitangent +y, normal +z: c = (sin a, 0, cos a) tilts the normal toward +x
    a = np.radians(40)
    rgb = np.float32([(np.sin(a) + 1) / 2, 0.5, (np.cos(a) + 1) / 2])
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0), fov=20)
    light = tk.Light(direction=(0, 0, 1))
    material = tk.Material(specular=0.0)
    picture = tk.render(flat_quad(), camera=camera, light=light, material=material, normal_map=np.tile(rgb, (8, 8, 1)), tangents=quad_tangents(), size=15)
    expected = 0.2 * 0.2 + 0.8 * np.cos(a)  # Lambert with the tilted normal, 8-bit-free float map
    assert picture.image[7, 7] == pytest.approx(np.full(3, expected), abs=1e-6)
    assert np.allclose(picture.normals[7, 7], [np.sin(a), 0, np.cos(a)], atol=1e-6)


def test_an_object_space_map_is_the_normal_itself_whatever_the_tangent_frame():
    # space="object": the texel is the normal in the mesh's axes; the tangent frame and y play no part
    a = np.radians(40)
    rgb = np.float32([0.5, (np.sin(a) + 1) / 2, (np.cos(a) + 1) / 2])
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0), fov=20)
    maps = np.tile(rgb, (8, 8, 1))
    turned = flat_quad().replace(uvs=flat_quad().uvs[:, ::-1].copy())  # u along y: another tangent frame
    for mesh, y in ((flat_quad(), "+"), (turned, "+"), (flat_quad(), "-")):
        picture = tk.render(mesh, camera=camera, normal_map=maps, size=9, y=y, space="object")
        assert np.allclose(picture.normals[4, 4], [0, np.sin(a), np.cos(a)], atol=1e-6)
    tangent = tk.render(turned, camera=camera, normal_map=maps, size=9)  # read as tangent space it turns with u
    assert not np.allclose(tangent.normals[4, 4], [0, np.sin(a), np.cos(a)], atol=1e-3)
    with pytest.raises(tk.OptionError, match="space must be 'tangent' or 'object', got 'world'"):
        tk.render(flat_quad(), camera=camera, normal_map=maps, size=9, space="world")


def test_base_colour_pages_each_face_its_own_and_white_without():
    # a mesh of several texture pages: each face multiplies the diffuse term by its own page's colour
    from tangentkit.mesh import Texture

    quad = flat_quad().replace(textures=(Texture("a.png"), Texture("b.png")), face_textures=[1, -1])
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0), fov=20)
    light, material = tk.Light(direction=(0, 0, 1)), tk.Material(specular=0.0)
    pages = [np.ones((4, 4, 3), np.float32) * np.float32([1, 0, 0]), np.ones((4, 4, 3), np.float32) * np.float32([0.5, 0.25, 1.0])]
    picture = tk.render(quad, camera=camera, light=light, material=material, base_color=pages, size=15, samples=1)
    lit = 0.2 * 0.2 + 0.8  # ambient + Lambert facing the light; the page multiplies the diffuse part only
    # face 0 (corners 0, 1, 2: below the diagonal y = x) shows page 1; face 1 has none: white
    assert picture.image[11, 10] == pytest.approx(0.2 * 0.2 + 0.8 * np.array([0.5, 0.25, 1.0]), abs=1e-6)
    assert picture.image[3, 4] == pytest.approx(np.full(3, lit), abs=1e-6)
    with pytest.raises(tk.OptionError, match=r"base_color as a sequence needs one image per texture of the mesh \(Mesh.textures, 2\), got 1"):
        tk.render(quad, camera=camera, base_color=pages[:1], size=8)


def test_green_convention_flips_the_bitangent_component():
    a = np.radians(30)
    rgb = np.float32([0.5, (np.sin(a) + 1) / 2, (np.cos(a) + 1) / 2])
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0), fov=20)
    maps = np.tile(rgb, (8, 8, 1))
    opengl = tk.render(flat_quad(), camera=camera, normal_map=maps, tangents=quad_tangents(), size=9)
    directx = tk.render(flat_quad(), camera=camera, normal_map=maps, tangents=quad_tangents(), size=9, y="-")
    assert np.allclose(opengl.normals[4, 4], [0, np.sin(a), np.cos(a)], atol=1e-6)
    assert np.allclose(directx.normals[4, 4], [0, -np.sin(a), np.cos(a)], atol=1e-6)


def test_decode_uses_the_interpolated_unnormalized_frame():
    # corner tangents differ (x at two corners, y at the other): the interpolated T is shorter than 1,
    # and the decoded normal is normalize(c.x T + c.y B + c.z N) with that T, as MikkTSpace renderers do
    mesh = flat_quad()
    tangents = np.array([[1, 0, 0, 1], [0, 1, 0, 1], [1, 0, 0, 1]] * 2, dtype=np.float64)
    c = np.array([0.6, 0.0, 0.8])
    camera = tk.Camera(position=(0.2, -0.3, 4), target=(0.2, -0.3, 0), up=(0, 1, 0), fov=1.0)
    picture = tk.render(mesh, camera=camera, normal_map=np.tile(np.float32((c + 1) / 2), (4, 4, 1)), tangents=tangents, size=1)
    # the ray hits (0.2, -0.3, 0) in face 0 = corners (-1,-1), (1,-1), (1,1): barycentrics by hand
    w1 = (0.2 - -0.3) / 2  # weight of corner 1 grows with x - y
    w2 = (-0.3 + 1) / 2
    w0 = 1 - w1 - w2
    t = w0 * np.array([1, 0, 0]) + w1 * np.array([0, 1, 0]) + w2 * np.array([1, 0, 0])
    b = np.cross([0, 0, 1], t)
    n = c[0] * t + c[1] * b + c[2] * np.array([0, 0, 1])
    assert np.allclose(picture.normals[0, 0], n / np.linalg.norm(n), atol=1e-6)


def test_base_colour_multiplies_the_diffuse_term_only():
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0), fov=20)
    light = tk.Light(direction=(0, 0, 1))
    colour = np.tile(np.float32([0.5, 0.25, 1.0]), (8, 8, 1))
    picture = tk.render(flat_quad(), camera=camera, light=light, base_color=colour, size=9)
    # N.L = 1 and N.H = 1 at the centre: ambient 0.04, diffuse 0.8 * base, specular 0.3
    assert picture.image[4, 4] == pytest.approx([0.04 + 0.4 + 0.3, 0.04 + 0.2 + 0.3, 1.0], abs=1e-6)


def checker_map(size, angle):
    """Neighbouring texels tilt the normal by +angle and -angle about the bitangent (x component)."""
    rows, cols = np.indices((size, size))
    sign = np.where((rows + cols) % 2 == 0, 1.0, -1.0)
    c = np.stack([sign * np.sin(angle), 0 * sign, np.full_like(sign, np.cos(angle))], axis=2)
    return ((c + 1) / 2).astype(np.float32)


def test_mipmaps_average_a_texel_pattern_smaller_than_a_pixel():
    camera = tk.Camera(position=(0, 0, 12), up=(0, 1, 0), fov=10)  # the quad covers ~19 px, the map has 128 texels
    light = tk.Light(direction=(0.3, 0.2, 1.0))
    checker = checker_map(128, np.radians(35))
    flat = tk.render(flat_quad(), camera=camera, light=light, size=24)
    mipped = tk.render(flat_quad(), camera=camera, light=light, normal_map=checker, tangents=quad_tangents(), size=24)
    aliased = tk.render(flat_quad(), camera=camera, light=light, normal_map=checker, tangents=quad_tangents(), size=24, mipmaps=False)
    inside = flat.coverage == 1
    assert np.abs(mipped.image - flat.image)[inside].max() < 1e-4  # averages to the flat normal
    assert np.abs(aliased.image - flat.image)[inside].max() > 0.05  # level 0 alone sees single texels


def test_toksvig_lowers_the_highlight_by_the_lost_length():
    angle = np.radians(25)
    shininess = 40.0
    camera = tk.Camera(position=(0, 0, 12), up=(0, 1, 0), fov=10)
    light = tk.Light(direction=(0, 0, 1))
    material = tk.Material(diffuse=0.0, ambient=0.0, specular=1.0, shininess=shininess)
    picture = tk.render(flat_quad(), camera=camera, light=light, material=material, normal_map=checker_map(128, angle),
                        tangents=quad_tangents(), size=24, toksvig=True, global_ambient=0.0)
    # averaged length cos(angle); Toksvig: f = L / (L + s (1 - L)), exponent f s, scale (1 + f s) / (1 + s)
    length = np.cos(angle)
    f = length / (length + shininess * (1 - length))
    expected = (1 + f * shininess) / (1 + shininess)
    # the centre pixel sees the quad head on: N.H = 1 there up to the perspective of the view ray
    assert picture.image[12, 12, 0] == pytest.approx(expected, rel=2e-3)
    assert expected < 0.3  # a real change from the 1.0 of an unfiltered flat highlight


def test_supersampled_coverage_matches_the_projected_disc(sphere):
    mesh, _ = sphere
    distance, fov, size = 4.0, 40.0, 40
    camera = tk.Camera(position=(distance, 0, 0), up=(0, 0, 1), fov=fov)
    picture = tk.render(mesh, camera=camera, size=size, samples=4)  # 16 rays per pixel
    assert set(np.unique(picture.coverage * 16).astype(int)) <= set(range(17))
    assert ((picture.coverage > 0) & (picture.coverage < 1)).any()
    # the silhouette is a circle of angular radius asin(1 / d): area in pixels by hand
    radius = np.tan(np.arcsin(1 / distance)) / np.tan(np.radians(fov / 2)) * size / 2
    assert picture.coverage.sum() == pytest.approx(np.pi * radius**2, rel=5e-3)


def test_render_cli_writes_a_readable_picture(tmp_path):
    mesh = flat_quad()
    path = tmp_path / "quad.obj"
    tk.save(mesh, path)
    flat = np.tile(np.float32([0.5, 0.5, 1.0]), (16, 32, 1))
    tk.write_image(tmp_path / "flat.png", flat, bits=8)
    out = tmp_path / "picture.png"
    code = main(["render", str(path), "--map", str(tmp_path / "flat.png"), "--tangents", "lengyel", "-o", str(out), "--size", "40", "--samples", "1", "--up", "y"])
    assert code == 0
    picture = tk.read_image(out)
    assert picture.shape == (40, 40, 3)
    # y up: azimuth 35 degrees from +z toward +x, elevation 20 degrees toward +y
    e, a = np.radians(20), np.radians(35)
    direction = np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
    loaded = tk.load(path)
    camera = tk.Camera.framing(loaded, direction=direction, up=(0, 1, 0))
    tangents = tk.corner_tangents(loaded.positions, loaded.normals, loaded.uvs, loaded.faces, method="lengyel")
    expected = tk.render(loaded, camera=camera, size=40, normal_map=tk.read_image(tmp_path / "flat.png"), tangents=tangents).image
    assert (expected > 0.2).mean() > 0.3  # the quad is in the picture
    assert np.abs(picture - expected).max() < 1.5 / 65535 + 1e-6  # 16-bit PNG of the same picture


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(size=0), r"size must be a positive integer or \(height, width\), got 0"),
        (dict(size=(4, 2.5)), r"size must be a positive integer"),
        (dict(samples=0), r"samples must be a positive integer \(per pixel and axis\), got 0"),
        (dict(y="x"), r"y must be '\+' .* got 'x'"),
        (dict(normal_map=np.zeros((4, 4, 2))), r"normal_map must be a numeric image of shape \(h, w, 3 or 4\), got float64 \(4, 4, 2\)"),
        (dict(normal_map=np.full((4, 4, 3), np.nan)), r"normal_map contains NaN or Inf"),
        (dict(base_color=np.zeros((4, 4, 2))), r"base_color must be a numeric image of shape \(h, w, 1 or 3 or 4\)"),
        (dict(normal_map=np.ones((2, 2, 3)), tangents=np.zeros((5, 4))), r"tangents must be per-corner, shape \(6, 4\), got \(5, 4\)"),
        (dict(camera="front"), r"camera must be a tangentkit.Camera, got str"),
        (dict(light=1), r"light must be a tangentkit.Light, got int"),
        (dict(material=None, global_ambient=(1, 2)), r"global_ambient must be a non-negative number or RGB triple"),
        (dict(caster="embree"), r"caster must be a RayCaster built for this mesh \(2 faces\), got str"),
        (dict(caster=tk.RayCaster(tk.Mesh(np.eye(3), [[0, 1, 2]]))), r"caster must be a RayCaster built for this mesh \(2 faces\), got one of 1 faces"),
    ],
)
def test_render_rejects_bad_options(change, message):
    options = dict(camera=tk.Camera(position=(0, 0, 4), up=(0, 1, 0)), size=4)
    options.update(change)
    with pytest.raises(tk.TangentkitError, match=message):
        tk.render(flat_quad(), **options)


def test_render_needs_uvs_for_a_map_and_a_mesh():
    quad = flat_quad().replace(uvs=None)
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0))
    with pytest.raises(tk.MeshError, match="has no UVs; textures need them"):
        tk.render(quad, camera=camera, normal_map=np.ones((2, 2, 3)), tangents=quad_tangents())
    with pytest.raises(tk.MeshError, match="render needs a tangentkit.Mesh, got ndarray"):
        tk.render(np.eye(3), camera=camera)


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: tk.Camera(position=(0, 0, 1), fov=180), r"fov must be in \(0, 180\) degrees, got 180"),
        (lambda: tk.Camera(position=(0, 0, 0)), "camera position and target must differ"),
        (lambda: tk.Camera(position=(0, 0, 3), up=(0, 0, 1)), r"camera up \[0.0, 0.0, 1.0\] is parallel to the view direction"),
        (lambda: tk.Camera(position=(0, np.inf, 1)), r"camera position must be 3 finite numbers"),
        (lambda: tk.Camera(position=(0, 1, 1), up=(0, 0, 0)), "camera up must not be the zero vector"),
        (lambda: tk.Light(kind="spot"), r"light kind must be 'directional' or 'point', got 'spot'"),
        (lambda: tk.Light(kind="point"), "a point light needs a position"),
        (lambda: tk.Light(diffuse=-1), r"light diffuse must be a non-negative number or RGB triple, got -1"),
        (lambda: tk.Material(shininess=-2), r"shininess must be a non-negative number, got -2"),
    ],
)
def test_scene_objects_reject_bad_values(build, message):
    with pytest.raises(tk.OptionError, match=message):
        build()


def test_mipmaps_stay_at_level_0_when_texels_are_larger_than_pixels():
    camera = tk.Camera(position=(0, 0, 3), up=(0, 1, 0), fov=40)  # 8 texels over ~50 pixels
    checker = checker_map(8, np.radians(35))
    mipped = tk.render(flat_quad(), camera=camera, normal_map=checker, tangents=quad_tangents(), size=48)
    level0 = tk.render(flat_quad(), camera=camera, normal_map=checker, tangents=quad_tangents(), size=48, mipmaps=False)
    assert np.array_equal(mipped.image, level0.image)
    assert np.abs(level0.image - tk.render(flat_quad(), camera=camera, size=48).image).max() > 0.05


def test_framing_fits_the_bounding_sphere_in_the_picture(sphere):
    mesh, _ = sphere
    for direction in ((1, 0, 0), (0.3, -0.5, 0.8), (0, 0, -1)):
        camera = tk.Camera.framing(mesh, direction=direction, fov=30)
        assert np.allclose(camera.target, 0, atol=1e-12)
        assert np.allclose(camera.forward, -np.asarray(direction) / np.linalg.norm(direction))
        coverage = tk.render(mesh, camera=camera, size=64).coverage
        assert not coverage[[0, -1]].any() and not coverage[:, [0, -1]].any()  # nothing clipped
        # the silhouette's angular radius is asin(sin(15 deg) / 1.05): its share of the picture height by hand
        rows = np.flatnonzero(coverage.any(axis=1))
        expected = np.tan(np.arcsin(np.sin(np.radians(15)) / 1.05)) / np.tan(np.radians(15))
        assert (rows[-1] - rows[0] + 1) / 64 == pytest.approx(expected, abs=2 / 64)


def test_base_colour_and_normal_map_combine():
    a = np.radians(50)
    rgb = np.float32([(np.sin(a) + 1) / 2, 0.5, (np.cos(a) + 1) / 2])
    camera = tk.Camera(position=(0, 0, 4), up=(0, 1, 0), fov=20)
    picture = tk.render(flat_quad(), camera=camera, light=tk.Light(direction=(0, 0, 1)), material=tk.Material(specular=0.0),
                        normal_map=np.tile(rgb, (8, 8, 1)), base_color=np.tile(np.float32([1.0, 0.5, 0.0]), (4, 4, 1)),
                        tangents=quad_tangents(), size=9)
    lambert = 0.8 * np.cos(a)
    assert picture.image[4, 4] == pytest.approx([0.04 + lambert, 0.04 + 0.5 * lambert, 0.04], abs=1e-6)


def test_render_cli_with_a_texture(tmp_path, capsys):
    tk.save(flat_quad(), tmp_path / "quad.obj")
    tk.write_image(tmp_path / "red.png", np.tile(np.float32([1.0, 0.0, 0.0]), (4, 4, 1)), bits=8)
    out = tmp_path / "red_quad.png"
    assert main(["render", str(tmp_path / "quad.obj"), "--texture", str(tmp_path / "red.png"), "-o", str(out), "--size", "24", "--up", "y"]) == 0
    picture = tk.read_image(out)
    inside = picture[12, 12]
    # green and blue get no diffuse light, only ambient and the white highlight; red gets all three
    assert inside[0] > inside[1] + 0.1 and abs(inside[1] - inside[2]) < 1e-4
    assert "texture" in capsys.readouterr().out.strip().splitlines()[-1]
    with pytest.raises(SystemExit) as exit_:
        main(["render", str(tmp_path / "quad.obj"), "-o", str(out), "--samples", "0"])
    assert exit_.value.code == 2
    assert "argument --samples: must be an integer from 1 to 16, got '0'" in capsys.readouterr().err
