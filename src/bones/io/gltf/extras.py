"""What bones wrote under a glTF document's ``extras.bones`` (other formats' extras, such
as BVH channel orders) back into ``asset.extras``."""

from __future__ import annotations

from typing import Any

from bones.io.gltf.container import JsonView, fields, plain

#: The key of the document's ``extras`` under which other formats' extras travel.
EXTRAS_KEY = "bones"


def carried(gltf: JsonView) -> dict[str, Any]:
    """The other formats' extras a document carries (none but what bones wrote there)."""
    extras = gltf.extras
    kept = fields(extras).get(EXTRAS_KEY) if isinstance(extras, JsonView) else None
    if not isinstance(kept, JsonView):
        return {}
    return {k: plain(v) for k, v in fields(kept).items() if k != "gltf"}
