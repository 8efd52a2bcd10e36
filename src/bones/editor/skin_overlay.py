"""The skin drawn over the bones, through :mod:`bones.skin` and :mod:`bones.render`.

The skin key steps through the modes: off; the tutorial's rigid quads on every bone; the
quads with their joints filled; and, where the document has weighted meshes (:class:`bones.Skin`
loaded with the file or with ``--mesh``), those meshes, their morph targets at the weights
the clip gives at the time shown.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton
from bones.skin import RigidSkin, fill_joints, gen_quads

if TYPE_CHECKING:
    from bones.render import Renderer

OFF, QUADS, JOINTS, MESH = "off", "rigid quads", "joint fill", "weighted mesh"
#: Width of the rigid quads in world units (the tutorial's boneGenQuads draws them 10 wide).
QUAD_WIDTH = 10.0
QUAD_ALPHA = 0.75
JOINT_COLOR = (0.55, 0.55, 0.6, QUAD_ALPHA)


def modes(has_meshes: bool) -> tuple[str, ...]:
    """The modes the skin key steps through, in order."""
    return (OFF, QUADS, JOINTS, MESH) if has_meshes else (OFF, QUADS, JOINTS)


class SkinOverlay:
    """Draws the skin in one of :func:`modes`; the quads are made again only when the
    skeleton or the bone lengths change."""

    def __init__(self) -> None:
        self._key: tuple[int, bytes] | None = None
        self._rigid: RigidSkin | None = None

    def rigid(self, skeleton: Skeleton, pose: Pose) -> RigidSkin:
        """Quads of the pose's bone lengths on every bone longer than 0."""
        key = (id(skeleton), pose.length.tobytes())
        if key != self._key or self._rigid is None:
            sized = skeleton.replace(rest_length=pose.length)
            self._rigid = gen_quads(sized, QUAD_WIDTH)
            self._key = key
        return self._rigid

    def draw(self, renderer: Renderer, mode: str, skeleton: Skeleton, pose: Pose,
             world: np.ndarray, meshes: list,
             morph_weights: Mapping[str, ArrayLike] | None = None) -> None:
        """Draw the skin of `mode` for the pose's world matrices (J, 3, 3).

        morph_weights: the meshes' morph target weights (T,) by mesh name, as
        :meth:`bones.Clip.sample_morphs` gives them at one time; meshes not named keep their
        default weights."""
        if mode == MESH:
            renderer.draw_skins(meshes, world, morph_weights=morph_weights)
            return
        if mode not in (QUADS, JOINTS):
            return
        rigid = self.rigid(skeleton, pose)
        if not rigid.polygons:
            return
        placed = rigid.place(world)
        # the quads' own colours (RGBA, P × 4) faded to QUAD_ALPHA, or one grey
        colors = JOINT_COLOR if rigid.colors is None else rigid.colors * (1, 1, 1, QUAD_ALPHA)
        renderer.draw_triangles(placed, rigid.triangles(), colors)
        if mode == JOINTS:
            points, triangles = fill_joints(rigid, world, placed).mesh()
            if len(triangles):
                renderer.draw_triangles(points, triangles, JOINT_COLOR)
