"""IK solves per second: bones (FABRIK, CCD; one at a time and batched) against ikpy on the
same 6-bone 3D chain and the same position targets, tolerance 1e-4.

    PYTHONPATH=src python benchmarks/bench_ik.py [--targets 10000] [--single 2000] [--ikpy 100]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import bones
from bones.ik import Chain
from bones.math import quaternion

from common import best_time as best

BONES, LENGTH, TOL = 6, 1.0, 1e-4


def _targets(count: int, rng: np.random.Generator, skeleton: bones.Skeleton) -> np.ndarray:
    rest = skeleton.rest_pose()
    rot = quaternion.normalize(rng.normal(size=(count, BONES, 4)))
    goal = bones.Pose(rest.translation, rot, rest.scale, rest.length)
    return bones.tails(bones.fk(skeleton, goal), goal.length)[:, -1]


def _ikpy_chain():
    from ikpy.chain import Chain as IkpyChain
    from ikpy.link import OriginLink, URDFLink

    links = [OriginLink()]
    for i in range(BONES):  # a ball joint as three hinges (z, y, x) on each bone
        for k, axis in enumerate(([0, 0, 1], [0, 1, 0], [1, 0, 0])):
            offset = [LENGTH if (k == 0 and i > 0) else 0.0, 0.0, 0.0]
            links.append(URDFLink(name=f"b{i}{'zyx'[k]}", origin_translation=offset,
                                  origin_orientation=[0, 0, 0], rotation=axis))
    links.append(URDFLink(name="tip", origin_translation=[LENGTH, 0, 0],
                          origin_orientation=[0, 0, 0], rotation=None, joint_type="fixed"))
    return IkpyChain(links, active_links_mask=[False] + [True] * (3 * BONES) + [False])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=10_000)
    ap.add_argument("--single", type=int, default=2_000)
    ap.add_argument("--ikpy", type=int, default=100)
    args = ap.parse_args()
    b = bones.SkeletonBuilder(3)
    prev = None
    for i in range(BONES):
        prev = b.add_bone(f"b{i}", prev, length=LENGTH)
    sk = b.build()
    chain = Chain(sk, "b0", f"b{BONES - 1}")
    rest = sk.rest_pose()
    targets = _targets(args.targets, np.random.default_rng(0), sk)
    print(f"{BONES}-bone 3D chain, {len(targets)} reachable targets, tolerance {TOL}")
    rows = []
    for method in ("fabrik", "ccd"):
        chain.solve(rest, targets[0], method)
        n = min(args.single, len(targets))
        t0 = time.perf_counter()
        for t in targets[:n]:
            chain.solve(rest, t, method, tolerance=TOL)
        single = n / (time.perf_counter() - t0)
        sec = best(lambda m=method: chain.solve(rest, targets, m, tolerance=TOL), repeat=15)
        _, result = chain.solve(rest, targets, method, tolerance=TOL)
        rows.append((method, single, len(targets) / sec, float(np.mean(result.reached))))
    ik = _ikpy_chain()
    n = min(args.ikpy, len(targets))
    t0 = time.perf_counter()
    hits = 0
    for t in targets[:n]:
        angles = ik.inverse_kinematics(t)
        hits += np.linalg.norm(ik.forward_kinematics(angles)[:3, 3] - t) <= TOL
    ikpy_rate = n / (time.perf_counter() - t0)
    print(f"{'solver':<18}{'one at a time /s':>18}{'batched /s':>14}{'reached':>9}")
    for method, single, batch, reached in rows:
        print(f"bones {method:<12}{single:>18,.0f}{batch:>14,.0f}{reached:>9.1%}")
    print(f"{'ikpy':<18}{ikpy_rate:>18,.0f}{'-':>14}{hits / n:>9.1%}")
    for method, single, batch, _ in rows:
        print(f"bones {method} / ikpy: {single / ikpy_rate:,.0f}x one at a time, "
              f"{batch / ikpy_rate:,.0f}x batched")


if __name__ == "__main__":
    main()
