"""Reading glTF 2.0 (.gltf with external or base64 buffers, and .glb) into an Asset.

The jobs, one module each: :mod:`~bones.io.gltf.container` (GLB chunks, the JSON and the
shape of its objects), :mod:`~bones.io.gltf.data` (buffers, views, accessors and their memory
budget), :mod:`~bones.io.gltf.nodes` (the skeleton and scenes),
:mod:`~bones.io.gltf.meshes` (skins and meshes), :mod:`~bones.io.gltf.images` (textures,
from an allow-list of formats), :mod:`~bones.io.gltf.animations` (clips) and
:mod:`~bones.io.gltf.extras` (what bones carried for other formats).

The file is untrusted: buffers and images are read only from data URIs or regular files
inside the file's folder (and `allow_paths`), at most their declared size; images are
decoded only as PNG, JPEG or WebP within a pixel budget; accessor arrays share one memory
budget. Every failure is a :class:`bones.FormatError` naming the file and the place.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from bones.errors import Diagnostics, FormatError
from bones.io.asset import Asset
from bones.io.files import read_regular
from bones.io.gltf import animations, meshes, nodes, springs
from bones.io.gltf.container import load_container
from bones.io.gltf.data import MAX_UNBACKED_BYTES, BinaryData, is_int
from bones.io.gltf.document import Document, GltfExtras
from bones.io.gltf.extras import carried
from bones.io.gltf.images import MAX_IMAGE_PIXELS

__all__ = ["GltfExtras", "read"]


def read(path: Path, strict: bool = False, *,
         allow_paths: list[str | os.PathLike] | tuple[str | os.PathLike, ...] = (),
         max_image_pixels: int = MAX_IMAGE_PIXELS,
         max_unbacked_bytes: int = MAX_UNBACKED_BYTES) -> Asset:
    """A glTF 2.0 file (.gltf or .glb) as an Asset.

    strict: warnings become FormatErrors. allow_paths: folders besides the file's own that
    buffer and image URIs may name (absolute, or relative to the current directory).
    max_image_pixels: the largest image decoded, in pixels (width × height).
    max_unbacked_bytes: bytes that accessors no buffer backs (zero-filled, sparse) may take.
    """
    if isinstance(allow_paths, (str, os.PathLike)):
        allow_paths = (allow_paths,)
    if not isinstance(allow_paths, (list, tuple)) or not all(
            isinstance(p, (str, os.PathLike)) for p in allow_paths):
        raise TypeError(f"allow_paths must be a list of folders, got {allow_paths!r}")
    for name, value in (("max_image_pixels", max_image_pixels),
                        ("max_unbacked_bytes", max_unbacked_bytes)):
        if not is_int(value) or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    try:
        return _read(path if isinstance(path, Path) else Path(path), strict, tuple(allow_paths),
                     max_image_pixels, max_unbacked_bytes)
    except (TypeError, AttributeError, OverflowError, KeyError, IndexError) as e:
        # A value of a type the checks did not foresee: still the file's fault.
        raise FormatError(f"malformed glTF ({type(e).__name__}: {e})"[:300], path) from None
    except (RecursionError, MemoryError) as e:
        raise FormatError(f"the file needs more than bones allows ({type(e).__name__})",
                          path) from None


def _read(path: Path, strict: bool, allow_paths: tuple[str | os.PathLike, ...] = (),
          max_image_pixels: int = MAX_IMAGE_PIXELS,
          max_unbacked_bytes: int = MAX_UNBACKED_BYTES) -> Asset:
    # The file as named may be a symbolic link: read what it leads to (URIs stay relative
    # to the folder it is named in).
    gltf, blob = load_container(path, read_regular(path, name=str(path), source=path,
                                                   follow_links=True))
    data = BinaryData(path, gltf, blob, allow_paths=allow_paths,
                      max_unbacked_bytes=max_unbacked_bytes)
    doc = Document(path, gltf, data, Diagnostics(path, strict), max_image_pixels)
    skeleton, bone_of = nodes.skeleton(doc)
    nodes.scenes(doc, skeleton, bone_of)
    skins = meshes.MeshReader(doc, skeleton, bone_of).skins()
    clips = animations.clips(doc, skeleton, bone_of)
    extras: dict[str, Any] = {"gltf": doc.extras}
    extras.update(carried(gltf))
    extras.update(springs.read(doc, skeleton, bone_of))
    return Asset(skeleton, clips, skins, warnings=list(doc.diag.messages), source=str(path),
                 format="gltf", extras=extras)
