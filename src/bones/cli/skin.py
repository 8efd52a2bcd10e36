"""``bones skin FILE [--clip C] [--time T] [--mesh N] [--method lbs|dqs] -o OUT.npy``."""

from __future__ import annotations

import argparse
import io
from typing import TYPE_CHECKING

from bones.cli.common import (
    SKINNING_METHODS,
    add_clip_arguments,
    add_file_argument,
    chosen_pose,
    open_asset,
)

if TYPE_CHECKING:
    from bones.io.asset import Asset
    from bones.skin.skin import Skin


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "skin", description="Deform one of the file's skins by the setup pose or a clip "
        "sampled at a time and save the vertex positions, shape (V, D), as a NumPy .npy file. The "
        "tutorial's skeleton files hold no mesh: give its mesh file with --mesh-file (the "
        "mesh is bound at the setup pose), or skin the tutorial's quads with --quads WIDTH.")
    add_file_argument(p)
    add_clip_arguments(p)
    p.add_argument("--mesh", default="0",
                   help="which skin: its index in the file or its name (default 0)")
    p.add_argument("--method", choices=SKINNING_METHODS, default="lbs",
                   help="linear blend (lbs, default) or dual-quaternion (dqs) skinning")
    p.add_argument("--mesh-file", metavar="MESH.txt",
                   help="a mesh in the tutorial's format ('count', then 'x y Bone weight "
                   "...' rows) to skin instead of the file's skins")
    p.add_argument("--quads", type=float, metavar="WIDTH",
                   help="skin the tutorial's boneGenQuads of this width (2D skeletons)")
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                   help="the saved array's type (default float64)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.npy", help="file to write")
    p.set_defaults(run=run)


def chosen_skin(asset: Asset, mesh: str, mesh_file: str | None, quads: float | None) -> Skin:
    """The skin the arguments name: from --mesh-file, --quads, or the file's skins."""
    from bones.io.tutorial import text as tutorial
    from bones.skin.rigid import gen_quads
    from bones.skin.skin import Skin

    if mesh_file is not None and quads is not None:
        raise ValueError("give either --mesh-file or --quads, not both")
    if mesh_file is not None:
        return Skin.from_tutorial_mesh(tutorial.read_mesh(mesh_file, asset.skeleton),
                                       asset.skeleton, name=mesh_file)
    if quads is not None:
        return gen_quads(asset.skeleton, quads, colors=None).skin
    if not asset.skins:
        raise ValueError(f"{asset.source}: the file has no skins; give a tutorial mesh with "
                         "--mesh-file MESH.txt or skin quads with --quads WIDTH")
    names = [s.name for s in asset.skins]
    if mesh in names:
        return asset.skins[names.index(mesh)]
    if mesh.lstrip("-").isdigit() and -len(names) <= int(mesh) < len(names):
        return asset.skins[int(mesh)]
    raise ValueError(f"{asset.source}: no skin {mesh!r}; skins: "
                     + ", ".join(f"{i} {n!r}" for i, n in enumerate(names)))


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from bones.io.files import write_bytes_atomic
    from bones.pose.fk import fk

    asset = open_asset(args)
    skin = chosen_skin(asset, args.mesh, args.mesh_file, args.quads)
    pose, clip, t = chosen_pose(asset, args.clip, args.time)
    weights = None
    if clip is not None and skin.morphs is not None:
        weights = asset.clips[clip].sample_morphs(t).get(skin.morph_key)
    verts = skin.deform(fk(asset.skeleton, pose), args.method, dtype=np.dtype(args.dtype),
                        morph_weights=weights)
    buf = io.BytesIO()
    np.save(buf, verts)
    write_bytes_atomic(args.output, buf.getvalue())
    when = "setup pose" if clip is None else f"clip {clip!r} at {t:g} s"
    print(f"{args.output}: {verts.shape[0]} vertices × {verts.shape[1]} ({verts.dtype}), "
          f"{skin.name or 'skin'} by {args.method} in the {when}")
    return 0
