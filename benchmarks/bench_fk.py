"""Batched forward kinematics: 10,000 poses of the tutorial's 18-bone human in one call.

Prints nanoseconds per bone-pose for bones.fk (Numba, all cores and one core) next to a plain
NumPy evaluation (one batched matrix product per depth level), with ratios, and the native
reference: ozz-animation's LocalToModelJob, about 11 ns per joint single-threaded C++ on this
kind of machine (a quoted figure, not run here).

    python benchmarks/bench_fk.py
"""

from __future__ import annotations

import warnings

import numba
import numpy as np

import bones
from bones.math import transform

from common import DATA, best_time

OZZ_NS_PER_JOINT = 11.0
POSES = 10_000


def numpy_levels_fk(skeleton: bones.Skeleton, pose: bones.Pose) -> np.ndarray:
    """World matrices by one batched matmul per depth level (no flags: the human has none)."""
    local = transform.compose(pose.translation, pose.rotation, pose.scale)
    world = np.empty_like(local)
    for level in skeleton.levels:
        parents = skeleton.parents[level]
        if parents[0] < 0:
            world[..., level, :, :] = local[..., level, :, :]
            continue
        tip = np.broadcast_to(np.eye(3), local[..., level, :, :].shape).copy()
        tip[..., 0, 2] = pose.length[..., parents]
        frame = world[..., parents, :, :] @ tip
        world[..., level, :, :] = frame @ local[..., level, :, :]
    return world


def main() -> None:
    with warnings.catch_warnings():  # its childCount fields disagree with its depths
        warnings.simplefilter("ignore", bones.FormatWarning)
        skeleton = bones.load(DATA / "gpwiki" / "human18Skel.txt").skeleton
    rng = np.random.default_rng(0)
    pose = skeleton.rest_pose().broadcast_to((POSES,)).replace(
        rotation=skeleton.rest_rotation + rng.uniform(-0.5, 0.5, (POSES, skeleton.n_bones)))
    out = np.empty((POSES, skeleton.n_bones, 3, 3))
    reference = numpy_levels_fk(skeleton, pose)
    np.testing.assert_allclose(bones.fk(skeleton, pose), reference, atol=1e-9)

    count = POSES * skeleton.n_bones
    threads = numba.get_num_threads()
    rows = [(f"bones.fk, Numba, {threads} threads",
             best_time(lambda: bones.fk(skeleton, pose, out=out)))]
    numba.set_num_threads(1)
    rows.append(("bones.fk, Numba, 1 thread", best_time(lambda: bones.fk(skeleton, pose,
                                                                          out=out))))
    numba.set_num_threads(threads)
    rows.append(("NumPy, one matmul per level", best_time(lambda: numpy_levels_fk(skeleton,
                                                                                  pose),
                                                          repeat=3)))
    ours = rows[0][1] / count * 1e9
    print(f"FK of {POSES:,} poses x {skeleton.n_bones} bones ({count:,} bone-poses)")
    print(f"{'method':<34}{'ns/bone-pose':>14}{'vs bones.fk':>14}")
    for name, seconds in rows:
        ns = seconds / count * 1e9
        print(f"{name:<34}{ns:>14.2f}{ns / ours:>13.2f}x")
    print(f"{'ozz-animation C++ (quoted)':<34}{OZZ_NS_PER_JOINT:>14.2f}"
          f"{OZZ_NS_PER_JOINT / ours:>13.2f}x")


if __name__ == "__main__":
    main()
