"""2D inherit modes: world transforms against evaluators written here from the definitions.

DragonBones: an evaluator that follows its MIT runtime's steps (DragonBonesJS
``Bone._updateGlobalTransformMatrix`` with ``Transform.fromMatrix`` / ``toMatrix``, no armature
flips), bone by bone with plain numbers. Spine: the formulas bones documents for the words of
Spine's user guide, evaluated bone by bone with plain 2x2 matrices, plus the properties those
words promise (no rotation: the world angle does not follow the parent's turn; no scale: the
size stays; no reflection: a mirrored parent does not mirror the bone).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bones
from bones.pose.fk import FK, fk, fk_numpy, pose_from_world
from bones.skeleton.skeleton import (
    ABSOLUTE_ANGLE,
    ABSOLUTE_POSITION,
    INHERIT_ALL,
    INHERIT_REFLECTION,
    INHERIT_ROTATION,
    INHERIT_SCALE,
    INHERIT_TRANSLATION,
    SPINE_INHERIT,
)


# ----------------------------------------------------------------- DragonBones' runtime
class _Transform:
    """DragonBones' Transform: x, y, skew, rotation, scaleX, scaleY (radians)."""

    def __init__(self, x, y, skew, rotation, sx, sy):
        self.x, self.y, self.skew, self.rotation, self.sx, self.sy = x, y, skew, rotation, sx, sy

    def to_matrix(self):
        """(a, b, c, d, tx, ty): x' = a x + c y + tx, y' = b x + d y + ty."""
        a, b = math.cos(self.rotation), math.sin(self.rotation)
        c, d = -math.sin(self.skew + self.rotation), math.cos(self.skew + self.rotation)
        return [a * self.sx, b * self.sx, c * self.sy, d * self.sy, self.x, self.y]

    def from_matrix(self, m):
        backup_sx, backup_sy = self.sx, self.sy
        a, b, c, d, tx, ty = m
        q = math.pi / 4
        self.x, self.y = tx, ty
        self.rotation = math.atan(b / a)
        skew_x = math.atan(-c / d)
        self.sx = a / math.cos(self.rotation) if -q < self.rotation < q else b / math.sin(
            self.rotation)
        self.sy = d / math.cos(skew_x) if -q < skew_x < q else -c / math.sin(skew_x)
        if backup_sx >= 0 and self.sx < 0:
            self.sx, self.rotation = -self.sx, self.rotation - math.pi
        if backup_sy >= 0 and self.sy < 0:
            self.sy, skew_x = -self.sy, skew_x - math.pi
        self.skew = skew_x - self.rotation


def _concat(local, parent):
    """DragonBones' ``local.concat(parent)``: parent applied after local."""
    a, b, c, d, tx, ty = local
    pa, pb, pc, pd, ptx, pty = parent
    return [pa * a + pc * b, pb * a + pd * b, pa * c + pc * d, pb * c + pd * d,
            pa * tx + pc * ty + ptx, pb * tx + pd * ty + pty]


def dragonbones_world(bones_data):
    """World matrices (a, b, c, d, tx, ty) of bones (parent, x, y, rotation, skew, sx, sy,
    inherit_translation, inherit_rotation, inherit_scale, inherit_reflection), parent first,
    offsets from the parent's origin, as DragonBones' runtime computes them."""
    matrices, globals_ = [], []
    for parent, x, y, rot, skew, sx, sy, it, ir, iscale, irefl in bones_data:
        g = _Transform(x, y, skew, rot, sx, sy)
        if parent < 0:
            m = g.to_matrix()
        else:
            pm, pg = matrices[parent], globals_[parent]
            if iscale:
                if not ir:
                    g.rotation = rot - pg.rotation
                m = _concat(g.to_matrix(), pm)
                if not it:
                    m[4], m[5] = x, y
                g.from_matrix(m)
            else:
                if it:
                    g.x = pm[0] * x + pm[2] * y + pm[4]
                    g.y = pm[1] * x + pm[3] * y + pm[5]
                if ir:
                    r = rot + pg.rotation + (math.pi if pg.sx < 0 else 0.0)
                    if pm[0] * pm[3] - pm[1] * pm[2] < 0:
                        r -= rot * 2
                        if irefl:
                            g.skew += math.pi
                    g.rotation = r
                m = g.to_matrix()
        matrices.append(m)
        globals_.append(g)
    return matrices


def _random_tree(rng, n):
    return [-1] + [int(rng.integers(0, i)) for i in range(1, n)]


@pytest.mark.parametrize("seed", range(6))
def test_dragonbones_flags_match_its_runtime(seed):
    rng = np.random.default_rng(seed)
    n = 24
    parents = _random_tree(rng, n)
    lengths = rng.uniform(0.0, 2.0, n)
    flags = rng.integers(0, 2, (n, 4)).astype(bool)
    rot = rng.uniform(-math.pi, math.pi, n)
    skew = rng.uniform(-0.6, 0.6, n)
    scale = rng.uniform(0.4, 2.0, (n, 2)) * rng.choice([-1.0, 1.0], (n, 2))
    origin_xy = rng.normal(size=(n, 2))
    data = [(parents[i], *origin_xy[i], rot[i], skew[i], *scale[i], *flags[i])
            for i in range(n)]
    expected = dragonbones_world(data)
    # bones: offsets from the parent's tip; the runtime ignores inheritReflection where
    # inheritScale is set, which the bits reproduce by setting reflection there
    t, r, s, f = flags.T
    inherit = 1 * t + 2 * r + 4 * s + 8 * (f | s)
    translation = origin_xy.copy()
    for i in range(1, n):
        if t[i]:
            translation[i, 0] -= lengths[parents[i]]
    sk = bones.Skeleton([f"b{i}" for i in range(n)], parents, rest_translation=translation,
                        rest_rotation=rot, rest_scale=scale, rest_length=lengths,
                        rest_shear=np.stack([np.zeros(n), skew], axis=1), inherit=inherit)
    pose = sk.rest_pose()
    for world in (fk_numpy(sk, pose), fk(sk, pose.broadcast_to((600,)))[17]):
        for i, (a, b, c, d, tx, ty) in enumerate(expected):
            np.testing.assert_allclose(world[i], [[a, c, tx], [b, d, ty], [0, 0, 1]],
                                       atol=1e-9, err_msg=f"bone {i} bits {inherit[i]}")


# ----------------------------------------------------------------- the documented formulas
def _rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def _local(r, shx, shy, sx, sy):
    return np.array([[sx * math.cos(r + shx), -sy * math.sin(r + shy)],
                     [sx * math.sin(r + shx), sy * math.cos(r + shy)]])


def reference_world(parents, bits, translation, rotation, shear, scale, length):
    """World 3x3 matrices by the formulas of bones.fk's docstring, one bone at a time."""
    out = []
    for i, p in enumerate(parents):
        a = _local(rotation[i], *shear[i], *scale[i])
        t = np.asarray(translation[i], dtype=float)
        if p < 0:
            lin, origin = a, t
        else:
            pw = out[p]
            pl, po = pw[:2, :2], pw[:2, 2]
            tip = po + pl[:, 0] * length[p]
            b = int(bits[i])
            rho = math.atan2(pl[1, 0], pl[0, 0])
            flipped = np.linalg.det(pl) < 0
            mirror = _rot(rho) @ np.diag([1.0, -1.0]) @ _rot(-rho)
            has_r, has_s, has_f = b & 2, b & 4, b & 8
            if has_s and has_r:
                lin = pl @ a
                if not has_f and flipped:
                    lin = mirror @ lin
            elif has_s:
                if has_f:
                    # the parent's rotation as DragonBones reads it back from its matrix
                    own_turn = parents[p] < 0 or not bits[p] & 4
                    turned = scale[p][0] < 0 and (own_turn or pl[0, 0] < 0)
                    theta = rho + (math.pi if turned else 0.0)
                    lin = pl @ _rot(-theta) @ a
                else:
                    lin = pl @ _rot(-rho) @ a
                    if flipped:
                        lin = mirror @ lin
            elif has_r:
                if not flipped:
                    lin = _rot(rho) @ a
                else:
                    lin = _rot(rho) @ _local(-rotation[i], *shear[i], *scale[i])
                    if has_f:
                        lin = lin @ np.diag([1.0, -1.0])
            else:
                lin = a
            origin = tip + pl @ t if b & 1 else t
        w = np.eye(3)
        w[:2, :2], w[:2, 2] = lin, origin
        out.append(w)
    return np.array(out)


def _random_skeleton(rng, n, bits=None, flags=None, shear=True):
    parents = _random_tree(rng, n)
    return bones.Skeleton(
        [f"b{i}" for i in range(n)], parents,
        rest_translation=rng.normal(size=(n, 2)), rest_rotation=rng.uniform(-3, 3, n),
        rest_scale=rng.uniform(0.4, 2.0, (n, 2)) * rng.choice([-1.0, 1.0], (n, 2)),
        rest_length=rng.uniform(0, 2, n),
        rest_shear=rng.uniform(-0.5, 0.5, (n, 2)) if shear else None,
        inherit=rng.integers(0, 16, n) if bits is None else bits,
        flags=flags)


def _random_pose(rng, n, batch):
    return bones.Pose(rng.normal(size=(*batch, n, 2)), rng.uniform(-3, 3, (*batch, n)),
                      rng.uniform(0.4, 2.0, (*batch, n, 2))
                      * rng.choice([-1.0, 1.0], (*batch, n, 2)),
                      rng.uniform(0, 2, (*batch, n)), rng.uniform(-0.5, 0.5, (*batch, n, 2)))


@pytest.mark.parametrize("seed", range(5))
def test_every_bit_combination_matches_the_reference(seed):
    rng = np.random.default_rng(100 + seed)
    n = 32
    sk = _random_skeleton(rng, n, bits=np.arange(n) % 16)   # every combination, twice
    pose = _random_pose(rng, n, (3,))
    numpy_world = fk_numpy(sk, pose)
    for k in range(3):
        want = reference_world(sk.parents, sk.inherit, pose.translation[k], pose.rotation[k],
                               pose.shear[k], pose.scale[k], pose.length[k])
        np.testing.assert_allclose(numpy_world[k], want, atol=1e-10)


def test_numpy_and_kernels_agree_to_1e12_on_batches():
    rng = np.random.default_rng(7)
    n = 40
    sk = _random_skeleton(rng, n, flags=rng.integers(0, 4, n))
    pose = _random_pose(rng, n, (5, 7))
    want = fk_numpy(sk, pose)
    np.testing.assert_allclose(fk(sk, pose), want, atol=1e-12, rtol=0)
    prepared = FK(sk, (5, 7))
    np.testing.assert_allclose(prepared(pose), want, atol=1e-12, rtol=0)
    from bones.pose import _kernels
    from bones.pose.fk import _kernel_args
    out = np.empty((35, n, 3, 3))
    _kernels.fk2d(*_kernel_args(sk, pose, 35), out)      # threaded variant
    np.testing.assert_allclose(out.reshape(want.shape), want, atol=1e-12, rtol=0)
    # one pose of the batch alone gives the same matrices
    np.testing.assert_allclose(fk(sk, pose[2, 3]), want[2, 3], atol=1e-12, rtol=0)


def test_prepared_fk_sees_shear_written_into_the_pose_later():
    rng = np.random.default_rng(3)
    sk = _random_skeleton(rng, 6, shear=False)
    pose = sk.rest_pose()
    pose.shear = np.zeros((6, 2))
    prepared = FK(sk)
    prepared(pose)
    pose.shear[2] = (0.3, -0.2)
    np.testing.assert_allclose(prepared(pose), fk_numpy(sk, pose), atol=1e-12)
    assert not np.allclose(prepared(pose), fk_numpy(sk, pose.replace(shear=None)))


def test_the_tutorials_flags_clear_bits():
    """Flag 1 (absolute angle) is inheriting only translation, flag 2 (absolute position)
    is not inheriting translation, whatever the inherit bits say."""
    rng = np.random.default_rng(11)
    n = 16
    sk = _random_skeleton(rng, n, bits=np.full(n, INHERIT_ALL), flags=np.arange(n) % 4)
    expect_bits = np.full(n, INHERIT_ALL)
    expect_bits[sk.flags & ABSOLUTE_ANGLE > 0] &= INHERIT_TRANSLATION
    expect_bits[sk.flags & ABSOLUTE_POSITION > 0] &= ~INHERIT_TRANSLATION
    assert np.array_equal(sk.effective_inherit, expect_bits)
    as_bits = sk.replace(flags=np.zeros(n, dtype=np.uint8), inherit=expect_bits)
    pose = _random_pose(rng, n, (4,))
    np.testing.assert_allclose(fk(sk, pose), fk(as_bits, pose), atol=1e-12)
    np.testing.assert_allclose(fk_numpy(sk, pose), fk(as_bits, pose), atol=1e-12)


def test_plain_skeletons_are_unchanged_by_the_modes():
    """INHERIT_ALL and no shear is exactly the tutorial's composition (world = parent tip
    frame times local)."""
    rng = np.random.default_rng(5)
    n = 12
    sk = _random_skeleton(rng, n, bits=np.full(n, INHERIT_ALL), shear=False)
    assert sk.plain
    pose = _random_pose(rng, n, ()).replace(shear=None)
    world = fk(sk, pose)
    for i, p in enumerate(sk.parents):
        local = np.eye(3)
        local[:2, :2] = _rot(pose.rotation[i]) @ np.diag(pose.scale[i])
        local[:2, 2] = pose.translation[i]
        if p >= 0:
            local[0, 2] += pose.length[p]
            local = world[p] @ local
        np.testing.assert_allclose(world[i], local, atol=1e-12)


# ----------------------------------------------------------------- what Spine's words promise
def _chain(inherit, parent_rotation=0.0, parent_scale=(1.0, 1.0)):
    sk = bones.Skeleton(["root", "arm", "hand"], [-1, 0, 1],
                        rest_translation=[[0, 0], [0.5, 0.2], [0.3, -0.1]],
                        rest_rotation=[0.3, parent_rotation, 0.4],
                        rest_scale=[[1, 1], parent_scale, [1.3, 0.7]],
                        rest_length=[1.0, 2.0, 1.0], inherit=[15, 15, inherit])
    return fk(sk, sk.rest_pose())


def test_only_translation_keeps_the_local_linear_part():
    world = _chain(SPINE_INHERIT["onlyTranslation"], 1.1, (2.0, -0.5))
    np.testing.assert_allclose(world[2, :2, :2], _rot(0.4) @ np.diag([1.3, 0.7]), atol=1e-12)
    arm = world[1]
    np.testing.assert_allclose(world[2, :2, 2],
                               arm[:2, 2] + arm[:2, :2] @ [2.0 + 0.3, -0.1], atol=1e-12)


def test_no_rotation_ignores_the_parents_turn_under_uniform_scale():
    for mode in ("noRotationOrReflection",):
        a = _chain(SPINE_INHERIT[mode], 0.0, (1.5, 1.5))
        b = _chain(SPINE_INHERIT[mode], 1.0, (1.5, 1.5))
        np.testing.assert_allclose(a[2, :2, :2], b[2, :2, :2], atol=1e-12)
        # it still takes the parent's scale (and the root's turn: the root is the arm's
        # parent, inherited normally, so it is part of the arm's world rotation)
        np.testing.assert_allclose(np.linalg.norm(a[2, :2, 0]), 1.3 * 1.5, atol=1e-12)


def test_no_scale_keeps_the_size_and_follows_the_turn():
    for mode in ("noScale", "noScaleOrReflection"):
        w = _chain(SPINE_INHERIT[mode], 0.8, (3.0, 0.25))
        np.testing.assert_allclose(np.linalg.norm(w[2, :2, :2], axis=0), [1.3, 0.7],
                                   atol=1e-12)
        arm_angle = math.atan2(w[1, 1, 0], w[1, 0, 0])
        hand_angle = math.atan2(w[2, 1, 0], w[2, 0, 0])
        assert math.isclose(math.remainder(hand_angle - arm_angle - 0.4, math.tau), 0,
                            abs_tol=1e-12)


def test_reflection_flips_only_where_it_is_inherited():
    """A parent with a negative scale mirrors a normal child; without reflection the child
    keeps a positive determinant."""
    for mode, mirrored in (("normal", True), ("noScale", True), ("noScaleOrReflection", False),
                           ("noRotationOrReflection", False), ("onlyTranslation", False)):
        w = _chain(SPINE_INHERIT[mode], 0.6, (-1.2, 0.8))
        assert (np.linalg.det(w[2, :2, :2]) < 0) == mirrored, mode


def test_no_rotation_or_reflection_under_a_mirrored_parent_is_unmirrored():
    """With a parent scaled (-1, 1), noRotationOrReflection gives the bone as it would be
    under an unmirrored parent (same size, same direction)."""
    a = _chain(SPINE_INHERIT["noRotationOrReflection"], 0.0, (-1.0, 1.0))
    b = _chain(SPINE_INHERIT["noRotationOrReflection"], 0.0, (1.0, 1.0))
    np.testing.assert_allclose(a[2, :2, :2], b[2, :2, :2], atol=1e-12)


def test_inherit_bit_constants_and_spine_table():
    assert (INHERIT_TRANSLATION, INHERIT_ROTATION, INHERIT_SCALE, INHERIT_REFLECTION,
            INHERIT_ALL) == (1, 2, 4, 8, 15)
    assert SPINE_INHERIT == {"normal": 15, "onlyTranslation": 1, "noRotationOrReflection": 5,
                             "noScale": 11, "noScaleOrReflection": 3}
    assert bones.SPINE_INHERIT is SPINE_INHERIT


# ----------------------------------------------------------------- inverse
@pytest.mark.parametrize("seed", range(3))
def test_pose_from_world_inverts_every_mode(seed):
    rng = np.random.default_rng(40 + seed)
    n = 32
    sk = _random_skeleton(rng, n, bits=np.arange(n) % 16, flags=rng.integers(0, 4, n))
    pose = _random_pose(rng, n, (4,))
    world = fk(sk, pose)
    back = pose_from_world(sk, world, pose.length)
    np.testing.assert_allclose(fk(sk, back), world, atol=1e-9)
    np.testing.assert_allclose(fk_numpy(sk, back), world, atol=1e-9)


def test_pose_from_world_of_a_plain_pose_has_no_shear():
    rng = np.random.default_rng(2)
    sk = _random_skeleton(rng, 8, bits=np.full(8, 15), shear=False)
    pose = _random_pose(rng, 8, ()).replace(shear=None)
    back = pose_from_world(sk, fk(sk, pose), pose.length)
    assert back.given_shear is None and not back.has_shear
    assert back.allclose(pose, atol=1e-9) or np.allclose(fk(sk, back), fk(sk, pose))


# ----------------------------------------------------------------- bad input
def test_bad_inherit_is_a_value_error_naming_it():
    sk = bones.Skeleton(["a", "b"], [-1, 0])
    for bad in ([16, 0], [-1, 0], [1.5, 15], [[1, 1]], ["x", "y"]):
        with pytest.raises(ValueError, match="inherit"):
            sk.replace(inherit=bad)
    with pytest.raises(ValueError, match="inherit"):
        bones.Skeleton(["a"], [-1], dim=3, inherit=[3])
    b = bones.SkeletonBuilder()
    b.add_bone("a", inherit=99)
    with pytest.raises(ValueError, match="inherit"):
        b.build()


def test_builder_and_replace_keep_inherit():
    b = bones.SkeletonBuilder()
    b.add_bone("a")
    b.add_bone("b", "a", inherit=SPINE_INHERIT["noScale"], shear=(0.1, -0.2))
    sk = b.build()
    assert sk.inherit.tolist() == [15, 11]
    assert sk.rest_shear.tolist() == [[0, 0], [0.1, -0.2]]
    again = bones.SkeletonBuilder.from_skeleton(sk).build()
    assert again == sk
    assert sk.replace(inherit=[15, 15]) != sk
    assert not sk.inherit.flags.writeable
