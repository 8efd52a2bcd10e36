"""The skeleton: names, ids, tree navigation, validation and the builder."""

from __future__ import annotations

import time

import numpy as np
import pytest

import bones

from conftest import data_file


@pytest.fixture
def human():
    return bones.load(data_file("gpwiki", "humanSkel.txt")).skeleton


def test_navigation_of_the_tutorials_human(human):
    assert human.names[0] == "Root" and human.roots == (0,)
    back = human.index("Back")
    assert human.names_in_tree_order() == human.names  # the file is already in tree order
    assert [human.names[c] for c in human.children("Root")] == ["Head", "Back", "LArm", "RArm"]
    assert [human.names[c] for c in human.children(back)] == ["LLeg", "RLeg"]
    assert human.parent("LLeg2") == human.index("LLeg") and human.parent("Root") is None
    assert [human.names[i] for i in human.subtree("Back")] == ["Back", "LLeg", "LLeg2", "RLeg",
                                                               "RLeg2"]
    assert human.depth("Root") == 0 and human.depth("RLeg2") == 3
    assert human.find("Head") == 1 and human.find("Tail") is None
    assert human.index(3) == 3 and human.index("LLeg") == 3
    assert [human.names[i] for i in human.chain("Root", "LLeg2")] == ["Root", "Back", "LLeg",
                                                                     "LLeg2"]
    assert human.is_ancestor("Back", "RLeg2") and not human.is_ancestor("LArm", "RLeg2")
    assert [list(level) for level in human.levels][:2] == [[0], [1, 2, 7, 9]]
    with pytest.raises(KeyError, match="Tail"):
        human.index("Tail")
    with pytest.raises(KeyError, match="id 99"):
        human.index(99)
    with pytest.raises(ValueError, match="not a descendant"):
        human.chain("LArm", "RLeg2")


def test_several_roots_and_tree_order_differs_from_id_order():
    s = bones.Skeleton(["a", "b", "c", "d", "e"], [-1, -1, 0, 1, 0])
    assert s.roots == (0, 1)
    assert s.tree_order == (0, 2, 4, 1, 3)
    assert s.names_in_tree_order() == ("a", "c", "e", "b", "d")
    assert s.subtree("b") == (1, 3)


def test_the_builder_has_none_of_the_tutorials_limits():
    b = bones.SkeletonBuilder()
    b.add_child(None, 0, 0, 0, 0, 0, "Center")
    long_name = "A" * 64
    b.add_child("Center", 0, 0, 0, 10, 0, long_name)
    for k in range(30):  # more than 8 children, more than 20 bones
        b.add_child("Center", 0, 0, k * 0.2, 10, 0, f"Arm{k}")
    s = b.build()
    assert len(s) == 32 and len(s.children("Center")) == 31 and long_name in s


def test_builder_edits_keep_parent_first_order():
    b = bones.SkeletonBuilder()
    for name, parent in [("r", None), ("a", "r"), ("b", "r"), ("c", "a")]:
        b.add_bone(name, parent, length=1.0)
    b.reparent("a", "b")  # now 'a' (and 'c') hang below 'b', which comes later in insertion
    s = b.build()
    assert all(p < i for i, p in enumerate(s.parents))
    assert s.names_in_tree_order() == ("r", "b", "a", "c")
    b.rename("c", "finger")
    assert b.build().parent("finger") == b.build().index("a")
    assert b.remove("b") == ["a", "b", "finger"]
    assert b.names == ("r",)
    with pytest.raises(ValueError, match="descendant"):
        b2 = bones.SkeletonBuilder.from_skeleton(s)
        b2.reparent("b", "c")


def test_builder_round_trips_a_skeleton(human):
    assert bones.SkeletonBuilder.from_skeleton(human).build() == human


@pytest.mark.parametrize("kwargs,match", [
    ({"names": ["a", "a"], "parents": [-1, 0]}, "duplicate"),
    ({"names": ["a", "b c"], "parents": [-1, 0]}, "white space"),
    ({"names": ["a", "b"], "parents": [1, -1]}, "parents come first"),
    ({"names": ["a"], "parents": [-1], "rest_length": [-1.0]}, "negative"),
    ({"names": ["a"], "parents": [-1], "flags": [4]}, "flags"),
    ({"names": ["a"], "parents": [-1], "min_angle": [1.0], "max_angle": [0.0]}, "min <= max"),
    ({"names": ["a", "b"], "parents": [-1, 0], "min_angle": [0.0, np.nan]},
     "bone 'b': angle limits"),
    ({"names": ["a"], "parents": [-1], "rest_translation": [[np.nan, 0]]}, "not finite"),
    ({"names": ["a"], "parents": [-1], "dim": 3, "rest_rotation": [[2.0, 0, 0, 0]]},
     "unit quaternion"),
])
def test_invalid_skeletons_are_refused_with_the_bone_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bones.Skeleton(**kwargs)


def test_builder_refuses_bad_bones():
    b = bones.SkeletonBuilder()
    b.add_bone("root")
    with pytest.raises(ValueError, match="duplicate"):
        b.add_bone("root")
    with pytest.raises(KeyError, match="no parent bone named 'nope'"):
        b.add_bone("x", "nope")
    with pytest.raises(ValueError, match="negative"):
        b.add_bone("x", "root", length=-2)
    with pytest.raises(ValueError, match="white space"):
        b.add_bone("a b", "root")


def test_skeleton_arrays_are_read_only(human):
    with pytest.raises(ValueError):
        human.rest_length[0] = 5.0


def test_rest_pose_is_a_fresh_copy(human):
    pose = human.rest_pose()
    pose.length[0] = 99.0
    assert human.rest_length[0] == 0.0
    assert human.with_rest(pose).rest_length[0] == 99.0


def test_levels_group_bones_by_depth_in_id_order():
    s = bones.Skeleton(list("abcdefg"), [-1, 0, -1, 1, 0, 2, 3])
    # depths written out: a0 b1 c0 d2 e1 f1 g3
    assert [list(level) for level in s.levels] == [[0, 2], [1, 4, 5], [3], [6]]
    assert bones.Skeleton([], []).levels == ()


def test_unique_names_number_repeats_in_order():
    from bones.skeleton import unique_names

    assert unique_names(["a", "b", "a", "a b", "a", "", " "]) == ["a", "b", "a2", "a_b", "a3",
                                                                  "bone", "bone2"]
    assert unique_names(["a", "a2", "a"]) == ["a", "a2", "a3"]
    assert unique_names(["x", "x"], taken=["x", "x2"]) == ["x3", "x4"]
    names = unique_names(["End"] * 1000)
    assert len(set(names)) == 1000 and names[-1] == "End1000"


def _cpu_seconds(call, repeat=2):
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        call()
        best = min(best, time.process_time() - start)
    return best


def test_a_100000_bone_chain_builds_and_walks_in_linear_time():
    """Building a chain with the builder, its levels, tree order, subtree, ancestors and chain,
    numbering 100,000 repeated names and removing the chain: 5x the bones costs well under the
    25x a quadratic step would (linear is 5x; the bound is loose for a loaded machine)."""
    from bones.skeleton import unique_names

    def work(n):
        b = bones.SkeletonBuilder(2)
        prev = None
        for i in range(n):
            prev = b.add_bone(f"b{i}", prev, length=1.0)
        s = b.build()
        assert len(s.levels) == n and s.tree_order[-1] == n - 1
        assert len(s.subtree(0)) == n and len(s.ancestors(n - 1)) == n - 1
        assert len(s.chain(0, n - 1)) == n
        assert unique_names(["End"] * n)[-1] == f"End{n}"
        assert len(b.remove("b0")) == n

    small = _cpu_seconds(lambda: work(20_000))
    large = _cpu_seconds(lambda: work(100_000), repeat=1)
    assert large / small < 12, f"{large / small:.1f}x the time for 5x the bones"
