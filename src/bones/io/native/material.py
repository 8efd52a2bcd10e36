"""A skin's :class:`bones.skin.Material` in the native format, and its shared images.

A skin's ``material`` object holds the material's fields under their attribute names
(``base_color``, ``metallic``, ``roughness``, ``emissive``, ``emissive_strength``,
``alpha_mode``, ``alpha_cutoff``, ``double_sided``, ``name``) and its texture references
(``base_color_texture``, ``emissive_texture``): ``{"image": k, "texcoord", "offset",
"rotation", "scale"}``, where ``k`` indexes the document's ``images`` list of uint8
(H, W, 4) RGBA typed arrays, so an image several textures sample is stored once. Every value
is checked by the :class:`Material` / :class:`TextureRef` rules, a bad one a FormatError
naming its JSON place (``skins[0].material.alpha_mode``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from bones.errors import excerpt
from bones.skin.material import Material, TextureRef

if TYPE_CHECKING:
    from bones.io.native.document import _Decoder

#: A material's plain fields and the JSON types each may have.
_FIELDS: dict[str, tuple[type, ...]] = {
    "base_color": (list,), "metallic": (int, float), "roughness": (int, float),
    "emissive": (list,), "emissive_strength": (int, float), "alpha_mode": (str,),
    "alpha_cutoff": (int, float), "double_sided": (bool,), "name": (str,)}
_TEXTURES = ("base_color_texture", "emissive_texture")
#: A texture reference's fields beside its image, and their JSON types.
_TEXTURE_FIELDS: dict[str, tuple[type, ...]] = {
    "texcoord": (int,), "offset": (list,), "rotation": (int, float), "scale": (list,)}
_PROBE = np.zeros((1, 1, 4), np.uint8)


class ImageTable:
    """The document's ``images``: each distinct image array once, in first-use order."""

    def __init__(self) -> None:
        self.images: list[NDArray[np.uint8]] = []
        self._index: dict[int, int] = {}

    def index(self, image: NDArray[np.uint8]) -> int:
        key = id(image)
        if key not in self._index:
            self._index[key] = len(self.images)
            self.images.append(image)
        return self._index[key]


def material_json(m: Material, images: ImageTable) -> dict[str, Any]:
    """A material as its JSON object, its images added to `images`."""
    out: dict[str, Any] = {f: list(v) if isinstance(v, tuple) else v
                           for f in _FIELDS for v in [getattr(m, f)]}
    for f in _TEXTURES:
        tex = getattr(m, f)
        if tex is not None:
            out[f] = {"image": images.index(tex.image), "texcoord": tex.texcoord,
                      "offset": list(tex.offset), "rotation": tex.rotation,
                      "scale": list(tex.scale)}
    return out


def _checked(d: _Decoder, obj: dict[str, Any], fields: dict[str, tuple[type, ...]],
             where: str, make: Any) -> dict[str, Any]:
    """The present `fields` of `obj`, each of its JSON type and accepted by `make` alone."""
    out = {}
    for key, kinds in fields.items():
        if obj.get(key) is None:
            continue
        value = d.typed(obj[key], key, kinds, f"{where}.{key}")
        if isinstance(value, list) and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool)
                and abs(v) <= 1e308 for v in value):
            raise d.error(f"{where}.{key}", f"expected a list of numbers, got {excerpt(value)}")
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1 << 62:
            raise d.error(f"{where}.{key}", f"number out of range: {excerpt(value)}")
        try:
            make(**{key: value})
        except (ValueError, TypeError) as e:
            raise d.error(f"{where}.{key}", str(e)) from None
        out[key] = value
    return out


def _texture(d: _Decoder, obj: Any, where: str, images: list[NDArray[np.uint8]]
             ) -> TextureRef:
    if not isinstance(obj, dict):
        raise d.error(where, f"expected a texture object, got {excerpt(obj)}")
    k = d.field(obj, "image", int, where)
    if not 0 <= k < len(images):
        raise d.error(f"{where}.image", f"expected an index into the {len(images)} images, "
                      f"got {k}")
    fields = _checked(d, obj, _TEXTURE_FIELDS, where,
                      lambda **kw: TextureRef(_PROBE, **kw))
    return TextureRef(images[k], **fields)


def material(d: _Decoder, obj: Any, where: str, images: list[NDArray[np.uint8]]) -> Material:
    """The material a JSON object stores (its textures' images from `images`)."""
    if not isinstance(obj, dict):
        raise d.error(where, f"expected a material object, got {excerpt(obj)}")
    fields: dict[str, Any] = _checked(d, obj, _FIELDS, where, Material)
    for f in _TEXTURES:
        if obj.get(f) is not None:
            fields[f] = _texture(d, obj[f], f"{where}.{f}", images)
    return Material(**fields)


def read_images(d: _Decoder, doc: dict[str, Any]) -> list[NDArray[np.uint8]]:
    """The document's ``images``, each a uint8 (H, W, 4) RGBA array."""
    out = []
    for k, obj in enumerate(d.items(doc, "images", "document")):
        image = d.array(obj, f"images[{k}]", "uint8")
        if image.ndim != 3 or image.shape[2] != 4:
            raise d.error(f"images[{k}]", f"expected an RGBA image of shape (H, W, 4), got "
                          f"shape {list(image.shape)}")
        image.setflags(write=False)
        out.append(image)
    return out
