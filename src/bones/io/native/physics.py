"""Physics settings in files: a ``--physics FILE.json`` of its own, and a bones JSON file's
``extras.physics`` (the schema is :mod:`bones.physics.settings`'s).

An asset keeps its settings as the JSON form in ``asset.extras["physics"]``, so the native
writer stores them as they are and every other writer that keeps extras carries them; the
native reader checks them on load (:func:`check_extras`), so a bad entry is a FormatError
naming the file and the place (``extras.physics.colliders[0].radius``) before anything runs.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bones.io.asset import Asset
    from bones.physics.settings import PhysicsSettings

#: The key of an asset's physics settings in ``Asset.extras``.
KEY = "physics"
#: The largest physics settings file read (bytes).
MAX_BYTES = 16 * 1024 * 1024


def load(path: str | os.PathLike) -> PhysicsSettings:
    """The physics settings file at `path`; FormatError naming it and the JSON place."""
    from bones.errors import FormatError
    from bones.io.files import json_loads, read_regular
    from bones.physics.settings import PhysicsSettings

    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError as e:
        raise FormatError(f"cannot read the physics settings ({e.strerror})", path) from None
    if size > MAX_BYTES:
        raise FormatError(f"{size} bytes of physics settings (at most {MAX_BYTES} are read)",
                          path)
    doc = json_loads(read_regular(path, size, follow_links=True), path)
    return PhysicsSettings.from_json(doc, str(path))


def check_extras(extras: dict[str, Any], path: str | os.PathLike) -> None:
    """Check a bones file's ``extras.physics`` (when there is one) as it loads: FormatError
    naming `path` and the place."""
    if KEY in extras:
        from bones.physics.settings import PhysicsSettings

        PhysicsSettings.from_json(extras[KEY], os.fspath(path), where=f"extras.{KEY}")


def settings_of(asset: Asset) -> PhysicsSettings | None:
    """The physics settings an asset carries, or None."""
    from bones.physics.settings import PhysicsSettings

    if KEY not in asset.extras:
        return None
    return PhysicsSettings.from_json(asset.extras[KEY], asset.source, where=f"extras.{KEY}")


def attach(asset: Asset, settings: PhysicsSettings | None) -> None:
    """Keep `settings` with `asset` (None removes them), for saving."""
    if settings is None:
        asset.extras.pop(KEY, None)
    else:
        asset.extras[KEY] = settings.to_json()


def with_physics(asset: Asset, path: str | os.PathLike | None, *, clip: str | None = None,
                 fps: float = 30.0) -> Asset:
    """`asset` with clip `clip` (default: its first; none: its setup pose held for the
    ragdoll's ``after`` seconds) played through physics settings and baked at `fps` (a key
    a frame): the settings file at `path`, else the asset's own ``extras.physics``; the
    asset itself where there are neither. The other clips are left out."""
    import dataclasses

    settings = load(path) if path is not None else settings_of(asset)
    if settings is None:
        return asset
    from bones.anim.clip import Clip

    run = settings.build(asset.skeleton)
    if clip is None:
        clip = next(iter(asset.clips), None)
    if clip is None:
        source = Clip("physics", asset.skeleton, [], duration=0.0)
    elif clip not in asset.clips:
        raise ValueError(f"no clip {clip!r} in {asset.source} (it has "
                         f"{', '.join(map(repr, asset.clips)) or 'none'})")
    else:
        source = asset.clips[clip]
    baked = run.bake(source, fps)
    return dataclasses.replace(asset, clips={baked.name: baked})
