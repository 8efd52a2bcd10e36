"""`Material`: how a mesh's surface looks, glTF 2.0's metallic-roughness model.

A :class:`Material` is plain immutable data (no GL): a base colour factor and texture, the
metallic and roughness factors, an emissive colour and texture with its strength
(``KHR_materials_emissive_strength``), the alpha mode (OPAQUE, MASK with a cutoff, BLEND)
and whether both faces are drawn. A :class:`TextureRef` is an image with the texture
coordinate set it samples and its ``KHR_texture_transform`` (offset, rotation, scale).
Vertex colours (glTF ``COLOR_0``) live on the :class:`bones.Skin` (``colors``) and multiply
the base colour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: The glTF alpha modes.
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")


def _image(a: ArrayLike) -> NDArray[np.uint8]:
    img = np.asarray(a)
    if img.ndim != 3 or img.shape[2] != 4 or img.dtype != np.uint8:
        raise ValueError(f"a texture image must be (H, W, 4) uint8 RGBA, got {img.shape} "
                         f"{img.dtype}")
    if img.flags.writeable:
        img = img.copy()
        img.setflags(write=False)
    return img


def _vector(value: Any, n: int, name: str, low: float | None = 0.0,
            high: float | None = None) -> tuple[float, ...]:
    if isinstance(value, (tuple, list)):
        items: Any = value
    elif isinstance(value, (int, float)):
        items = (value,)
    else:
        items = np.asarray(value, dtype=np.float64).reshape(-1).tolist()
    try:
        v = tuple(float(x) for x in items)
    except (TypeError, ValueError, OverflowError):
        v = ()
    if len(v) != n or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{name} must be {n} finite numbers, got {value!r}")
    if (low is not None and min(v) < low) or (high is not None and max(v) > high):
        raise ValueError(f"{name} {list(v)} must lie in {low}..{high}")
    return v


@dataclass(frozen=True, eq=False)
class TextureRef:
    """An image sampled by a material.

    image: (H, W, 4) uint8 RGBA, top row first (as glTF and PNG store it; u runs right, v
    down). texcoord: the mesh's texture coordinate set it samples (glTF ``TEXCOORD_n``).
    offset (2,), rotation (radians, counter-clockwise in uv space as
    ``KHR_texture_transform`` has it) and scale (2,): the uv transform.
    """

    image: NDArray[np.uint8]
    texcoord: int = 0
    offset: tuple[float, float] = (0.0, 0.0)
    rotation: float = 0.0
    scale: tuple[float, float] = (1.0, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "image", _image(self.image))
        if not isinstance(self.texcoord, (int, np.integer)) or self.texcoord < 0:
            raise ValueError(f"texcoord must be a set number >= 0, got {self.texcoord!r}")
        object.__setattr__(self, "texcoord", int(self.texcoord))
        object.__setattr__(self, "offset", _vector(self.offset, 2, "offset", None))
        object.__setattr__(self, "rotation", _vector(self.rotation, 1, "rotation", None)[0])
        object.__setattr__(self, "scale", _vector(self.scale, 2, "scale", None))

    @property
    def transformed(self) -> bool:
        """Whether the uv transform is anything but the identity."""
        return self.offset != (0.0, 0.0) or self.rotation != 0.0 or self.scale != (1.0, 1.0)

    def uv_matrix(self) -> NDArray[np.float64]:
        """The (3, 3) matrix taking (u, v, 1) to the sampled coordinates: translation ·
        rotation · scale, exactly as ``KHR_texture_transform`` defines it."""
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        t = np.array([[1, 0, self.offset[0]], [0, 1, self.offset[1]], [0, 0, 1.0]])
        r = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1.0]])
        k = np.diag([self.scale[0], self.scale[1], 1.0])
        return t @ r @ k

    def transform(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Texture coordinates (..., 2) after the uv transform."""
        m = self.uv_matrix()
        p = np.asarray(uv, dtype=np.float64)
        return p @ m[:2, :2].T + m[:2, 2]


@dataclass(frozen=True, eq=False)
class Material:
    """A surface in glTF's metallic-roughness model.

    - ``base_color`` RGBA factor in 0..1 (linear), times the vertex colours and the
      ``base_color_texture``.
    - ``metallic``, ``roughness`` factors in 0..1 (glTF's defaults: 1 and 1).
    - ``emissive`` RGB factor in 0..1 times ``emissive_strength`` (>= 0,
      ``KHR_materials_emissive_strength``) times the ``emissive_texture``: light the surface
      gives off, added after lighting.
    - ``alpha_mode``: "OPAQUE" (alpha ignored), "MASK" (a fragment of alpha below
      ``alpha_cutoff`` is not drawn, the rest is opaque) or "BLEND" (blended over what is
      behind, drawn after the opaque meshes, back to front).
    - ``double_sided``: draw back faces too (else they are culled).
    - ``name``.
    """

    base_color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    base_color_texture: TextureRef | None = None
    metallic: float = 1.0
    roughness: float = 1.0
    emissive: tuple[float, float, float] = (0.0, 0.0, 0.0)
    emissive_strength: float = 1.0
    emissive_texture: TextureRef | None = None
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    name: str = field(default="")

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "base_color", _vector(self.base_color, 4, "base_color", 0.0, 1.0))
        put(self, "metallic", _vector(self.metallic, 1, "metallic", 0.0, 1.0)[0])
        put(self, "roughness", _vector(self.roughness, 1, "roughness", 0.0, 1.0)[0])
        put(self, "emissive", _vector(self.emissive, 3, "emissive", 0.0, 1.0))
        put(self, "emissive_strength",
            _vector(self.emissive_strength, 1, "emissive_strength", 0.0)[0])
        put(self, "alpha_cutoff", _vector(self.alpha_cutoff, 1, "alpha_cutoff", 0.0)[0])
        if self.alpha_mode not in ALPHA_MODES:
            raise ValueError(f"alpha_mode must be one of {', '.join(ALPHA_MODES)}, got "
                             f"{self.alpha_mode!r}")
        for name in ("base_color_texture", "emissive_texture"):
            tex = getattr(self, name)
            if tex is not None and not isinstance(tex, TextureRef):
                raise ValueError(f"{name} must be a TextureRef or None, got "
                                 f"{type(tex).__name__}")
        put(self, "double_sided", bool(self.double_sided))
        put(self, "name", str(self.name))

    @property
    def blended(self) -> bool:
        """Whether it is drawn blended (after the opaque meshes, back to front)."""
        return self.alpha_mode == "BLEND"

    @property
    def emission(self) -> tuple[float, float, float]:
        """The emitted RGB factor: ``emissive`` times ``emissive_strength``."""
        return tuple(c * self.emissive_strength for c in self.emissive)  # type: ignore[return-value]

    def replace(self, **changes: Any) -> Material:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def describe(self) -> str:
        """One line: what differs from glTF's default material."""
        parts = [self.alpha_mode.lower()]
        if self.alpha_mode == "MASK":
            parts[-1] += f" < {self.alpha_cutoff:g}"
        parts.append("base " + " ".join(f"{c:.3g}" for c in self.base_color))
        if self.base_color_texture is not None:
            h, w = self.base_color_texture.image.shape[:2]
            parts.append(f"texture {w}x{h}")
        parts.append(f"metallic {self.metallic:g} roughness {self.roughness:g}")
        if any(self.emission):
            parts.append("emissive " + " ".join(f"{c:.3g}" for c in self.emission))
        if self.double_sided:
            parts.append("double-sided")
        return ", ".join(parts)
