"""A built-in textured puppet: a 2D character of slots for examples, tests and benchmarks.

:func:`puppet` builds it through the slot API: a root with five arms of bones, one slot per
bone showing a region of a small generated atlas page (written as a PNG into a folder), a
second skin (``"red"``) and a second attachment on the first slot, and a looping clip
(``"wave"``) that bends the arms, switches that attachment, fades a slot's colour and fires
events.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from bones.anim.clip import Clip, Event
from bones.anim.slot_tracks import SlotTrack
from bones.anim.track import Track
from bones.io.asset import Asset
from bones.skeleton.builder import SkeletonBuilder
from bones.skin.atlas import Atlas, AtlasPage, AtlasRegion
from bones.skin.slots import RegionAttachment, Slot, SlotLayer

#: The regions of the puppet's page: name -> (x, y) of its 32 × 32 cell and its RGB.
REGIONS = {"blue": ((0, 0), (0.2, 0.4, 1.0)), "green": ((32, 0), (0.2, 0.9, 0.3)),
           "yellow": ((0, 32), (1.0, 0.85, 0.2)), "red": ((32, 32), (1.0, 0.15, 0.1))}
#: Seconds of the ``wave`` clip, and when its events fire.
WAVE_DURATION = 2.0
WAVE_EVENTS = (Event(0.5, "step", "left"), Event(1.5, "step", "right"))
#: When the first slot shows ``"closed"`` instead of its setup ``"open"`` in ``wave``.
BLINK = (1.0, 1.2)


def page_image(size: int = 64) -> NDArray[np.uint8]:
    """The atlas page (size × size RGBA, top row first): each 32 × 32 cell of
    :data:`REGIONS` a disc of its colour, lighter towards the middle, transparent around."""
    img = np.zeros((size, size, 4), np.uint8)
    y, x = np.mgrid[0:32, 0:32] + 0.5
    r = np.hypot(x - 16, y - 16) / 15.0
    alpha = np.clip((1.0 - r) * 8.0, 0.0, 1.0)
    shade = 1.0 - 0.5 * np.clip(r, 0.0, 1.0)
    for (cx, cy), rgb in REGIONS.values():
        cell = img[cy:cy + 32, cx:cx + 32]
        cell[..., :3] = np.round(255 * np.asarray(rgb) * shade[..., None])
        cell[..., 3] = np.round(255 * alpha)
    return img


def puppet(folder: str | os.PathLike, *, arms: int = 5, bones_per_arm: int = 6,
           length: float = 18.0) -> Asset:
    """The puppet: a root and `arms` chains of `bones_per_arm` bones of `length` units,
    one slot per bone (arms × bones_per_arm slots: 30 by default), its page written to
    ``folder/puppet.png``. Slots alternate the blue, green and yellow regions; the ``red``
    skin shows the red region on every third slot; slot 0 has attachments ``open`` (setup)
    and ``closed`` (yellow)."""
    from PIL import Image

    folder = Path(folder)
    png = folder / "puppet.png"
    Image.fromarray(page_image()).save(png)
    b = SkeletonBuilder(2)
    b.add_bone("root", length=0.0)
    names = []
    for a in range(arms):
        parent = "root"
        for k in range(bones_per_arm):
            name = f"arm{a}_{k}"
            angle = 2 * np.pi * a / arms if k == 0 else 0.0
            b.add_bone(name, parent, rotation=angle, length=length)
            names.append(name)
            parent = name
    skeleton = b.build()
    page = AtlasPage("puppet.png", str(png), 64, 64, "linear", False)
    regions = [AtlasRegion(n, page, x, y, 32, 32) for n, ((x, y), _) in REGIONS.items()]
    atlas = Atlas([page], regions)
    colors = ("blue", "green", "yellow")
    slots, default, red = [], {}, {}
    for i, name in enumerate(names):
        att = "open" if i == 0 else "body"
        slots.append(Slot(f"s{i}", skeleton.index(name), attachment=att))
        default[(i, att)] = RegionAttachment(att, colors[i % 3], x=length / 2, width=length + 6,
                                             height=length * 0.7)
        if i % 3 == 0:
            red[(i, att)] = RegionAttachment(att, "red", x=length / 2, width=length + 6,
                                             height=length * 0.7)
    default[(0, "closed")] = RegionAttachment("closed", "yellow", x=length / 2,
                                              width=length + 6, height=length * 0.3)
    layer = SlotLayer(slots, {"default": default, "red": red})
    times = np.linspace(0.0, WAVE_DURATION, 9)
    tracks = []
    for n, name in enumerate(names):
        arm, k = divmod(n, bones_per_arm)
        base = 2 * np.pi * arm / arms if k == 0 else 0.0
        phase = 0.7 * k + arm
        tracks.append(Track(name, "angle", times,
                            base + 0.35 * np.sin(2 * np.pi * times / WAVE_DURATION + phase)))
    slot_tracks = [SlotTrack(0, "attachment", [0.0, *BLINK], ["open", "closed", "open"]),
                   SlotTrack(1, "alpha", [0.0, 1.0, WAVE_DURATION], [1.0, 0.3, 1.0])]
    wave = Clip("wave", skeleton, tracks, duration=WAVE_DURATION, events=WAVE_EVENTS,
                wrap="loop", slot_tracks=slot_tracks)
    return Asset(skeleton, {"wave": wave}, source=str(folder / "puppet"), format="sample",
                 slots=layer, atlas=atlas)
