"""glTF materials read into :class:`bones.skin.Material` and written back.

Read: ``pbrMetallicRoughness`` (baseColorFactor, baseColorTexture, metallicFactor,
roughnessFactor), emissiveFactor and emissiveTexture, alphaMode / alphaCutoff, doubleSided,
and the extensions ``KHR_texture_transform`` (on each texture: offset, rotation, scale and
its texCoord override) and ``KHR_materials_emissive_strength``. Images are decoded once
each through :mod:`bones.io.gltf.images` (the allow-list and pixel budget). Every value is
checked: a wrong type or range is a :class:`bones.FormatError` naming the material and
field. Parts bones does not draw (normal, occlusion and metallic-roughness textures, other
extensions) are not kept.

Written: the same fields, each only where it differs from glTF's default, the extensions
listed in ``extensionsUsed`` where used; textures as PNG in the binary buffer.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.io.gltf.container import JsonView, fields
from bones.io.gltf.document import Document
from bones.io.gltf.images import decode
from bones.skin.material import ALPHA_MODES, Material, TextureRef

TRANSFORM = "KHR_texture_transform"
EMISSIVE_STRENGTH = "KHR_materials_emissive_strength"
_NUMBER = (int, float)


class MaterialReader:
    """The materials of one document, each read once (and each image decoded once)."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self._materials: dict[int, Material] = {}
        self._images: dict[int, NDArray[np.uint8]] = {}

    def of(self, prim: Any, where: str) -> Material | None:
        """The material of a primitive (None where it names none)."""
        if prim.material is None:
            return None
        doc = self.doc
        k = doc.data.index(prim.material, doc.gltf.materials, "material", where)
        if k not in self._materials:
            self._materials[k] = self._material(k)
        return self._materials[k]

    # ------------------------------------------------------------------ fields
    def _object(self, value: Any, where: str) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, JsonView):
            raise self.doc.error(f"{where} must be an object, got {value!r}"[:200])
        return fields(value)

    def _number(self, obj: dict, key: str, default: float, where: str, low: float = 0.0,
                high: float | None = 1.0) -> float:
        v = obj.get(key, default)
        if type(v) not in _NUMBER or not abs(v) < 1e308 or v < low or (
                high is not None and v > high):
            span = f"{low:g}..{high:g}" if high is not None else f">= {low:g}"
            raise self.doc.error(f"{where} {key} must be a number in {span}, got {v!r}"[:200])
        return float(v)

    def _numbers(self, obj: dict, key: str, default: tuple, where: str,
                 low: float | None = 0.0, high: float | None = 1.0) -> tuple[float, ...]:
        v = obj.get(key, list(default))
        ok = type(v) is list and len(v) == len(default) and all(type(x) in _NUMBER for x in v)
        if ok:       # abs(x) < 1e308: finite (NaN fails it), and no int float() overflows
            ok = all(abs(x) < 1e308 for x in v) and (low is None or min(v) >= low) and (
                high is None or max(v) <= high)
        if not ok:
            span = "" if low is None else f" in {low:g}..{high:g}" if high is not None else ""
            raise self.doc.error(f"{where} {key} must be {len(default)} numbers{span}, got "
                                 f"{v!r}"[:200])
        return tuple(float(x) for x in v)

    # ---------------------------------------------------------------- material
    def _material(self, k: int) -> Material:
        doc = self.doc
        where = f"material {k}"
        mat = self._object(doc.gltf.materials[k], where)
        pbr = self._object(mat.get("pbrMetallicRoughness"), f"{where} pbrMetallicRoughness")
        here = f"{where} pbrMetallicRoughness"
        ext = self._object(mat.get("extensions"), f"{where} extensions")
        strength = self._object(ext.get(EMISSIVE_STRENGTH), f"{where} {EMISSIVE_STRENGTH}")
        mode = mat.get("alphaMode", "OPAQUE")
        if mode not in ALPHA_MODES:
            raise doc.error(f"{where} alphaMode must be one of {', '.join(ALPHA_MODES)}, got "
                            f"{mode!r}"[:200])
        double = mat.get("doubleSided", False)
        if type(double) is not bool:
            raise doc.error(f"{where} doubleSided must be true or false, got {double!r}"[:200])
        name = mat.get("name", "")
        out = Material(
            base_color=self._numbers(pbr, "baseColorFactor", (1.0, 1.0, 1.0, 1.0), here),
            base_color_texture=self._texture(pbr.get("baseColorTexture"),
                                             f"{here} baseColorTexture"),
            metallic=self._number(pbr, "metallicFactor", 1.0, here),
            roughness=self._number(pbr, "roughnessFactor", 1.0, here),
            emissive=self._numbers(mat, "emissiveFactor", (0.0, 0.0, 0.0), where),
            emissive_strength=self._number(strength, "emissiveStrength", 1.0,
                                           f"{where} {EMISSIVE_STRENGTH}", high=None),
            emissive_texture=self._texture(mat.get("emissiveTexture"),
                                           f"{where} emissiveTexture"),
            alpha_mode=mode,
            alpha_cutoff=self._number(mat, "alphaCutoff", 0.5, where, high=None),
            double_sided=double,
            name=name if isinstance(name, str) else "")
        sets = {t.texcoord for t in (out.base_color_texture, out.emissive_texture)
                if t is not None}
        if len(sets) > 1:
            doc.diag.warn(f"{where}: its textures sample different texture coordinate sets "
                          f"({', '.join(f'TEXCOORD_{n}' for n in sorted(sets))}); both are "
                          f"drawn with TEXCOORD_{texcoord_set(out)}")
        return out

    def _texture(self, value: Any, where: str) -> TextureRef | None:
        """A textureInfo object as a TextureRef (None where absent, or where its texture
        names no image)."""
        if value is None:
            return None
        doc, gltf = self.doc, self.doc.gltf
        info = self._object(value, where)
        t = doc.data.index(info.get("index"), gltf.textures, "texture", where)
        tex = gltf.textures[t]
        if not isinstance(tex, JsonView):
            raise doc.error(f"texture {t} must be an object")
        if tex.source is None:
            return None
        k = doc.data.index(tex.source, gltf.images, "image", f"texture {t}")
        if k not in self._images:
            self._images[k] = self._image(k)
        texcoord = info.get("texCoord", 0)
        ext = self._object(info.get("extensions"), f"{where} extensions")
        tr = self._object(ext.get(TRANSFORM), f"{where} {TRANSFORM}")
        texcoord = tr.get("texCoord", texcoord)
        if type(texcoord) is not int or not 0 <= texcoord < 1 << 16:
            raise doc.error(f"{where} texCoord must be a set number >= 0, got "
                            f"{texcoord!r}"[:200])
        here = f"{where} {TRANSFORM}"
        rotation = self._number(tr, "rotation", 0.0, here, low=-np.inf, high=None)
        return TextureRef(self._images[k], texcoord,
                          offset=self._numbers(tr, "offset", (0.0, 0.0), here, None, None),
                          rotation=rotation,
                          scale=self._numbers(tr, "scale", (1.0, 1.0), here, None, None))

    def _image(self, k: int) -> NDArray[np.uint8]:
        doc = self.doc
        image = doc.gltf.images[k]
        where = f"image {k}"
        if not isinstance(image, JsonView):
            raise doc.error(f"{where} must be an object")
        if image.bufferView is not None:
            raw = doc.data.view(image.bufferView, where)[0]
        elif image.uri is not None:
            raw = doc.data.uri_bytes(image.uri, where)
        else:
            raise doc.error(f"{where}: needs a uri or a bufferView")
        mime = image.mimeType
        if isinstance(image.uri, str) and image.uri.startswith("data:") and mime is None:
            declared = image.uri[5:].partition(";")[0].partition(",")[0]
            mime = declared or None
        return decode(raw, mime, where, doc.path, doc.max_image_pixels)


def texcoord_set(material: Material | None) -> int:
    """The TEXCOORD_n set a skin's ``uv`` holds for this material: the one its base colour
    texture samples (else its emissive texture's, else 0)."""
    if material is None:
        return 0
    for tex in (material.base_color_texture, material.emissive_texture):
        if tex is not None:
            return tex.texcoord
    return 0


# ---------------------------------------------------------------------- writing
class MaterialWriter:
    """Adds materials, textures and images to a pygltflib document being written; one
    glTF material per distinct :class:`Material` object, one image per distinct array.

    view: stores bytes in the binary buffer and returns the bufferView index.
    """

    def __init__(self, gltf: Any, view: Callable[[bytes], int]) -> None:
        self.gltf = gltf
        self.view = view
        self._materials: dict[int, int] = {}
        self._textures: dict[int, int] = {}
        self._keep: list[Any] = []     # objects whose id() is a key above

    def index(self, skin: Any) -> int | None:
        """The glTF material index for a skin (its material, or a plain one carrying its
        texture), or None where it has neither. The skin's ``uv`` is written as
        TEXCOORD_0, so the textures sample set 0."""
        mat = getattr(skin, "material", None)
        if mat is None:
            if skin.texture is None:
                return None
            mat = Material(base_color_texture=TextureRef(skin.texture))
        elif mat.base_color_texture is None and skin.texture is not None:
            mat = mat.replace(base_color_texture=TextureRef(skin.texture))
        key = id(mat)
        if key not in self._materials:
            self._keep.append(mat)
            self._materials[key] = self._material(mat)
        return self._materials[key]

    def _use(self, extension: str) -> None:
        used = self.gltf.extensionsUsed
        if extension not in used:
            used.append(extension)

    def _material(self, mat: Material) -> int:
        import pygltflib as g

        pbr = g.PbrMetallicRoughness()
        if mat.base_color != (1.0, 1.0, 1.0, 1.0):
            pbr.baseColorFactor = list(mat.base_color)
        pbr.baseColorTexture = self._texture_info(mat.base_color_texture)
        pbr.metallicFactor = None if mat.metallic == 1.0 else mat.metallic
        pbr.roughnessFactor = None if mat.roughness == 1.0 else mat.roughness
        out = g.Material(pbrMetallicRoughness=pbr, alphaMode=mat.alpha_mode,
                         alphaCutoff=mat.alpha_cutoff if mat.alpha_mode == "MASK" else None,
                         doubleSided=mat.double_sided,
                         emissiveFactor=list(mat.emissive) if any(mat.emissive) else None,
                         emissiveTexture=self._texture_info(mat.emissive_texture))
        if mat.name:
            out.name = mat.name
        if mat.emissive_strength != 1.0:
            self._use(EMISSIVE_STRENGTH)
            out.extensions = {EMISSIVE_STRENGTH: {"emissiveStrength": mat.emissive_strength}}
        self.gltf.materials.append(out)
        return len(self.gltf.materials) - 1

    def _texture_info(self, tex: TextureRef | None) -> Any:
        import pygltflib as g

        if tex is None:
            return None
        info = g.TextureInfo(index=self._texture(tex.image))
        if tex.transformed:
            self._use(TRANSFORM)
            info.extensions = {TRANSFORM: {"offset": list(tex.offset),
                                           "rotation": tex.rotation,
                                           "scale": list(tex.scale)}}
        return info

    def _texture(self, rgba: NDArray[np.uint8]) -> int:
        import pygltflib as g
        from PIL import Image

        key = id(rgba)
        if key not in self._textures:
            out = io.BytesIO()
            Image.fromarray(np.ascontiguousarray(rgba), "RGBA").save(out, format="PNG")
            self.gltf.images.append(g.Image(bufferView=self.view(out.getvalue()),
                                            mimeType="image/png"))
            self.gltf.textures.append(g.Texture(source=len(self.gltf.images) - 1))
            self._keep.append(rgba)
            self._textures[key] = len(self.gltf.textures) - 1
        return self._textures[key]
