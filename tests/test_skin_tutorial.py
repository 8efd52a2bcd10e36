"""Skins from the tutorial's mesh files, and the ``bones skin`` command."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bones
from bones.cli import main
from bones.io.tutorial import text as tutorial

from conftest import data_file

# the seed's example mesh, for its humanoid (weights as written: they sum to 1.5 and 2.5)
SEED_MESH = "2\n11.0 22.0 Root 1.0 Head 0.0 Back 0.5\n44.0 55.0 Root 1.0 Head 0.5 Back 1.0\n"


def _gl_world(skeleton, angles):
    """World 3×3 matrices the tutorial's way (getBoneMatrix): for each bone, from the root,
    glTranslatef(parent length, 0) · glTranslatef(x, y) · glRotatef(angle)."""
    out = np.zeros((skeleton.n_bones, 3, 3))
    for i in range(skeleton.n_bones):
        p = skeleton.parents[i]
        c, s = np.cos(angles[i]), np.sin(angles[i])
        x, y = skeleton.rest_translation[i]
        step = np.array([[c, -s, x], [s, c, y], [0, 0, 1.0]])
        if p < 0:
            out[i] = step
        else:
            tip = np.array([[1, 0, skeleton.rest_length[p]], [0, 1, 0], [0, 0, 1.0]])
            out[i] = out[p] @ tip @ step
    return out


def test_the_seeds_mesh_over_its_humanoid():
    sk = bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton
    mesh = tutorial.parse_mesh(SEED_MESH, sk)
    assert bones.Skin.from_rest(sk, mesh.positions, mesh.bone_ids,
                                mesh.weights).unnormalized().tolist() == [0, 1]
    skin = bones.Skin.from_tutorial_mesh(mesh, sk)
    assert skin.unnormalized().size == 0
    np.testing.assert_allclose(skin.deform(bones.fk(sk, sk.rest_pose())), mesh.positions,
                               atol=1e-9)
    angles = sk.rest_rotation.copy()
    angles[sk.index("Back")] += 0.6
    angles[sk.index("Head")] -= 0.3
    world = bones.fk(sk, sk.rest_pose().replace(rotation=angles))
    rest, posed = _gl_world(sk, sk.rest_rotation), _gl_world(sk, angles)
    want = np.zeros((2, 2))
    for v in range(2):
        p = np.array([*mesh.positions[v], 1.0])
        total = mesh.weights[v].sum()
        for b, w in zip(mesh.bone_ids[v], mesh.weights[v], strict=True):
            want[v] += w / total * (posed[b] @ np.linalg.inv(rest[b]) @ p)[:2]
    np.testing.assert_allclose(skin.deform(world), want, atol=1e-9)
    assert np.abs(want - mesh.positions).max() > 1.0


def _snake_mesh_text(sk):
    """A strip of vertices along the snake's bones, blended across each joint."""
    world = bones.fk(sk, sk.rest_pose())
    rows = []
    for b in range(sk.n_bones):
        for t in (0.25, 0.5, 0.75, 1.0):
            for side in (-4.0, 4.0):
                local = np.array([t * sk.rest_length[b], side, 1.0])
                x, y = (world[b] @ local)[:2]
                pairs = f"{sk.names[b]} 1.0"
                kids = sk.children(b)
                if t == 1.0 and kids:
                    pairs = f"{sk.names[b]} 0.5 {sk.names[kids[0]]} 0.5"
                rows.append(f"{x:.6f} {y:.6f} {pairs}")
    return f"{len(rows)}\n" + "\n".join(rows) + "\n"


@pytest.mark.parametrize("method", ["lbs", "dqs"])
def test_bones_skin_command_with_a_tutorial_mesh_file(tmp_path, capsys, method):
    skel = data_file("gpwiki", "snakeSkel.txt")
    sk = bones.load(skel).skeleton
    mesh_file = tmp_path / "snakeMesh.txt"
    mesh_file.write_text(_snake_mesh_text(sk))
    out = tmp_path / "verts.npy"
    assert main(["skin", str(skel), "--mesh-file", str(mesh_file), "--method", method,
                 "-o", str(out)]) == 0
    assert "verts.npy: 48 vertices × 2" in capsys.readouterr().out
    got = np.load(out)
    mesh = tutorial.read_mesh(mesh_file, sk)
    np.testing.assert_allclose(got, mesh.positions, atol=1e-9)   # setup pose = bind pose
    assert main(["skin", str(skel), "--quads", "6", "--dtype", "float32", "-o", str(out)]) == 0
    quads = np.load(out)
    assert quads.shape == (4 * sk.n_bones, 2) and quads.dtype == np.float32


def test_bones_skin_command_errors_are_one_line(tmp_path, capsys):
    skel = str(data_file("gpwiki", "snakeSkel.txt"))
    bad = tmp_path / "bad.txt"
    bad.write_text("1\n0 0 Nobody 1.0\n")
    out = str(tmp_path / "o.npy")
    cases = [
        (["--mesh-file", str(bad)], "bad.txt:2:5: vertex 0: unknown bone 'Nobody'"),
        ([], "has no skins; give a tutorial mesh with --mesh-file"),
        (["--quads", "5", "--mesh-file", str(bad)], "either --mesh-file or --quads"),
        (["--quads", "5", "--time", "0.5"], "has no clips"),
    ]
    for extra, message in cases:
        assert main(["skin", skel, *extra, "-o", out]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "o.npy").exists()
    assert main(["skin", skel, "--method", "spline", "-o", out]) == 2
    assert "argument --method: invalid choice: 'spline'" in capsys.readouterr().err


@given(st.binary(max_size=200), st.integers(0, 60))
@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_mangled_mesh_files_raise_only_format_errors(noise, cut):
    sk = bones.load(data_file("gpwiki", "snakeSkel.txt")).skeleton
    text = _snake_mesh_text(sk).encode()
    data = text[:cut] + noise + text[cut + len(noise):]
    try:
        mesh = tutorial.parse_mesh(data.decode("utf-8", errors="replace"), sk)
    except bones.FormatError:
        return
    skin = bones.Skin.from_tutorial_mesh(mesh, sk)
    assert skin.n_vertices == len(mesh.positions)


@pytest.mark.parametrize(("row", "message"), [
    ("0 0 Root -0.5", r":2:10: vertex 0: weight -0.5 for 'Root' must be >= 0"),
    ("0 0 Root 0.0 One 0", r":2: vertex 0: weights sum to 0"),
    ("0 0 Root nan", r":2:10: expected vertex 0 weight for 'Root'"),
    ("0 nan Root 1", r":2:3: expected vertex 0 y"),
    ("0 0 Root", r":2: vertex 0: expected 'x y BoneName weight"),
])
def test_bad_mesh_files_are_format_errors_naming_line_and_vertex(tmp_path, row, message):
    sk = bones.load(data_file("gpwiki", "snakeSkel.txt")).skeleton
    path = tmp_path / "m.txt"
    path.write_text(f"1\n{row}\n")
    with pytest.raises(bones.FormatError, match=message):
        bones.Skin.from_tutorial_mesh(tutorial.read_mesh(path, sk), sk)


def test_bones_skin_command_samples_the_tutorial_keyframes(tmp_path, capsys):
    skel = tmp_path / "arm.txt"
    skel.write_text("# 0.0 0.0 0.0 40.0 1 3 Upper 0 0.0 40.0 1000 1.2 40.0\n"
                    "## 0.0 0.0 0.0 30.0 0 0 Lower 0 0.0 30.0 1000 -0.8 30.0\n")
    mesh = tmp_path / "armMesh.txt"
    mesh.write_text("3\n20.0 3.0 Upper 1.0\n40.0 0.0 Upper 0.5 Lower 0.5\n65.0 -2.0 Lower 1.0\n")
    out = tmp_path / "arm.npy"
    assert main(["skin", str(skel), "--mesh-file", str(mesh), "--time", "0.5", "-o",
                 str(out)]) == 0
    asset = bones.load(skel)
    skin = bones.Skin.from_tutorial_mesh(tutorial.read_mesh(mesh, asset.skeleton),
                                         asset.skeleton)
    pose = next(iter(asset.clips.values())).sample(0.5)
    world = bones.fk(asset.skeleton, pose)
    np.testing.assert_allclose(np.load(out), skin.deform(world), atol=1e-12)
    # the first vertex rides the upper bone rigidly: turned by its angle at 0.5 s
    a = pose.rotation[0]
    np.testing.assert_allclose(np.load(out)[0], [20 * np.cos(a) - 3 * np.sin(a),
                                                 20 * np.sin(a) + 3 * np.cos(a)], atol=1e-9)
    assert abs(a) > 0.1
