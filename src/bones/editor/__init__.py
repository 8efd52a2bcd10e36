"""The puppet editor: the tutorial's interactive bone tool grown into a real one.

The model and controller (:class:`Document`, :class:`Controller`) are plain Python and run
without a display; :func:`bones.editor.window.run` opens the pygame-ce / OpenGL window.
"""

from bones.editor.controller import BINDINGS, Controller, help_lines
from bones.editor.document import Document
from bones.editor.files import (
    Autosaver,
    as_asset,
    attach_mesh,
    dump_frame,
    dumps_path,
    new_document,
    open_document,
    recovery_path,
    save_document,
    write_recovery,
)
from bones.editor.history import Command, History, Snapshot
from bones.editor.timeline import Timeline
from bones.editor.view import View, pick

__all__ = [
    "BINDINGS",
    "Autosaver",
    "Command",
    "Controller",
    "Document",
    "History",
    "Snapshot",
    "Timeline",
    "View",
    "as_asset",
    "attach_mesh",
    "dump_frame",
    "dumps_path",
    "help_lines",
    "new_document",
    "open_document",
    "pick",
    "recovery_path",
    "save_document",
    "write_recovery",
]
