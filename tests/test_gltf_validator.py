"""Every kind of glTF that bones writes passes the Khronos glTF-Validator with 0 errors.

The validator is the npm package ``gltf-validator``, run by ``tests/gltf_validator.js`` under
node. ``.ci/run`` installs it into ``.ci/node``; elsewhere set ``GLTF_VALIDATOR`` to the
package's folder. The test skips, saying so, where node or the package is missing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import bones
from bones import samples
from bones.io.asset import Asset
from bones.skeleton.skeleton import Skeleton
from bones.skin import Skin

from conftest import DATA, REPO

SCRIPT = Path(__file__).with_name("gltf_validator.js")
_PLACES = (REPO / ".ci" / "node" / "node_modules" / "gltf-validator",
           REPO / "tests" / "node_modules" / "gltf-validator")


def _validator() -> tuple[str, Path]:
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the glTF-Validator (npm gltf-validator) needs it")
    env = os.environ.get("GLTF_VALIDATOR")
    places = (Path(env),) if env else _PLACES
    for place in places:
        if (place / "package.json").exists():
            return node, place
    pytest.skip("the npm package gltf-validator is missing: run `npm install --prefix "
                ".ci/node gltf-validator` (as .ci/run does) or set GLTF_VALIDATOR to its folder")


def _validate(paths: list[Path]) -> dict[str, dict]:
    node, module = _validator()
    proc = subprocess.run([node, str(SCRIPT), str(module), *map(str, paths)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


def _empty() -> Asset:
    """One bone and nothing else: a GLB with no binary data at all."""
    return Asset(Skeleton(["only"], [-1], dim=3), {}, [])


def _rigid_triangle() -> Asset:
    """A mesh on one bone with weight 1 (written on the bone's node, without a skin)."""
    skeleton = Skeleton(["root", "tip"], [-1, 0], dim=3, rest_translation=[[0, 0, 0],
                                                                            [0, 1, 0]])
    skin = Skin([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[1], [1], [1]], np.ones((3, 1)),
                np.broadcast_to(np.eye(4), (2, 4, 4)), triangles=[[0, 1, 2]], name="tri")
    return Asset(skeleton, {}, [skin])


def _morphs(tmp_path: Path) -> Asset:
    """A file with morph targets and an animation of their weights, as read."""
    from test_gltf_bad import _good, _write

    doc = _good()
    doc["meshes"][0]["primitives"][0]["targets"] = [{"POSITION": 0}]
    doc["meshes"][0]["weights"] = [0.5]
    doc["animations"][0]["samplers"].append({"input": 5, "output": 5})
    doc["animations"][0]["channels"].append({"sampler": 1, "target": {"node": 2,
                                                                      "path": "weights"}})
    return bones.load(_write(tmp_path, doc, "morphs.gltf"))


def _sources(tmp_path: Path) -> dict[str, Asset]:
    """One asset of every kind bones writes as glTF, from the shared files where present."""
    out: dict[str, Asset] = {"empty": _empty(), "rigid": _rigid_triangle(),
                             "morphs": _morphs(tmp_path),
                             "2d-skin": samples.animated_human()}
    for name in ("RiggedSimple.glb", "RiggedFigure.glb", "CesiumMan.glb", "Fox.glb",
                 "InterpolationTest.glb", "RecursiveSkeletons.glb", "SimpleSkin.gltf"):
        if (DATA / "gltf" / name).exists():
            out[name] = bones.load(DATA / "gltf" / name)
    if (DATA / "bvh" / "01_01.bvh").exists():
        out["bvh"] = bones.load(DATA / "bvh" / "01_01.bvh")
    return out


def test_every_written_gltf_passes_the_validator(tmp_path):
    _validator()
    written = []
    for name, asset in _sources(tmp_path).items():
        for suffix in (".glb", ".gltf"):
            path = tmp_path / f"{name.replace('.', '_')}{suffix}"
            bones.save(asset, path)
            written.append(path)
    report = _validate(written)
    assert set(report) == {str(p) for p in written}
    errors = {path: [m for m in r["messages"] if m["severity"] == 0]
              for path, r in report.items() if r["errors"]}
    assert errors == {}


def test_a_glb_without_binary_data_has_no_buffer_and_no_bin_chunk(tmp_path):
    path = tmp_path / "empty.glb"
    bones.save(_empty(), path)
    data = path.read_bytes()
    json_length = int.from_bytes(data[12:16], "little")
    assert len(data) == 20 + json_length       # header, JSON chunk header, JSON: nothing more
    doc = json.loads(data[20:])
    assert "buffers" not in doc and "bufferViews" not in doc
    again = bones.load(path)
    assert again.skeleton.names == ("only",)
    assert _validate([path])[str(path)]["errors"] == 0


def test_the_validator_reports_errors_in_a_broken_file(tmp_path):
    """The harness itself: a file with a zero-length buffer fails, as the validator says."""
    path = tmp_path / "bad.gltf"
    path.write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"byteLength": 0}]}))
    assert _validate([path])[str(path)]["errors"] >= 1
