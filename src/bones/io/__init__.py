"""Reading and writing files: one package per format, and `load` / `save` over all of them."""

from bones.io.asset import Asset
from bones.io.registry import FORMATS, Format, detect, format_for_suffix, load, save

__all__ = ["FORMATS", "Asset", "Format", "detect", "format_for_suffix", "load", "save"]
