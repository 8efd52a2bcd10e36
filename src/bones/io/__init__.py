"""Reading and writing files: one module per format, and `load` / `save` over all of them."""

from bones.io.asset import Asset
from bones.io.formats import FORMATS, Format, detect, load, save

__all__ = ["FORMATS", "Asset", "Format", "detect", "load", "save"]
