"""``bones render FILE -o OUT``: pictures and videos of a skeleton, its skins and a clip."""

from __future__ import annotations

import argparse
import math

from bones.cli.common import SKINNING_METHODS, add_file_argument, finite_float, open_asset


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render", description="Render a file's skeleton (and its skinned meshes) headless "
        "through EGL. The output's suffix picks the kind: .png (one frame with --time or "
        "without clips, else a numbered sequence OUT_0000.png...), .gif, .mp4 (H.264), "
        ".json (a sprite sheet: the .json of frame rectangles and a .png atlas beside it).")
    add_file_argument(p)
    p.add_argument("--clip", help="the clip to play (default: the file's first clip)")
    p.add_argument("--time", type=finite_float,
                   help="render the single frame at this time (s)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--size", default="400x400", help="WIDTHxHEIGHT in pixels (default 400x400)")
    p.add_argument("--camera", default="auto",
                   help="auto (frame the whole animation; default), tutorial (2D: the "
                   "tutorial's -200..200 view), LEFT,RIGHT,BOTTOM,TOP (2D view in world "
                   "units), or YAW,PITCH in degrees (3D orbit camera around the animation)")
    p.add_argument("--names", action="store_true", help="draw bone names")
    p.add_argument("--grid", action="store_true", help="draw a grid and axes")
    p.add_argument("--onion", type=int, default=0, metavar="N",
                   help="ghosts of N frames before and after each frame")
    p.add_argument("--no-bones", action="store_true", help="draw the meshes only")
    p.add_argument("--no-mesh", action="store_true", help="draw the bones only")
    p.add_argument("--quads", type=float, metavar="WIDTH",
                   help="2D: draw the tutorial's quads of this width on every bone, with "
                   "their joint fills (for skeleton files without a mesh)")
    p.add_argument("--cpu-skinning", action="store_true",
                   help="deform meshes on the CPU instead of the GPU")
    p.add_argument("--method", choices=SKINNING_METHODS, default="lbs",
                   help="skinning: linear blend (default, on the GPU) or dual quaternions")
    p.add_argument("--select", help="draw this bone blue to yellow")
    p.add_argument("--sheet", action="store_true", help="write a .png OUT as a sprite sheet")
    p.add_argument("--transparent", action="store_true",
                   help="transparent background (PNG and sprite sheets)")
    p.add_argument("--compare", metavar="OTHER", action="append",
                   help="render OTHER (its clip named --clip, else its first) beside FILE in "
                   "one picture or video, each in a panel of --size with its own camera (a "
                   "clip and the same clip retargeted: see bones retarget); repeatable")
    p.add_argument("--physics", metavar="FILE.json", help="play the clip through the "
                   "colliders, contacts, springs and ragdoll FILE.json describes "
                   "(docs/physics.md); a bones file's own physics settings are used without it")
    p.add_argument("-o", "--output", required=True, help="the file to write")
    p.set_defaults(run=run)


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480); ValueError for anything else, a zero size or one larger than
    :func:`bones.render.limits.check_size` allows."""
    from bones.render.limits import check_size

    parts = text.lower().split("x")
    try:
        w, h = (int(v) for v in parts)
    except ValueError:
        raise ValueError(f"--size must be WIDTHxHEIGHT in pixels, e.g. 400x400, got {text!r}"
                         ) from None
    return check_size((w, h), "--size")


def parse_camera(text: str, dim: int):
    """The camera of ``--camera`` for a 2D or 3D asset; None means automatic framing."""
    from bones.render.camera import Camera2D

    if text == "auto":
        return None
    if text == "tutorial":
        if dim != 2:
            raise ValueError("--camera tutorial is the 2D tutorial's view; this file is 3D")
        return Camera2D()
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    finite = all(math.isfinite(v) for v in values)
    if dim == 2 and len(values) == 4 and finite and values[0] < values[1] and values[2] < values[3]:
        return Camera2D(*values)
    if dim == 3 and len(values) == 2 and finite:
        return ("orbit", math.radians(values[0]), math.radians(values[1]))
    expected = ("auto, tutorial or LEFT,RIGHT,BOTTOM,TOP with LEFT<RIGHT and BOTTOM<TOP"
                if dim == 2 else "auto or YAW,PITCH in degrees")
    raise ValueError(f"--camera must be {expected} for a {dim}D file, got {text!r}")


def run(args: argparse.Namespace) -> int:
    """Check every option (before the file is read, where the file is not needed for it),
    read the file, check the work the options ask for (frames, ghosts, the GL context's
    largest picture), and only then render."""
    from bones.render.export import check_fps, check_output_folder, output_kind
    from bones.render.limits import check_onion

    kind = output_kind(args.output, sheet=args.sheet)
    check_fps(args.fps, kind)
    check_output_folder(args.output)
    size = parse_size(args.size)
    check_onion(args.onion, "--onion")
    if args.quads is not None and not (math.isfinite(args.quads) and args.quads > 0):
        raise ValueError(f"--quads must be a positive width, got {args.quads:g}")
    asset = open_asset(args)
    from bones.io.native.physics import with_physics
    asset = with_physics(asset, args.physics, clip=args.clip, fps=args.fps)
    if args.compare:
        return run_compare(args, asset, size)
    camera = parse_camera(args.camera, asset.skeleton.dim)
    if args.select is not None:
        asset.skeleton.index(args.select)
    rigid = []
    if args.quads is not None:
        from bones.skin import gen_quads

        rigid.append(gen_quads(asset.skeleton, args.quads))

    from bones.render.frames import check_export, export_animation
    from bones.render.scene import Scene, View

    # refuses an unknown clip, naming the file's clips, before any rendering
    scene = Scene(asset, args.clip or next(iter(asset.clips), None), rigid=rigid)
    *_, times = check_export(scene, args.output, fps=args.fps, size=size, time=args.time,
                             onion=args.onion, sheet=args.sheet)
    if isinstance(camera, tuple):
        camera = scene.auto_camera(times, size[0] / size[1], yaw=camera[1], pitch=camera[2])
    view = View(names=args.names, grid=args.grid, onion=args.onion, bones=not args.no_bones,
                meshes=not args.no_mesh, gpu=not args.cpu_skinning, selected=args.select,
                method=args.method,
                background=(0.0, 0.0, 0.0, 0.0 if args.transparent else 1.0))
    result = export_animation(asset, args.output, clip=args.clip, fps=args.fps, size=size,
                              camera=camera, time=args.time, view=view, sheet=args.sheet,
                              progress=True, rigid=rigid)
    where = (", ".join(map(str, result.paths)) if len(result.paths) <= 2
             else f"{result.paths[0]} ... {result.paths[-1]}")
    print(f"wrote {result.frames} frame{'s' * (result.frames != 1)} of "
          f"{size[0]}x{size[1]}: {where}")
    return 0


def run_compare(args: argparse.Namespace, asset, size: tuple[int, int]) -> int:
    """``--compare``: FILE and every OTHER side by side."""
    from bones.cli.common import load_file
    from bones.render.frames import export_comparison
    from bones.render.scene import View

    for option, given in (("--sheet", args.sheet), ("--quads", args.quads is not None),
                          ("--select", args.select is not None)):
        if given:
            raise ValueError(f"{option} does not go with --compare")
    orbit = None
    if args.camera != "auto":
        camera = parse_camera(args.camera, 3)
        orbit = camera[1:]
    panels = [(asset, args.clip)]
    for path in args.compare:
        other = load_file(path, args)
        clip = args.clip if args.clip in other.clips else None
        panels.append((other, clip))
    view = View(names=args.names, grid=args.grid, onion=args.onion, bones=not args.no_bones,
                meshes=not args.no_mesh, gpu=not args.cpu_skinning, method=args.method,
                background=(0.0, 0.0, 0.0, 0.0 if args.transparent else 1.0))
    result = export_comparison(panels, args.output, fps=args.fps, size=size, time=args.time,
                               view=view, progress=True, orbit=orbit)
    where = (", ".join(map(str, result.paths)) if len(result.paths) <= 2
             else f"{result.paths[0]} ... {result.paths[-1]}")
    print(f"wrote {result.frames} frame{'s' * (result.frames != 1)} of "
          f"{result.size[0]}x{result.size[1]} ({len(panels)} side by side): {where}")
    return 0
