"""(a) Sampling throughput: 1,000 characters x 20 bones x 4 channels, each character at its own
time, in one call; nanoseconds per bone-sample, side by side with NumPy and SciPy peers.

The native reference (ozz-animation's SamplingJob) is about 20 ns per joint single-threaded
on this kind of machine; the aim is under 50 ns.

    PYTHONPATH=src python benchmarks/bench_anim_sampling.py
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.interpolate import interp1d
from scipy.spatial.transform import Rotation, Slerp

import bones
from _timing import cpu
from bones.anim import Clip, Track
from bones.math import quaternion

from common import best_time as best

CHARACTERS, BONES, KEYS, DURATION = 1000, 20, 30, 2.0


def chain(dim: int) -> bones.Skeleton:
    return bones.Skeleton([f"b{i}" for i in range(BONES)], np.arange(BONES) - 1, dim=dim,
                          rest_length=np.full(BONES, 1.0))


def clip_2d(rng, interpolation: str) -> Clip:
    s = chain(2)
    times = np.linspace(0, DURATION, KEYS)
    tracks = []
    for b in s.names:
        for ch in ("angle", "length", "x", "y"):
            tracks.append(Track(b, ch, times, rng.normal(size=KEYS), interpolation))
    return Clip("walk", s, tracks)


def clip_3d(rng, rotation: str) -> Clip:
    s = chain(3)
    times = np.linspace(0, DURATION, KEYS)
    tracks = []
    for b in s.names:
        q = quaternion.normalize(rng.normal(size=(KEYS, 4)))
        tracks += [Track(b, "rotation", times, q, rotation=rotation),
                   Track(b, "translation", times, rng.normal(size=(KEYS, 3))),
                   Track(b, "scale", times, 1 + 0.1 * rng.normal(size=(KEYS, 3))),
                   Track(b, "length", times, 1 + rng.random(KEYS))]
    return Clip("walk", s, tracks)


def numpy_peer(clip: Clip, t: np.ndarray) -> np.ndarray:
    """One np.interp per track and component (vectorised over characters)."""
    return np.stack([np.interp(t, tr.times, tr.values[:, c])
                     for tr in clip.tracks for c in range(tr.width)], axis=-1)


def scipy_peer_2d(fns, t):
    return [f(t) for f in fns]


def scipy_peer_3d(slerps, fns, t):
    return [s(t) for s in slerps] + [f(t) for f in fns]


def report(label: str, fn, base: float | None = None) -> float:
    """Print wall and CPU time of fn and ns per bone-sample (by wall); return the wall time."""
    wall, used = best(fn), cpu(fn)
    per = 1e9 / (CHARACTERS * BONES)
    ratio = f"  {wall / base:5.2f}x the first" if base else ""
    print(f"  {label:<44} {wall * 1e3:7.3f} ms wall {wall * per:6.1f} ns | cpu "
          f"{used * 1e3:7.3f} ms {used * per:6.1f} ns per bone-sample{ratio}")
    return wall


def bezier_clip(rng) -> Clip:
    return Clip("b", chain(2), [Track(tr.bone, tr.channel, tr.times, tr.values, "bezier",
                                      bezier=[0.25, 0.1, 0.25, 1.0])
                                for tr in clip_2d(rng, "linear").tracks])


def ours(label: str, clip: Clip, t: np.ndarray) -> float:
    """Report Clip.sample (serial kernel + Pose) and the threaded kernel; return the first."""
    zeros = np.zeros(len(t), dtype=np.int64)
    serial = report(f"bones Clip.sample, {label}", lambda: clip.sample(t))
    report("bones kernel, threaded variant",
           lambda: clip.packed.sample_flat(zeros, t, parallel=True), serial)
    return serial


def main() -> None:
    rng = np.random.default_rng(7)
    t = rng.uniform(0, DURATION, CHARACTERS)
    threads = numba.get_num_threads()
    print(f"{CHARACTERS} characters x {BONES} bones x 4 channels, {KEYS} keys per track, "
          f"each character at its own time; wall: best of 7, cpu: process time per call; "
          f"{threads} Numba threads for the threaded variant; a loaded 2-core machine")
    for interp in ("linear", "smooth", "bezier"):
        clip = bezier_clip(rng) if interp == "bezier" else clip_2d(rng, interp)
        print(f"2D, {interp}:")
        base = ours("1 thread", clip, t)
        uneven = Clip("u", clip.skeleton, [
            Track(tr.bone, tr.channel, tr.times + np.r_[0, rng.uniform(0, 1e-3, KEYS - 2), 0],
                  tr.values, interp, bezier=tr.bezier if interp == "bezier" else None)
            for tr in clip.tracks])
        report("bones Clip.sample, uneven keys (bisection)", lambda u=uneven: u.sample(t), base)
        if interp == "linear":
            report("NumPy np.interp per track", lambda c=clip: numpy_peer(c, t), base)
            fns = [interp1d(tr.times, tr.values[:, 0], assume_sorted=True) for tr in clip.tracks]
            report("SciPy interp1d per track", lambda f=fns: scipy_peer_2d(f, t), base)
    clip = clip_3d(rng, "slerp")
    print("3D (rotation, translation, scale, length):")
    base = ours("slerp, 1 thread", clip, t)
    fast = clip_3d(np.random.default_rng(7), "nlerp")
    report("bones Clip.sample, nlerp (as ozz), 1 thread", lambda: fast.sample(t), base)
    slerps = [Slerp(tr.times, Rotation.from_quat(tr.values[:, [1, 2, 3, 0]]))
              for tr in clip.tracks if tr.channel == "rotation"]
    fns = [interp1d(tr.times, tr.values, axis=0, assume_sorted=True)
           for tr in clip.tracks if tr.channel != "rotation"]
    report("SciPy Slerp + interp1d per track", lambda: scipy_peer_3d(slerps, fns, t), base)
    print("reference: ozz-animation SamplingJob ~20 ns/joint single-threaded (native, not run "
          "here); aim < 50 ns")


if __name__ == "__main__":
    main()
