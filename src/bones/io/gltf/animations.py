"""glTF animations as :class:`bones.Clip` objects, one per animation, named as in the file.

Translation / rotation / scale channels become tracks with STEP, LINEAR (slerp for
rotations) or CUBICSPLINE (cubic Hermite with the file's tangents, scaled by the segment
duration) keys, clamped outside the key range. Channels of morph target weights become the
clip's :class:`bones.anim.WeightsTrack` of the node's mesh instance, keyed as its
:attr:`bones.skin.Morphs.mesh` (:func:`bones.io.gltf.morph_keys.morph_keys`): STEP, LINEAR
or CUBICSPLINE (whose output holds, per key, T in-tangents, T weights and T out-tangents).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.anim import Clip, Track, WeightsTrack
from bones.anim.track import key_lengths, unit_aligned
from bones.io.gltf.document import Document
from bones.io.gltf.meshes import FLOAT, mesh_keys
from bones.io.gltf.targets import target_count
from bones.skeleton.skeleton import Skeleton

_INTERPOLATION = {"STEP": "step", "LINEAR": "linear", "CUBICSPLINE": "hermite"}
_WEIGHTS_INTERPOLATION = {"STEP": "step", "LINEAR": "linear", "CUBICSPLINE": "cubicspline"}
#: target path -> (bones channel, values per key).
_PATHS = {"translation": ("translation", 3), "rotation": ("rotation", 4),
          "scale": ("scale", 3)}
_ROTATION_COMPONENTS = (5126, 5120, 5121, 5122, 5123)


def _sampler(doc: Document, anim: Any, a: int, s: Any, path: str, width: int,
             checked: set[int]) -> tuple[NDArray, NDArray, str, NDArray | None, NDArray | None]:
    """(times (K,), values (K, width), interpolation, in tangents, out tangents) of
    animation a's sampler s; tangents are None unless CUBICSPLINE. For ``weights`` width
    is the number of morph targets T (values (K, T)). checked: the input accessors whose
    times are already known good (this one is added)."""
    where = f"animation {a} sampler {s}"
    s = doc.data.index(s, anim.samplers, "sampler", f"animation {a} channel")
    sampler = anim.samplers[s]
    interp = sampler.interpolation or "LINEAR"
    if not isinstance(interp, str) or interp not in _INTERPOLATION:
        raise doc.error(f"{where}: interpolation must be STEP, LINEAR or CUBICSPLINE, got "
                        f"{interp!r}"[:300])
    times = doc.data.accessor(sampler.input, f"{where} input", types=("SCALAR",),
                              components=FLOAT)[:, 0]
    if sampler.input not in checked:
        if times.size == 0:
            raise doc.error(f"{where}: input has no keys")
        steps = times[1:] <= times[:-1]
        if times[0] < 0 or steps.any():
            k = int(np.flatnonzero(steps)[0] + 1) if steps.any() else 0
            raise doc.error(f"{where}: input times must be >= 0 and strictly increasing "
                            f"(key {k}: {times[k]})")
        checked.add(sampler.input)
    comps = _ROTATION_COMPONENTS if path == "rotation" else FLOAT
    # weights outputs are SCALAR whatever the target count (T = 3 included)
    types = {"rotation": ("VEC4",), "weights": ("SCALAR",)}.get(path, ("VEC3",))
    out = doc.data.accessor(sampler.output, f"{where} output", types=types,
                            components=comps if path != "weights" else None)
    if out.dtype.kind != "f":
        raise doc.error(f"{where}: integer output must be normalized")
    per_key = 3 if interp == "CUBICSPLINE" else 1
    keys = len(times)
    values = out
    if path == "weights":
        flat = out.reshape(-1)
        if len(flat) != per_key * keys * width:
            raise doc.error(f"{where}: output has {len(flat)} weights; {keys} keys of "
                            f"{width} morph targets ({per_key} per key and target for "
                            f"{interp}) need {per_key * keys * width}")
        values = flat.reshape(keys * per_key, width)
    elif len(values) != per_key * keys:
        raise doc.error(f"{where}: output has {len(values)} elements for {keys} keys "
                        f"({per_key} per key for {interp})")
    if per_key == 3:
        v3 = values.reshape(keys, 3, -1)
        return times, v3[:, 1], interp, v3[:, 0], v3[:, 2]
    return times, values, interp, None, None


def _wxyz(q: NDArray | None) -> NDArray | None:
    """(K, 4) quaternions x, y, z, w as a new read-only w, x, y, z array (the Track takes
    it as it is)."""
    if q is None:
        return None
    out = q.take((3, 0, 1, 2), axis=1)
    out.setflags(write=False)
    return out


def _track(bone: str, channel: str, times: NDArray, values: NDArray, interp: str,
           in_tangents: NDArray | None, out_tangents: NDArray | None) -> Track:
    """The Track of one channel. `times` and `values` are as :func:`_sampler` checked them
    (read-only float64, finite, times >= 0 and increasing, one value per key, the channel's
    width), so a LINEAR channel takes :meth:`Track.from_checked`; a rotation whose keys
    come near zero length, and other curves, take the checking constructor (ValueError)."""
    if interp == "LINEAR":
        if channel != "rotation":
            return Track.from_checked(bone, channel, times, values)
        norms = key_lengths(values)
        if norms.min() > 1e-10:
            return Track.from_checked(bone, channel, times, values,
                                      unit_aligned(values, norms))
    return Track(bone, channel, times, values, _INTERPOLATION[interp],
                 in_tangents=in_tangents, out_tangents=out_tangents)


def _clip(doc: Document, a: int, name: str, skeleton: Skeleton, tracks: list[Track],
          animated: list[tuple[int, str]], morph_tracks: tuple[WeightsTrack, ...]) -> Clip:
    """Animation a's Clip. Each track's bone is a skeleton bone and its values have the
    channel's width (:func:`_sampler`), so unless two channels animate the same bone's
    translation, rotation or scale the clip takes :meth:`Clip.from_checked`; the checking
    constructor names the overlap."""
    if len(set(animated)) == len(animated):
        return Clip.from_checked(name, skeleton, tuple(tracks),
                                 np.array([bone for bone, _ in animated], dtype=np.int64),
                                 morph_tracks)
    try:
        return Clip(name, skeleton, tracks, morph_tracks=morph_tracks)
    except ValueError as e:
        raise doc.error(f"animation {a}: {e}") from None


def clips(doc: Document, skeleton: Skeleton, bone_of: dict[int, int]) -> dict[str, Clip]:
    """Every animation of the file as a Clip on `skeleton`, morph weight channels as its
    weight tracks."""
    out: dict[str, Clip] = {}
    keys = mesh_keys(doc) if doc.gltf.animations else {}
    for a, anim in enumerate(doc.gltf.animations or []):
        name = anim.name if isinstance(anim.name, str) and anim.name else f"animation{a}"
        while name in out:
            name += f"_{a}"
        tracks: list[Track] = []
        animated: list[tuple[int, str]] = []   # (bone id, channel) of each track
        morph: dict[str, WeightsTrack] = {}
        checked: set[int] = set()
        for c, channel in enumerate(anim.channels or []):
            target = channel.target
            if target is None or target.node is None:
                continue
            n = doc.data.index(target.node, doc.nodes, "node",
                               f"animation {a} channel {c} target")
            path = target.path
            if path not in (*_PATHS, "weights"):
                raise doc.error(f"animation {a} channel {c}: target path must be "
                                f"translation, rotation, scale or weights, got "
                                f"{path!r}"[:300])
            if path == "weights":
                key, track = _weights_track(doc, anim, a, c, n, channel, checked, keys)
                if key in morph:
                    raise doc.error(f"animation {a} channel {c}: a second weights channel "
                                    f"for node {n} (mesh {key!r}) "
                                    f"(animations[{a}].channels[{c}])")
                morph[key] = track
                continue
            if n not in bone_of:
                continue
            channel_name, width = _PATHS[path]
            times, values, interp, a_in, b_out = _sampler(doc, anim, a, channel.sampler,
                                                          path, width, checked)
            if path == "rotation":
                values, a_in, b_out = _wxyz(values), _wxyz(a_in), _wxyz(b_out)
            try:
                tracks.append(_track(skeleton.names[bone_of[n]], channel_name, times, values,
                                     interp, a_in, b_out))
            except ValueError as e:
                raise doc.error(f"animation {a} channel {c}: {e}") from None
            animated.append((bone_of[n], channel_name))
        out[name] = _clip(doc, a, name, skeleton, tracks, animated, tuple(morph.values()))
    return out


def _weights_track(doc: Document, anim: Any, a: int, c: int, n: int, channel: Any,
                   checked: set[int], keys: dict[int, str]) -> tuple[str, WeightsTrack]:
    """(weights key, track) of animation a's channel c of node n's morph weights; the node
    must have a mesh with morph targets. keys: :func:`mesh_keys` of the document."""
    where = f"animation {a} channel {c} (animations[{a}].channels[{c}])"
    mesh = doc.nodes[n].mesh
    if mesh is None:
        raise doc.error(f"{where}: animates the morph weights of node {n}, which has no mesh")
    m = doc.data.index(mesh, doc.gltf.meshes, "mesh", f"node {n}")
    prims = doc.gltf.meshes[m].primitives
    count = target_count(doc, m, prims if isinstance(prims, list) else [])
    key = keys[n]
    if count == 0:
        raise doc.error(f"{where}: animates the morph weights of mesh {m} ({key!r}), which "
                        "has no morph targets")
    times, values, interp, a_in, b_out = _sampler(doc, anim, a, channel.sampler, "weights",
                                                  count, checked)
    return key, WeightsTrack(key, times, values, _WEIGHTS_INTERPOLATION[interp],
                             in_tangents=a_in, out_tangents=b_out)
