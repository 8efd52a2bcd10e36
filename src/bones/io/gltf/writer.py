"""Writing an Asset as glTF 2.0 (.glb, or .gltf with its buffer embedded as base64).

The container is built with pygltflib. One node per bone (TRS), one scene per scene the
asset came with (else one scene of all roots). A skin becomes a mesh with one primitive:
rigid skins (every vertex on one bone with weight 1 and an identity inverse bind) hang on
that bone's node, the others get a skinned-mesh node at the root, with the bones they use
as joints. Clips become animations: 3D rotation / translation / scale tracks with step,
linear or hermite curves keep their keys (STEP, LINEAR, CUBICSPLINE); any other track, and
every 2D clip, is sampled at 30 frames per second and written LINEAR, with a note.
Morph targets are written as sparse accessors (position and normal deltas; glTF's
``targets``, the mesh's ``weights`` and ``extras.targetNames``), and a clip's weight tracks
as ``weights`` channels of each node carrying that mesh, with their keys (STEP, LINEAR,
CUBICSPLINE).

glTF has no bone lengths, 2D or inherit flags: a 2D skeleton is laid in the z = 0 plane
(angles about +z) and lengths are folded into the children's translations, so heads keep
their places; the returned notes say so.
"""

from __future__ import annotations

import base64
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as g
from numpy.typing import NDArray

from bones.anim import Clip
from bones.io.asset import Asset
from bones.io.bvh.asset import source_channels
from bones.io.files import write_bytes_atomic, write_text_atomic
from bones.io.gltf import springs as gltf_springs
from bones.io.gltf.container import glb_bytes
from bones.io.gltf.data import is_int
from bones.io.gltf.extras import EXTRAS_KEY
from bones.io.gltf.materials import MaterialWriter
from bones.io.gltf.morph_keys import morph_keys
from bones.io.native.document import json_extras
from bones.io.notes import (
    clip_notes,
    duration_notes,
    euler_notes,
    limit_notes,
    listed,
    nlerp_notes,
)
from bones.math import quaternion
from bones.pose.pose import Pose
from bones.skeleton.skeleton import Skeleton
from bones.skin.dualquat import embed_2d

RESAMPLE_FPS = 30.0
_EXACT = {"step": "STEP", "linear": "LINEAR", "hermite": "CUBICSPLINE"}
_PATH = {"rotation": "rotation", "translation": "translation", "scale": "scale"}


class _Buffers:
    """One binary buffer, its views and accessors, appended as the document grows."""

    def __init__(self, doc: g.GLTF2) -> None:
        self.doc = doc
        self.chunks: list[bytes] = []
        self.size = 0
        self.materials = MaterialWriter(doc, self.view)

    def view(self, data: bytes, target: int | None = None) -> int:
        pad = (-self.size) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.size += pad
        self.doc.bufferViews.append(g.BufferView(buffer=0, byteOffset=self.size,
                                                 byteLength=len(data), target=target))
        self.chunks.append(data)
        self.size += len(data)
        return len(self.doc.bufferViews) - 1

    def accessor(self, array: NDArray, kind: str, *, minmax: bool = False,
                 target: int | None = None, component: int = g.FLOAT) -> int:
        dtype = {g.FLOAT: "<f4", g.UNSIGNED_SHORT: "<u2", g.UNSIGNED_INT: "<u4"}[component]
        a = np.ascontiguousarray(array, dtype=dtype)
        count = a.shape[0]
        view = self.view(a.tobytes(), target)
        acc = g.Accessor(bufferView=view, componentType=component, count=count, type=kind)
        if minmax and count:
            flat = a.reshape(count, -1)
            acc.min = [float(v) for v in flat.min(axis=0)]
            acc.max = [float(v) for v in flat.max(axis=0)]
        self.doc.accessors.append(acc)
        return len(self.doc.accessors) - 1

    def blob(self) -> bytes:
        return b"".join(self.chunks)


def _as_3d(skeleton: Skeleton, pose: Pose) -> tuple[NDArray, NDArray, NDArray]:
    """Translation (..., J, 3), rotation (..., J, 4) and scale (..., J, 3) of a pose in 3D,
    with each parent's length folded into its children's translation."""
    t, r, s = pose.translation, pose.rotation, pose.scale
    if skeleton.dim == 2:
        pad = np.zeros((*t.shape[:-1], 1))
        t = np.concatenate([t, pad], axis=-1)
        s = np.concatenate([s, pad + 1.0], axis=-1)
        r = quaternion.from_axis_angle([0.0, 0.0, 1.0], r)
    else:
        t = t.copy()
    parents = skeleton.parents
    has = parents >= 0
    t[..., has, 0] += pose.length[..., parents[has]]
    return t, r, s


def _extra(extras: Any, key: str) -> Any:
    """A field of the glTF extras, kept as GltfExtras or (from a native file) as a dict."""
    return extras.get(key) if isinstance(extras, dict) else getattr(extras, key, None)


def _xyzw(q: NDArray) -> NDArray:
    return np.roll(q, -1, axis=-1)


def _nodes(doc: g.GLTF2, asset: Asset) -> None:
    s = asset.skeleton
    t, r, sc = _as_3d(s, s.rest_pose())
    for j in range(s.n_bones):
        node = g.Node(name=s.names[j], children=[int(c) for c in s.children(j)] or None)
        if np.any(t[j]):
            node.translation = [float(v) for v in t[j]]
        if np.any(r[j] != [1, 0, 0, 0]):
            node.rotation = [float(v) for v in _xyzw(r[j])]
        if np.any(sc[j] != 1):
            node.scale = [float(v) for v in sc[j]]
        doc.nodes.append(node)
    extras = asset.extras.get("gltf")
    scenes = _kept_scenes(_extra(extras, "scenes"), s)
    if scenes:
        for name, roots in scenes:
            doc.scenes.append(g.Scene(name=name, nodes=[s.index(n) for n in roots]))
        default = _extra(extras, "default_scene")
        doc.scene = default if is_int(default) and 0 <= default < len(scenes) else None
    else:
        doc.scenes.append(g.Scene(nodes=list(s.roots)))
        doc.scene = 0


def _kept_scenes(scenes: Any, skeleton: Skeleton) -> list[tuple[str, list[str]]]:
    """The scenes the asset came with, as (name, root bone names), if every one of them is
    well formed and names roots of this skeleton; else [] (extras come from files, and the
    skeleton may have changed since)."""
    roots = {skeleton.names[r] for r in skeleton.roots}
    if not isinstance(scenes, (list, tuple)):
        return []
    out = []
    for scene in scenes:
        if not isinstance(scene, (list, tuple)) or len(scene) != 2:
            return []
        name, nodes = scene
        if not isinstance(name, str) or not isinstance(nodes, (list, tuple)) or not all(
                isinstance(n, str) and n in roots for n in nodes):
            return []
        out.append((name, list(nodes)))
    return out


def _rigid_bone(skin: Any) -> int | None:
    """The bone that carries every vertex of a skin (V >= 1) with weight 1 and an identity
    inverse bind matrix, or None."""
    ids = skin.bone_ids
    if not np.all(ids[:, 0] == ids[0, 0]) or np.any(ids[:, 1:] >= 0):
        return None
    b = int(ids[0, 0])
    bind = skin.inverse_bind[b]
    if not np.allclose(skin.weights[:, 0], 1.0) or not np.allclose(bind, np.eye(len(bind))):
        return None
    return b


def _sparse_target(buffers: _Buffers, count: int, ids: NDArray, deltas: NDArray,
                   minmax: bool) -> int:
    """A VEC3 accessor of `count` elements, zero but at vertices ids (n,) where it holds
    deltas (n, 3): sparse, without a bufferView; where n is 0, an accessor with neither
    bufferView nor sparse, which glTF reads as all zeros."""
    acc = g.Accessor(componentType=g.FLOAT, count=count, type="VEC3", byteOffset=None)
    if len(ids):
        index_view = buffers.view(np.ascontiguousarray(ids, dtype="<u4").tobytes())
        value_view = buffers.view(np.ascontiguousarray(deltas, dtype="<f4").tobytes())
        acc.sparse = g.Sparse(count=len(ids),
                              indices=g.AccessorSparseIndices(bufferView=index_view,
                                                              componentType=g.UNSIGNED_INT),
                              values=g.AccessorSparseValues(bufferView=value_view))
    if minmax:
        values = np.asarray(deltas, dtype=np.float32).astype(np.float64)
        if len(ids) < count:
            values = np.concatenate([values, np.zeros((1, 3))])
        acc.min = [float(v) for v in values.min(axis=0)] if len(values) else [0.0] * 3
        acc.max = [float(v) for v in values.max(axis=0)] if len(values) else [0.0] * 3
    buffers.doc.accessors.append(acc)
    return len(buffers.doc.accessors) - 1


def _targets(buffers: _Buffers, skin: Any, notes: list[str]) -> list[dict[str, int]]:
    """The glTF targets of a skin's morphs (position and normal deltas)."""
    m = skin.morphs
    if m.tangents is not None:
        notes.append(f"skin {skin.name!r}: glTF morph tangents need the mesh's own "
                     "tangents, which bones does not keep: the tangent deltas were dropped")
    targets = []
    for t in range(m.n_targets):
        part = slice(m.offsets[t], m.offsets[t + 1])
        ids = m.indices[part]
        entry = {}
        for key, attr in (("POSITION", "positions"), ("NORMAL", "normals")):
            deltas = getattr(m, attr)
            if deltas is None:
                continue
            d = deltas[part]
            if d.shape[1] == 2:
                d = np.concatenate([d, np.zeros((len(d), 1))], axis=1)
            entry[key] = _sparse_target(buffers, m.vertex_count, ids, d, key == "POSITION")
        targets.append(entry)
    return targets


def _mesh(doc: g.GLTF2, buffers: _Buffers, skin: Any, k: int, rigid: bool,
          notes: list[str]) -> int:
    pos = skin.positions
    if pos.shape[1] == 2:
        pos = np.concatenate([pos, np.zeros((len(pos), 1))], axis=1)
    attrs = g.Attributes(POSITION=buffers.accessor(pos, "VEC3", minmax=True,
                                                   target=g.ARRAY_BUFFER))
    if skin.normals is not None:
        attrs.NORMAL = buffers.accessor(skin.normals, "VEC3", target=g.ARRAY_BUFFER)
    if skin.uv is not None:
        attrs.TEXCOORD_0 = buffers.accessor(skin.uv, "VEC2", target=g.ARRAY_BUFFER)
    if skin.colors is not None:
        kind = "VEC3" if skin.colors.shape[1] == 3 else "VEC4"
        attrs.COLOR_0 = buffers.accessor(skin.colors, kind, target=g.ARRAY_BUFFER)
    prim = g.Primitive(attributes=attrs, mode=g.TRIANGLES)
    if skin.triangles is not None:
        prim.indices = buffers.accessor(skin.triangles.reshape(-1), "SCALAR",
                                        component=g.UNSIGNED_INT,
                                        target=g.ELEMENT_ARRAY_BUFFER)
    prim.material = buffers.materials.index(skin)
    if not rigid:
        eye = np.eye(skin.inverse_bind.shape[-1])
        bound = np.flatnonzero(np.any(skin.inverse_bind != eye, axis=(1, 2)))
        joints = np.union1d(skin.bone_ids[skin.bone_ids >= 0], bound)
        local = np.searchsorted(joints, np.maximum(skin.bone_ids, 0))
        w = np.where(skin.bone_ids >= 0, skin.weights, 0.0)
        local = np.where(skin.bone_ids >= 0, local, 0)
        width = -(-local.shape[1] // 4) * 4
        local = np.pad(local, ((0, 0), (0, width - local.shape[1])))
        w = np.pad(w, ((0, 0), (0, width - w.shape[1])))
        for s in range(width // 4):
            setattr(attrs, f"JOINTS_{s}", buffers.accessor(
                local[:, 4 * s: 4 * s + 4], "VEC4", component=g.UNSIGNED_SHORT,
                target=g.ARRAY_BUFFER))
            setattr(attrs, f"WEIGHTS_{s}", buffers.accessor(
                w[:, 4 * s: 4 * s + 4], "VEC4", target=g.ARRAY_BUFFER))
        bind = skin.inverse_bind[joints]
        if bind.shape[-1] == 3:
            bind = embed_2d(bind)
        ibm = buffers.accessor(bind.transpose(0, 2, 1).reshape(-1, 16), "MAT4")
        doc.skins.append(g.Skin(joints=[int(j) for j in joints], inverseBindMatrices=ibm))
    mesh = g.Mesh(name=skin.name or f"mesh{k}", primitives=[prim])
    if skin.morphs is not None and skin.morphs.n_targets:
        prim.targets = _targets(buffers, skin, notes)
        mesh.weights = [float(w) for w in skin.morphs.weights]
        mesh.extras = {"targetNames": list(skin.morphs.names)}
    doc.meshes.append(mesh)
    return len(doc.meshes) - 1


def _skins(doc: g.GLTF2, buffers: _Buffers, asset: Asset, notes: list[str]
           ) -> dict[str, list[tuple[int, int]]]:
    """Each skin as a mesh on its bone's node (rigid) or on a new skinned-mesh node, and a
    note where readers, which take meshes in node order, will see another skin order.
    Returns, per name that weight tracks key morphs by (:attr:`bones.skin.Morphs.mesh`, or
    the skin's name), the (node, target count) of each node carrying such a mesh."""
    morph_nodes: dict[str, list[tuple[int, int]]] = {}
    scene_roots = doc.scenes[doc.scene or 0].nodes
    names: list[str] = []
    node_of: list[int] = []
    keyed: list[tuple[str, str, int]] = []   # (skin name, weights key, node) of morphed skins
    for k, skin in enumerate(asset.skins):
        if skin.n_vertices == 0:
            notes.append(f"glTF has no empty meshes: skin {skin.name or k!r} (0 vertices) "
                         "not written")
            continue
        if skin.unnormalized().size:
            notes.append(f"glTF weights sum to 1: the weights of skin {skin.name or k!r} "
                         "were normalised (the mesh deforms differently where they did not)")
            skin = skin.normalized()
        bone = _rigid_bone(skin)
        rigid = bone is not None and doc.nodes[bone].mesh is None
        m = _mesh(doc, buffers, skin, k, rigid, notes)
        if rigid:
            doc.nodes[bone].mesh = m
        else:
            doc.nodes.append(g.Node(name=skin.name or f"mesh{k}", mesh=m,
                                    skin=len(doc.skins) - 1))
            scene_roots.append(len(doc.nodes) - 1)
        names.append(repr(skin.name or k))
        node_of.append(bone if rigid else len(doc.nodes) - 1)
        if skin.morphs is not None and skin.morphs.n_targets:
            key = skin.morph_key
            morph_nodes.setdefault(key, []).append((node_of[-1], skin.morphs.n_targets))
            keyed.append((skin.name, key, node_of[-1]))
    read_keys = morph_keys({n: node.mesh for n, node in enumerate(doc.nodes)
                            if node.mesh is not None}, [mesh.name for mesh in doc.meshes])
    notes += [f"skin {name!r}: glTF keys morph weights by mesh and node: the weights of "
              f"{key!r} read back as those of {read_keys[n]!r}"
              for name, key, n in keyed if read_keys[n] != key]
    order = np.argsort(node_of, kind="stable")
    if np.any(np.diff(order) < 0):
        notes.append("glTF readers take meshes in node order (rigid skins hang on their "
                     "bones' nodes): skins read back as " + listed([names[i] for i in order]))
    return morph_nodes


def _exact_tracks(clip: Clip, skeleton: Skeleton) -> bool:
    return skeleton.dim == 3 and all(
        t.channel in _PATH and len(set(t.interpolation)) <= 1
        and set(t.interpolation) <= set(_EXACT) for t in clip.tracks)


def _sampler(buffers: _Buffers, times: NDArray, values: NDArray, interp: str,
             a_in: NDArray | None = None, b_out: NDArray | None = None) -> g.AnimationSampler:
    if interp == "CUBICSPLINE":
        values = np.stack([a_in, values, b_out], axis=1).reshape(-1, values.shape[1])
    kind = {3: "VEC3", 4: "VEC4"}[values.shape[1]]
    inp = buffers.accessor(times, "SCALAR", minmax=True)
    out = buffers.accessor(values, kind)
    return g.AnimationSampler(input=inp, output=out, interpolation=interp)


def _weights_entries(buffers: _Buffers, clip: Clip,
                     morph_nodes: dict[str, list[tuple[int, int]]], notes: list[str]
                     ) -> list[tuple[int, str, g.AnimationSampler]]:
    """A ``weights`` channel for every node that carries the mesh of each of the clip's
    weight tracks (output: per key T weights, or for CUBICSPLINE T in-tangents, T weights
    and T out-tangents)."""
    entries = []
    for t in clip.morph_tracks:
        nodes = [n for n, count in morph_nodes.get(t.mesh, []) if count == t.n_targets]
        if not nodes:
            notes.append(f"clip {clip.name!r}: no mesh {t.mesh!r} with {t.n_targets} morph "
                         "targets was written: its weight track was dropped")
            continue
        interp = t.interpolation.upper()
        values = t.values
        if interp == "CUBICSPLINE":
            values = np.stack([t.in_tangents, values, t.out_tangents], axis=1)
        inp = buffers.accessor(t.times, "SCALAR", minmax=True)
        out = buffers.accessor(values.reshape(-1), "SCALAR")
        for node in nodes:
            entries.append((node, "weights",
                            g.AnimationSampler(input=inp, output=out, interpolation=interp)))
    return entries


def _animation(buffers: _Buffers, clip: Clip, skeleton: Skeleton, notes: list[str],
               morph_nodes: dict[str, list[tuple[int, int]]]) -> g.Animation:
    anim = g.Animation(name=clip.name)
    entries: list[tuple[int, str, g.AnimationSampler]] = []
    if _exact_tracks(clip, skeleton):
        last = max(t.end for t in (*clip.tracks, *clip.morph_tracks))
        notes += duration_notes("glTF", clip, last, "key")
        notes += nlerp_notes("glTF", clip, "keys")
        for t in clip.tracks:
            interp = _EXACT[t.interpolation[0]] if t.interpolation else "LINEAR"
            values, a_in, b_out = t.values, t.in_tangents, t.out_tangents
            if t.channel == "rotation":
                values = _xyzw(values)
                a_in = None if a_in is None else _xyzw(a_in)
                b_out = None if b_out is None else _xyzw(b_out)
            entries.append((skeleton.index(t.bone), _PATH[t.channel],
                            _sampler(buffers, t.times, values, interp, a_in, b_out)))
    else:
        notes.append(f"clip {clip.name!r}: sampled at {RESAMPLE_FPS:g} frames per second "
                     "(glTF keeps only 3D rotation/translation/scale with STEP, LINEAR or "
                     "CUBICSPLINE)")
        count = int(np.ceil(clip.duration * RESAMPLE_FPS - 1e-9)) + 1
        times = np.linspace(0.0, clip.duration, count) if clip.duration > 0 else np.zeros(1)
        notes += nlerp_notes("glTF", clip, "frames")
        t, r, s = _as_3d(skeleton, clip.sample(times))
        moving = {skeleton.index(tr.bone) for tr in clip.tracks}
        if skeleton.dim == 2 or any(tr.channel == "length" for tr in clip.tracks):
            moving |= {c for b in list(moving) for c in skeleton.children(b)}
        for b in sorted(moving):
            for path, values in (("translation", t), ("rotation", _xyzw(r)), ("scale", s)):
                entries.append((b, path, _sampler(buffers, times, values[:, b], "LINEAR")))
    entries += _weights_entries(buffers, clip, morph_nodes, notes)
    for node, path, sampler in entries:
        anim.samplers.append(sampler)
        anim.channels.append(g.AnimationChannel(
            sampler=len(anim.samplers) - 1,
            target=g.AnimationChannelTarget(node=node, path=path)))
    return anim


def build(asset: Asset) -> tuple[g.GLTF2, bytes, list[str]]:
    """The glTF document of an asset, its binary buffer and notes on what was lost."""
    doc = g.GLTF2(asset=g.Asset(version="2.0", generator="bones"))
    buffers = _Buffers(doc)
    notes: list[str] = []
    s = asset.skeleton
    if s.dim == 2:
        notes.append("glTF is 3D: the 2D skeleton was laid in the z = 0 plane")
    if np.any(s.rest_length):
        notes.append("glTF has no bone lengths: they were folded into the children's "
                     "translations (tips of leaf bones are lost)")
    if np.any(s.flags[s.parents >= 0]):
        notes.append("glTF has no absolute-angle or absolute-position flags: they were "
                     "dropped")
    notes += limit_notes("glTF", s)
    notes += euler_notes("glTF", s, source_channels(asset))
    _nodes(doc, asset)
    morph_nodes = _skins(doc, buffers, asset, notes)
    for clip in asset.clips.values():
        if not clip.tracks and not clip.morph_tracks:
            notes.append(f"glTF animations need a channel: clip {clip.name!r} has no tracks "
                         "and was not written")
            continue
        anim = _animation(buffers, clip, s, notes, morph_nodes)
        if not anim.channels:
            notes.append(f"glTF animations need a channel: clip {clip.name!r} kept none and "
                         "was not written")
            continue
        doc.animations.append(anim)
        notes.extend(clip_notes("glTF", clip))
    notes.extend(gltf_springs.write(doc, asset))
    kept, more = json_extras(asset.extras, skip=("gltf", gltf_springs.EXTENSION))
    notes.extend(more)
    if kept:
        doc.extras = {EXTRAS_KEY: kept}
    blob = buffers.blob()
    if blob:
        doc.buffers.append(g.Buffer(byteLength=len(blob)))
    return doc, blob, notes


def write(asset: Asset, path: Path) -> list[str]:
    """Write .glb (binary) or .gltf (JSON with the buffer as a base64 data URI)."""
    doc, blob, notes = build(asset)
    if path.suffix.lower() == ".glb":
        write_bytes_atomic(path, glb_bytes(doc.to_json(), blob))
    else:
        if blob:
            doc.buffers[0].uri = ("data:application/octet-stream;base64,"
                                  + base64.b64encode(blob).decode("ascii"))
        write_text_atomic(path, doc.to_json())
    return notes
