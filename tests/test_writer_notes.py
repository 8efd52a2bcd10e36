"""Every loss a writer makes is a note naming the bone, clip or track, and only a real loss.

Each test builds an asset with the feature (or loads a real file that has it), saves it to
BVH and glTF and looks for the note; the same asset without the feature gets no such note.
The glTF reader's warnings on renormalised weights and on meshes and skins it does not read
(or reads in another order) are checked on hand-written files.
"""

from __future__ import annotations

import base64
import re
import warnings

import numpy as np
import pytest

import bones
from bones.skeleton.skeleton import LIMIT_BALL, LIMIT_HINGE
from test_gltf_bad import _good, _write

from conftest import data_file

WRITERS = ("x.bvh", "x.glb")


def _skeleton(**limits) -> bones.Skeleton:
    """A 3D chain root -> arm -> hand -> tip, one unit apart along +y."""
    return bones.Skeleton(["root", "arm", "hand", "tip"], [-1, 0, 1, 2], dim=3,
                          rest_translation=[[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]],
                          **limits)


def _turn(angle: float) -> list[float]:
    return [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]


def _rotation(bone: str, times, curve="linear", **kw) -> bones.Track:
    return bones.Track(bone, "rotation", times, [_turn(0.8 * k) for k in range(len(times))],
                       curve, **kw)


def _save(tmp_path, asset: bones.Asset, name: str) -> list[str]:
    return bones.save(asset, tmp_path / name)


def _with(notes: list[str], text: str) -> list[str]:
    return [n for n in notes if text in n]


# ----------------------------------------------------------------------- joint limits
@pytest.mark.parametrize("name", WRITERS)
def test_3d_joint_limits_are_noted_by_bone_and_kind(tmp_path, name):
    s = _skeleton(limit_kind=[0, LIMIT_HINGE, LIMIT_BALL, 0], limit_min=[-np.inf, -1, -0.5,
                  -np.inf], limit_max=[np.inf, 1, 0.5, np.inf], limit_swing=[np.pi, np.pi,
                  0.7, np.pi])
    (note,) = _with(_save(tmp_path, bones.Asset(s), name), "joint limits")
    assert re.search(r"hinge limits of arm\b", note), note
    assert re.search(r"ball-and-socket limits of hand\b", note), note
    assert "root" not in note and "tip" not in note


def test_2d_angle_limits_are_noted_by_bone_in_gltf(tmp_path):
    s = bones.Skeleton(["root", "arm", "hand"], [-1, 0, 1], dim=2,
                       min_angle=[-np.inf, -1.0, -np.inf], max_angle=[np.inf, np.inf, 0.5])
    (note,) = _with(_save(tmp_path, bones.Asset(s), "x.glb"), "joint limits")
    assert "angle limits of arm, hand" in note


@pytest.mark.parametrize("name", WRITERS)
def test_no_limits_no_limit_note(tmp_path, name):
    assert not _with(_save(tmp_path, bones.Asset(_skeleton()), name), "limit")


# ----------------------------------------------------------------------- duration
@pytest.mark.parametrize("name, written_end", [("x.glb", 1.0), ("x.bvh", 2.0)])
def test_a_duration_past_the_last_key_is_noted(tmp_path, name, written_end):
    """glTF ends at the last key (1 s); BVH at the last whole frame (1 s frames: 2 s)."""
    s = _skeleton()
    clip = bones.Clip("wave", s, [_rotation("arm", [0.0, 1.0])], duration=2.5)
    (note,) = _with(_save(tmp_path, bones.Asset(s, {"wave": clip}), name), "duration")
    assert "'wave'" in note and "2.5 s" in note and f"shortened to {written_end:g} s" in note
    (back,) = bones.load(tmp_path / name).clips.values()
    assert back.duration == pytest.approx(written_end, abs=1e-6)


def test_a_duration_on_the_bvh_frame_grid_is_not_noted_by_bvh(tmp_path):
    s = _skeleton()
    clip = bones.Clip("wave", s, [_rotation("arm", [0.0, 0.5, 1.0])], duration=2.0)
    assert not _with(_save(tmp_path, bones.Asset(s, {"wave": clip}), "x.bvh"), "duration")
    (back,) = bones.load(tmp_path / "x.bvh").clips.values()
    assert back.duration == pytest.approx(2.0)


@pytest.mark.parametrize("name", WRITERS)
def test_a_clip_ending_at_its_last_key_gets_no_duration_note(tmp_path, name):
    s = _skeleton()
    clip = bones.Clip("wave", s, [_rotation("arm", [0.0, 0.5, 1.0])])
    assert not _with(_save(tmp_path, bones.Asset(s, {"wave": clip}), name), "duration")


# ----------------------------------------------------------------------- nlerp
@pytest.mark.parametrize("name", WRITERS)
def test_nlerp_rotations_are_noted_by_clip_and_bone(tmp_path, name):
    s = _skeleton()
    clip = bones.Clip("swing", s, [_rotation("arm", [0, 1, 2], rotation="nlerp"),
                                   _rotation("hand", [0, 1, 2])])
    (note,) = _with(_save(tmp_path, bones.Asset(s, {"swing": clip}), name), "nlerp")
    assert "'swing'" in note and "slerp" in note
    assert re.search(r"rotation of arm plays", note), note


@pytest.mark.parametrize("name", WRITERS)
def test_slerp_and_stepped_nlerp_get_no_nlerp_note(tmp_path, name):
    s = _skeleton()
    clip = bones.Clip("swing", s, [_rotation("arm", [0, 1, 2], "step", rotation="nlerp"),
                                   _rotation("hand", [0, 1, 2])])
    assert not _with(_save(tmp_path, bones.Asset(s, {"swing": clip}), name), "nlerp")


# ----------------------------------------------------------------------- sampled curves
def test_bvh_notes_the_curves_it_samples_by_track_and_frame_rate(tmp_path):
    s = _skeleton()
    tracks = [_rotation("arm", [0, 0.5, 1.0], ["bezier", "sine_in"],
                        bezier=[0.3, 0.0, 0.7, 1.0]),
              _rotation("hand", [0, 0.5, 1.0], "smooth"),
              _rotation("root", [0, 0.5, 1.0])]
    clip = bones.Clip("ease", s, tracks)
    (note,) = _with(_save(tmp_path, bones.Asset(s, {"ease": clip}), "x.bvh"), "sampled at")
    assert "'ease'" in note and "bezier, sine_in, smooth segments" in note
    assert "arm rotation, hand rotation were" in note and "root" not in note
    assert "2 frames per second" in note  # keys every 0.5 s: the frame time


@pytest.mark.parametrize("curve", ["step", "hermite", "expo_out"])
def test_bvh_names_step_hermite_and_easing_curves(tmp_path, curve):
    s = _skeleton()
    kw = {"in_tangents": np.zeros((3, 4)), "out_tangents": np.zeros((3, 4))} \
        if curve == "hermite" else {}
    clip = bones.Clip("c", s, [_rotation("arm", [0, 1 / 30, 2 / 30], curve, **kw)])
    (note,) = _with(_save(tmp_path, bones.Asset(s, {"c": clip}), "x.bvh"), "sampled at")
    assert f"the {curve} segments of arm rotation were sampled at 30 frames" in note


def test_linear_tracks_are_not_noted_as_sampled(tmp_path):
    s = _skeleton()
    clip = bones.Clip("c", s, [_rotation("arm", [0, 0.5, 1.0])])
    assert not _with(_save(tmp_path, bones.Asset(s, {"c": clip}), "x.bvh"), "sampled")


# ----------------------------------------------------------------------- Euler channels
def _bvh_channel_orders(path) -> dict[str, str]:
    """Joint name -> the order of its rotation channels, read from the file's text."""
    out, name = {}, None
    for line in path.read_text().splitlines():
        words = line.split()
        if words[:1] in (["ROOT"], ["JOINT"]):
            name = words[1]
        elif words[:1] == ["CHANNELS"] and name is not None:
            out[name] = "".join(w[0].upper() for w in words[2:] if w.endswith("rotation"))
    return out


def test_gltf_notes_the_euler_orders_of_a_bvh_source(tmp_path):
    path = data_file("bvh", "01_01.bvh")
    orders = _bvh_channel_orders(path)
    asset = bones.load(path)
    (note,) = _with(_save(tmp_path, asset, "x.glb"), "Euler")
    assert f"{len(orders)} BVH joint(s)" in note
    for order in set(orders.values()):
        first = next(j for j, o in orders.items() if o == order)
        assert re.search(rf"{order} on [^;]*\b{first}\b", note), (order, first, note)
    without_extras = bones.Asset(asset.skeleton, asset.clips)  # channels from the file read
    assert _with(_save(tmp_path, without_extras, "y.glb"), "Euler") == [note]


def test_no_euler_note_without_bvh_channels(tmp_path):
    s = _skeleton()
    clip = bones.Clip("c", s, [_rotation("arm", [0, 0.5, 1.0])])
    assert not _with(_save(tmp_path, bones.Asset(s, {"c": clip}), "x.glb"), "Euler")
    assert not _with(_save(tmp_path, bones.load(data_file("bvh", "01_01.bvh")), "x.bvh"),
                     "Euler")


# ----------------------------------------------------------------------- glTF reader
def _load(path) -> bones.Asset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(path)


def _load_warnings(path) -> list[str]:
    return _load(path).warnings


def _weights_u8(doc: dict, row: list[int]) -> dict:
    """The document with WEIGHTS_0 replaced by normalised u8 weights `row` on every vertex."""
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",")[1])
    data = np.array([row] * 4, np.uint8).tobytes()
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": 16})
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5121,
                             "count": 4, "type": "VEC4", "normalized": True})
    doc["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"] = len(doc["accessors"]) - 1
    blob += data
    doc["buffers"][0] = {"byteLength": len(blob), "uri": "data:;base64,"
                         + base64.b64encode(blob).decode()}
    return doc


def test_renormalised_weights_are_a_warning_naming_the_primitive(tmp_path):
    doc = _weights_u8(_good(), [100, 100, 0, 0])  # sum 200/255
    (warning,) = _load_warnings(_write(tmp_path, doc))
    assert "mesh 0 primitive 0" in warning and "4 of 4 vertices" in warning
    assert "renormalised" in warning and f"{1 - 200 / 255:.3g}" in warning


def test_weights_quantised_to_u8_that_sum_to_1_within_rounding_are_not_warned(tmp_path):
    for row in ([128, 128, 0, 0], [128, 127, 0, 0]):  # 256/255 and 1
        assert _load_warnings(_write(tmp_path, _weights_u8(_good(), row))) == []
    assert _load_warnings(_write(tmp_path, _good())) == []  # float 0.5 + 0.5


def test_meshes_and_skins_on_no_node_are_warned(tmp_path):
    doc = _good()
    doc["meshes"].append(dict(doc["meshes"][0], name="spare"))
    doc["skins"].append({"joints": [1]})
    found = _load_warnings(_write(tmp_path, doc))
    assert any("mesh(es) on no node were not read: 1" in w for w in found), found
    assert any("skin(s) used by no mesh node were not read" in w and w.endswith(": 1")
               for w in found), found
    assert len(_load(_write(tmp_path, doc)).skins) == 1


def test_meshes_read_out_of_their_order_are_warned(tmp_path):
    doc = _good()
    doc["meshes"].append(dict(doc["meshes"][0], name="second"))
    doc["nodes"][2]["mesh"] = 1
    doc["nodes"].append({"name": "body2", "mesh": 0, "skin": 0})
    doc["scenes"][0]["nodes"].append(3)
    (warning,) = _load_warnings(_write(tmp_path, doc))
    assert "meshes 1, 0 in that order" in warning
    assert [s.name for s in _load(_write(tmp_path, doc)).skins] == ["second", "mesh0"]
    doc["nodes"][2]["mesh"], doc["nodes"][3]["mesh"] = 0, 1
    assert _load_warnings(_write(tmp_path, doc)) == []


# ----------------------------------------------------------------------- glTF skin order
def _skin(name: str, rigid: bool) -> bones.Skin:
    pos = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    ids = [[2, -1]] * 3 if rigid else [[1, 2]] * 3
    weights = [[1.0, 0.0]] * 3 if rigid else [[0.5, 0.5]] * 3
    return bones.Skin(pos, ids, weights, np.tile(np.eye(4), (4, 1, 1)), triangles=[[0, 1, 2]],
                      name=name)


def test_gltf_notes_skins_that_read_back_in_another_order(tmp_path):
    asset = bones.Asset(_skeleton(), skins=[_skin("cloth", False), _skin("badge", True)])
    (note,) = _with(_save(tmp_path, asset, "x.glb"), "node order")
    assert "read back as 'badge', 'cloth'" in note
    assert [s.name for s in _load(tmp_path / "x.glb").skins] == ["badge", "cloth"]


def test_gltf_skins_that_keep_their_order_get_no_order_note(tmp_path):
    asset = bones.Asset(_skeleton(), skins=[_skin("badge", True), _skin("cloth", False)])
    assert not _with(_save(tmp_path, asset, "x.glb"), "order")
    assert [s.name for s in _load(tmp_path / "x.glb").skins] == ["badge", "cloth"]


def _dragonbones(name: str) -> bones.Asset:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bones.FormatWarning)
        return bones.load(data_file("dragonbones", name))


def _raw_armature(name: str) -> dict:
    import json

    return json.loads(data_file("dragonbones", name).read_text(encoding="utf-8-sig")
                      )["armature"][0]


def _slot_notes(notes: list[str]) -> list[str]:
    return [n for n in notes if "not kept by" in n]


@pytest.mark.parametrize(("suffix", "title"), [(".glb", "glTF"),
                                               (".txt", "the tutorial's format")])
def test_a_dragonbones_slot_layer_saved_without_one_is_noted(tmp_path, suffix, title):
    asset = _dragonbones("mecha_1406_ske.json")
    raw = _raw_armature("mecha_1406_ske.json")
    notes = _slot_notes(bones.save(asset, tmp_path / f"mecha{suffix}"))
    slots = next(n for n in notes if "2D slots" in n)
    assert slots.endswith(f"are not kept by {title}")
    assert f"2D slots ({len(raw['slot'])}: {raw['slot'][0]['name']}," in slots
    assert "skins of their attachments" in slots and "the atlas (1 page(s)" in slots
    ik = next(n for n in notes if n.startswith("IK constraints"))
    assert f"{len(raw['ik'])} constraint(s)" in ik and raw["ik"][0]["name"] in ik


def test_dragonbones_slot_and_deform_tracks_saved_to_gltf_are_noted(tmp_path):
    notes = _slot_notes(bones.save(_dragonbones("mecha_1004d_ske.json"), tmp_path / "m.glb"))
    assert "clip 'walk': its slot tracks are not kept by glTF" in notes
    assert not any("clip 'idle'" in n for n in notes)    # idle keys no slot
    notes = _slot_notes(bones.save(_dragonbones("you_xin_body_ske.json"), tmp_path / "y.glb"))
    assert "clip 'idle': its deform tracks are not kept by glTF" in notes


def test_the_convert_command_prints_the_slot_layer_note(tmp_path, capsys):
    from bones.cli.app import main

    out = tmp_path / "mecha.glb"
    assert main(["convert", str(data_file("dragonbones", "mecha_1406_ske.json")),
                 str(out)]) == 0
    err = capsys.readouterr().err
    assert f"note: {out}: 2D slots (13:" in err and "IK constraints are not kept by glTF" in err


@pytest.mark.parametrize("name", ["m.json", "m_ske.json", "m_spine.json"])
def test_formats_that_keep_the_slot_layer_get_no_such_note(tmp_path, name):
    fmt = "spine" if "spine" in name else None
    notes = bones.save(_dragonbones("mecha_1406_ske.json"), tmp_path / name, format=fmt)
    assert _slot_notes(notes) == []


def test_an_asset_without_a_slot_layer_gets_no_such_note(tmp_path):
    asset = _dragonbones("mecha_1406_ske.json")
    bare = bones.Asset(asset.skeleton, asset.clips)
    assert _slot_notes(bones.save(bare, tmp_path / "m.glb")) == []


def test_bvh_notes_the_ik_constraints_of_a_3d_asset(tmp_path):
    from bones.ik import IKConstraint

    skeleton = _skeleton()
    reach = IKConstraint("arm", "hand", target=(0.5, 1.0, 0.0), method="two_bone",
                         name="reach")
    notes = bones.save(bones.Asset(skeleton, constraints=[reach]), tmp_path / "x.bvh")
    assert ("IK constraints are not kept by BVH: 1 constraint(s) (reach) dropped"
            in notes)
    assert _slot_notes(bones.save(bones.Asset(skeleton), tmp_path / "y.bvh")) == []
