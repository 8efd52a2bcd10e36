"""Forward kinematics through the public surface, side by side, at 1 to 10,000 poses.

Skeletons: CesiumMan and Fox (glTF), 01_01 (BVH, CMU) in 3D, the tutorial's 18-bone human in
2D; poses sampled from each file's first clip (the human's are random angles). For each
count of poses it prints nanoseconds per joint-pose (median and range of three runs) of:

- ``bones.fk``: the public function (checks, then NumPy for a handful of poses while Numba is
  not loaded, else the Numba kernel on the threads ``bones._threads`` picks);
- ``FK(skeleton)``: the prepared object for a fixed batch shape (buffers kept, no checks);
- the serial kernel and the parallel kernel forced onto every usable core;
- NumPy, one batched matrix product per depth level (``bones.pose.fk_numpy``), the peer;

with each row's ratio to ``bones.fk``, and ozz-animation's LocalToModelJob, about 11 ns per
joint single-threaded C++ on this kind of machine, as the quoted anchor (not run here).

    python benchmarks/bench_fk.py            # quiet machine
    python benchmarks/bench_fk.py --busy 2   # beside two processes that each keep a core busy
"""

from __future__ import annotations

import warnings

import numpy as np

import bones
from bones import _threads
from bones.pose import FK, _kernels, fk_numpy

from common import DATA, busy, busy_from_argv, header, spread, three_runs

OZZ_NS_PER_JOINT = 11.0
COUNTS = (1, 10, 100, 1_000, 10_000)


def _skeletons() -> dict[str, tuple[bones.Skeleton, object]]:
    """name -> (skeleton, a function of n giving a batch of n poses)."""
    found = {}
    for name, path in (("CesiumMan", DATA / "gltf" / "CesiumMan.glb"),
                       ("Fox", DATA / "gltf" / "Fox.glb"),
                       ("01_01", DATA / "bvh" / "01_01.bvh")):
        if not path.exists():
            print(f"  ({path} missing: skipped)")
            continue
        asset = bones.load(path)
        clip = next(iter(asset.clips.values()))

        def poses(n, clip=clip):
            return clip.sample(np.random.default_rng(n).uniform(0, clip.duration, n))

        found[name] = (asset.skeleton, poses)
    path = DATA / "gpwiki" / "human18Skel.txt"
    if path.exists():
        with warnings.catch_warnings():   # its childCount fields disagree with its depths
            warnings.simplefilter("ignore", bones.FormatWarning)
            human = bones.load(path).skeleton

        def random_angles(n, sk=human):
            rng = np.random.default_rng(n)
            return sk.rest_pose().broadcast_to((n,)).replace(
                rotation=sk.rest_rotation + rng.uniform(-0.5, 0.5, (n, sk.n_bones)))

        found["human18 (2D)"] = (human, random_angles)
    return found


def _kernel(skeleton: bones.Skeleton, pose: bones.Pose, variant: str):
    """A call of one kernel variant on prepared flat arrays."""
    import sys

    fk_module = sys.modules["bones.pose.fk"]
    n = pose.shape[0]
    args = fk_module._kernel_args(skeleton, pose, n)
    out = np.empty((n, skeleton.n_bones, skeleton.dim + 1, skeleton.dim + 1))
    pair = _kernels.FK2D if skeleton.dim == 2 else _kernels.FK3D
    if variant == "serial":
        return lambda: pair.serial(*args, out)
    cores = _threads.usable_cores()
    return lambda: _threads.run_parallel(pair.parallel, cores, *args, out, chunk=pair.chunk)


def measure(skeleton: bones.Skeleton, pose: bones.Pose) -> dict[str, tuple[float, ...]]:
    n = pose.shape[0]
    prepared = FK(skeleton, (n,))
    out = np.empty((n, skeleton.n_bones, skeleton.dim + 1, skeleton.dim + 1))
    rows = {
        "bones.fk(out=)": lambda: bones.fk(skeleton, pose, out=out),
        "FK(skeleton) prepared": lambda: prepared(pose),
        "kernel, serial": _kernel(skeleton, pose, "serial"),
        f"kernel, {_threads.usable_cores()} threads": _kernel(skeleton, pose, "parallel"),
        "NumPy per level": lambda: fk_numpy(skeleton, pose),
    }
    np.testing.assert_allclose(bones.fk(skeleton, pose), fk_numpy(skeleton, pose),
                               atol=1e-9 * max(1.0, float(np.abs(prepared(pose)).max())))
    repeat = 7 if n <= 1000 else 3
    return {name: three_runs(call, repeat=repeat) for name, call in rows.items()}


def report(name: str, skeleton: bones.Skeleton, make_poses) -> None:
    print(f"\n{name}: {skeleton.n_bones} joints, {skeleton.dim}D")
    print(f"  {'poses':>6}  {'method':<24}{'ns/joint-pose (range)':>30}{'vs bones.fk':>13}"
          f"{'vs ozz':>9}")
    for n in COUNTS:
        pose = make_poses(n)
        times = measure(skeleton, pose)
        per = n * skeleton.n_bones
        ours = times["bones.fk(out=)"][0]
        for method, runs in times.items():
            print(f"  {n:>6}  {method:<24}{spread(runs, 1e9 / per):>30}"
                  f"{runs[0] / ours:>12.2f}x{runs[0] / per * 1e9 / OZZ_NS_PER_JOINT:>8.1f}x")


def main() -> None:
    header("Forward kinematics: ns per joint-pose, bones.fk against the prepared FK, the "
           "serial and parallel kernels and NumPy")
    n_busy = busy_from_argv()
    print(f"busy processes beside the run: {n_busy}; usable cores "
          f"{_threads.usable_cores()}, free now {_threads.free_cores()}")
    print(f"ozz-animation LocalToModelJob (quoted): {OZZ_NS_PER_JOINT:.0f} ns/joint, one core")
    skeletons = _skeletons()
    with busy(n_busy):
        for name, (skeleton, make_poses) in skeletons.items():
            report(name, skeleton, make_poses)


if __name__ == "__main__":
    main()
