"""Skinning Fox and CesiumMan against an evaluation written here with pygltflib and NumPy.

The independent side decodes accessors (with the tests' gltf_reference), samples the LINEAR
animation channels (slerp for rotations), chains node matrices and sums w · jointMatrix · v,
as the glTF 2.0 spec defines skinning. Our side builds a Skeleton, Pose and Skin from the same
file and runs bones.fk and Skin.deform (and, where the glTF reader is present, goes through
bones.load instead).
"""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.io.registry import FORMATS
from gltf_reference import Reference

from conftest import data_file


class Gltf(Reference):
    """The parts of a GLB the reference needs: accessors decoded by gltf_reference, and the
    spec's skinning written out here."""

    def __init__(self, path):
        super().__init__(path)
        self.parents = np.full(len(self.g.nodes), -1)
        for c, i in self.parent.items():
            self.parents[c] = i

    def local_trs(self, animation, t):
        """Per node translation (3), rotation (x, y, z, w), scale (3) at time t."""
        trs = []
        for node in self.g.nodes:
            if node.matrix is not None:
                m = np.array(node.matrix, dtype=np.float64).reshape(4, 4).T
                s = np.linalg.norm(m[:3, :3], axis=0)
                trs.append([m[:3, 3], _quat_of_matrix(m[:3, :3] / s), s])
            else:
                trs.append([np.array(node.translation or [0.0, 0, 0], dtype=float),
                            np.array(node.rotation or [0.0, 0, 0, 1], dtype=float),
                            np.array(node.scale or [1.0, 1, 1], dtype=float)])
        if animation is not None:
            anim = self.g.animations[animation]
            for ch in anim.channels:
                sampler = anim.samplers[ch.sampler]
                assert sampler.interpolation in (None, "LINEAR")
                times = self.accessor(sampler.input)[:, 0]
                values = self.accessor(sampler.output)
                slot = {"translation": 0, "rotation": 1, "scale": 2}[ch.target.path]
                trs[ch.target.node][slot] = _sample(times, values, t, slot == 1)
        return trs

    def globals(self, trs):
        world = np.zeros((len(trs), 4, 4))
        for i in self.order():
            t, q, s = trs[i]
            local = np.eye(4)
            local[:3, :3] = _matrix_of_quat(q) * s
            local[:3, 3] = t
            p = self.parents[i]
            world[i] = local if p < 0 else world[p] @ local
        return world

    def order(self):
        """Node ids parent first (depth-first from the roots)."""
        out, stack = [], [i for i in range(len(self.parents)) if self.parents[i] < 0][::-1]
        while stack:
            i = stack.pop()
            out.append(i)
            stack.extend((self.g.nodes[i].children or [])[::-1])
        return out

    def skinned_node(self):
        return next(i for i, n in enumerate(self.g.nodes) if n.skin is not None)

    def mesh_arrays(self):
        node = self.g.nodes[self.skinned_node()]
        prim = self.g.meshes[node.mesh].primitives[0]
        skin = self.g.skins[node.skin]
        return (self.accessor(prim.attributes.POSITION),
                self.accessor(prim.attributes.JOINTS_0).astype(np.int64),
                self.accessor(prim.attributes.WEIGHTS_0),
                np.asarray(skin.joints),
                self.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1))

    def reference_vertices(self, animation, t):
        """The spec's skinning: Σ_k w_k · global(joint_k) · inverseBind_k · v."""
        positions, joints, weights, joint_nodes, ibm = self.mesh_arrays()
        world = self.globals(self.local_trs(animation, t))
        joint_mats = world[joint_nodes] @ ibm
        blended = np.einsum("vk,vkij->vij", weights, joint_mats[joints])
        return np.einsum("vij,vj->vi", blended[:, :3, :3], positions) + blended[:, :3, 3]


def _sample(times, values, t, rotation):
    if t <= times[0]:
        return values[0]
    if t >= times[-1]:
        return values[-1]
    i = int(np.searchsorted(times, t, side="right")) - 1
    u = (t - times[i]) / (times[i + 1] - times[i])
    a, b = values[i], values[i + 1]
    if not rotation:
        return (1 - u) * a + u * b
    if np.dot(a, b) < 0:
        b = -b
    theta = np.arccos(min(1.0, float(np.dot(a, b))))
    if theta < 1e-9:
        return a
    q = (np.sin((1 - u) * theta) * a + np.sin(u * theta) * b) / np.sin(theta)
    return q / np.linalg.norm(q)


def _matrix_of_quat(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _quat_of_matrix(r):
    w = np.sqrt(max(0.0, 1 + np.trace(r))) / 2
    if w > 1e-6:
        return np.array([(r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w),
                         (r[1, 0] - r[0, 1]) / (4 * w), w])
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(r).as_quat()


def ours_from_arrays(gl: Gltf, animation, times):
    """Our pipeline on arrays the test decoded: Skeleton of every node, Pose, fk, Skin."""
    order = gl.order()
    bone_of = np.empty(len(order), dtype=np.int64)
    bone_of[order] = np.arange(len(order))
    names = [f"n{i}_{gl.g.nodes[i].name or ''}".replace(" ", "_") for i in order]
    parents = [int(bone_of[gl.parents[i]]) if gl.parents[i] >= 0 else -1 for i in order]
    poses = []
    for t in times:
        trs = gl.local_trs(animation, t)
        tr = np.array([trs[i][0] for i in order])
        rot = np.array([trs[i][1] for i in order])[:, [3, 0, 1, 2]]
        sc = np.array([trs[i][2] for i in order])
        poses.append(bones.Pose(tr, rot / np.linalg.norm(rot, axis=1, keepdims=True), sc,
                                np.zeros(len(order))))
    skeleton = bones.Skeleton(names, parents, dim=3)
    positions, joints, weights, joint_nodes, ibm = gl.mesh_arrays()
    inverse_bind = np.tile(np.eye(4), (len(order), 1, 1))
    inverse_bind[bone_of[joint_nodes]] = ibm
    skin = bones.Skin(positions, bone_of[joint_nodes][joints], weights, inverse_bind)
    return skin, bones.fk(skeleton, bones.Pose.stack(poses))


CASES = [("Fox.glb", 1, [0.0, 0.37, 0.8]), ("Fox.glb", 2, [0.21]),
         ("CesiumMan.glb", 0, [0.0, 0.5, 1.37])]


@pytest.mark.parametrize(("name", "animation", "times"), CASES)
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_skin_from_decoded_arrays_matches_the_spec_evaluation(name, animation, times, dtype):
    gl = Gltf(data_file("gltf", name))
    skin, world = ours_from_arrays(gl, animation, times)
    got = skin.deform(world, dtype=dtype)
    assert got.shape == (len(times), skin.n_vertices, 3) and got.dtype == dtype
    tol = 1e-5 if dtype == np.float64 else 1e-5 * max(1.0, float(np.abs(got).max()))
    for k, t in enumerate(times):
        want = gl.reference_vertices(animation, t)
        np.testing.assert_allclose(got[k], want, atol=tol, rtol=0)
    # the pose really moves the mesh, so the comparison is not of two bind meshes
    bind = gl.reference_vertices(None, 0.0)
    moved = np.abs(gl.reference_vertices(animation, times[-1]) - bind).max()
    assert moved > 0.05 * np.ptp(bind, axis=0).max()


def _gltf_reader():
    fmt = next((f for f in FORMATS if ".glb" in f.suffixes and f.read is not None), None)
    if fmt is None:
        pytest.skip("no glTF reader registered in bones.io.registry.FORMATS")
    return fmt


@pytest.mark.parametrize(("name", "animation", "times"), CASES)
def test_skin_from_bones_load_matches_the_spec_evaluation(name, animation, times):
    _gltf_reader()
    gl = Gltf(data_file("gltf", name))
    asset = bones.load(data_file("gltf", name))
    clip_name = gl.g.animations[animation].name or next(iter(asset.clips))
    clip = asset.clips[clip_name] if clip_name in asset.clips else list(asset.clips.values())[
        animation]
    world = bones.fk(asset.skeleton, clip.sample(np.array(times)))
    got = asset.skins[0].deform(world)
    for k, t in enumerate(times):
        np.testing.assert_allclose(got[k], gl.reference_vertices(animation, t), atol=1e-5,
                                   rtol=0)


def test_dual_quaternion_skinning_of_the_fox_stays_near_linear_blend():
    gl = Gltf(data_file("gltf", "Fox.glb"))
    skin, world = ours_from_arrays(gl, 1, [0.37])
    lbs = skin.deform(world)
    dqs = skin.deform(world, "dqs")
    ref = skin.deform(world, "dqs", backend="numpy")
    np.testing.assert_allclose(dqs, ref, atol=1e-9)
    size = np.ptp(lbs[0], axis=0).max()
    # the two methods agree on rigidly bound vertices and differ a little where bones blend
    assert np.median(np.linalg.norm(dqs - lbs, axis=-1)) < 1e-3 * size
    assert np.linalg.norm(dqs - lbs, axis=-1).max() < 0.1 * size


@pytest.mark.parametrize("method", ["lbs", "dqs"])
def test_bones_skin_command_on_the_fox(tmp_path, capsys, method):
    from bones.cli import main

    _gltf_reader()
    path = data_file("gltf", "Fox.glb")
    gl = Gltf(path)
    out = tmp_path / "fox.npy"
    assert main(["skin", str(path), "--clip", "Walk", "--time", "0.37", "--method", method,
                 "-o", str(out)]) == 0
    assert "clip 'Walk' at 0.37 s" in capsys.readouterr().out
    got = np.load(out)
    want = gl.reference_vertices(1, 0.37)
    if method == "lbs":
        np.testing.assert_allclose(got, want, atol=1e-5, rtol=0)
    else:
        assert np.median(np.linalg.norm(got - want, axis=1)) < 1e-3 * np.ptp(want, axis=0).max()
    assert main(["skin", str(path), "--mesh", "7", "-o", str(out)]) == 2
    assert "no skin '7'" in capsys.readouterr().err
