"""``bones.show``: the viewer as a Jupyter widget (anywidget), with two-way state.

The widget carries bones' glTF export of the asset as bytes and runs the viewer of
``bones view`` in the notebook (JupyterLab, Notebook 7, VS Code: anywidget needs no server
extension). ``time`` (s), ``clip``, ``playing``, ``speed``, ``fade`` and ``selected_bone``
follow the view (clicking a bone selects it) and move it when set from Python. Where no kernel runs
(nbviewer, exported HTML) the output's text/html is the static viewer of :func:`to_html`.
"""

from __future__ import annotations

import os
from typing import Any

from bones.io.asset import Asset
from bones.view.html import DEFAULT_HEIGHT, to_html
from bones.view.modules import widget_module
from bones.view.payload import Payload, payload_of

try:
    import anywidget
    import traitlets
except ImportError as e:                    # pragma: no cover - depends on the install
    raise ImportError('bones.show needs anywidget: pip install "bones[view]"') from e


class Viewer(anywidget.AnyWidget):
    """The bones viewer in a notebook. Read or set ``clip``, ``time`` (seconds into the
    clip), ``playing``, ``speed``, ``fade`` (seconds of crossfade when the clip changes) and
    ``selected_bone`` (a bone name, "" for none)."""

    _esm = traitlets.Unicode().tag(sync=True)
    glb = traitlets.Bytes(b"").tag(sync=True)
    meta = traitlets.Dict().tag(sync=True)
    clip = traitlets.Unicode("").tag(sync=True)
    time = traitlets.Float(0.0).tag(sync=True)
    playing = traitlets.Bool(True).tag(sync=True)
    speed = traitlets.Float(1.0).tag(sync=True)
    fade = traitlets.Float(0.3).tag(sync=True)
    selected_bone = traitlets.Unicode("").tag(sync=True)
    height = traitlets.Int(DEFAULT_HEIGHT).tag(sync=True)

    def __init__(self, payload: Payload, clip: str | None = None, *, embed_static: bool = True,
                 **kwargs: Any) -> None:
        clips = [name for name, _ in payload.meta.get("clips", [])]
        if clip is not None and clip not in clips:
            raise KeyError(f"no clip {clip!r} (the file has {', '.join(clips) or 'none'})")
        super().__init__(_esm=widget_module(), glb=payload.glb, meta=payload.meta,
                         clip=clip or (clips[0] if clips else ""), **kwargs)
        self._embed_static = embed_static

    def to_html(self) -> str:
        """The static viewer of this widget's asset, starting at its clip (see to_html)."""
        return to_html(Payload(self.glb, self.meta), self.clip or None, height=self.height)

    def _repr_html_(self) -> str:
        return self.to_html()

    def _repr_mimebundle_(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]] | None:
        """anywidget's (data, metadata) with the static viewer added as text/html (shown
        where no widget manager runs)."""
        bundle = super()._repr_mimebundle_(**kwargs)
        if bundle is None or not self._embed_static:
            return bundle
        data, metadata = bundle
        return {**data, "text/html": self.to_html()}, metadata


def show(asset_or_path: Asset | str | os.PathLike, clip: str | None = None, *,
         embed_static: bool = True, **load_options: Any) -> Viewer:
    """A notebook widget that plays an asset, or the file at a path (read with
    :func:`bones.load` and `load_options`), starting with `clip` (default: the first).

    embed_static: also give the output a text/html fallback (three.js and the glTF inlined,
    about 1 MB plus the file) for nbviewer and exported HTML.
    """
    return Viewer(payload_of(asset_or_path, **load_options), clip, embed_static=embed_static)
