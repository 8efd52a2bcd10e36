"""Retargeting speed: CMU 01_01 (2,752 frames, 31 joints) onto the Mixamo rig of
test_freebvh.bvh, through T-poses, in frames per second.

Side by side in the same run:
- ``bones.retarget``: the whole call (bone maps, T-poses, the Numba pass over every frame,
  the new clip's tracks);
- the same maths as a per-frame Python loop (NumPy over the bones of a frame, one frame at a
  time), timed on the frame loop alone, its result checked against bones.retarget's.

    BONES_DATA=/work/shared/data python benchmarks/bench_retarget.py [--busy N]
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

import bones
from bones.math import quaternion as quat
from bones.retarget import key_times, map_bones, tpose
from bones.retarget.reference import world_rotations
from bones.retarget.transfer import _pairs, _Reference, body_turn

from common import DATA, busy, busy_from_argv, header, spread, three_runs

#: Frames the per-frame loop runs (its rate is the same for any number; a tenth of the clip
#: keeps the run short).
LOOP_FRAMES = 275


def per_frame_loop(clip: bones.Clip, src: bones.Skeleton, tgt: bones.Skeleton
                   ) -> tuple[Callable[[], None], np.ndarray]:
    """A call running the transfer on the first LOOP_FRAMES frames one at a time in Python,
    and the target's local rotations it fills (LOOP_FRAMES, Jt, 4)."""
    smap, tmap, pairs = _pairs(map_bones(src), map_bones(tgt), None)
    source, target = _Reference(smap, tpose(src, smap)), _Reference(tmap, tpose(tgt, tmap))
    turn = body_turn(source, target)
    gs = world_rotations(src, source.pose.rotation)
    gt = world_rotations(tgt, target.pose.rotation)
    post = {k: quat.multiply(quat.multiply(quat.conjugate(gs[j]), quat.conjugate(turn)), gt[k])
            for k, j in pairs.items()}
    poses = clip.sample(key_times(clip)[:LOOP_FRAMES])
    out = np.empty((poses.shape[0], tgt.n_bones, 4))
    parents = tgt.parents.tolist()

    def run() -> None:
        for f in range(poses.shape[0]):
            ws = world_rotations(src, poses.rotation[f])
            wt = np.empty((tgt.n_bones, 4))
            for k, p in enumerate(parents):
                j = pairs.get(k)
                if j is not None:
                    wt[k] = quat.multiply(quat.multiply(turn, ws[j]), post[k])
                else:
                    wt[k] = target.pose.rotation[k] if p < 0 else quat.multiply(
                        wt[p], target.pose.rotation[k])
                out[f, k] = wt[k] if p < 0 else quat.multiply(quat.conjugate(wt[p]), wt[k])

    return run, out


def main() -> None:
    header("bones.retarget: CMU 01_01 onto the Mixamo rig (test_freebvh.bvh), T-pose reference")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cmu = bones.load(DATA / "bvh" / "01_01.bvh")
        mixamo = bones.load(DATA / "bvh" / "test_freebvh.bvh").skeleton
    src, clip = cmu.skeleton, cmu.clips["01_01"]
    frames = len(key_times(clip))
    ends = sum(name.endswith("_End") for name in src.names)
    print(f"{frames} frames, {src.n_bones - ends} source joints (+{ends} End Sites), "
          f"{mixamo.n_bones} target bones")

    def ours() -> bones.Clip:
        return bones.retarget(clip, src, mixamo, reference="tpose")

    loop, looped = per_frame_loop(clip, src, mixamo)
    result = ours()
    with busy(busy_from_argv()):
        fast = three_runs(ours, repeat=5)
        slow = three_runs(loop, repeat=1, warmup=0)
    got = np.moveaxis(np.stack([t.values for t in result.tracks if t.channel == "rotation"]),
                      0, 1)
    names = [t.bone for t in result.tracks if t.channel == "rotation"]
    got = got[:LOOP_FRAMES]
    want = looped[:, [mixamo.index(n) for n in names]]
    gap = np.max(1.0 - np.abs(np.sum(got * want, axis=-1)))
    print(f"per-frame loop and bones.retarget agree: max 1 - |q·q'| = {gap:.2e}")
    rate_fast = rates(fast, frames)
    rate_slow = rates(slow, LOOP_FRAMES)
    print(f"bones.retarget, whole call, {frames} frames: {spread(fast, 1e3, 'ms')}, "
          f"{spread(rate_fast, 1.0, 'frames/s')}")
    print(f"per-frame Python loop, {LOOP_FRAMES} frames:  {spread(slow, 1e3, 'ms')}, "
          f"{spread(rate_slow, 1.0, 'frames/s')}")
    print(f"speed-up {rate_fast[0] / rate_slow[0]:.0f}x (medians); aim >= 100,000 frames/s")


def rates(runs: tuple[float, float, float], frames: int) -> tuple[float, float, float]:
    """(median, low, high) frames per second of (median, low, high) seconds."""
    med, lo, hi = runs
    return frames / med, frames / hi, frames / lo


if __name__ == "__main__":
    main()
