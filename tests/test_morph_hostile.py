"""Hostile and fuzzed morph targets: bounded memory and time (capped child processes, as
``tests/test_gltf_hostile.py`` does), and nothing but a FormatError from any edit of the
targets, weights and weight channels of a good file (Hypothesis)."""

from __future__ import annotations

import copy
import json
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones import FormatError
from hostile import load_capped
from test_morph_gltf import morph_doc, write


def test_one_accessor_named_by_a_million_targets_is_refused_within_the_budget(tmp_path):
    """Each target's copy of a shared dense accessor counts against the reader's budget:
    200,000 targets of a 9-vertex mesh would otherwise hold 200,000 copies."""
    doc = morph_doc(targets=2, animate=False)
    prim = doc["meshes"][0]["primitives"][0]
    dense = prim["targets"][1]
    prim["targets"] = [dense] * 200_000
    doc["meshes"][0].pop("weights")
    doc["meshes"][0].pop("extras")
    path = write(tmp_path, doc, "many.gltf")
    outcome = load_capped(path, max_unbacked_bytes=1 << 20)
    assert outcome.outcome == "FormatError", outcome.output
    assert "budget" in outcome.message


def test_a_sparse_target_claiming_more_entries_than_its_view_holds_is_refused(tmp_path):
    doc = morph_doc()
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]]
    acc["count"] = 9
    acc["sparse"]["count"] = 9          # the views hold 4 entries
    outcome = load_capped(write(tmp_path, doc, "claims.gltf"))
    assert outcome.outcome == "FormatError", outcome.output
    assert "sparse" in outcome.message and "bytes" in outcome.message


def test_a_huge_declared_target_count_allocates_nothing(tmp_path):
    doc = morph_doc()
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]]
    acc["count"] = 2**40
    acc["sparse"]["count"] = 2**40
    outcome = load_capped(write(tmp_path, doc, "huge.gltf"), memory=1 << 29)
    assert outcome.outcome == "FormatError", outcome.output


#: JSON places of the good file that the fuzz test rewrites, as key paths.
PLACES = [
    ("meshes", 0, "weights"), ("meshes", 0, "extras", "targetNames"),
    ("meshes", 0, "primitives", 0, "targets"),
    ("meshes", 0, "primitives", 0, "targets", 0),
    ("meshes", 0, "primitives", 0, "targets", 0, "POSITION"),
    ("meshes", 0, "primitives", 0, "targets", 1, "POSITION"),
    ("meshes", 0, "primitives", 0, "targets", 0, "NORMAL"),
    ("accessors", 1, "count"), ("accessors", 1, "sparse"), ("accessors", 1, "sparse", "count"),
    ("accessors", 1, "sparse", "indices", "componentType"),
    ("accessors", 1, "sparse", "indices", "bufferView"),
    ("accessors", 1, "sparse", "values", "byteOffset"), ("accessors", 1, "type"),
    ("accessors", 2, "count"), ("accessors", 2, "bufferView"),
    ("nodes", 0, "weights"), ("nodes", 0, "mesh"),
    ("animations", 0, "channels", 0, "target", "path"),
    ("animations", 0, "channels", 0, "target", "node"),
    ("animations", 0, "samplers", 0, "output"), ("animations", 0, "samplers", 0, "input"),
    ("animations", 0, "samplers", 0, "interpolation"),
]
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-3, 2**33) | st.floats(allow_nan=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner,
                                                                max_size=3),
    max_leaves=8)
GOOD = morph_doc(targets=2)


def _set(doc: dict, place: tuple, value) -> None:
    node = doc
    for key in place[:-1]:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            return
    if isinstance(node, dict) or (isinstance(node, list) and isinstance(place[-1], int)
                                  and place[-1] < len(node)):
        node[place[-1]] = value


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(edits=st.lists(st.tuples(st.sampled_from(PLACES), JSON_VALUES), min_size=1,
                      max_size=3))
def test_any_edit_of_targets_and_weights_loads_or_is_a_format_error(tmp_path, edits):
    doc = copy.deepcopy(GOOD)
    for place, value in edits:
        _set(doc, place, value)
    path = tmp_path / "fuzz.gltf"
    path.write_text(json.dumps(doc))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            asset = bones.load(path)
        except FormatError as e:
            assert str(path) in str(e)
            return
    for skin in asset.skins:        # what loads is whole: deforming it works
        world = bones.fk(asset.skeleton, asset.skeleton.rest_pose())
        assert np.isfinite(skin.deform(world)).all()
    for clip in asset.clips.values():
        for mesh, w in clip.sample_morphs(np.linspace(0, clip.duration, 5)).items():
            assert np.isfinite(w).all() and any((s.morphs.mesh or s.name) == mesh
                                                for s in asset.skins if s.morphs)


@pytest.mark.parametrize("value", [[], {}, "x", -1, 10**9, [0.5, "a"]])
def test_bad_default_weights_are_format_errors(tmp_path, value):
    doc = morph_doc(animate=False)
    doc["meshes"][0]["weights"] = value
    with pytest.raises(FormatError, match="weights"):
        bones.load(write(tmp_path, doc))


@pytest.mark.parametrize("shape", [[], [18]])
def test_native_skin_positions_of_another_shape_beside_morphs_name_the_place(tmp_path, shape):
    from test_morph_roundtrip import morphed_asset

    path = tmp_path / "face.json"
    bones.save(morphed_asset(), path)
    doc = json.loads(path.read_text())
    doc["skins"][0]["positions"] = {"dtype": "float64", "shape": shape,
                                    "data": [0.5] * (18 if shape else 1)}
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match=r"skins\[0\]\.positions.*\(V, D\)"):
        bones.load(path)
