"""The viewer's JavaScript as one module, for the places that have no server to fetch from.

The page of ``bones view`` loads ``static/three.js`` and ``static/viewer.js`` as files. The
Jupyter widget (its ``_esm``) and the static HTML cannot: they get one module made of the
text of three.js as a string (imported from a blob URL by ``static/embed.js``), the viewer,
and their own glue.
"""

from __future__ import annotations

import json
from functools import cache

from bones.view.server import static_bytes


def js_string(text: str) -> str:
    """`text` as a JavaScript string literal that is also safe inside an HTML <script>."""
    return json.dumps(text).replace("</", "<\\/").replace("<!--", "<\\!--")


@cache
def standalone_prelude() -> str:
    """three.js as ``THREE_SOURCE``, ``loadThree()``, ``fromBase64()`` and ``createViewer``."""
    three = static_bytes("three.js").decode("utf-8")
    return "\n".join([f"const THREE_SOURCE = {js_string(three)};",
                      static_bytes("embed.js").decode("utf-8"),
                      static_bytes("viewer.js").decode("utf-8")])


@cache
def widget_module() -> str:
    """The anywidget module of :func:`bones.show`: the prelude and ``static/widget.js``."""
    return standalone_prelude() + "\n" + static_bytes("widget.js").decode("utf-8")
