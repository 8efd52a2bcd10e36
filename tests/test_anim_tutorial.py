"""The tutorial's keyframes and [FRAME] dumps as clips, through bones.load/save and the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.anim import Clip, Track
from bones.cli import main
from bones.io.tutorial import text as tutorial
from bones.io.tutorial.asset import CLIP_NAME, FRAME_RATE, read_frames_asset

from conftest import data_file

WAVE = """\
# 0.0000 0.0000 1.5708 20.0000 2 0 Body
## 0.0000 0.0000 0.0000 10.0000 1 0 Arm 0 0.0000 10.0000 500 1.0000 12.0000 1000 0.0000 10.0000
### 0.0000 0.0000 0.5000 5.0000 0 0 Hand
## 0.0000 0.0000 3.1416 10.0000 0 0 Leg 250 3.1416 10.0000 750 2.5000 10.0000
"""


@pytest.fixture
def wave(tmp_path):
    p = tmp_path / "wave.txt"
    p.write_text(WAVE)
    return p


def test_keyframes_load_as_a_clip_of_angle_and_length_tracks(wave):
    asset = bones.load(wave)
    clip = asset.clips[CLIP_NAME]
    assert clip.duration == 1.0 and clip.key_count == 10
    assert clip.track("Arm", "angle").times.tolist() == [0.0, 0.5, 1.0]
    assert clip.track("Hand", "angle") is None                 # no keys: the setup pose
    p = clip.sample(0.25)
    assert p.rotation[1] == pytest.approx(0.5) and p.length[1] == pytest.approx(11.0)
    assert p.rotation[2] == 0.5
    assert clip.sample(0.1).rotation[3] == pytest.approx(3.1416)   # before the first key
    assert clip.sample(0.5).rotation[3] == pytest.approx((3.1416 + 2.5) / 2)


def test_keyframes_save_back_byte_for_byte(wave, tmp_path):
    out = tmp_path / "again.txt"
    assert bones.save(bones.load(wave), out) == []
    assert out.read_text() == WAVE


def test_keys_on_a_real_skeleton_round_trip(tmp_path):
    asset = bones.load(data_file("gpwiki", "humanSkel.txt"))
    s = asset.skeleton
    clip = Clip("wave", s, [
        Track("LArm", "angle", [0, 0.25, 0.5], [-0.1, 0.9, -0.1]),
        Track("LArm2", "length", [0.1, 0.4], [40.0, 44.0]),
    ])
    asset.clips["wave"] = clip
    path = tmp_path / "human_wave.txt"
    bones.save(asset, path)
    back = bones.load(path)
    assert back.skeleton == s
    got = back.clips[CLIP_NAME]
    times = np.linspace(0, 0.5, 21)
    np.testing.assert_allclose(got.sample(times).rotation, clip.sample(times).rotation,
                               atol=1e-4)
    # LArm2's keys come with its (unkeyed) angle, as the tutorial's triples do
    assert got.track("LArm2", "angle").values[:, 0].tolist() == pytest.approx([0.1, 0.1])


def test_a_looping_clips_last_key_is_written_with_its_own_value(tmp_path):
    s = bones.load(data_file("gpwiki", "starSkel.txt")).skeleton
    arm = s.names[1]
    clip = Clip("spin", s, [Track(arm, "angle", [0.0, 0.5], [0.25, 1.5])], wrap="loop")
    path = tmp_path / "spin.txt"
    bones.save(bones.Asset(s, clips={"spin": clip}), path)
    keys = tutorial.read_skeleton(path).keys[arm]
    np.testing.assert_allclose(keys[:, :2], [[0.0, 0.25], [500.0, 1.5]])


def test_writer_notes_what_the_triples_cannot_hold(tmp_path):
    s = bones.load(data_file("gpwiki", "starSkel.txt")).skeleton
    arm = s.names[1]
    clip = Clip("c", s, [Track(arm, "x", [0, 1], [0, 5]),
                         Track(arm, "angle", [0, 1], [0, 1], "sine_in")], events=[(0.5, "e")])
    notes = bones.save(bones.Asset(s, clips={"c": clip, "d": clip}), tmp_path / "o.txt")
    text = " ".join(notes)
    assert "x track" in text and "sine_in" in text and "events" in text and "'d'" in text


def frames_file(tmp_path, count=4):
    s = bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    frames = []
    for f in range(count):
        rot = s.rest_rotation.copy()
        rot[s.index("LArm")] += 0.2 * f
        length = s.rest_length.copy()
        length[s.index("Head")] += f
        frames.append(s.replace(rest_rotation=rot, rest_length=length))
    path = tmp_path / "frames.txt"
    tutorial.write_frames(path, frames)
    return path, frames


def test_frame_dumps_become_a_clip_at_the_default_frame_rate(tmp_path):
    path, frames = frames_file(tmp_path)
    asset = bones.load(path)
    clip = asset.clips[CLIP_NAME]
    assert FRAME_RATE == 12.0 and clip.duration == pytest.approx(3 / 12)
    assert sorted((t.bone, t.channel) for t in clip.tracks) == [("Head", "length"),
                                                                 ("LArm", "angle")]
    for f, sk in enumerate(frames):
        p = clip.sample(f / 12)
        np.testing.assert_allclose(p.rotation, np.round(sk.rest_rotation, 4), atol=1e-12)
        np.testing.assert_allclose(p.length, sk.rest_length, atol=1e-12)
    half = clip.sample(1.5 / 12)
    assert half.rotation[asset.skeleton.index("LArm")] == pytest.approx(-0.1 + 0.3, abs=1e-4)


def test_frame_dumps_at_another_rate(tmp_path):
    path, _ = frames_file(tmp_path, 5)
    assert read_frames_asset(path, fps=24).clips[CLIP_NAME].duration == pytest.approx(4 / 24)
    with pytest.raises(ValueError, match="fps"):
        read_frames_asset(path, fps=0)


# ----------------------------------------------------------------------------- CLI
def test_info_lists_the_clip_with_duration_and_keys(wave, capsys):
    assert main(["info", str(wave)]) == 0
    assert "animation: 1.0000 s, 10 keys" in capsys.readouterr().out


def test_dump_prints_the_keyframes(wave, capsys):
    assert main(["dump", str(wave)]) == 0
    assert capsys.readouterr().out == WAVE


def test_pose_json_samples_the_clip(wave, capsys):
    assert main(["pose", str(wave), "--clip", CLIP_NAME, "--time", "0.25", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["clip"] == CLIP_NAME and doc["time"] == 0.25
    by = {b["name"]: b for b in doc["bones"]}
    # Independently: Body points up (1.5708), 20 long; Arm at 0.5 rad relative, length 11.
    body = 1.5708
    tip = np.array([20 * math.cos(body), 20 * math.sin(body)])
    np.testing.assert_allclose(by["Arm"]["head"], tip, atol=1e-9)
    arm = body + 0.5
    np.testing.assert_allclose(by["Arm"]["tail"], tip + 11 * np.array([math.cos(arm),
                                                                       math.sin(arm)]),
                               atol=1e-9)
    assert main(["pose", str(wave), "--time", "0.25", "--json"]) == 0   # first clip
    assert json.loads(capsys.readouterr().out)["bones"] == doc["bones"]


def test_pose_with_an_unknown_clip_is_a_one_line_error(wave, capsys):
    assert main(["pose", str(wave), "--clip", "run", "--json"]) == 2
    assert "no clip named 'run'" in capsys.readouterr().err


# ----------------------------------------------------------------------------- bad files
@pytest.mark.parametrize("keys, words", [
    ("0 0.0 10.0 500 1.0 12.0 400 0.0 10.0", ["key 2", "400 ms", "after"]),
    ("0 0.0 10.0 500 1.0 12.0 500 0.0 10.0", ["key 2", "500 ms", "after"]),
    ("0 0.0 10.0 500 nan 12.0", ["key 1 angle"]),
    ("0 0.0 10.0 500 1.0", ["triples"]),
    ("0 0.0 10.0 5x0 1.0 12.0", ["key 1 time"]),
])
def test_bad_keyframes_are_format_errors_naming_file_line_bone_and_key(tmp_path, keys, words):
    p = tmp_path / "bad.txt"
    p.write_text(f"# 0 0 0 10 1 0 Body\n## 0 0 0 10 0 0 Arm {keys}\n")
    with pytest.raises(bones.FormatError) as err:
        bones.load(p)
    msg = str(err.value)
    assert err.value.line == 2 and str(p) in msg and "'Arm'" in msg
    for w in words:
        assert w in msg


@pytest.mark.filterwarnings("ignore::bones.FormatWarning")
@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_mutated_keyframe_files_raise_only_format_errors(tmp_path, data):
    raw = bytearray(WAVE.encode())
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(raw) - 1))
        op = data.draw(st.sampled_from(["set", "delete", "insert"]))
        byte = data.draw(st.sampled_from(list(b"0123456789 .-#\nxe")))
        if op == "set":
            raw[i] = byte
        elif op == "delete":
            del raw[i]
        else:
            raw.insert(i, byte)
    p = tmp_path / "m.txt"
    p.write_bytes(bytes(raw))
    try:
        asset = bones.load(p)
    except bones.FormatError:
        return
    for clip in asset.clips.values():
        clip.sample(np.linspace(0, clip.duration, 5))
