"""``bones demo``: the main job on the built-in sample."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bones.cli.info import describe
from bones.cli.pose import pose_document

if TYPE_CHECKING:
    from bones.io.asset import Asset
    from bones.physics.settings import PhysicsSettings

#: The kick scene: the wall's face (x) and the floor (y), in the human's units.
WALL_X, FLOOR_Y = 45.0, -88.0
#: When the kicker's motors let go (seconds into the kick) and how long it falls after.
RAGDOLL_START, FALL = 1.0, 1.5
#: Ragdoll capsule radii of the human's bones (the other bones: a tenth of their length).
BODY_RADIUS = {"Back": 10.0, "Neck": 4.0, "Head": 9.0, "LShoulder": 4.0, "RShoulder": 4.0,
               "LArm": 4.5, "RArm": 4.5, "LForearm": 3.5, "RForearm": 3.5, "LThigh": 6.5,
               "RThigh": 6.5, "LShin": 5.5, "RShin": 5.5, "LFoot": 3.0, "RFoot": 3.0}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", description="Show the built-in human: its bone tree and the world "
                       "head and tail of every bone in its setup pose; then render its "
                       "walk cycle, skinned, to a GIF and an MP4; then (with the physics "
                       "extra) the human kicking a wall that stops its foot, its hair "
                       "swinging, and falling as a ragdoll, to kick.gif and kick.mp4.")
    p.add_argument("--output-dir", default=str(Path(tempfile.gettempdir()) / "bones-demo"),
                   help="where to write walk.gif and walk.mp4 (default: %(default)s)")
    p.add_argument("--size", default="320x320", help="WIDTHxHEIGHT of the videos")
    p.set_defaults(run=run)


def kick_scene() -> tuple[Asset, PhysicsSettings, list[Any]]:
    """The kick scene: the built-in human with a ponytail (``Hair1``..``Hair3``) and a
    ``Wall`` bone (a kinematic prop, drawn), its ``kick`` clip (the right foot swings through
    where the wall stands), the physics settings and the rigid polygons that draw the wall
    and the hair. Physics: a powered ragdoll tracks the kick (its hips held where the clip
    puts them) and the wall stops the foot, the knee giving way; the hair swings on
    springs; at :data:`RAGDOLL_START` s the motors let go and the body falls to the floor,
    carrying the kick's motion. (The ragdoll's engine rather than
    :class:`bones.physics.Contacts` stops the foot here, so the quick start has no kernels
    to compile on its first run.)"""
    from bones.anim import Clip, Track
    from bones.io.asset import Asset
    from bones.physics.settings import PhysicsSettings
    from bones.samples import human_skeleton, human_skin
    from bones.skeleton.builder import SkeletonBuilder
    from bones.skeleton.skeleton import ABSOLUTE
    from bones.skin import gen_quads

    b = SkeletonBuilder.from_skeleton(human_skeleton())
    deg = np.deg2rad
    b.add_bone("Hair1", "Head", translation=(-3.0, 0.0), rotation=deg(125), length=12)
    b.add_bone("Hair2", "Hair1", rotation=deg(15), length=12)
    b.add_bone("Hair3", "Hair2", rotation=deg(15), length=12)
    b.add_bone("Wall", translation=(WALL_X + 4.0, FLOOR_Y), rotation=deg(90), length=130,
               flags=ABSOLUTE)
    s = b.build()

    def swing(bone: str, times: list[float], turns: list[float]) -> Track:
        rest = s.rest_rotation[s.index(bone)]
        return Track(bone, "angle", times, rest + deg(np.array(turns)), "smooth")

    keys = [0.0, 0.35, 0.6, 1.0]
    kick = Clip("kick", s, [
        swing("RThigh", keys, [0, -15, 60, 60]),      # wind up, then kick forward and up
        swing("RShin", keys, [0, 70, 4, 4]),          # bend, then straighten
        swing("Back", keys, [0, -4, 14, 14]),         # lean back to balance
        swing("Head", keys, [0, 10, -15, -15]),
        swing("LArm", keys, [0, 30, -40, -40]),
        swing("RArm", keys, [0, -30, 20, 20]),
    ], duration=RAGDOLL_START + 0.2)
    asset = Asset(s, clips={"kick": kick}, skins=[human_skin(s)], source="<built-in kick>",
                  format="built-in")
    settings = PhysicsSettings.from_json({
        "colliders": [
            {"type": "plane", "point": [WALL_X, 0.0], "normal": [-1.0, 0.0], "name": "wall"},
            {"type": "plane", "point": [0.0, FLOOR_Y], "normal": [0.0, 1.0], "name": "floor"}],
        "springs": [{"chains": [["Hair1", "Hair3"]], "stiffness": 60.0, "damping": 3.0,
                     "gravity": [0.0, -400.0]}],
        "ragdoll": {"start": 0.0, "strength": 1.0, "root_strength": 1.0,
                    "limp": RAGDOLL_START, "after": FALL, "gravity": [0.0, -981.0],
                    "radius": BODY_RADIUS, "kinematic": ["Wall"]},
    }, "<built-in kick>")
    brown, grey = (0.35, 0.2, 0.1), (0.55, 0.55, 0.6)
    rigid = [gen_quads(s, 8.0, colors=grey, bones=[s.index("Wall")]),
             gen_quads(s, 4.0, colors=brown, bones=s.indices(["Hair1", "Hair2", "Hair3"]))]
    return asset, settings, rigid


def run(args: argparse.Namespace) -> int:
    from bones.cli.render import parse_size
    from bones.samples import animated_human, human

    size = parse_size(args.size)
    asset = human()
    print(describe(asset))
    print("setup pose (world head -> tail):")
    for bone in pose_document(asset, None, None)["bones"]:
        head = ", ".join(f"{v:8.3f}" for v in bone["head"])
        tail = ", ".join(f"{v:8.3f}" for v in bone["tail"])
        print(f"  {bone['name']:<10} ({head}) -> ({tail})")

    from bones.render.frames import export_animation
    from bones.render.scene import View

    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    walker = animated_human()
    view = View(grid=True)
    for name in ("walk.gif", "walk.mp4"):
        result = export_animation(walker, out / name, fps=30, size=size, view=view,
                                  progress=True)
        print(f"rendered the walk cycle ({result.frames} frames, {size[0]}x{size[1]}): "
              f"{result.paths[0].resolve()}")
    render_kick(out, size, view)
    return 0


def render_kick(out: Path, size: tuple[int, int], view: Any) -> None:
    """The kick scene (:func:`kick_scene`) baked at 30 fps and rendered to kick.gif and
    kick.mp4 in `out`; a note instead where the physics extra is not installed."""
    import dataclasses
    import importlib.util

    from bones.render.frames import export_animation

    if importlib.util.find_spec("pymunk") is None:
        print('skipped the kick scene: it needs pymunk (pip install "bones[physics]")')
        return
    asset, settings, rigid = kick_scene()
    baked = settings.build(asset.skeleton).bake(asset.clips["kick"], 30.0)
    scene = dataclasses.replace(asset, clips={"kick": baked})
    for name in ("kick.gif", "kick.mp4"):
        result = export_animation(scene, out / name, fps=30, size=size, view=view,
                                  progress=True, rigid=rigid)
        print(f"rendered the kick, stopped by the wall, and the fall ({result.frames} frames, "
              f"{size[0]}x{size[1]}): {result.paths[0].resolve()}")
