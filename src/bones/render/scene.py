"""What to draw of an asset at a time: its bones, skins, ghosts and grid, and a camera that
frames the whole animation."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.pose.fk import fk, heads, tails
from bones.render.camera import Camera, Camera2D, OrbitCamera
from bones.render.limits import MAX_FRAMES

if TYPE_CHECKING:
    from bones.io.asset import Asset
    from bones.render.renderer import Renderer

#: Most poses deformed to find a clip's mesh bounds when framing it.
_FRAMING_SAMPLES = 12



@dataclass(frozen=True)
class View:
    """Drawing options.

    bones / joints / names / meshes / grid: what to show. selected: a bone (id or name) drawn
    blue to yellow. onion: ghosts of that many frames before and after the current one,
    `onion_step` seconds apart (one frame at the export rate by default), fading with
    distance. gpu: skin meshes on the GPU (False: on the CPU). method: "lbs" or "dqs" (dual
    quaternions, on the CPU). background: RGBA clear colour.
    width: bone line width in pixels.
    """

    bones: bool = True
    joints: bool = True
    names: bool = False
    meshes: bool = True
    grid: bool = False
    selected: int | str | None = None
    onion: int = 0
    onion_step: float | None = None
    gpu: bool = True
    method: str = "lbs"
    background: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    width: float = 2.0


#: Bones, joints and meshes, no names, grid or ghosts, on black.
DEFAULT_VIEW = View()


class Scene:
    """An asset and the clip that moves it (None: the setup pose at every time).

    rigid: :class:`bones.skin.RigidSkin` objects of the asset's skeleton to draw too (rigid
    polygons per bone with their joint fills), under the asset's skins.
    """

    def __init__(self, asset: Asset, clip: str | None = None, *,
                 rigid: Sequence[Any] = ()) -> None:
        if clip is not None and clip not in asset.clips:
            raise ValueError(f"{asset.source}: no clip named {clip!r}; clips: "
                             + (", ".join(asset.clips) or "none"))
        self.asset = asset
        self.skeleton = asset.skeleton
        self.clip = None if clip is None else asset.clips[clip]
        self.rigid = tuple(rigid)
        #: The 2D slot layer drawn textured (None: the asset has none); its meshes are the
        #: asset's skins, drawn through it.
        self.slots = asset.slots if self.skeleton.dim == 2 else None
        for r in self.rigid:
            if r.skeleton.n_bones != self.skeleton.n_bones:
                raise ValueError(f"a rigid skin of {r.skeleton.n_bones} bones for a skeleton "
                                 f"of {self.skeleton.n_bones}")

    @property
    def duration(self) -> float:
        """The clip's length in seconds (0 without a clip)."""
        return float(self.clip.duration) if self.clip is not None else 0.0

    def times(self, fps: float) -> NDArray[np.float64]:
        """Frame times in seconds at `fps` over the clip: round(duration · fps) frames (at
        least one) starting at 0, the last one a frame short of the end (clips loop).
        ValueError for more than :data:`MAX_FRAMES` frames."""
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        count = self.duration * fps
        if not count < MAX_FRAMES + 0.5:            # also inf and nan
            frames = f"{count:,.0f}" if np.isfinite(count) else "too many"
            raise ValueError(f"fps {fps:g} over the clip's {self.duration:g} s makes {frames} "
                             f"frames; at most {MAX_FRAMES:,} are rendered (lower the fps)")
        n = max(1, round(count))
        return np.arange(n) / fps

    def world(self, times: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World matrices (T, J, D+1, D+1) and bone lengths (T, J) at times (T,) seconds."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        if self.clip is None:
            pose = self.skeleton.rest_pose()
            w = fk(self.skeleton, pose)
            return (np.broadcast_to(w, (len(t), *w.shape)),
                    np.broadcast_to(pose.length, (len(t), self.skeleton.n_bones)))
        pose = self.clip.sample(t)
        return fk(self.skeleton, pose), pose.length

    def points(self, times: ArrayLike) -> NDArray[np.float64]:
        """Every bone head and tail at the times, and skin vertices (morphed by the clip's
        weights) at up to 12 of them: (N, D), what an automatic camera must keep in view."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        world, length = self.world(t)
        d = self.skeleton.dim
        pts = [heads(world).reshape(-1, d), tails(world, length).reshape(-1, d)]
        pick = np.unique(np.linspace(0, len(world) - 1, _FRAMING_SAMPLES).round().astype(int))
        weights = self.morphs(t[pick])
        for skin in [*self.asset.skins, *(r.skin for r in self.rigid)]:
            w = weights.get(getattr(skin, "morph_key", None))
            extra = {} if w is None else {"morph_weights": w[:, -1]}
            pts.append(np.asarray(skin.deform(world[pick], **extra)).reshape(-1, d))
        if self.slots is not None:
            pts.extend(self.slot_list(float(t[k]), world[k]).positions for k in pick)
        return np.concatenate(pts)

    def slot_list(self, t: float, world: NDArray) -> Any:
        """The slots' :class:`bones.skin.slot_geometry.DrawList` at time t seconds for the
        world matrices (J, 3, 3) of that time (the setup slots without a clip)."""
        from bones.anim.slot_tracks import SlotState
        from bones.skin.slot_geometry import draw_list

        state = (SlotState.setup(self.slots) if self.clip is None
                 else self.clip.sample_slots(t, self.slots))
        return draw_list(self.slots, self.asset.skins, world, state, self.asset.atlas)

    @property
    def folder(self) -> str | None:
        """The folder relative atlas page paths are read from: the asset's."""
        return None if self.asset.source is None else os.path.dirname(self.asset.source)

    def auto_camera(self, times: ArrayLike, aspect: float = 1.0, **orbit: Any) -> Camera:
        """A camera framing the whole animation over `times`: orthographic for 2D, an orbit
        camera (keyword arguments: yaw, pitch, fov in radians) for 3D."""
        pts = self.points(times)
        if self.skeleton.dim == 2:
            return Camera2D.framing(pts, aspect)
        return OrbitCamera.framing(pts, aspect, **orbit)

    def poses(self, times: ArrayLike, view: View = DEFAULT_VIEW, fps: float = 30.0
              ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Everything a run of frames at times (T,) draws, sampled in one batch: world
        matrices (T, G, J, D+1, D+1) and lengths (T, G, J) of G = 2·onion + 1 poses per
        frame (the ghosts in time order, then the frame itself last), the ghosts' offsets in
        frames (G,) (0 last) and which of them fall inside the clip (T, G)."""
        t, offsets, at = self._pose_times(times, view, fps)
        valid = np.ones(at.shape, bool) if self.clip is None else (
            (at >= 0) & (at <= self.duration))
        world, length = self.world(at.reshape(-1))
        g = len(offsets)
        return (world.reshape(len(t), g, *world.shape[1:]),
                length.reshape(len(t), g, -1), offsets, valid)

    @staticmethod
    def _pose_times(times: ArrayLike, view: View, fps: float
                    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
        """Frame times (T,), ghost offsets in frames (G,) (0 last), and the times (T, G) of
        the ghosts and frame."""
        t = np.atleast_1d(np.asarray(times, dtype=np.float64))
        step = view.onion_step or 1.0 / fps
        offsets = np.concatenate([np.arange(-view.onion, 0), np.arange(1, view.onion + 1),
                                  [0]]).astype(np.int64)
        return t, offsets, t[:, None] + offsets[None] * step

    def morphs(self, times: ArrayLike, view: View = DEFAULT_VIEW, fps: float = 30.0
               ) -> dict[str, NDArray[np.float64]]:
        """The morph target weights the clip gives at the times (T,) of :meth:`poses`:
        {mesh name: (T, G, targets)}, for the meshes it animates (the others keep their
        default weights)."""
        if self.clip is None or not getattr(self.clip, "morph_tracks", ()):
            return {}
        _, _, at = self._pose_times(times, view, fps)
        return self.clip.sample_morphs(at)

    def draw(self, renderer: Renderer, camera: Camera, t: float, view: View = DEFAULT_VIEW,
             *, fps: float = 30.0) -> None:
        """Draw the scene at time `t` seconds into the renderer's target (begins the frame)."""
        world, length, offsets, valid = self.poses([t], view, fps)
        morphs = {k: w[0] for k, w in self.morphs([t], view, fps).items()}
        self.draw_posed(renderer, camera, world[0], length[0], offsets, valid[0], view,
                        morphs=morphs, time=t)

    def draw_posed(self, renderer: Renderer, camera: Camera, world: NDArray, length: NDArray,
                   offsets: NDArray, valid: NDArray, view: View = DEFAULT_VIEW, *,
                   morphs: Mapping[str, NDArray] | None = None, time: float = 0.0) -> None:
        """Draw one frame from one row of :meth:`poses`: begins the frame, draws the grid,
        the ghosts (earlier ones bluish, later ones reddish, fading with distance) and the
        pose itself (with its slots, at `time` seconds, where the asset has them). morphs:
        one row of :meth:`morphs`, {mesh name: (G, targets)}."""
        weights = morphs or {}
        renderer.begin(camera, background=view.background)
        if view.grid:
            renderer.draw_grid()
        for k, o in enumerate(offsets[:-1]):
            if not valid[k]:
                continue
            fade = 0.45 * (1.0 - (abs(o) - 1) / max(view.onion, 1))
            tint = (0.6, 0.75, 1.0, fade) if o < 0 else (1.0, 0.75, 0.6, fade)
            self._draw_pose(renderer, world[k], length[k], view, tint,
                            {m: w[k] for m, w in weights.items()})
        if self.slots is not None and view.meshes:
            renderer.draw_slots(self.slot_list(time, world[-1]), self.asset.atlas,
                                folder=self.folder)
        self._draw_pose(renderer, world[-1], length[-1], view, (1.0, 1.0, 1.0, 1.0),
                        {m: w[-1] for m, w in weights.items()})

    def _draw_pose(self, renderer: Renderer, world: NDArray, length: NDArray, view: View,
                   tint: tuple[float, float, float, float],
                   morphs: Mapping[str, NDArray]) -> None:
        ghost = tint[3] < 1.0
        if view.meshes:
            for rigid in self.rigid:
                renderer.draw_rigid(rigid, world, gpu=view.gpu, tint=tint)
            if self.slots is None:          # else the skins are the slots' meshes
                renderer.draw_skins(self.asset.skins, world, gpu=view.gpu, tint=tint,
                                    method=view.method, morph_weights=morphs)
        if view.bones:
            renderer.draw_bones(self.skeleton, world, length,
                                selected=None if ghost else view.selected,
                                joints=view.joints and not ghost,
                                names=view.names and not ghost, width=view.width,
                                alpha=tint[3])
