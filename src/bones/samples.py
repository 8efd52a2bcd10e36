"""Built-in sample data: the tutorial's puppet, ready to use without any file."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from bones.io.asset import Asset
from bones.math.transform import transform_points as transform
from bones.pose.fk import fk, heads
from bones.skeleton.builder import SkeletonBuilder
from bones.skeleton.skeleton import Skeleton

if TYPE_CHECKING:
    from bones.anim import Clip
    from bones.skin import Skin


def human_skeleton() -> Skeleton:
    """A 2D human of 16 bones in the tutorial's style, with angle limits on the joints.

    A null root bone at the hips; the back and neck go up, arms hang from the top of the back,
    legs from the root. Angles in radians, lengths in the tutorial's pixels (a ±200 view).
    Knees open from 20° to 180° as the tutorial describes.
    """
    b = SkeletonBuilder(dim=2)
    deg = np.deg2rad
    b.add_bone("Root")
    b.add_bone("Back", "Root", rotation=deg(90), length=60, min_angle=deg(60),
               max_angle=deg(120))
    b.add_bone("Neck", "Back", length=12, min_angle=deg(-40), max_angle=deg(40))
    b.add_bone("Head", "Neck", length=25, min_angle=deg(-45), max_angle=deg(45))
    for side, sign in (("L", 1.0), ("R", -1.0)):
        b.add_bone(f"{side}Shoulder", "Back", translation=(-2, 0), rotation=sign * deg(90),
                   length=14, min_angle=sign * deg(90) - deg(20),
                   max_angle=sign * deg(90) + deg(20))
        b.add_bone(f"{side}Arm", f"{side}Shoulder", rotation=sign * deg(70), length=32,
                   min_angle=-deg(180), max_angle=deg(180))
        b.add_bone(f"{side}Forearm", f"{side}Arm", rotation=sign * deg(20), length=30,
                   min_angle=min(0.0, sign * deg(150)), max_angle=max(0.0, sign * deg(150)))
    for side, sign in (("L", 1.0), ("R", -1.0)):
        b.add_bone(f"{side}Thigh", "Root", rotation=deg(-90) - sign * deg(12), length=45,
                   min_angle=deg(-90) - deg(60), max_angle=deg(-90) + deg(60))
        b.add_bone(f"{side}Shin", f"{side}Thigh", rotation=sign * deg(-5), length=42,
                   min_angle=min(0.0, sign * deg(-160)), max_angle=max(0.0, sign * deg(-160)))
        b.add_bone(f"{side}Foot", f"{side}Shin", rotation=sign * deg(-75), length=12,
                   min_angle=min(sign * deg(-105), sign * deg(-45)),
                   max_angle=max(sign * deg(-105), sign * deg(-45)))
    return b.build()


def human() -> Asset:
    """The built-in human as an Asset."""
    return Asset(human_skeleton(), source="<built-in human>", format="built-in")


#: Swing of the walk cycle per bone, radians added to the setup angle at t = 0, ¼, ½, ¾, 1 s.
_WALK_SWING = {
    "LThigh": (0.45, 0.0, -0.45, 0.0, 0.45), "RThigh": (-0.45, 0.0, 0.45, 0.0, -0.45),
    "LShin": (-0.1, -0.6, -0.1, -0.2, -0.1), "RShin": (-0.1, -0.2, -0.1, -0.6, -0.1),
    "LArm": (-0.5, 0.0, 0.5, 0.0, -0.5), "RArm": (0.5, 0.0, -0.5, 0.0, 0.5),
    "LForearm": (0.3, 0.5, 0.3, 0.1, 0.3), "RForearm": (-0.3, -0.1, -0.3, -0.5, -0.3),
    "Head": (0.05, -0.05, 0.05, -0.05, 0.05), "Back": (0.04, 0.0, -0.04, 0.0, 0.04),
}

#: Width (half across, pixels) and colour of the rigid polygon of each bone of the human.
_BODY = {"Back": (11, (0.25, 0.45, 0.8)), "Neck": (4, (0.95, 0.8, 0.65)),
         "Head": (10, (0.95, 0.8, 0.65)), "Shoulder": (5, (0.25, 0.45, 0.8)),
         "Arm": (5, (0.25, 0.45, 0.8)), "Forearm": (4, (0.95, 0.8, 0.65)),
         "Thigh": (7, (0.2, 0.25, 0.35)), "Shin": (6, (0.2, 0.25, 0.35)),
         "Foot": (4, (0.35, 0.2, 0.1))}


def human_walk(skeleton: Skeleton | None = None) -> Clip:
    """A one-second looping walk cycle of the built-in human: smooth angle keys every
    quarter second on the legs, arms, back and head, and a bob of the hips."""
    from bones.anim import Clip, Track

    s = skeleton or human_skeleton()
    times = np.linspace(0.0, 1.0, 5)
    tracks = [Track(name, "angle", times, s.rest_rotation[s.index(name)] + np.array(swing),
                    "smooth") for name, swing in _WALK_SWING.items()]
    tracks.append(Track("Root", "y", times, [0.0, 3.0, 0.0, 3.0, 0.0], "sine_in_out"))
    return Clip("walk", s, tracks, duration=1.0, wrap="loop")


def human_skin(skeleton: Skeleton | None = None, fill_segments: int = 10) -> Skin:
    """A 2D body for the built-in human: a rigid rectangle along every bone (weight 1 on that
    bone) and a joint fill at every joint between two bones: a disc of `fill_segments` rim
    vertices, each weighted half to the parent and half to the child, covering the gap the
    rigid pieces open as the joint bends. Bound at the setup pose; coloured per vertex."""
    from bones.skin import Skin

    s = skeleton or human_skeleton()
    world = fk(s, s.rest_pose())
    kinds = [next((k for k in _BODY if n.endswith(k)), None) for n in s.names]
    bone = np.array([i for i, k in enumerate(kinds) if k and s.rest_length[i] > 0])
    half = np.array([_BODY[kinds[i]][0] for i in bone], dtype=np.float64)
    color = np.array([_BODY[kinds[i]][1] for i in bone])
    ln = s.rest_length[bone]
    # Rigid rectangles: 4 corners per bone in its local frame, to mesh (world) space.
    local = np.stack([np.stack([0 * ln, -half], 1), np.stack([ln, -half], 1),
                      np.stack([ln, half], 1), np.stack([0 * ln, half], 1)], 1)
    rect = transform(world[bone][:, None], local)
    quads = (np.arange(len(bone)) * 4)[:, None, None] + np.array([[0, 1, 2], [0, 2, 3]])[None]
    # Joint fills: a disc at each child's head, shared between it and its parent.
    child = np.array([i for i in bone if s.parents[i] >= 0 and kinds[s.parents[i]]])
    parent = s.parents[child]
    radius = np.array([min(_BODY[kinds[c]][0], _BODY[kinds[p]][0]) for c, p in
                       zip(child, parent, strict=True)], dtype=np.float64)
    a = np.linspace(0.0, 2 * np.pi, fill_segments, endpoint=False)
    centre = heads(world)[child][:, None]
    rim = centre + radius[:, None, None] * np.stack([np.cos(a), np.sin(a)], -1)
    disc = np.concatenate([centre, rim], 1)
    n_rect, per = 4 * len(bone), fill_segments + 1
    k = np.arange(fill_segments)
    fan = np.stack([np.zeros_like(k), 1 + k, 1 + (k + 1) % fill_segments], 1)
    fans = n_rect + (np.arange(len(child)) * per)[:, None, None] + fan[None]
    positions = np.concatenate([rect.reshape(-1, 2), disc.reshape(-1, 2)])
    ids = np.concatenate([np.repeat(np.stack([bone, -np.ones_like(bone)], 1), 4, axis=0),
                          np.repeat(np.stack([parent, child], 1), per, axis=0)])
    weights = np.where(ids >= 0, 1.0, 0.0)
    weights[n_rect:] = 0.5
    child_color = np.array([_BODY[kinds[c]][1] for c in child])
    colors = np.concatenate([np.repeat(color, 4, axis=0), np.repeat(child_color, per, axis=0)])
    # Fills first, so the rigid pieces are drawn over them.
    triangles = np.concatenate([fans.reshape(-1, 3), quads.reshape(-1, 3)])
    return Skin.from_rest(s, positions, ids, weights, triangles=triangles, colors=colors,
                          name="body")


def animated_human() -> Asset:
    """The built-in human with its walk clip and its 2D body skin."""
    s = human_skeleton()
    return Asset(s, clips={"walk": human_walk(s)}, skins=[human_skin(s)],
                 source="<built-in human>", format="built-in")


#: A BVH of three joints (Hips, Chest and its End Site) and four frames 0.1 s apart: the
#: smallest motion capture file, for trying the BVH reader and the command line.
SMALL_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 4
Frame Time: 0.1
0 0 0 0 0 0 0 0 0
1 0 0 10 0 0 5 0 0
2 0 0 20 0 0 10 0 0
3 0 0 30 0 0 15 0 0
"""


def ragdoll_humanoid(lying: bool = False) -> Skeleton:
    """A 9-bone 3D figure (metres) for physics: ball-and-socket chest, head, thighs and arms,
    hinge knees about +z. Standing, its hips are 1 m up, the torso along +y; lying, the torso
    runs along +x at 0.4 m."""
    from bones.math.quaternion import from_axis_angle

    z_axis = (0.0, 0.0, 1.0)
    b = SkeletonBuilder(dim=3)
    b.add_bone("Hips", translation=(0.0, 0.4 if lying else 1.0, 0.0),
               rotation=(1.0, 0.0, 0.0, 0.0) if lying else from_axis_angle(z_axis, np.pi / 2),
               length=0.3)
    b.add_bone("Chest", "Hips", length=0.3)
    b.add_bone("Head", "Chest", length=0.2)
    back = from_axis_angle(z_axis, np.pi)
    for side, z in (("L", 0.15), ("R", -0.15)):
        b.add_bone(f"{side}Thigh", "Hips", translation=(-0.3, 0.0, z), rotation=back,
                   length=0.45)
        b.add_bone(f"{side}Shin", f"{side}Thigh", length=0.45)
        b.add_bone(f"{side}Arm", "Chest", translation=(0.0, 0.0, 1.5 * z), rotation=back,
                   length=0.3)
    s = b.build()
    s = s.with_ball_socket("Chest", 0.5, -0.3, 0.3).with_ball_socket("Head", 0.6, -0.5, 0.5)
    for side in "LR":
        s = s.with_ball_socket(f"{side}Thigh", 1.0, -0.4, 0.4)
        s = s.with_hinge(f"{side}Shin", z_axis, -2.4, 0.0)
        s = s.with_ball_socket(f"{side}Arm", 1.2, -0.6, 0.6)
    return s
