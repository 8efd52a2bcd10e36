"""Sampling and FK: 3D clips of real files (CesiumMan, Fox, CMU 01_01) through
``clip.sample(times)`` at 1 to 10,000 sorted times, nanoseconds per joint, slerp and nlerp
rotations, beside SciPy's Slerp and np.interp per track in the same run, and ``bones.fk`` of
those poses beside a NumPy FK (SciPy rotation matrices, one batched matmul per joint); 2D
curves (linear, smooth, Bézier) on a synthetic 20-bone clip; and one character at one time,
the game loop's case: a prepared ``Sampler`` (sample, sample + FK) and the ``Mixer``'s
update + pose, per call, beside the public ``clip.sample(t)`` + ``bones.fk``.

Every figure is the median (lowest-highest) of three runs of best-of-7. ozz-animation's
quoted anchors (native C++, not run here): sampling about 20 ns per joint, local-to-model
about 11 ns per joint, on one core of this kind of machine.

    PYTHONPATH=src python benchmarks/bench_anim_sampling.py [--busy 2]
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

import bones
from bones.anim import Clip, Mixer, Track

from common import DATA, busy, busy_from_argv, header, spread, three_runs

FILES = (("gltf", "CesiumMan.glb", None), ("gltf", "Fox.glb", "Walk"), ("bvh", "01_01.bvh", None))
COUNTS = (1, 10, 100, 1_000, 10_000)
BONES2D, KEYS2D = 20, 30


def with_rotation(clip: Clip, mode: str) -> Clip:
    """The clip with every rotation track interpolating by `mode`."""
    return Clip(clip.name, clip.skeleton, [
        Track(t.bone, t.channel, t.times, t.values, list(t.interpolation) or "linear",
              bezier=t.bezier, in_tangents=t.in_tangents, out_tangents=t.out_tangents,
              rotation=mode) if t.is_quaternion else t for t in clip.tracks],
        duration=clip.duration, wrap=clip.wrap)


def peers(clip: Clip):
    """SciPy Slerp per rotation track and np.interp per component of the others."""
    slerps = [Slerp(t.times, Rotation.from_quat(t.eval_values[:, [1, 2, 3, 0]]))
              if t.key_count > 1 else None for t in clip.tracks if t.is_quaternion]
    others = [t for t in clip.tracks if not t.is_quaternion]

    def scipy_peer(times: np.ndarray) -> list:
        local = np.clip(times, 0.0, clip.duration)
        out = [s(np.clip(local, s.times[0], s.times[-1])).as_quat() for s in slerps if s]
        out += [np.interp(local, t.times, t.values[:, c]) for t in others
                for c in range(t.width)]
        return out

    return scipy_peer


def numpy_fk(skeleton: bones.Skeleton, pose: bones.Pose) -> np.ndarray:
    """World matrices (N, J, 4, 4) of a batched 3D pose: local TRS matrices from SciPy's
    rotation matrices, then one batched matmul per joint in parent-first order (bone lengths
    along the parent's x axis, as the glTF and BVH joints here have length 0)."""
    n, j = pose.shape[0], skeleton.n_bones
    local = np.zeros((n, j, 4, 4))
    rot = Rotation.from_quat(pose.rotation.reshape(-1, 4)[:, [1, 2, 3, 0]]).as_matrix()
    local[:, :, :3, :3] = rot.reshape(n, j, 3, 3) * pose.scale[:, :, None, :]
    local[:, :, :3, 3] = pose.translation
    local[:, :, 3, 3] = 1.0
    world = np.empty_like(local)
    for b, parent in enumerate(skeleton.parents):
        world[:, b] = local[:, b] if parent < 0 else world[:, parent] @ local[:, b]
    return world


def report(label: str, runs: tuple[float, float, float], per: float, base: float | None,
           versus: str = "bones slerp") -> None:
    ratio = f"  {runs[0] / base:6.2f}x {versus}" if base else ""
    print(f"    {label:<34} {spread(runs, 1e9 / per, 'ns/joint')}{ratio}")


def kernel_alone(clip: Clip, times: np.ndarray):
    """The sampling kernel of ``clip.sample(times)`` on buffers made once (its output
    buffer, local times, clip ids, fill plan): what the public call adds is the rest."""
    from bones.anim.clip import local_time
    from bones.anim.packed import kernels
    pk = clip.packed
    local = local_time(times, clip.duration, clip.wrap)
    ids = np.zeros(len(times), dtype=np.int64)
    out = np.empty(pk.pose_size(len(times)))
    tbase, tstride = pk.pose_targets(len(times))
    fill = pk.pose_fill
    cursor = pk.new_cursor()
    sample = kernels().sample
    return lambda: sample(ids, local, pk.ints, pk.floats, tbase, tstride, fill, cursor, out)


def sampling_3d() -> None:
    print("3D clip.sample(times) at sorted times, ns per joint (times x joints):")
    rng = np.random.default_rng(1)
    for folder, name, clip_name in FILES:
        asset = bones.load(DATA / folder / name)
        clip = asset.clips[clip_name] if clip_name else next(iter(asset.clips.values()))
        joints = asset.skeleton.n_bones
        nlerp = with_rotation(clip, "nlerp")
        peer = peers(clip)
        print(f"  {name} '{clip.name}': {joints} joints, {len(clip.tracks)} tracks, "
              f"{clip.key_count} keys")
        for n in COUNTS:
            t = np.sort(rng.uniform(0, clip.duration, n))
            print(f"   {n} time(s):")
            ours = three_runs(lambda c=clip, t=t: c.sample(t))
            report("bones slerp (default)", ours, n * joints, None)
            if n >= 1000:
                report("  its kernel alone, kept buffers", three_runs(kernel_alone(clip, t)),
                       n * joints, ours[0])
            report("bones nlerp", three_runs(lambda c=nlerp, t=t: c.sample(t)), n * joints,
                   ours[0])
            report("SciPy Slerp + np.interp per track", three_runs(lambda t=t, p=peer: p(t)),
                   n * joints, ours[0])
            pose = clip.sample(t)
            skel = asset.skeleton
            fk = three_runs(lambda p=pose, s=skel: bones.fk(s, p))
            report("bones.fk of the poses", fk, n * joints, None)
            report("NumPy FK (SciPy matrices, matmul)", three_runs(
                lambda p=pose, s=skel: numpy_fk(s, p)), n * joints, fk[0], "bones.fk")


def clip_2d(rng: np.random.Generator, interpolation: str) -> Clip:
    s = bones.Skeleton([f"b{i}" for i in range(BONES2D)], np.arange(BONES2D) - 1, dim=2,
                       rest_length=np.full(BONES2D, 1.0))
    times = np.linspace(0, 2.0, KEYS2D)
    bez = {"bezier": [0.25, 0.1, 0.25, 1.0]} if interpolation == "bezier" else {}
    return Clip("c", s, [Track(b, ch, times, rng.normal(size=KEYS2D), interpolation, **bez)
                         for b in s.names for ch in ("angle", "length", "x", "y")])


def sampling_2d() -> None:
    print(f"2D clip.sample at 1,000 random times, {BONES2D} bones x 4 channels, "
          f"{KEYS2D} keys, ns per joint:")
    rng = np.random.default_rng(2)
    t = rng.uniform(0, 2.0, 1000)
    for interpolation in ("linear", "smooth", "bezier"):
        clip = clip_2d(rng, interpolation)
        ours = three_runs(lambda c=clip: c.sample(t))
        report(f"bones {interpolation}", ours, 1000 * BONES2D, None)
        if interpolation == "bezier":
            mixed = Clip("m", clip.skeleton, [
                Track(tr.bone, tr.channel, tr.times, tr.values, "bezier",
                      bezier=rng.uniform(0, 1, (KEYS2D - 1, 4))) for tr in clip.tracks])
            report("bones bezier, a curve per track", three_runs(lambda c=mixed: c.sample(t)),
                   1000 * BONES2D, ours[0], "bones bezier")
        if interpolation == "linear":
            def interp(c: Clip = clip) -> list:
                return [np.interp(t, tr.times, tr.values[:, 0]) for tr in c.tracks]
            report("np.interp per track", three_runs(interp), 1000 * BONES2D, ours[0],
                   "bones linear")


def one_character() -> None:
    print("One character at one time, µs per call (times moving forward at 60 Hz):")
    asset = bones.load(DATA / "gltf" / "Fox.glb")
    skel, clip = asset.skeleton, asset.clips["Walk"]
    sampler = clip.sampler(wrap="loop")
    clock = iter(np.arange(10**8) / 60.0)
    rows = {
        "Sampler.sample(t)": lambda: sampler.sample(next(clock)),
        "Sampler.world(t): sample + FK": lambda: sampler.world(next(clock)),
        "clip.sample(t) + bones.fk": lambda: bones.fk(skel, clip.sample(next(clock))),
    }
    mixer = Mixer(skel, asset.clips)
    mixer.play("Walk", loop=True)
    fading = Mixer(skel, asset.clips)
    fading.play("Walk", loop=True)
    fading.play("Run", loop=True, mix=1e9)

    def step(m: Mixer) -> object:
        m.update(1 / 60)
        return m.pose()

    rows["Mixer update + pose, one clip"] = lambda: step(mixer)
    rows["Mixer update + pose, crossfading"] = lambda: step(fading)
    print(f"  Fox 'Walk', {skel.n_bones} joints:")
    base = None
    for label, call in rows.items():
        runs = three_runs(lambda c=call: [c() for _ in range(100)])
        ratio = f"  {runs[0] / base:6.2f}x Sampler.world" if base else ""
        print(f"    {label:<34} {spread(runs, 1e6 / 100, 'µs')}{ratio}")
        if label.startswith("Sampler.world"):
            base = runs[0]


def main() -> None:
    header("bones sampling: 3D real clips, 2D curves, one character per call")
    with busy(busy_from_argv()):
        bones.load(DATA / "gltf" / "Fox.glb").clips["Walk"].sampler().world(0.0)  # kernels
        sampling_3d()
        sampling_2d()
        one_character()
    print("anchors (ozz-animation, native, quoted, not run here): sampling ~20 ns/joint, "
          "local-to-model ~11 ns/joint, one core")


if __name__ == "__main__":
    main()
