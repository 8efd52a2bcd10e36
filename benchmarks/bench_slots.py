"""Slots per frame: sampling a clip's slot timelines and building the draw list of one 2D
character of 30 slots (25 region attachments, 5 weighted meshes of 24 vertices, colour,
attachment, draw-order and deform keys), side by side with a per-slot NumPy loop.

For each it prints microseconds per character-frame (median and range of three runs):

- ``clip.sample_slots(t, layer)``: attachments, colours, draw order and deform offsets;
- ``mixer.slots(layer)``: the same through a Mixer playing the clip;
- ``draw_list(...)``: every visible slot's vertices, uv and colours in draw order;
- the peer: the same vertices from a Python loop over the slots (each region's corners by
  its bone matrix with NumPy, each mesh through ``Skin.deform``), with its ratio to
  ``draw_list``.

    python benchmarks/bench_slots.py            # quiet machine
    python benchmarks/bench_slots.py --busy 2   # beside two busy processes
"""

from __future__ import annotations

import numpy as np

import bones
from bones.anim import DeformTrack, DrawOrderTrack, Mixer, SlotTrack
from bones.skeleton.skeleton import Skeleton
from bones.skin import (
    Atlas,
    AtlasPage,
    AtlasRegion,
    MeshAttachment,
    RegionAttachment,
    Skin,
    Slot,
    SlotLayer,
    draw_list,
)

from common import busy, busy_from_argv, header, spread, three_runs

SLOTS, BONES, MESH_VERTICES = 30, 20, 24
FRAMES = 500


def character():
    """(skeleton, layer, skins, atlas, clip) of the benchmark's character."""
    rng = np.random.default_rng(0)
    skeleton = Skeleton([f"b{i}" for i in range(BONES)], [-1] + [i // 2 for i in range(1, BONES)],
                        dim=2, rest_translation=np.tile([3.0, 1.0], (BONES, 1)),
                        rest_rotation=np.linspace(0, 1, BONES), rest_length=np.full(BONES, 4.0))
    page = AtlasPage("p", "p.png", 1024, 1024)
    atlas = Atlas([page], [AtlasRegion(f"r{i}", page, (i % 8) * 100, (i // 8) * 100, 60, 60,
                                       90 * (i % 2), offset_x=1, offset_y=2,
                                       original_width=100, original_height=70)
                           for i in range(SLOTS)])
    world = bones.fk(skeleton, skeleton.rest_pose())
    skins, slots, table = [], [], {}
    for i in range(SLOTS):
        bone = i % BONES
        if i % 6 == 5:
            n = MESH_VERTICES
            bind = rng.normal(size=(n, 2)) * 5 + world[bone, :2, 2]
            ids = np.stack([np.full(n, bone), np.full(n, max(bone - 1, 0))], 1)
            tri = (np.arange(n)[:, None] + np.arange(3)) % n
            skins.append(Skin.from_rest(skeleton, bind, ids, np.tile([0.7, 0.3], (n, 1)),
                                        triangles=tri, uv=rng.uniform(size=(n, 2))))
            table[(i, f"r{i}")] = MeshAttachment(f"r{i}", skin=len(skins) - 1)
        else:
            table[(i, f"r{i}")] = RegionAttachment(f"r{i}", x=1, y=2, rotation=0.3, width=50,
                                                   height=35)
        slots.append(Slot(f"s{i}", bone, blend="additive" if i == 20 else "normal",
                          attachment=f"r{i}"))
    layer = SlotLayer(slots, {"default": table})
    clip = bones.Clip(
        "c", skeleton, [bones.Track("b1", "angle", [0, 1], [0, 1])],
        slot_tracks=[SlotTrack(i, "rgba", [0, 0.5, 1], rng.uniform(size=(3, 4)), "sine_in_out")
                     for i in range(0, SLOTS, 3)] + [SlotTrack(4, "attachment", [0, 0.5],
                                                               ["r4", None])],
        draw_order=DrawOrderTrack([0, 0.7], [np.arange(SLOTS), np.arange(SLOTS)[::-1]]),
        deform_tracks=[DeformTrack(5, "r5", [0, 1], rng.normal(size=(2, MESH_VERTICES, 2)))])
    return skeleton, layer, skins, atlas, clip


def per_slot_loop(layer, skins, world, state):
    """The draw list's positions from a Python loop over the slots in draw order."""
    parts = []
    for slot in state.order.tolist():
        att = layer.attachment(slot, state.attachments[slot])
        if isinstance(att, RegionAttachment):
            c, s = np.cos(att.rotation), np.sin(att.rotation)
            corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * 0.5 * (att.width,
                                                                            att.height)
            local = corners @ np.array([[c, s], [-s, c]]) + (att.x, att.y)
            m = world[layer.slots[slot].bone]
            parts.append(local @ m[:2, :2].T + m[:2, 2])
        elif isinstance(att, MeshAttachment):
            skin = skins[att.skin]
            offsets = state.deform.get((slot, att.name))
            if offsets is not None:
                skin = skin.replace(positions=skin.positions + offsets)
            parts.append(skin.deform(world))
    return np.concatenate(parts)


def main() -> None:
    header(f"slots: one character of {SLOTS} slots per frame")
    skeleton, layer, skins, atlas, clip = character()
    world = bones.fk(skeleton, clip.sample(0.3))
    state = clip.sample_slots(0.3, layer)
    mixer = Mixer(skeleton, [clip])
    mixer.play("c", loop=True)
    times = np.linspace(0.0, 0.99, FRAMES).tolist()

    def sample():
        for t in times:
            clip.sample_slots(t, layer)

    def mix():
        for _ in range(FRAMES):
            mixer.update(0.002)
            mixer.slots(layer)

    def draw():
        for _ in range(FRAMES):
            draw_list(layer, skins, world, state, atlas)

    def loop():
        for _ in range(FRAMES):
            per_slot_loop(layer, skins, world, state)

    scale = 1e6 / FRAMES
    with busy(busy_from_argv()):
        rows = {name: three_runs(call) for name, call in (
            ("clip.sample_slots", sample), ("mixer.slots", mix), ("draw_list", draw),
            ("per-slot NumPy loop (peer)", loop))}
    for name, runs in rows.items():
        ratio = runs[0] / rows["draw_list"][0]
        print(f"{name:28s} {spread(runs, scale, 'us'):>28s}   x{ratio:.2f} of draw_list")


if __name__ == "__main__":
    main()
