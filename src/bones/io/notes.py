"""Notes the writers return on what a target format cannot hold, shared between them."""

from __future__ import annotations

from bones.anim import Clip


def clip_notes(format_name: str, clip: Clip) -> list[str]:
    """What a format without clip events and wrap modes loses of a clip."""
    notes = []
    if clip.events:
        notes.append(f"{format_name} has no clip events: {len(clip.events)} event(s) of clip "
                     f"{clip.name!r} dropped")
    if clip.wrap != "clamp":
        notes.append(f"{format_name} has no wrap modes: clip {clip.name!r} plays "
                     f"{clip.wrap!r} in bones, clamped elsewhere")
    return notes
