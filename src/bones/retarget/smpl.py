"""SMPL, SMPL+H and SMPL-X body models' kinematic trees, and their axis-angle pose
parameters as clips.

The joint names and parents are the published ones (the models' ``kintree_table``): SMPL's
24 joints, SMPL+H's 52 (SMPL's first 22 and 15 per hand, as AMASS stores them) and
SMPL-X's 55 (SMPL+H's plus jaw and eyes, in the smplx package's order). A pose vector holds
one axis-angle (radians, 3 values) per joint in that order: the root's global orientation
first, each other joint's rotation relative to its parent.

No model file is needed or shipped. The rest skeleton's joint offsets come from
:data:`SMPL_REST_JOINTS`: approximate joint locations of the neutral SMPL model at its mean
shape (betas = 0), in metres, Y up, the model's own frame, rounded to millimetres; the
hands, jaw and eyes of SMPL+H and SMPL-X hang from them at the offsets of a generic adult
hand and head drawn to the same scale (:data:`HAND_OFFSETS`, :data:`HEAD_OFFSETS`). Exact,
shape-dependent offsets need the user's model: pass its rest joint locations (J, 3) as
``joints=`` (for example the first J rows of the smplx package's output joints at zero pose
for the subject's betas).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bones.anim.clip import Clip
from bones.anim.track import Track, unit_aligned
from bones.skeleton.skeleton import Skeleton

#: SMPL's 24 joints, in the order of its pose vector and ``kintree_table``.
SMPL_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck",
    "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)
SMPL_PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)
#: The 15 joints of one hand in SMPL+H / SMPL-X order: three per finger from the knuckle.
FINGERS: tuple[str, ...] = ("index", "middle", "pinky", "ring", "thumb")
_HAND = tuple(f"{finger}{k}" for finger in FINGERS for k in (1, 2, 3))
_BODY = SMPL_NAMES[:22]


def _hand_parents(wrist: int, first: int) -> tuple[int, ...]:
    """Parents of a hand's 15 joints whose first joint has id `first`: each finger's
    knuckle hangs from the wrist, the next two from the joint before."""
    return tuple(p for f in range(5) for p in (wrist, first + 3 * f, first + 3 * f + 1))


#: SMPL+H (52 joints): SMPL's body without its hand joints, then the left and right hands.
SMPLH_NAMES: tuple[str, ...] = (*_BODY, *(f"left_{n}" for n in _HAND),
                                *(f"right_{n}" for n in _HAND))
SMPLH_PARENTS: tuple[int, ...] = (*SMPL_PARENTS[:22], *_hand_parents(20, 22),
                                  *_hand_parents(21, 37))
#: SMPL-X (55 joints): SMPL's body, jaw and eyes, then the left and right hands.
SMPLX_NAMES: tuple[str, ...] = (*_BODY, "jaw", "left_eye_smplhf", "right_eye_smplhf",
                                *(f"left_{n}" for n in _HAND), *(f"right_{n}" for n in _HAND))
SMPLX_PARENTS: tuple[int, ...] = (*SMPL_PARENTS[:22], 15, 15, 15, *_hand_parents(20, 25),
                                  *_hand_parents(21, 40))

#: Model name -> (joint names, parents).
MODELS: dict[str, tuple[tuple[str, ...], tuple[int, ...]]] = {
    "smpl": (SMPL_NAMES, SMPL_PARENTS),
    "smplh": (SMPLH_NAMES, SMPLH_PARENTS),
    "smplx": (SMPLX_NAMES, SMPLX_PARENTS),
}
#: Pose vector width -> model: 24, 52 or 55 axis-angles.
MODEL_OF_WIDTH = {3 * len(names): model for model, (names, _) in MODELS.items()}

#: Approximate rest joint locations (24, 3) of the neutral SMPL model at betas = 0: metres,
#: Y up, +X the body's left, +Z its front (see the module docstring).
SMPL_REST_JOINTS = np.array([
    [-0.002, -0.223, 0.028], [0.070, -0.314, 0.024], [-0.068, -0.315, 0.021],
    [-0.003, -0.110, 0.002], [0.103, -0.694, 0.027], [-0.106, -0.696, 0.023],
    [0.003, 0.027, 0.003], [0.088, -1.093, -0.022], [-0.088, -1.092, -0.022],
    [0.002, 0.080, 0.028], [0.119, -1.150, 0.097], [-0.121, -1.148, 0.101],
    [-0.002, 0.293, -0.014], [0.078, 0.202, -0.003], [-0.078, 0.201, -0.008],
    [0.003, 0.371, 0.036], [0.185, 0.236, -0.017], [-0.184, 0.235, -0.019],
    [0.443, 0.222, -0.041], [-0.443, 0.220, -0.043], [0.706, 0.233, -0.047],
    [-0.707, 0.233, -0.047], [0.792, 0.224, -0.059], [-0.795, 0.221, -0.059],
])
SMPL_REST_JOINTS.setflags(write=False)
#: A generic left hand (15, 3), metres: each joint's offset from its parent (the knuckles'
#: from the wrist), fingers along +X with the palm down; the right hand mirrors X.
HAND_OFFSETS = np.array([
    [0.095, -0.006, 0.025], [0.034, -0.003, 0.001], [0.024, -0.003, 0.000],   # index
    [0.098, -0.006, 0.004], [0.037, -0.003, 0.000], [0.026, -0.003, 0.000],   # middle
    [0.082, -0.010, -0.034], [0.022, -0.003, -0.003], [0.018, -0.003, -0.002],  # pinky
    [0.092, -0.008, -0.016], [0.032, -0.003, -0.002], [0.024, -0.003, -0.001],  # ring
    [0.030, -0.016, 0.030], [0.026, -0.006, 0.020], [0.024, -0.004, 0.015],   # thumb
])
HAND_OFFSETS.setflags(write=False)
#: Jaw, left eye and right eye offsets (3, 3) from the head joint, metres.
HEAD_OFFSETS = np.array([[0.0, -0.025, 0.045], [0.032, 0.055, 0.075], [-0.032, 0.055, 0.075]])
HEAD_OFFSETS.setflags(write=False)
#: A quarter turn about +X taking Z-up data (AMASS) to bones' Y up: (w, x, y, z).
Z_UP_TO_Y_UP = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0, 0.0])


def rest_joints(model: str = "smpl") -> NDArray[np.float64]:
    """The default rest joint locations (J, 3) of a model (``smpl``, ``smplh``, ``smplx``),
    metres, in its joint order (see the module docstring for where they come from)."""
    names, parents = _model(model)
    if model == "smpl":
        return SMPL_REST_JOINTS.copy()
    joints = np.zeros((len(names), 3))
    joints[:22] = SMPL_REST_JOINTS[:22]
    hand_starts = (22, 37) if model == "smplh" else (25, 40)
    if model == "smplx":
        joints[22:25] = SMPL_REST_JOINTS[15] + HEAD_OFFSETS
    for start, side in zip(hand_starts, (1.0, -1.0), strict=True):
        offsets = HAND_OFFSETS * np.array([side, 1.0, 1.0])
        for k in range(15):                      # parents come first within a hand
            joints[start + k] = joints[parents[start + k]] + offsets[k]
    return joints


def _model(model: str) -> tuple[tuple[str, ...], tuple[int, ...]]:
    try:
        return MODELS[model]
    except KeyError:
        raise ValueError(f"unknown body model {model!r}; known: {', '.join(MODELS)}") from None


def smpl_skeleton(model: str = "smpl", joints: ArrayLike | None = None) -> Skeleton:
    """The rest skeleton of a body model (``smpl``: 24 joints, ``smplh``: 52, ``smplx``: 55):
    its joint names and parents, identity rest rotations, and offsets from `joints` (J, 3)
    rest joint locations in the model's frame (metres; :func:`rest_joints` by default). The
    root's rest translation is its rest location, so that ``trans`` of a pose adds to it as
    in the model."""
    names, parents = _model(model)
    j = rest_joints(model) if joints is None else np.asarray(joints, dtype=np.float64)
    if j.shape != (len(names), 3):
        raise ValueError(f"joints for {model} must have shape ({len(names)}, 3), got {j.shape}")
    if not np.isfinite(j).all():
        bad = int(np.argwhere(~np.isfinite(j))[0, 0])
        raise ValueError(f"joints: joint {names[bad]!r} is not finite ({j[bad].tolist()})")
    p = np.array(parents)
    offsets = j - np.where(p[:, None] >= 0, j[np.maximum(p, 0)], 0.0)
    return Skeleton(names, p, dim=3, rest_translation=offsets)


def axis_angle_to_quaternion(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions (w, x, y, z) (..., 4) of axis-angle vectors (..., 3): the axis
    times the angle in radians (w >= 0 for angles up to pi)."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = np.sqrt(np.einsum("...i,...i->...", r, r))
    half = 0.5 * angle
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    # sin(a/2)/a, by its series below 1e-4 rad (error < 1e-18)
    factor = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / safe)
    return np.concatenate([np.cos(half)[..., None], r * factor[..., None]], axis=-1)


def from_smpl(poses: ArrayLike, trans: ArrayLike | None = None, betas: ArrayLike | None = None,
              *, fps: float = 30.0, model: str | None = None, joints: ArrayLike | None = None,
              z_up: bool = False, name: str = "smpl") -> Clip:
    """A clip on the body model's skeleton (:func:`smpl_skeleton`) from SMPL-family pose
    parameters.

    poses: (T, 72) SMPL, (T, 156) SMPL+H (AMASS) or (T, 165) SMPL-X axis-angles in
    radians, the root's global orientation first (the model is told by the width, or by
    `model`). trans: (T, 3) root translations in metres (zeros when None), added to the
    root's rest location as the model does. fps: frames per second (frame f keyed at f /
    fps). joints: the rest joint locations (J, 3) of the user's own model for the subject
    (exact offsets); the built-in neutral offsets otherwise. betas: shape coefficients;
    bones has no model to turn them into offsets, so without `joints` non-zero betas are
    refused (pass the joints your model gives for those betas instead; with `joints` the
    betas are not needed and not used); all-zero betas are the mean shape.
    z_up: the data is Z up (AMASS's world): the root is turned a quarter turn about +X so
    the clip is Y up, as bones and glTF are.

    Joints whose axis-angle is zero in every frame (hands left at rest) get no track. The
    result's clip.skeleton is the model's skeleton; FK of a sampled frame gives the
    model's posed joint locations (without pose-dependent corrections, which move only the
    surface). ValueError naming the joint and frame for non-finite values, and for wrong
    shapes.
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] < 1:
        raise ValueError(f"poses must have shape (frames, 72 | 156 | 165), got {p.shape}")
    if model is None:
        model = MODEL_OF_WIDTH.get(p.shape[1])
        if model is None:
            raise ValueError(f"poses have {p.shape[1]} values per frame; SMPL has 72 (24 "
                             "joints), SMPL+H 156 (52), SMPL-X 165 (55)")
    names, _ = _model(model)
    count, frames = len(names), p.shape[0]
    if p.shape[1] != 3 * count:
        raise ValueError(f"{model} poses need {3 * count} values per frame ({count} joints), "
                         f"got {p.shape[1]}")
    if joints is None:
        _refuse_betas(betas)
    rotvec = p.reshape(frames, count, 3)
    _check_finite(rotvec, names, "poses")
    t = np.zeros((frames, 3)) if trans is None else np.asarray(trans, dtype=np.float64)
    if t.shape != (frames, 3):
        raise ValueError(f"trans must have shape ({frames}, 3), got {t.shape}")
    _check_finite(t[:, None], names[:1], "trans")
    fps = float(fps)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps}")
    skeleton = smpl_skeleton(model, joints)
    q = np.ascontiguousarray(np.swapaxes(axis_angle_to_quaternion(rotvec), 0, 1))
    root = skeleton.rest_translation[0] + t
    if z_up:
        from bones.math import quaternion

        q[0] = quaternion.multiply(Z_UP_TO_Y_UP, q[0])
        root = quaternion.rotate_vectors(Z_UP_TO_Y_UP, root)
    q = unit_aligned(q)                             # sign-continuous over frames, read-only
    times = np.arange(frames) / fps
    times.setflags(write=False)
    root = np.ascontiguousarray(root)
    root.setflags(write=False)
    tracks = [Track.from_checked(names[0], "translation", times, root)]
    turning = np.any(rotvec != 0.0, axis=(0, 2))
    turning[0] |= z_up                              # the turned root always has a rotation
    tracks += [Track.from_checked(names[j], "rotation", times, q[j])
               for j in np.flatnonzero(turning).tolist()]
    return Clip(name, skeleton, tracks, duration=float(times[-1]))


def _refuse_betas(betas: ArrayLike | None) -> None:
    if betas is None:
        return
    b = np.asarray(betas, dtype=np.float64)
    if np.any(b != 0):
        raise ValueError("betas change the joint offsets through the model's shape blend "
                         "shapes and joint regressor, which bones does not have (no model "
                         "file is shipped); pass joints= (J, 3), the rest joint locations "
                         "your SMPL model gives for these betas at zero pose, instead")


def _check_finite(values: NDArray[np.float64], names: tuple[str, ...], what: str) -> None:
    """ValueError naming the joint and frame of the first non-finite value of (T, J, C)."""
    finite = np.isfinite(values).all(axis=-1)
    if not finite.all():
        t, j = divmod(int(np.flatnonzero(~finite.ravel())[0]), values.shape[1])
        raise ValueError(f"{what}: joint {names[j]!r} frame {t} is not finite "
                         f"({values[t, j].tolist()})")


def read_smpl_npz(path: str | Path) -> dict[str, object]:
    """SMPL-family parameters from an ``.npz`` file: a dict with ``poses`` (T, 72 | 156 |
    165), ``trans`` (T, 3), ``fps`` (float or None) and ``betas`` (or None).

    Layouts read: AMASS's (``poses``, ``trans``, ``mocap_framerate``; SMPL-X AMASS's
    ``mocap_frame_rate``), the split form (``root_orient`` (T, 3), ``pose_body`` (T, 63),
    optional ``pose_hand`` (T, 90)), and ``fps`` where a file stores it so. Arrays are read
    without pickles. ValueError naming the file and what is missing or wrong.
    """
    where = str(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = set(data.files)
            arrays = {k: np.asarray(data[k]) for k in keys if k in _NPZ_KEYS}
    except (OSError, ValueError) as error:
        raise ValueError(f"{where}: not a readable .npz of arrays ({error})") from None
    if "poses" in arrays:
        poses = arrays["poses"]
    elif "root_orient" in arrays and "pose_body" in arrays:
        parts = [arrays["root_orient"], arrays["pose_body"]]
        if "pose_hand" in arrays:
            parts.append(arrays["pose_hand"])
        try:
            poses = np.concatenate(parts, axis=-1)
        except ValueError as error:
            raise ValueError(f"{where}: root_orient, pose_body and pose_hand do not line up "
                             f"({error})") from None
        if poses.shape[-1] == 66:                      # body only: hands at rest
            poses = np.concatenate([poses, np.zeros((*poses.shape[:-1], 90))], axis=-1)
    else:
        raise ValueError(f"{where}: no 'poses' array (nor 'root_orient' with 'pose_body'); "
                         f"arrays found: {', '.join(sorted(keys)) or 'none'}")
    fps = next((float(arrays[k]) for k in ("mocap_framerate", "mocap_frame_rate", "fps")
                if k in arrays and arrays[k].size == 1), None)
    trans = arrays.get("trans")
    return {"poses": poses.astype(np.float64), "fps": fps, "betas": arrays.get("betas"),
            "trans": None if trans is None else trans.astype(np.float64)}


_NPZ_KEYS = frozenset({"poses", "trans", "betas", "mocap_framerate", "mocap_frame_rate", "fps",
                       "root_orient", "pose_body", "pose_hand"})
