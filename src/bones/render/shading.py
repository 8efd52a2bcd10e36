"""How a :class:`bones.skin.Material` is drawn: the light, the mesh program's uniforms for a
material, the back-to-front order of blended triangles, and the key of a skin's morph
weights.

The light is one white directional light of intensity :data:`LIGHT` from
:func:`light_direction` plus a uniform ambient :data:`AMBIENT`; the surface formula is the
mesh fragment shader's (:data:`bones.render.shaders.MESH_FS`, described there).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.render.camera import Camera, OrbitCamera
from bones.skin.material import Material, TextureRef

#: Intensity of the uniform ambient light and of the directional key light.
AMBIENT = 0.35
LIGHT = 0.65

#: How a skin without a material is drawn: its colours (grey by default) and texture,
#: dielectric, rough, both faces, alpha blended in the order drawn.
PLAIN = Material(metallic=0.0, double_sided=True)

_ALPHA = {"OPAQUE": 0, "MASK": 1, "BLEND": 2}
_IDENTITY = np.eye(3, dtype=np.float32)


def material_of(skin: Any) -> Material:
    """The skin's material, or :data:`PLAIN` where it has none."""
    mat = getattr(skin, "material", None)
    return PLAIN if mat is None else mat


def blended(skin: Any) -> bool:
    """Whether the skin is drawn blended, after the opaque ones and back to front."""
    mat = getattr(skin, "material", None)
    return mat is not None and mat.blended


def light_direction(camera: Camera) -> tuple[float, float, float]:
    """The key light: a unit vector towards it, from above and behind the camera's right
    shoulder."""
    if isinstance(camera, OrbitCamera):
        d = camera.eye - np.asarray(camera.target) + np.array([0.0, camera.distance, 0.0])
    else:
        d = np.array([0.3, 0.5, 1.0])
    d = d / np.linalg.norm(d)
    return (float(d[0]), float(d[1]), float(d[2]))


def _uv(tex: TextureRef | None) -> bytes:
    m = _IDENTITY if tex is None else tex.uv_matrix().astype(np.float32)
    return np.ascontiguousarray(m.T).tobytes()      # GLSL matrices are column-major


def set_material(prog: Any, skin: Any, camera: Camera, tint: NDArray, lit: bool) -> None:
    """Set the mesh program's surface uniforms for the skin's material under the camera."""
    mat = material_of(skin)
    legacy = getattr(skin, "material", None) is None
    prog["base_factor"].value = mat.base_color
    prog["metallic"].value = mat.metallic
    prog["roughness"].value = mat.roughness
    prog["emission"].value = mat.emission
    prog["alpha_mode"].value = 2 if legacy else _ALPHA[mat.alpha_mode]
    prog["alpha_cutoff"].value = mat.alpha_cutoff
    prog["base_uv"].write(_uv(mat.base_color_texture))
    prog["emissive_uv"].write(_uv(mat.emissive_texture))
    prog["tint"].value = tuple(float(v) for v in tint)
    prog["lit"].value = bool(lit)
    prog["ambient"].value = AMBIENT
    prog["light"].value = LIGHT
    prog["light_dir"].value = light_direction(camera)
    if isinstance(camera, OrbitCamera):
        prog["perspective"].value = True
        prog["eye"].value = tuple(float(v) for v in camera.eye)
    else:
        prog["perspective"].value = False
        prog["eye"].value = (0.0, 0.0, 1.0)


def depths(clip: NDArray) -> NDArray[np.float64]:
    """Normalised device depth (N,) of clip-space points (N, 4): larger is farther."""
    c = np.asarray(clip, dtype=np.float64)
    return c[:, 2] / c[:, 3]


def back_to_front(clip: NDArray, triangles: NDArray) -> NDArray[np.int64]:
    """The order (T,) in which to draw triangles (T, 3) of vertices at clip-space positions
    (V, 4) so that blending composes them correctly: farthest centroid depth first."""
    z = depths(clip)[np.asarray(triangles)].mean(axis=1)
    return np.argsort(-z, kind="stable")
