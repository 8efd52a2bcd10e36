"""``bones import-positions IN -o OUT``: joint positions (.npy) or SMPL-family parameters
(.npz) made into an animation file of any writable format."""

from __future__ import annotations

import argparse
import sys

from bones.cli.common import finite_float

#: --skeleton values naming a built-in body model rather than a file.
BODY_MODELS = ("smpl", "smplh", "smplx")
TWIST_MODES = ("previous", "rest", "up")
#: Joints per frame of body-only positions (HumanML3D, MDM): the SMPL family's first 22.
BODY_JOINTS = 22


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "import-positions", help="joint positions or SMPL parameters to an animation file",
        description="Fit a skeleton's rotations to joint positions, or turn SMPL / SMPL+H / "
        "SMPL-X pose parameters into a clip, and write it in the format OUT's suffix names "
        "(BVH, glTF, native JSON, ...). IN is a .npy of positions (frames, joints, 3), or "
        "(frames, joints, 2) for a 2D skeleton, joints in the skeleton's bone order (22 "
        "joints on a body model: its body joints, HumanML3D's layout); or a "
        ".npz of SMPL parameters (AMASS layout: poses, trans, mocap_framerate; or "
        "root_orient, pose_body, pose_hand).")
    p.add_argument("input", metavar="IN", help="positions .npy or SMPL parameters .npz")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="the file to write (atomically); its suffix picks the format")
    p.add_argument("--skeleton", default="smpl", metavar="smpl|smplh|smplx|FILE",
                   help="the skeleton: a built-in body model (default smpl; for .npz the "
                   "model follows the pose width) or any file with a skeleton")
    p.add_argument("--fps", type=finite_float, help="frames per second (.npy: default 30; "
                   ".npz: the file's frame rate, else 30)")
    p.add_argument("--joints", metavar="J.npy", help="rest joint locations (joints, 3) of "
                   "your own body model for the subject (exact SMPL offsets)")
    p.add_argument("--twist", choices=TWIST_MODES, default="previous",
                   help="positions: how single-child bones twist (default previous: the "
                   "least turn from the last frame)")
    p.add_argument("--up", metavar="X,Y,Z", help="positions with --twist up: the world up "
                   "vector (default 0,1,0)")
    p.add_argument("--smooth", type=finite_float, default=0.0, metavar="SECONDS",
                   help="positions: Gaussian smoothing over time before the fit (default 0)")
    p.add_argument("--no-limits", dest="limits", action="store_false",
                   help="positions: ignore the skeleton's joint limits")
    p.add_argument("--z-up", action="store_true", help=".npz: the data is Z up (AMASS); "
                   "turn it to Y up")
    p.add_argument("--name", help="the clip's name (default: IN's file name)")
    p.set_defaults(run=run)


def _vector(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise ValueError(f"--up must be three numbers X,Y,Z, got {text!r}")
    return values  # type: ignore[return-value]


def _array(path: str, what: str):
    import numpy as np

    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise ValueError(f"{path}: not a readable .npy array of {what} ({error})") from None


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from bones.io.asset import Asset
    from bones.io.registry import load, save

    name = args.name or Path(args.input).stem
    joints = _array(args.joints, "rest joint locations") if args.joints else None
    if args.input.lower().endswith(".npz"):
        clip = _from_parameters(args, name, joints)
    else:
        clip = _from_positions(args, name, joints, load)
    notes = save(Asset(clip.skeleton, clips={clip.name: clip}), args.output)
    for note in notes:
        print(f"bones: note: {args.output}: {note}", file=sys.stderr)
    frames = clip.tracks[0].key_count if clip.tracks else 1
    print(f"wrote {args.output}: {clip.skeleton.n_bones} bones, clip {clip.name!r} of "
          f"{frames} frames ({clip.duration:.4g} s)")
    return 0


def _from_parameters(args: argparse.Namespace, name: str, joints):
    from bones.retarget.smpl import MODEL_OF_WIDTH, from_smpl, read_smpl_npz

    params = read_smpl_npz(args.input)
    model = MODEL_OF_WIDTH.get(params["poses"].shape[-1]) if params["poses"].ndim == 2 else None
    if model is None:
        raise ValueError(f"{args.input}: poses of shape {params['poses'].shape}; SMPL has "
                         "(frames, 72), SMPL+H (frames, 156), SMPL-X (frames, 165)")
    if args.skeleton not in BODY_MODELS:
        raise ValueError(f"{args.input}: SMPL parameters go onto the {model} skeleton, not "
                         f"{args.skeleton}; move the result with `bones retarget`")
    if params["betas"] is not None and joints is None and (params["betas"] != 0).any():
        print(f"bones: note: {args.input}: its betas (body shape) are not applied: bones has "
              "no SMPL model to turn them into joint offsets, so the neutral offsets are "
              "used; pass --joints with your model's rest joints for this subject",
              file=sys.stderr)
    fps = args.fps or params["fps"] or 30.0
    return from_smpl(params["poses"], params["trans"], fps=fps, model=model, joints=joints,
                     z_up=args.z_up, name=name)


def _from_positions(args: argparse.Namespace, name: str, joints, load):
    from bones.retarget.fit import from_positions
    from bones.retarget.smpl import SMPL_NAMES, smpl_skeleton

    positions = _array(args.input, "joint positions")
    names = None
    if args.skeleton in BODY_MODELS:
        skeleton = smpl_skeleton(args.skeleton, joints)
        if positions.ndim == 3 and positions.shape[1] == BODY_JOINTS < skeleton.n_bones:
            names = SMPL_NAMES[:BODY_JOINTS]
            print(f"bones: note: {args.input}: {BODY_JOINTS} joints per frame, read as "
                  f"{args.skeleton}'s body joints {names[0]} .. {names[-1]} (HumanML3D's "
                  "layout); the others keep their rest rotation", file=sys.stderr)
    else:
        if joints is not None:
            raise ValueError("--joints gives a body model's rest joints; with --skeleton "
                             f"{args.skeleton} the file's skeleton is used")
        skeleton = load(args.skeleton).skeleton
    up = _vector(args.up) if args.up else None
    return from_positions(skeleton, positions, args.fps or 30.0, name=name, twist=args.twist,
                          up=up, smooth=args.smooth, limits=args.limits, names=names)
