"""The ``bones`` command line."""

from bones.cli.app import main

__all__ = ["main"]
