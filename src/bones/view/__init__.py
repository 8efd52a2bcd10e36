"""The browser viewer and the Jupyter widget: bones' glTF export of a file played by three.js.

::

    bones view Fox.glb                   # a local page at http://127.0.0.1:8765/
    bones.show("Fox.glb", clip="Walk")   # in a notebook: a widget with two-way state

The page, the widget and the static HTML (:func:`to_html`) run the same viewer
(``static/viewer.js``) on the same three.js build (``static/three.js``, version in
``static/three-VERSION``), shipped with the package so that everything works offline.
``import bones.view`` is light: anywidget and the glTF writer load when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from bones import _lazy_exports

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "Payload": "bones.view.payload",
    "payload_of": "bones.view.payload",
    "ViewServer": "bones.view.server",
    "to_html": "bones.view.html",
    "show": "bones.view.widget",
}

__all__ = ["Payload", "ViewServer", "payload_of", "show", "to_html"]

__getattr__, __dir__ = _lazy_exports("bones.view", _EXPORTS, globals())

if TYPE_CHECKING:
    from bones.view.html import to_html
    from bones.view.payload import Payload, payload_of
    from bones.view.server import ViewServer
    from bones.view.widget import show
