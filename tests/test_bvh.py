"""BVH: reading real files, world positions checked against SciPy, writing, round trips."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bones
from bones.io.bvh import document as bvh

from conftest import data_file

FILES = ["01_01.bvh", "Boxing_Toes.bvh", "test_freebvh.bvh", "test_mocapbank.bvh"]


def _independent(path):
    """Joints (name, parent, offset, channels) and the frame rows, read with str.split."""
    text = path.read_text()
    head, motion = re.split(r"^\s*MOTION\s*$", text, flags=re.M)
    joints, stack = [], []
    for line in head.splitlines():
        t = line.split()
        if not t:
            continue
        if t[0] in ("ROOT", "JOINT") or t[0] == "End":
            name = t[1] if t[0] != "End" else None
            joints.append({"name": name, "parent": stack[-1] if stack else -1,
                           "channels": []})
        elif t[0] == "{":
            stack.append(len(joints) - 1)
        elif t[0] == "}":
            stack.pop()
        elif t[0] == "OFFSET":
            joints[stack[-1]]["offset"] = np.array([float(v) for v in t[1:4]])
        elif t[0] == "CHANNELS":
            joints[stack[-1]]["channels"] = t[2:]
    rows = [ln.split() for ln in motion.strip().splitlines()[2:]]
    return joints, rows


def _world_positions(joints, row):
    """World head of every joint at one frame: R from SciPy in CHANNELS order (intrinsic)."""
    values = iter(float(v) for v in row)
    world = []
    for j in joints:
        pos = j["offset"].copy()
        order, angles = "", []
        for c in j["channels"]:
            v = next(values)
            if c.endswith("position"):
                pos["XYZ".index(c[0])] = v
            else:
                order += c[0]
                angles.append(v)
        r = Rotation.from_euler(order, angles, degrees=True) if order else Rotation.identity()
        if j["parent"] < 0:
            world.append((r, pos))
        else:
            pr, pp = world[j["parent"]]
            world.append((pr * r, pp + pr.apply(pos)))
    return np.array([p for _, p in world])


@pytest.mark.parametrize(("name", "order", "frames"), [
    ("01_01.bvh", "ZYX", [0, 1, 777, 2751]),
    ("Boxing_Toes.bvh", "ZXY", [0, 1500, 3068]),
    ("test_mocapbank.bvh", "ZXY", [0, 230, 454]),
    ("test_freebvh.bvh", "ZYX", [0, 68]),
])
def test_world_positions_match_scipy(name, order, frames):
    path = data_file("bvh", name)
    joints, rows = _independent(path)
    assert all("".join(c[0] for c in j["channels"] if "rot" in c) in ("", order)
               for j in joints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        asset = bones.load(path)
    s = asset.skeleton
    assert s.n_bones == len(joints)
    clip = next(iter(asset.clips.values()))
    doc_time = asset.extras["bvh"]["frame_time"]
    world = bones.fk(s, clip.sample(np.array(frames) * doc_time))
    for k, f in enumerate(frames):
        expected = _world_positions(joints, rows[f])
        np.testing.assert_allclose(bones.heads(world[k]), expected, atol=1e-9)


def test_cmu_file_facts():
    asset = bones.load(data_file("bvh", "01_01.bvh"))
    s = asset.skeleton
    assert s.n_bones == 31 + 7
    assert asset.extras["bvh"]["frame_time"] == pytest.approx(0.0083333)
    clip = asset.clips["01_01"]
    assert clip.duration == pytest.approx(2751 * 0.0083333)
    ends = [n for n in s.names if n.endswith("_End")]
    assert len(ends) == 7 and "LeftToeBase_End" in ends
    toe_end = s.index("LeftToeBase_End")
    assert s.children(toe_end) == () and s.names[s.parents[toe_end]] == "LeftToeBase"
    np.testing.assert_allclose(s.rest_translation[toe_end], [0.0, -0.0, 1.18966])
    assert asset.extras["bvh"]["channels"]["Hips"] == (
        "Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
    assert asset.extras["bvh"]["channels"]["LeftToeBase_End"] == ()


def test_extra_row_is_a_warning_and_the_declared_frames_load():
    path = data_file("bvh", "Boxing_Toes.bvh")
    with pytest.warns(bones.FormatWarning, match="3069 but 3070"):
        asset = bones.load(path)
    assert asset.warnings and ":128:" in asset.warnings[0]
    with pytest.raises(bones.FormatError, match="3069 but 3070"):
        bones.load(path, strict=True)
    clip = asset.clips["Boxing_Toes"]
    assert clip.duration == pytest.approx(3068 * 0.01)


def test_mixamo_names_keep_their_colons():
    s = bones.load(data_file("bvh", "test_freebvh.bvh")).skeleton
    assert s.names[0] == "mixamorig:Hips"
    assert s.n_bones == 55 + 15


@pytest.mark.parametrize("name", FILES)
def test_load_save_load_round_trip(name, tmp_path):
    path = data_file("bvh", name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        a = bones.load(path)
    out = tmp_path / "again.bvh"
    assert bones.save(a, out) == []
    b = bones.load(out)
    assert b.skeleton.names == a.skeleton.names
    assert np.array_equal(b.skeleton.parents, a.skeleton.parents)
    np.testing.assert_allclose(b.skeleton.rest_translation, a.skeleton.rest_translation,
                               atol=1e-9)
    # every joint keeps its own channel order
    assert b.extras["bvh"]["channels"] == a.extras["bvh"]["channels"]
    orig = [ln.split()[2:] for ln in path.read_text().splitlines() if "CHANNELS" in ln]
    again = [ln.split()[2:] for ln in out.read_text().splitlines() if "CHANNELS" in ln]
    assert orig == again
    (ca,), (cb,) = a.clips.values(), b.clips.values()
    t = np.arange(60) * (ca.duration / 59)
    pa, pb = ca.sample(t), cb.sample(t)
    assert pa.allclose(pb, atol=1e-6)
    np.testing.assert_allclose(bones.fk(b.skeleton, pb), bones.fk(a.skeleton, pa), atol=1e-6)


SYNTHETIC = (
    "HIERARCHY\r"
    "ROOT Left Root\r{\r\tOFFSET 1 2 3\r\tCHANNELS 6 Xposition Yposition Zposition "
    "Xrotation Yrotation Zrotation\r"
    "\tJOINT arm:upper\r\t{\r\t\tOFFSET 0 1 0\r\t\tCHANNELS 3 Yrotation Xrotation Zrotation\r"
    "\t\tJOINT hand\r\t\t{\r\t\t\tOFFSET 0 0 1\r"
    "\t\t\tCHANNELS 6 Zrotation Xrotation Yrotation Xposition Yposition Zposition\r"
    "\t\t\tEnd Site\r\t\t\t{\r\t\t\t\tOFFSET 0.5 0 0\r\t\t\t}\r\t\t}\r\t}\r}\r"
    "ROOT second\r{\r\tOFFSET -1 0 0\r\tCHANNELS 3 Zrotation Yrotation Xrotation\r"
    "\tEnd Site\r\t{\r\t\tOFFSET 0 0 2\r\t}\r}\r"
    "MOTION\rFrames:\t2\rFrame Time: .5\r"
    "1 2 3 10 20 30 5 6 7 8 9 10 .1 .2 .3 40 50 60\r"
    "4 5 6 -10 -20 -30 1 2 3 4 5 6 -.1 -.2 -.3 1e1 2E1 +3\r"
)


def test_synthetic_file_with_every_variation(tmp_path):
    path = tmp_path / "odd.bvh"
    path.write_bytes(SYNTHETIC.encode())
    asset = bones.load(path)
    s = asset.skeleton
    assert s.names == ("Left_Root", "arm:upper", "hand", "hand_End", "second", "second_End")
    assert s.roots == (0, 4)
    ch = asset.extras["bvh"]["channels"]
    assert ch["arm:upper"] == ("Yrotation", "Xrotation", "Zrotation")
    assert ch["hand"][:3] == ("Zrotation", "Xrotation", "Yrotation")
    pose = asset.clips["odd"].sample(0.5)
    # hand: 6 channels with rotations first; the position replaces the OFFSET
    np.testing.assert_allclose(pose.translation[2], [-0.1, -0.2, -0.3])
    expected = Rotation.from_euler("ZXY", [4, 5, 6], degrees=True).as_quat(scalar_first=True)
    assert abs(abs(np.dot(pose.rotation[2], expected)) - 1) < 1e-12
    expected = Rotation.from_euler("YXZ", [1, 2, 3], degrees=True).as_quat(scalar_first=True)
    assert abs(abs(np.dot(pose.rotation[1], expected)) - 1) < 1e-12
    # written back: spaces restored in the name, End Sites as End Site, orders kept
    out = tmp_path / "again.bvh"
    bones.save(asset, out)
    text = out.read_text()
    assert "ROOT Left Root\n" in text and text.count("End Site") == 2
    assert "CHANNELS 6 Zrotation Xrotation Yrotation Xposition Yposition Zposition" in text
    again = bones.load(out)
    assert again.clips["again"].sample(0.25).allclose(asset.clips["odd"].sample(0.25), 1e-9)


def test_a_skeleton_from_elsewhere_gets_default_channels(tmp_path):
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("root", translation=[0, 1, 0])
    b.add_bone("spine", "root", translation=[0, 2, 0],
               rotation=Rotation.from_euler("x", 30, degrees=True).as_quat(scalar_first=True))
    b.add_bone("tip", "spine", translation=[0, 1, 0])
    skel = b.build()
    notes = bones.save(bones.Asset(skel), tmp_path / "s.bvh")
    assert notes == []
    text = (tmp_path / "s.bvh").read_text()
    # a leaf not named <parent>_End keeps its name as a JOINT without channels
    assert "End Site" not in text and "JOINT spine" in text
    assert "JOINT tip\n\t\t{\n\t\t\tOFFSET 0 0.8660254038 0.5\n\t\t\tCHANNELS 0\n" in text
    back = bones.load(tmp_path / "s.bvh")
    assert back.skeleton.names == skel.names
    w0 = bones.fk(skel, skel.rest_pose())
    w1 = bones.fk(back.skeleton, back.clips["s"].sample(0.0))
    np.testing.assert_allclose(bones.heads(w1), bones.heads(w0), atol=1e-9)


def test_2d_skeleton_cannot_be_bvh(tmp_path):
    from bones.samples import human
    with pytest.raises(ValueError, match="3D"):
        bones.save(human(), tmp_path / "h.bvh")


def test_motion_block_parsed_exactly_like_python_floats():
    path = data_file("bvh", "01_01.bvh")
    _, rows = _independent(path)
    doc = bvh.read_document(path)
    np.testing.assert_array_equal(doc.values, np.array(rows, dtype=float))


def test_bones_not_in_depth_first_order_are_written_in_hierarchy_order(tmp_path):
    from bones.anim import Clip, Track
    b = bones.SkeletonBuilder(dim=3)
    b.add_bone("root")
    b.add_bone("a", "root", translation=[1, 0, 0])
    b.add_bone("b", "root", translation=[-1, 0, 0])
    b.add_bone("a2", "a", translation=[0, 1, 0])
    b.add_bone("b2", "b", translation=[0, 2, 0])
    skel = b.build()  # breadth first: root, a, b, a2, b2
    assert skel.tree_order == (0, 1, 3, 2, 4)
    tracks = [Track(n, "rotation", [0, 1], Rotation.from_euler(
        "ZYX", [[0, 0, 0], [40 - 15 * k, 10 * k, -20]], degrees=True).as_quat(scalar_first=True))
        for k, n in enumerate(("root", "a", "b", "a2", "b2"))]
    clip = Clip("m", skel, tracks)
    bones.save(bones.Asset(skel, {"m": clip}), tmp_path / "m.bvh")
    back = bones.load(tmp_path / "m.bvh")
    assert back.skeleton.names == ("root", "a", "a2", "b", "b2")
    ids = [back.skeleton.index(n) for n in skel.names]
    t = np.linspace(0, 1, 5)
    np.testing.assert_allclose(bones.heads(bones.fk(back.skeleton, back.clips["m"].sample(t)))
                               [:, ids], bones.heads(bones.fk(skel, clip.sample(t))),
                               atol=1e-9)


@pytest.mark.parametrize("change", [
    lambda g, root: 5,
    lambda g, root: {**g, "channels": 5},
    lambda g, root: {**g, "channels": {**g["channels"], root: ["Wrotation"]}},
    lambda g, root: {**g, "channels": {**g["channels"], root: ["Xrotation", "xrotation"]}},
    lambda g, root: {**g, "channels": {**g["channels"], root: 3}},
    lambda g, root: {**g, "frame_time": "x"},
    lambda g, root: {**g, "frame_time": -1.0},
    lambda g, root: {**g, "file_names": 4},
    lambda g, root: {**g, "file_names": {**g["file_names"], root: "two\nlines"}},
])
def test_bvh_extras_that_do_not_fit_are_dropped_when_writing(change, tmp_path):
    asset = bones.load(data_file("bvh", "test_freebvh.bvh"))
    asset.extras = {"bvh": change(asset.extras["bvh"], asset.skeleton.names[0])}
    bones.save(asset, tmp_path / "o.bvh")
    back = bones.load(tmp_path / "o.bvh")
    assert back.skeleton.n_bones == asset.skeleton.n_bones
    assert back.extras["bvh"]["frame_time"] > 0
    assert all("\n" not in n for n in back.extras["bvh"]["file_names"].values() if n)
    t = np.arange(5) * back.extras["bvh"]["frame_time"]
    np.testing.assert_allclose(bones.heads(bones.fk(back.skeleton, back.clips["o"].sample(t))),
                               bones.heads(bones.fk(asset.skeleton,
                                                    asset.clips["test_freebvh"].sample(t))),
                               atol=1e-6)


# ------------------------------------------------------------------------------- two paths
@pytest.mark.parametrize("name", ["test_freebvh.bvh", "test_mocapbank.bvh"])
def test_numpy_and_numba_euler_paths_agree(name):
    """Every channel order of the files (and the synthetic file's mixed orders), both ways."""
    from bones.io.bvh import channels

    for doc in (bvh.read_document(data_file("bvh", name)), bvh.parse(SYNTHETIC.encode())):
        j1, small = channels.rotation_keys(doc.channels, doc.values, kernel=False)
        j2, large = channels.rotation_keys(doc.channels, doc.values, kernel=True)
        assert np.array_equal(j1, j2)
        np.testing.assert_allclose(small, large, rtol=0, atol=1e-12)
        # and against SciPy, joint by joint in its own CHANNELS order
        for r, j in enumerate(j1):
            order = "".join(c[0].upper() for c in doc.channels[j] if "rot" in c.lower())
            cols = [k for k, c in enumerate(doc.channels[j]) if "rot" in c.lower()]
            start = sum(len(c) for c in doc.channels[:j])
            want = Rotation.from_euler(order, doc.values[:, [start + k for k in cols]],
                                       degrees=True).as_quat(scalar_first=True)
            dots = np.abs(np.sum(small[:, r] * want, axis=-1))
            np.testing.assert_allclose(dots, 1.0, atol=1e-12)


def test_a_small_file_loads_without_numba(tmp_path):
    """The NumPy paths below the size thresholds: no BVH kernel module is imported, and
    numba is not either where nothing but the BVH reader would import it."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = str(Path(__file__).resolve().parent.parent / "src")
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    (tmp_path / "small.bvh").write_bytes(SYNTHETIC.encode())
    script = (
        "import sys, bones\n"
        "import bones.anim, bones.io.asset, bones.pose.pose, bones.skeleton\n"
        "before = 'numba' in sys.modules\n"
        f"a = bones.load({str(tmp_path / 'small.bvh')!r})\n"
        "assert a.clips['small'].duration == 0.5\n"
        "print(before, 'numba' in sys.modules, 'bones.io.bvh._kernels' in sys.modules,\n"
        "      'bones.io.bvh.bake' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         check=True, env=env).stdout.split()
    before, after, kernels, writer = (w == "True" for w in out)
    assert not kernels and not writer
    assert before or not after
