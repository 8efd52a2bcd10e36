"""Built-in sample data: the tutorial's puppet, ready to use without any file."""

from __future__ import annotations

import numpy as np

from bones.io.asset import Asset
from bones.skeleton.builder import SkeletonBuilder
from bones.skeleton.skeleton import Skeleton


def human_skeleton() -> Skeleton:
    """A 2D human of 15 bones in the tutorial's style, with angle limits on the joints.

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
