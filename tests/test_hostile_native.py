"""Hostile native (bones JSON) files, each read by `bones.load` in a child process capped at
1 GiB of address space and a minute of CPU time: every one is a FormatError naming the file,
or loads, and none exhausts the machine."""

from __future__ import annotations

import base64
import json

import numpy as np
import pytest

from hostile import load_capped

HEADER = '{"format": "bones", "version": 2, '


def _array(a) -> dict:
    a = np.ascontiguousarray(a)
    return {"dtype": a.dtype.name, "shape": list(a.shape),
            "base64": base64.b64encode(a.tobytes()).decode()}


def _skeleton(n: int, parents=None) -> dict:
    parents = np.full(n, -1) if parents is None else parents
    return {"dim": 2, "names": [f"b{i}" for i in range(n)],
            "arrays": {"parents": _array(np.asarray(parents, dtype=np.int64))}}


def _doc(**parts) -> str:
    return json.dumps({"format": "bones", "version": 2, "skeleton": _skeleton(1), **parts})


def _expect(tmp_path, text: str | bytes, outcome: str, match: str = "", name="h.json"):
    path = tmp_path / name
    if isinstance(text, str):
        text = text.encode()
    path.write_bytes(text)
    got = load_capped(path)
    assert got.outcome == outcome, got.output[-2000:]
    if outcome == "FormatError":
        assert got.message.startswith(f"{path}"), got.message
        assert match in got.message, got.message
    return got


def test_a_million_brackets_deep(tmp_path):
    _expect(tmp_path, HEADER + '"bones": ' + "[" * 1_000_000 + "]" * 1_000_000 + "}",
            "FormatError", "nested deeper than")


def test_a_million_unclosed_brackets(tmp_path):
    _expect(tmp_path, HEADER + '"bones": ' + "[" * 1_000_000, "FormatError",
            "nested deeper than")


@pytest.mark.parametrize("shape", [[2 ** 40], [2 ** 20, 2 ** 20, 2 ** 20], [10 ** 30],
                                   [0, 10 ** 1000], [3] * 8])
def test_a_base64_array_claiming_a_huge_shape(tmp_path, shape):
    skel = _skeleton(1)
    skel["arrays"]["rest_length"] = {"dtype": "float64", "shape": shape, "base64": "AAAA"}
    _expect(tmp_path, json.dumps({"format": "bones", "version": 2, "skeleton": skel}),
            "FormatError", "skeleton.arrays.rest_length: shape")


def test_an_inline_array_claiming_a_huge_shape(tmp_path):
    skel = _skeleton(1)
    skel["arrays"]["rest_length"] = {"dtype": "float64", "shape": [2 ** 62], "data": [1.0]}
    _expect(tmp_path, json.dumps({"format": "bones", "version": 2, "skeleton": skel}),
            "FormatError", f"data must be {2 ** 62} numbers")


def test_a_shape_with_a_5000_digit_size(tmp_path):
    _expect(tmp_path, _doc().replace('"shape": [1]', '"shape": [' + "9" * 5000 + "]"),
            "FormatError", "a number of 5000 digits")


def test_a_million_empty_objects(tmp_path):
    """Each `{}` costs Python about 64 bytes: 3 MB of text, 70 MB parsed."""
    _expect(tmp_path, _doc(clips=[{}] * 1_000_000), "FormatError", "clips[0]: missing 'name'")


def test_a_large_real_array_loads_within_the_cap(tmp_path):
    """A 2-million-vertex skin (about 130 MB of base64) is what the file really holds."""
    count = 2_000_000
    skin = {"name": "big", "positions": _array(np.zeros((count, 2))),
            "bone_ids": _array(np.zeros((count, 1), dtype=np.int64)),
            "weights": _array(np.ones((count, 1))),
            "inverse_bind": _array(np.eye(3)[None])}
    _expect(tmp_path, _doc(skins=[skin]), "ok")


def test_a_100000_level_chain_loads(tmp_path):
    n = 100_000
    doc = {"format": "bones", "version": 2, "skeleton": _skeleton(n, np.arange(n) - 1)}
    _expect(tmp_path, json.dumps(doc), "ok")


def test_a_version_1_file_with_ragged_and_deep_lists(tmp_path):
    v1 = {"format": "bones", "version": 1,
          "skeleton": {"dim": 2, "names": ["a"], "parents": [-1],
                       "rest_translation": [[0, [0] * 100_000]]}}
    _expect(tmp_path, json.dumps(v1), "FormatError", "skeleton.rest_translation: expected a list")
