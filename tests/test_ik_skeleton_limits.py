"""The 3D joint limit fields of Skeleton: defaults, builder, replace, equality, validation."""

from __future__ import annotations

import numpy as np
import pytest

import bones
from bones.ik import with_angle_limits, with_ball_socket, with_hinge
from bones.skeleton.skeleton import _ARRAY_FIELDS, LIMIT_BALL, LIMIT_HINGE, LIMIT_NONE


def _leg3d() -> bones.Skeleton:
    b = bones.SkeletonBuilder(3)
    b.add_bone("Hip", length=1.0)
    b.add_bone("Knee", "Hip", length=1.0, limit_kind=LIMIT_HINGE, limit_axis=(0, 0, 2),
               limit_min=-2.5, limit_max=0.0)
    b.add_bone("Ankle", "Knee", length=0.3, limit_kind=LIMIT_BALL, limit_swing=0.5,
               limit_min=-0.2, limit_max=0.2)
    return b.build()


def test_defaults_mean_no_limit():
    s = bones.Skeleton(["a", "b"], [-1, 0], dim=3)
    assert list(s.limit_kind) == [LIMIT_NONE] * 2
    assert np.array_equal(s.limit_axis, [[1, 0, 0], [1, 0, 0]])
    assert np.all(s.limit_min == -np.inf) and np.all(s.limit_max == np.inf)
    assert np.all(s.limit_swing == np.pi)
    for f in ("limit_kind", "limit_axis", "limit_min", "limit_max", "limit_swing"):
        assert f in _ARRAY_FIELDS
        assert not getattr(s, f).flags.writeable


def test_builder_keeps_limits_and_round_trips():
    s = _leg3d()
    assert list(s.limit_kind) == [0, 1, 2]
    assert np.allclose(s.limit_axis[1], [0, 0, 1])  # normalised
    assert s.limit_min[1] == -2.5 and s.limit_swing[2] == 0.5
    again = bones.SkeletonBuilder.from_skeleton(s).build()
    assert again == s
    assert s.replace(limit_swing=[np.pi, np.pi, 0.4]) != s
    assert s.replace() == s


def test_helpers_set_one_bone():
    s = _leg3d()
    h = with_hinge(s, "Hip", (1, 0, 0), -1, 1)
    assert h.limit_kind[0] == LIMIT_HINGE and h.limit_min[0] == -1 and h.limit_kind[2] == 2
    b = with_ball_socket(s, "Knee", 0.3, -0.1, 0.1, axis=(0, 1, 0))
    assert b.limit_kind[1] == LIMIT_BALL and np.allclose(b.limit_axis[1], [0, 1, 0])
    with pytest.raises(ValueError, match="'Nope'"):
        with_hinge(s, "Nope", (1, 0, 0), 0, 1)
    with pytest.raises(ValueError, match="2D"):
        with_angle_limits(s, "Hip", 0, 1)
    with pytest.raises(ValueError, match=r"'Knee': a limit axis is a 3-vector.*\(2,\)"):
        with_hinge(s, "Knee", (0, 1), 0, 1)
    with pytest.raises(ValueError, match=r"'Hip': a limit axis is a 3-vector"):
        with_ball_socket(s, "Hip", 0.3, 0, 1, axis=[[1, 0, 0]])


@pytest.mark.parametrize("kwargs, message", [
    ({"limit_min": [0, 2], "limit_max": [1, 1]}, "limit_min <= limit_max"),
    ({"limit_min": [0, np.nan]}, "limit_min <= limit_max"),
    ({"limit_kind": [0, 7]}, "limit_kind"),
    ({"limit_axis": [[1, 0, 0], [0, 0, 0]]}, "limit_axis"),
    ({"limit_axis": [[1, 0, 0], [np.inf, 0, 0]]}, "limit_axis"),
    ({"limit_swing": [1, 4]}, "limit_swing"),
    ({"limit_swing": [-0.1, 1]}, "limit_swing"),
])
def test_bad_limits_name_the_bone(kwargs, message):
    with pytest.raises(ValueError, match=message) as err:
        bones.Skeleton(["first", "second"], [-1, 0], dim=3, **kwargs)
    assert "'second'" in str(err.value) or "'first'" in str(err.value)


def test_2d_skeleton_rejects_3d_limits():
    with pytest.raises(ValueError, match=r"'b'.*3D"):
        bones.Skeleton(["a", "b"], [-1, 0], dim=2, limit_kind=[0, 1])


def test_builder_bad_limit_names_bone_at_build():
    b = bones.SkeletonBuilder(3)
    b.add_bone("Shoulder", limit_kind=LIMIT_BALL, limit_min=1.0, limit_max=0.0)
    with pytest.raises(ValueError, match="'Shoulder'"):
        b.build()


def test_limits_survive_the_native_format(tmp_path):
    s = _leg3d()
    path = tmp_path / "leg.json"
    bones.save(bones.Asset(s), path)
    loaded = bones.load(path).skeleton
    assert loaded == s
    assert list(loaded.limit_kind) == [0, 1, 2] and loaded.limit_swing[2] == 0.5
