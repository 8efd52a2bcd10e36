"""Materials on screen: golden images of coloured untextured materials (a glTF written here
and the factor-only Khronos samples), and pixel checks of the surface formula, MASK, BLEND
order, culling, emission and the texture transform against values computed here, on the GPU
skinning path and the CPU one alike."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.render import OrbitCamera
from bones.render.scene import Scene, View
from bones.render.shading import AMBIENT, LIGHT, light_direction
from bones.skin.material import Material, TextureRef
from material_support import cube, lit_colour, write_gltf
from render_support import assert_golden, difference, headless

from conftest import data_file

CAM = OrbitCamera(target=(0, 0, 0), distance=4.0, yaw=0.0, pitch=0.0)
SIZE = (64, 64)
BACKGROUND = (0.0, 0.0, 1.0, 1.0)


def root():
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("Root")
    s = b.build()
    return bones.fk(s, s.rest_pose())


def quad(material, *, z=0.0, half=1.0, colors=None, facing=1.0, uv=None):
    """A square at depth z facing +z (facing -1: facing away, wound the other way)."""
    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * half
    pos[:, 2] = z
    tri = [[0, 1, 2], [0, 2, 3]] if facing > 0 else [[0, 2, 1], [0, 3, 2]]
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float) if uv is None else uv
    return bones.Skin(pos, np.zeros((4, 1), int), np.ones((4, 1)), np.eye(4)[None],
                      normals=np.tile([0, 0, facing], (4, 1)), triangles=tri, colors=colors,
                      uv=uv, material=material)


def draw(skins, gpu=True, size=SIZE):
    r = headless(size)
    r.begin(CAM, background=BACKGROUND)
    r.draw_skins(skins, root(), gpu=gpu)
    return r.read()[..., :3].astype(float)


def expected(base, material, point=(0.0, 0.0, 0.0), normal=(0, 0, 1)):
    view = CAM.eye - np.asarray(point)
    c = lit_colour(np.asarray(base)[:3], material.metallic, material.roughness, normal,
                   light_direction(CAM), view, AMBIENT, LIGHT, np.asarray(material.emission))
    return np.clip(c, 0, 1) * 255


@pytest.mark.parametrize("gpu", [True, False], ids=["gpu", "cpu"])
@pytest.mark.parametrize("material", [
    Material(base_color=(0.9, 0.2, 0.1, 1), metallic=0.0, roughness=0.8),
    Material(base_color=(0.6, 0.6, 0.65, 1), metallic=1.0, roughness=0.4),
    Material(base_color=(0.2, 0.7, 0.3, 1), metallic=0.5, roughness=0.5,
             emissive=(0.1, 0.0, 0.3), emissive_strength=2.0),
], ids=["dielectric", "metal", "emissive"])
def test_the_centre_pixel_is_the_lighting_formula(material, gpu):
    image = draw([quad(material)], gpu)
    want = expected(material.base_color, material)
    assert np.abs(image[32, 32] - want).max() <= 3, (image[32, 32], want)


def test_a_grey_robot_shows_its_colour():
    # glTF's default metallic 1, roughness 1: no black metal for want of an environment
    mat = Material(base_color=(0.5, 0.5, 0.5, 1))
    centre = draw([quad(mat)])[32, 32]
    ndl = max(np.dot([0, 0, 1], light_direction(CAM)), 0)
    assert np.abs(centre - 0.5 * (AMBIENT + LIGHT * ndl) * 255).max() <= 3, centre


def test_vertex_colours_multiply_the_base_colour():
    mat = Material(base_color=(1.0, 0.5, 1.0, 1), metallic=0.0, roughness=1.0)
    colors = np.tile([0.5, 1.0, 0.0], (4, 1))
    centre = draw([quad(mat, colors=colors)])[32, 32]
    assert np.abs(centre - expected((0.5, 0.5, 0.0), mat)).max() <= 3, centre


def _alpha_ramp(mode, cutoff=0.5):
    """A quad whose vertex alpha runs 0 at its left edge to 1 at its right, in `mode`."""
    mat = Material(base_color=(1, 1, 1, 1), metallic=0.0, roughness=1.0, alpha_mode=mode,
                   alpha_cutoff=cutoff)
    colors = np.array([[1, 0, 0, 0], [1, 0, 0, 1], [1, 0, 0, 1], [1, 0, 0, 0]], float)
    return mat, quad(mat, colors=colors, half=1.4)


def _columns():
    """Pixel columns across the quad of half width 1.4 and the alpha there."""
    left, right = bones.render.project(CAM.matrix(1.0), [[-1.4, 0, 0], [1.4, 0, 0]],
                                       SIZE)[:, 0]
    cols = np.arange(int(np.ceil(left)) + 1, int(right) - 1)
    return cols, (cols + 0.5 - left) / (right - left)


@pytest.mark.parametrize("gpu", [True, False], ids=["gpu", "cpu"])
def test_mask_draws_opaque_above_the_cutoff_and_nothing_below(gpu):
    mat, skin = _alpha_ramp("MASK", 0.5)
    row = draw([skin], gpu)[32]
    cols, alpha = _columns()
    red = expected((1, 0, 0), mat)
    bg = np.array(BACKGROUND[:3]) * 255
    below, above = cols[alpha < 0.45], cols[alpha > 0.55]
    assert len(below) > 5 and len(above) > 5
    assert np.abs(row[below] - bg).max() <= 1             # discarded: the background
    assert np.abs(row[above] - red).max() <= 3            # opaque: no background through


def test_opaque_ignores_alpha_and_blend_mixes_by_it():
    cols, alpha = _columns()
    bg = np.array(BACKGROUND[:3]) * 255
    mat, skin = _alpha_ramp("OPAQUE")
    red = expected((1, 0, 0), mat)
    assert np.abs(draw([skin])[32, cols] - red).max() <= 3
    _, skin = _alpha_ramp("BLEND")
    want = alpha[:, None] * red + (1 - alpha[:, None]) * bg
    assert np.abs(draw([skin])[32, cols] - want).max() <= 4


def _over(src, alpha, dst):
    return alpha * src + (1 - alpha) * dst


@pytest.mark.parametrize("gpu", [True, False], ids=["gpu", "cpu"])
@pytest.mark.parametrize("one_mesh", [False, True], ids=["two-meshes", "one-mesh"])
def test_blended_surfaces_are_drawn_back_to_front(one_mesh, gpu):
    near_mat = Material(base_color=(1, 0, 0, 0.5), metallic=0, roughness=1, alpha_mode="BLEND")
    far_mat = Material(base_color=(0, 1, 0, 0.5), metallic=0, roughness=1, alpha_mode="BLEND")
    near, far = quad(near_mat, z=0.5, half=0.5), quad(far_mat, z=-0.5, half=2.0)
    if one_mesh:        # the near quad's triangles first in the mesh, green colours after
        pos = np.concatenate([near.positions, far.positions])
        colors = np.array([[1, 0, 0, 1]] * 4 + [[0, 1, 0, 1]] * 4, float)
        skins = [bones.Skin(pos, np.zeros((8, 1), int), np.ones((8, 1)), np.eye(4)[None],
                            normals=np.tile([0, 0, 1.0], (8, 1)),
                            triangles=[[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]],
                            colors=colors, material=near_mat.replace(base_color=(1, 1, 1, .5)))]
    else:
        skins = [near, far]      # given near first: the renderer must sort them
    image = draw(skins, gpu)
    bg = np.array(BACKGROUND[:3]) * 255
    red = expected((1, 0, 0), near_mat, (0, 0, 0.5))
    green = expected((0, 1, 0), far_mat, (0, 0, -0.5))
    right = _over(red, 0.5, _over(green, 0.5, bg))
    wrong = _over(green, 0.5, _over(red, 0.5, bg))
    assert np.abs(right - wrong).max() > 30            # the order shows
    assert np.abs(image[32, 32] - right).max() <= 4, (image[32, 32], right)
    # beside the near quad only the far one: blended once over the background
    assert np.abs(image[32, 4] - _over(green, 0.5, bg)).max() <= 4


def test_blend_is_drawn_after_opaque_whatever_the_order_given():
    glass = Material(base_color=(1, 0, 0, 0.5), metallic=0, roughness=1, alpha_mode="BLEND")
    wall = Material(base_color=(0, 1, 0, 1), metallic=0, roughness=1)
    image = draw([quad(glass, z=0.5, half=0.5), quad(wall, z=-0.5)])
    want = _over(expected((1, 0, 0), glass, (0, 0, 0.5)), 0.5,
                 expected((0, 1, 0), wall, (0, 0, -0.5)))
    assert np.abs(image[32, 32] - want).max() <= 4, image[32, 32]


@pytest.mark.parametrize("gpu", [True, False], ids=["gpu", "cpu"])
def test_back_faces_are_culled_unless_double_sided(gpu):
    single = Material(base_color=(1, 1, 0, 1), metallic=0, roughness=1)
    back = draw([quad(single, facing=-1)], gpu)[32, 32]
    assert np.abs(back - np.array(BACKGROUND[:3]) * 255).max() <= 1
    double = single.replace(double_sided=True)
    seen = draw([quad(double, facing=-1)], gpu)[32, 32]
    # the back face is lit as the side seen: its normal turned towards the camera
    assert np.abs(seen - expected((1, 1, 0), double)).max() <= 3, seen


def test_emission_is_added_to_a_black_surface():
    mat = Material(base_color=(0, 0, 0, 1), metallic=0, roughness=1, emissive=(0, 1, 0),
                   emissive_strength=0.5)
    centre = draw([quad(mat)])[32, 32]
    assert np.abs(centre - expected((0, 0, 0), mat)).max() <= 3
    assert 120 < centre[1] < 150 and centre[0] < 30


def test_the_texture_transform_moves_the_texture():
    image = np.zeros((1, 2, 4), np.uint8)
    image[0, 0] = (255, 0, 0, 255)
    image[0, 1] = (0, 0, 255, 255)
    plain = Material(base_color_texture=TextureRef(image), metallic=0, roughness=1,
                     emissive=(1, 1, 1))     # emission saturates: the texture shows as is
    moved = plain.replace(base_color_texture=TextureRef(image, offset=(0.5, 0.0)))
    mat = plain.replace(emissive=(0, 0, 0))
    left = bones.render.project(CAM.matrix(1.0), [[-0.5, 0, 0]], SIZE)[0].astype(int)
    a = draw([quad(mat)])[left[1], left[0]]
    b = draw([quad(moved.replace(emissive=(0, 0, 0)))])[left[1], left[0]]
    assert a[0] > 100 and a[2] < 30        # u = 0.25: red
    assert b[2] > 100 and b[0] < 30        # u = 0.25 + 0.5: blue


# ------------------------------------------------------------------------ golden images
def _cubes(tmp_path):
    pos, nrm, tri = cube(0.5)
    prims = []
    for k, shift in enumerate((-0.7, 0.7)):
        prims.append({"POSITION": pos + np.array([shift, 0, 0], np.float32), "NORMAL": nrm,
                      "indices": tri, "material": k})
    materials = [{"name": "orange", "pbrMetallicRoughness": {
                     "baseColorFactor": [0.95, 0.45, 0.1, 1.0], "metallicFactor": 0.0,
                     "roughnessFactor": 0.5}},
                 {"name": "steel", "pbrMetallicRoughness": {
                     "baseColorFactor": [0.55, 0.6, 0.7, 1.0], "metallicFactor": 1.0,
                     "roughnessFactor": 0.35}, "emissiveFactor": [0.0, 0.05, 0.1]}]
    return bones.load(write_gltf(tmp_path / "cubes.gltf", prims, materials))


@pytest.mark.parametrize("gpu", [True, False], ids=["gpu", "cpu"])
def test_coloured_cubes_match_their_golden(tmp_path, gpu):
    asset = _cubes(tmp_path)
    scene = Scene(asset)
    r = headless((160, 120))
    cam = scene.auto_camera([0.0], 160 / 120, yaw=0.5, pitch=0.45)
    scene.draw(r, cam, 0.0, View(bones=False, gpu=gpu, background=(0.1, 0.1, 0.1, 1)))
    image = r.read()
    assert_golden(image, "material_cubes")
    # the orange cube is orange and the steel one bluish grey where each is drawn
    px = bones.render.project(cam.matrix(160 / 120), [[-0.7, 0, 0], [0.7, 0, 0]], (160, 120))
    (ox, oy), (sx, sy) = px.astype(int)
    o, s = image[oy, ox, :3].astype(int), image[sy, sx, :3].astype(int)
    assert o[0] > o[1] > o[2] and s[2] > s[0]


@pytest.mark.parametrize("name", ["RiggedSimple.glb", "RiggedFigure.glb"])
def test_factor_only_khronos_samples_match_their_goldens(name):
    asset = bones.load(data_file("gltf", name))
    scene = Scene(asset, next(iter(asset.clips)))
    r = headless((160, 160))
    cam = scene.auto_camera(scene.times(10), 1.0)
    pictures = []
    for gpu in (True, False):
        scene.draw(r, cam, 0.5, View(bones=False, gpu=gpu))
        pictures.append(r.read())
    assert_golden(pictures[0], name.split(".")[0].lower() + "_material")
    mean, frac = difference(*pictures)
    assert mean < 1.0 and frac < 0.01, (mean, frac)
    # the drawn pixels carry the material's hue, not the plain grey of no material
    base = np.asarray(asset.skins[0].material.base_color[:3])
    drawn = pictures[0][..., :3].reshape(-1, 3).astype(float)
    drawn = drawn[drawn.max(1) > 20]
    hue = drawn.mean(0) / drawn.mean(0).max()
    assert np.abs(hue - base / base.max()).max() < 0.1, (hue, base)
