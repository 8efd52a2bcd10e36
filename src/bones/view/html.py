"""The static viewer: one HTML snippet with three.js, the viewer and the glTF inlined.

For places that run no kernel and no server (nbviewer, a notebook exported to HTML, a page
of its own): it plays the clips with every control of the viewer, but talks to no Python.
"""

from __future__ import annotations

import base64
import json
import os
import uuid
from typing import Any

from bones.io.asset import Asset
from bones.view.modules import js_string, standalone_prelude
from bones.view.payload import Payload, payload_of

DEFAULT_HEIGHT = 480


def to_html(asset_or_path: Asset | str | os.PathLike | Payload, clip: str | None = None, *,
            height: int = DEFAULT_HEIGHT, **load_options: Any) -> str:
    """An HTML snippet (a <div> of `height` pixels and a module <script>) that plays the asset,
    or the file at a path (read with `load_options`), starting with `clip` (default: the
    first). The element's ``bonesView`` property is the viewer (see static/viewer.js)."""
    p = asset_or_path if isinstance(asset_or_path, Payload) else payload_of(asset_or_path,
                                                                              **load_options)
    box = f"bones-view-{uuid.uuid4().hex}"
    meta = js_string(json.dumps(p.meta))
    start = js_string(clip or "")
    glb = base64.b64encode(p.glb).decode("ascii")
    return (f'<div id="{box}" style="height:{int(height)}px"></div>\n'
            '<script type="module">\n'
            f"{standalone_prelude()}\n"
            f'const box = document.getElementById("{box}");\n'
            "const viewer = createViewer(await loadThree(), box);\n"
            "box.bonesView = viewer;\n"
            f'await viewer.load(fromBase64("{glb}"), JSON.parse({meta}));\n'
            f"if ({start}) viewer.setClip({start}, 0);\n"
            "</script>\n")
