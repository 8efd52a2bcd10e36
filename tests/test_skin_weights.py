"""Weight tools and bad input: every error names the vertex (or bone) and what was wrong."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import bones
from bones.skin import (
    normalize_weights,
    pad_influences,
    prune_influences,
    sort_influences,
    unnormalized_vertices,
)


def _skin(**changes):
    fields = {"positions": np.zeros((3, 3)), "bone_ids": [[0, 1], [1, -1], [2, 0]],
              "weights": [[0.5, 0.5], [1.0, 0.0], [0.25, 0.75]],
              "inverse_bind": np.tile(np.eye(4), (3, 1, 1))}
    fields.update(changes)
    return bones.Skin(**fields)


def test_normalise_prune_and_report():
    ids = np.array([[0, 1, 2, 3], [4, 2, -1, -1]])
    w = np.array([[0.1, 0.4, 0.2, 0.5], [2.0, 2.0, 0.0, 0.0]])
    assert unnormalized_vertices(w).tolist() == [0, 1]
    n = normalize_weights(w)
    np.testing.assert_allclose(n.sum(axis=1), 1.0)
    np.testing.assert_allclose(n[0], w[0] / 1.2)
    assert unnormalized_vertices(n).size == 0
    pids, pw = prune_influences(ids, w, 2)
    assert pids.tolist() == [[3, 1], [4, 2]]
    np.testing.assert_allclose(pw, [[5 / 9, 4 / 9], [0.5, 0.5]])
    sids, sw = sort_influences(ids, w)
    assert sids[0].tolist() == [3, 1, 2, 0] and sids[1, 2:].tolist() == [-1, -1]
    np.testing.assert_allclose(sw[0], [0.5, 0.4, 0.2, 0.1])


def test_skin_weight_methods_return_new_skins():
    skin = _skin(weights=[[1.0, 3.0], [2.0, 0.0], [0.25, 0.75]])
    assert skin.unnormalized().tolist() == [0, 1]
    assert skin.normalized().unnormalized().size == 0
    pruned = skin.pruned(1)
    assert pruned.bone_ids.tolist() == [[1], [1], [0]]
    np.testing.assert_allclose(pruned.weights, 1.0)
    assert skin.weights[0, 1] == 3.0      # unchanged


def test_sparse_influences_are_padded():
    ids, w = pad_influences([2, 0, 2, 1, 2], [5, 1, 6, 3, 7], [0.2, 1.0, 0.3, 1.0, 0.5], 3)
    assert ids.tolist() == [[1, -1, -1], [3, -1, -1], [5, 6, 7]]
    np.testing.assert_allclose(w[2], [0.2, 0.3, 0.5])
    skin = bones.Skin.from_influences(np.zeros((3, 2)), [2, 0, 2, 1, 2], [5, 1, 6, 3, 7],
                                      [0.2, 1.0, 0.3, 1.0, 0.5], np.tile(np.eye(3), (8, 1, 1)))
    assert skin.n_influences == 3 and skin.used_bones().tolist() == [1, 3, 5, 6, 7]


@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 20), st.integers(1, 6)),
                  elements=st.floats(0.0, 10.0)), st.integers(1, 6))
@settings(max_examples=40)
def test_prune_keeps_the_heaviest_and_renormalises(w, k):
    w[:, 0] += 0.5                       # every vertex has some weight
    ids = np.tile(np.arange(w.shape[1]), (len(w), 1))
    pids, pw = prune_influences(ids, w, k)
    assert pids.shape[1] == min(k, w.shape[1])
    np.testing.assert_allclose(pw.sum(axis=1), 1.0)
    kept = np.take_along_axis(w, pids, axis=1)
    dropped = w.copy()
    np.put_along_axis(dropped, pids, -1.0, axis=1)
    assert np.all(kept.min(axis=1) >= dropped.max(axis=1))


BAD = [
    ({"bone_ids": [[0, 1], [1, -1], [9, 0]]}, r"vertex 2: influence 0 names bone 9"),
    ({"bone_ids": [[0, 1], [-2, -1], [2, 0]]}, r"vertex 1: influence 0 names bone -2"),
    ({"weights": [[0.5, 0.5], [1.0, 0.0], [-0.25, 1.25]]}, r"vertex 2: weight -0.25 .*negative"),
    ({"weights": [[0.5, 0.5], [0.0, 0.0], [0.25, 0.75]]}, r"vertex 1: its weights are all zero"),
    ({"weights": [[0.5, 0.5], [1.0, 0.5], [0.25, 0.75]]}, r"vertex 1: .*padding"),
    ({"weights": [[0.5, np.nan], [1.0, 0.0], [0.25, 0.75]]}, r"vertex 0: weights .* not finite"),
    ({"positions": [[0, 0, 0], [0, np.nan, 0], [0, 0, 0]]}, r"vertex 1: positions .*not finite"),
    ({"inverse_bind": np.array([np.eye(4), np.eye(4), np.diag([1.0, 0, 1, 1])])},
     r"bone 2: inverse bind matrix cannot be inverted .*vertex 2"),
    ({"inverse_bind": np.array([np.eye(4), np.full((4, 4), np.inf), np.eye(4)])},
     r"bone 1: inverse bind matrix is not finite \(it influences vertex 0\)"),
    ({"inverse_bind": np.tile(np.eye(4), (2, 1, 1))}, r"vertex 2: influence 0 names bone 2"),
    ({"normals": np.zeros((2, 3))}, r"normals must have shape \(3, 3\)"),
    ({"triangles": [[0, 1, 3]]}, r"triangle 0: vertex ids \[0, 1, 3\]"),
    ({"weights": [[0.5, 0.5], [1.0, 0.0]]}, r"weights must have the shape of bone_ids"),
]


@pytest.mark.parametrize(("changes", "message"), BAD)
def test_bad_skin_input_is_a_value_error_naming_the_place(changes, message):
    with pytest.raises(ValueError, match=message):
        _skin(**changes)


def test_bad_world_matrices_and_arguments():
    skin = _skin()
    with pytest.raises(ValueError, match=r"world must have shape \(\.\.\., 3, 4, 4\)"):
        skin.deform(np.tile(np.eye(4), (2, 1, 1)))
    world = np.tile(np.eye(4), (3, 1, 1))
    world[1, 0, 0] = np.nan
    with pytest.raises(ValueError, match="bone 1: world matrix is not finite"):
        skin.deform(world)
    with pytest.raises(ValueError, match="method must be one of"):
        skin.deform(np.tile(np.eye(4), (3, 1, 1)), "blend")
    with pytest.raises(ValueError, match="dtype must be float32 or float64"):
        skin.deform(np.tile(np.eye(4), (3, 1, 1)), dtype=np.int32)
    with pytest.raises(ValueError, match="has no normals"):
        skin.deform_normals(np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(ValueError, match="vertex 0: weights sum to 0"):
        normalize_weights([[0.0, 0.0]])
    with pytest.raises(ValueError, match="k must be at least 1"):
        prune_influences([[0]], [[1.0]], 0)


def test_describe_is_one_line():
    line = _skin(name="arm", triangles=[[0, 1, 2]]).describe()
    assert "\n" not in line
    assert line.startswith("arm: 3 vertices, 1 triangles, 3D, up to 2 influences per vertex")
    assert "3 of 3 bones" in line


def test_a_rest_pose_of_zero_scale_cannot_bind():
    sk = bones.Skeleton(["a", "b"], [-1, 0], dim=3, rest_scale=[[1, 1, 1], [1, 0, 1]])
    with pytest.raises(ValueError, match="bone 'b': its rest pose has zero scale"):
        bones.Skin.from_rest(sk, np.zeros((1, 3)), [[0]], [[1.0]])
