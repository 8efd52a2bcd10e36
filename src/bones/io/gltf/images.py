"""Decoding glTF images through an allow-list: PNG, JPEG, and WebP where Pillow has it.

The format is chosen by the image's first bytes, and must agree with the declared mimeType
where there is one; Pillow is asked to open only that one format (never its whole plugin
set, so an EPS, PSD or PDF "image" is refused here and no external program such as
Ghostscript ever runs). The image's size is read from its header and checked against a pixel
budget before any pixel is decoded, so a decompression bomb costs nothing.
"""

from __future__ import annotations

import io
import warnings

import numpy as np
from numpy.typing import NDArray

from bones.errors import FormatError

#: The largest image decoded by default, in pixels (width × height): 64 Mpx.
MAX_IMAGE_PIXELS = 64_000_000

#: (Pillow format, mimeType, test on the first 16 bytes) of the formats bones decodes.
_KINDS = (("PNG", "image/png", lambda head: head[:8] == b"\x89PNG\r\n\x1a\n"),
          ("JPEG", "image/jpeg", lambda head: head[:3] == b"\xff\xd8\xff"),
          ("WEBP", "image/webp", lambda head: head[:4] == b"RIFF" and head[8:12] == b"WEBP"))


def _has_webp() -> bool:
    from PIL import features

    return bool(features.check_module("webp"))


def image_format(head: bytes, mime: object) -> str:
    """Pillow's name for the format of an image starting with `head`, declared as `mime`
    (None where the file does not say). Raises ValueError saying why it is refused."""
    found = next(((name, kind) for name, kind, test in _KINDS if test(head)), None)
    if found is None:
        allowed = "PNG, JPEG or WebP" if _has_webp() else "PNG or JPEG"
        raise ValueError(f"not a {allowed} image (it starts with {bytes(head[:8])!r}; other "
                         "formats are not decoded)")
    name, kind = found
    if mime is not None and mime != kind:
        raise ValueError(f"its bytes are {name} but its mimeType says {mime!r}"[:200])
    if name == "WEBP" and not _has_webp():
        raise ValueError("a WebP image, and this Pillow cannot decode WebP")
    return name


def decode(raw: bytes, mime: object, where: str, path: object,
           max_pixels: int = MAX_IMAGE_PIXELS) -> NDArray[np.uint8]:
    """An image file's pixels as RGBA, shape (H, W, 4) uint8.

    mime: the declared mimeType (None if not given); where: the image's place in the file
    (``"image 0"``) and path: the file, for messages; max_pixels: the pixel budget. Anything
    but an allow-listed format, an image over the budget, or one that does not decode is a
    FormatError.
    """
    from PIL import Image, UnidentifiedImageError

    def refuse(why: str) -> FormatError:
        return FormatError(f"{where}: cannot decode ({why})", path)

    try:
        name = image_format(bytes(raw[:16]), mime)
    except ValueError as e:
        raise refuse(str(e)) from None
    if name == "WEBP":
        from PIL import WebPImagePlugin  # noqa: F401  (registers WebP without every plugin)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(raw), formats=[name]) as im:
                width, height = im.size
                if width * height > max_pixels:
                    raise refuse(f"{width} × {height} = {width * height} pixels exceed the "
                                 f"budget of {max_pixels} (max_image_pixels)")
                return np.asarray(im.convert("RGBA"), dtype=np.uint8)
    except FormatError:
        raise
    except Image.DecompressionBombError as e:
        raise refuse(f"over Pillow's own pixel limit: {e}") from None
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError, EOFError) as e:
        raise refuse(f"{type(e).__name__}: {e}"[:300]) from None
