"""One crowd frame: 1,000 characters, each crossfading two clips at its own times and weight,
sampled + blended + forward kinematics; milliseconds per frame (60 Hz is 16.7 ms), side by
side with a NumPy pipeline (np.interp per track, the same blend and FK kernels) and a
per-character Mixer loop. Each figure is the median (lowest-highest) of three runs of
best-of-7.

    PYTHONPATH=src python benchmarks/bench_anim_crowd.py [--busy 2]
"""

from __future__ import annotations

import os

import numba
import numpy as np

import bones
from bones.anim import Clip, ClipBank, Mixer, Track
from bones.anim.blend import blend_flat, blend_many_flat
from bones.anim.packed import field_offsets, unflatten
from bones.math import quaternion
from bones.samples import human_skeleton

from common import busy, busy_from_argv, header, spread, three_runs

CHARACTERS = 1000


def cycles_2d(skel: bones.Skeleton) -> list[Clip]:
    clips = []
    for name, period, amp in (("walk", 1.2, 0.4), ("run", 0.7, 0.9)):
        times = np.linspace(0, period, 13)
        tracks = []
        for j, b in enumerate(skel.names):
            vals = skel.rest_rotation[j] + amp * np.sin(2 * np.pi * times / period + j)
            vals[-1] = vals[0]
            tracks.append(Track(b, "angle", times, vals, "smooth"))
        tracks.append(Track(skel.names[0], "translation", times,
                            np.column_stack([times * 3, np.sin(times * 9)])))
        clips.append(Clip(name, skel, tracks, wrap="loop"))
    return clips


def chain_3d(joints: int = 24) -> bones.Skeleton:
    return bones.Skeleton([f"j{i}" for i in range(joints)], np.arange(joints) - 1, dim=3,
                          rest_translation=np.tile([0.0, 0.1, 0.0], (joints, 1)))


def cycles_3d(skel: bones.Skeleton, rng, rotation: str = "nlerp") -> list[Clip]:
    clips = []
    for name, period in (("walk", 1.2), ("run", 0.7)):
        times = np.linspace(0, period, 31)
        tracks = []
        for b in skel.names:
            q = quaternion.from_axis_angle(rng.normal(size=3),
                                           0.3 * np.sin(2 * np.pi * times / period))
            tracks += [Track(b, "rotation", times, q, rotation=rotation),
                       Track(b, "translation", times, 0.1 + 0.01 * rng.normal(size=(31, 3)))]
        clips.append(Clip(name, skel, tracks, wrap="loop"))
    return clips


def crowd_frame(bank: ClipBank, times: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """ClipBank.blend, then bones.fk: two public calls."""
    pose = bank.blend(np.array([[0, 1]]), times, np.stack([1 - alpha, alpha], axis=1))
    return bones.fk(bank.skeleton, pose)


def fused_frame(bank: ClipBank, times: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """ClipBank.world: sample, blend and FK in one kernel call."""
    return bank.world(np.array([[0, 1]]), times, np.stack([1 - alpha, alpha], axis=1))[1]


def numpy_frame(bank: ClipBank, times: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The same frame with np.interp per track (linear, no Numba in the sampling)."""
    s = bank.skeleton
    rows = np.broadcast_to(bank.packed.rest, (2, len(alpha), bank.packed.rest.shape[0])).copy()
    for k, clip in enumerate(bank.clips):
        local = np.mod(times[:, k], clip.duration)
        pk = clip.packed
        for tr, tgt in zip(clip.tracks, pk.target, strict=True):
            for c in range(tr.width):
                rows[k, :, tgt + c] = np.interp(local, tr.times, tr.eval_values[:, c])
    if s.dim == 3:
        off = field_offsets(s)
        r0, r1 = off["rotation"], off["scale"]
        for k in range(2):
            q = rows[k, :, r0:r1].reshape(len(alpha), -1, 4)
            rows[k, :, r0:r1] = (q / np.linalg.norm(q, axis=-1, keepdims=True)).reshape(
                len(alpha), -1)
    mixed = blend_flat(s, rows[0], rows[1], alpha[:, None])
    return bones.fk(s, unflatten(s, mixed))


def mixer_frames(mixers: list[Mixer]) -> list[np.ndarray]:
    out = []
    for m in mixers:
        m.update(1 / 60)
        out.append(bones.fk(m.skeleton, m.pose()))
    return out


def run(label: str, clips: list[Clip], rng) -> None:
    bank = ClipBank(clips)
    skel = bank.skeleton
    times = rng.uniform(0, 2, (CHARACTERS, 2))
    alpha = rng.uniform(0, 1, CHARACTERS)
    print(f"{label}: {CHARACTERS} characters x {skel.n_bones} bones, {len(clips[0].tracks)} "
          "tracks per clip, crossfading 2 clips, ms per frame:")
    fused = three_runs(lambda: fused_frame(bank, times, alpha))
    rows = [("bones ClipBank.world (one call)", fused),
            ("bones ClipBank.blend + bones.fk", three_runs(
                lambda: crowd_frame(bank, times, alpha))),
            ("NumPy np.interp per track + blend + fk", three_runs(
                lambda: numpy_frame(bank, times, alpha)))]
    sampled = bank.sample_flat(np.array([[0, 1]]), times)
    weights = np.stack([1 - alpha, alpha], axis=1)
    mixed = unflatten(skel, blend_many_flat(skel, sampled, weights))
    parts = {"sample 2 x 1000": three_runs(lambda: bank.sample_flat(np.array([[0, 1]]), times)),
             "blend (rows)": three_runs(lambda: blend_many_flat(skel, sampled, weights)),
             "fk": three_runs(lambda: bones.fk(skel, mixed))}
    few = 50
    mixers = []
    for n in range(few):
        m = Mixer(skel, clips)
        m.play("walk", start=times[n, 0])
        m.update(0.5)
        m.play("run", mix=1.0, start=times[n, 1])
        mixers.append(m)
    loop = three_runs(lambda: mixer_frames(mixers), repeat=3)
    rows.append((f"a Mixer per character (x{CHARACTERS // few} of {few})",
                 tuple(v * CHARACTERS / few for v in loop)))
    for name, runs in rows:
        ratio = f"  {runs[0] / fused[0]:6.2f}x ClipBank.world" if runs is not fused else \
            f"  ({runs[0] * 60 * 100:4.1f}% of a 60 Hz frame)"
        print(f"  {name:<44} {spread(runs, 1e3, 'ms')}{ratio}")
    print("    the separate steps: " + ", ".join(f"{k} {spread(v, 1e3, 'ms')}"
                                               for k, v in parts.items()))


def main() -> None:
    header("bones crowd frame: sample + blend + FK of 1,000 characters")
    rng = np.random.default_rng(11)
    threads = int(os.environ.get("BONES_BENCH_THREADS", "1"))
    numba.set_num_threads(threads)
    print(f"Numba threads: {threads} (set BONES_BENCH_THREADS to change)")
    with busy(busy_from_argv()):
        skel = human_skeleton()
        run("2D human", cycles_2d(skel), rng)
        skel3 = chain_3d()
        run("3D chain, nlerp rotations (as ozz samples)", cycles_3d(skel3, rng), rng)
        run("3D chain, slerp rotations", cycles_3d(skel3, rng, "slerp"), rng)


if __name__ == "__main__":
    main()
