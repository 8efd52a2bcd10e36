"""Joint positions to animation: frames per second of bones.from_positions on 10,000 frames x
24 joints (the SMPL skeleton; positions from an FK of a smooth random SMPL motion), beside a
per-frame Python loop of the same maths (per bone: the shortest arc from the previous
frame's rotation, the best twist and the best-fit refinement for the pelvis and spine3,
with bones.math.quaternion on single rotations) in the same run. Also fit_pose (a Pose, no
clip) and the rest-twist mode (frames in parallel). The aim: >= 100,000 frames/s.

    PYTHONPATH=src python benchmarks/bench_fit.py [--frames 10000] [--loop-frames 300]
                                                  [--busy N]
"""

from __future__ import annotations

import argparse

import numpy as np

import bones
from bones.math import quaternion as qn
from bones.retarget import smpl
from bones.retarget.fit import fit_plan, fit_pose, from_positions

from common import busy, busy_from_argv, header, spread, three_runs

AIM = 100_000
FPS = 30.0


def smpl_motion(frames: int, seed: int = 0) -> np.ndarray:
    """Posed joints (frames, 24, 3) of a smooth random SMPL motion (bones.from_smpl + FK)."""
    rng = np.random.default_rng(seed)
    poses = np.cumsum(rng.normal(scale=0.02, size=(frames, 72)), axis=0)
    trans = np.cumsum(rng.normal(scale=0.005, size=(frames, 3)), axis=0)
    clip = bones.from_smpl(poses, trans, fps=FPS)
    world = bones.fk(clip.skeleton, clip.sample(np.arange(frames) / FPS))
    return np.ascontiguousarray(bones.heads(world))


def python_loop(skeleton: bones.Skeleton, positions: np.ndarray) -> np.ndarray:
    """The fit's maths one frame and one bone at a time in Python (twist from the previous
    frame, no limits): local rotations (T, J, 4)."""
    plan = fit_plan(skeleton)
    frames, count = positions.shape[:2]
    out = np.empty((frames, count, 4))
    for t in range(frames):
        world = np.empty((count, 4))
        for j in range(count):
            p = plan.parents[j]
            frame = qn.IDENTITY if p < 0 else world[p]
            ref = out[t - 1, j] if t else skeleton.rest_rotation[j]
            first, end = plan.child_start[j], plan.child_start[j + 1]
            q = ref
            if end > first:
                kids = plan.child_ids[first:end]
                v = qn.rotate_vectors(qn.conjugate(frame), positions[t, kids] - positions[t, j])
                v /= np.linalg.norm(v, axis=-1, keepdims=True)
                a = qn.rotate_vectors(ref, plan.child_offsets[first])
                axis = np.cross(a, v[0])
                q = qn.multiply(_arc(a, v[0], axis), ref)
                if end - first > 1:
                    q = _fit_several(q, plan.child_offsets[first:end], v)
            out[t, j] = q
            world[j] = qn.multiply(frame, q)
    return out


def _arc(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    q = np.array([1.0 + a @ b, *axis])
    return q / np.linalg.norm(q)


def _fit_several(q: np.ndarray, offsets: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The best twist about the first target, then the best-fit refinement (Müller)."""
    d = targets[0]
    a = qn.rotate_vectors(q, offsets)
    across = a - np.outer(a @ d, d)
    angle = np.arctan2(np.sum(np.cross(d, across) * targets), np.sum(across * targets))
    q = qn.multiply(qn.from_axis_angle(d, angle), q)
    for _ in range(64):
        a = qn.rotate_vectors(q, offsets)
        omega = np.cross(a, targets).sum(0) / (abs(np.sum(a * targets)) + 1e-12)
        size = np.linalg.norm(omega)
        if size < 1e-15:
            break
        q = qn.normalize(qn.multiply(qn.from_axis_angle(omega / size, size), q))
    return q


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--loop-frames", type=int, default=300)
    parser.add_argument("--busy", type=int, default=0)
    args = parser.parse_args()
    header(f"from_positions: {args.frames} frames x 24 joints (SMPL skeleton)")
    skeleton = smpl.smpl_skeleton("smpl")
    positions = smpl_motion(args.frames)
    loop_positions = positions[:args.loop_frames]
    with busy(busy_from_argv(args.busy)):
        rows = [
            ("from_positions (Clip), twist=previous", args.frames,
             three_runs(lambda: from_positions(skeleton, positions, FPS), repeat=5)),
            ("from_positions (Clip), twist=rest", args.frames,
             three_runs(lambda: from_positions(skeleton, positions, FPS, twist="rest"),
                        repeat=5)),
            ("fit_pose (Pose), twist=previous", args.frames,
             three_runs(lambda: fit_pose(skeleton, positions), repeat=5)),
            ("per-frame Python loop, same maths", args.loop_frames,
             three_runs(lambda: python_loop(skeleton, loop_positions), repeat=1, warmup=0)),
        ]
    loop_rate = rows[-1][1] / rows[-1][2][0]
    print(f"{'':40s} {'frames/s: median (range)':>34s} {'x loop':>8s}")
    for name, frames, runs in rows:
        med, lo, hi = runs
        rate = f"{frames / med:,.0f} ({frames / hi:,.0f}-{frames / lo:,.0f})"
        print(f"{name:40s} {rate:>34s} {frames / med / loop_rate:8.1f}")
    print(f"seconds per call, from_positions: {spread(rows[0][2], 1e3, 'ms')}")
    best = rows[0][1] / rows[0][2][0]
    print(f"aim >= {AIM:,} frames/s: {'met' if best >= AIM else 'NOT met'} "
          f"({best:,.0f} frames/s, twist=previous)")
    check = fit_pose(skeleton, loop_positions).rotation
    loop = python_loop(skeleton, loop_positions)
    same = np.abs(np.abs(np.sum(check * loop, -1)) - 1).max()
    print(f"loop and kernel agree: max |1 - |q_kernel . q_loop|| = {same:.2e}")


if __name__ == "__main__":
    main()
