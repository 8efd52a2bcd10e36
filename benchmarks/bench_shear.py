"""2D shear and inherit modes: what they cost in FK and sampling, and what plain skeletons pay.

Times, in one run, on a 30-bone 2D chain-and-branch skeleton (median and range of three runs):

- ``bones.fk`` of (10,000, 30) poses: plain (no shear, INHERIT_ALL), with shear, and with
  every bone in a mixed inherit mode;
- ``clip.sample`` of a 2 s clip keying every bone's angle and translation at 10,000 times,
  plain and with a shear track per bone.

``--against SRC`` runs the plain rows again with another copy of bones' sources (say the
commit before shear existed: ``git archive <commit> src | tar -x -C /tmp/base``) in
subprocesses interleaved with this tree's, and prints their ratio.

    python benchmarks/bench_shear.py
    python benchmarks/bench_shear.py --against /tmp/base/src
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from common import busy, busy_from_argv, header, spread, three_runs

BONES, POSES, TIMES = 30, 10_000, 10_000


def _skeleton(bones_mod, inherit: bool, shear: bool):
    rng = np.random.default_rng(0)
    parents = [-1] + [max(0, i - 1 - (i % 5 == 0) * 3) for i in range(1, BONES)]
    kw = {}
    if inherit:
        kw["inherit"] = rng.choice([15, 1, 5, 11, 3, 13], BONES)
    if shear:
        kw["rest_shear"] = rng.uniform(-0.3, 0.3, (BONES, 2))
    return bones_mod.Skeleton([f"b{i}" for i in range(BONES)], parents,
                              rest_translation=rng.normal(size=(BONES, 2)),
                              rest_rotation=rng.uniform(-1, 1, BONES),
                              rest_length=rng.uniform(0.5, 1.5, BONES), **kw)


def _poses(bones_mod, skeleton, shear: bool):
    rng = np.random.default_rng(1)
    kw = {"shear": rng.uniform(-0.3, 0.3, (POSES, BONES, 2))} if shear else {}
    return bones_mod.Pose(rng.normal(size=(POSES, BONES, 2)),
                          rng.uniform(-3, 3, (POSES, BONES)),
                          rng.uniform(0.5, 1.5, (POSES, BONES, 2)),
                          rng.uniform(0.5, 1.5, (POSES, BONES)), **kw)


def _clip(bones_mod, skeleton, shear: bool):
    times = np.linspace(0, 2, 9)
    rng = np.random.default_rng(2)
    tracks = []
    for name in skeleton.names:
        tracks.append(bones_mod.Track(name, "angle", times, rng.uniform(-1, 1, 9)))
        tracks.append(bones_mod.Track(name, "translation", times, rng.normal(size=(9, 2))))
        if shear:
            tracks.append(bones_mod.Track(name, "shear", times, rng.uniform(-.3, .3, (9, 2))))
    return bones_mod.Clip("c", skeleton, tracks)


def measure(rows: tuple[str, ...]) -> dict[str, tuple[float, float, float]]:
    """Seconds (median, low, high) of each named row."""
    import bones as bones_mod

    out = {}
    t = np.linspace(0, 2, TIMES)
    for row in rows:
        sheared, mixed = "shear" in row, "inherit" in row
        sk = _skeleton(bones_mod, mixed, sheared)
        if row.startswith("fk"):
            pose = _poses(bones_mod, sk, sheared)
            target = np.empty((POSES, BONES, 3, 3))
            out[row] = three_runs(lambda sk=sk, pose=pose, target=target:
                                  bones_mod.fk(sk, pose, out=target))
        else:
            clip = _clip(bones_mod, sk, sheared)
            out[row] = three_runs(lambda clip=clip: clip.sample(t))
    return out


ROWS = ("fk plain", "fk shear", "fk inherit", "fk shear inherit", "sample plain",
        "sample shear")
PLAIN_ROWS = ("fk plain", "sample plain")


def _in_subprocess(src: str) -> dict[str, list[float]]:
    code = ("import json, sys; sys.path.insert(0, 'benchmarks'); import bench_shear as b; "
            "print(json.dumps(b.measure(b.PLAIN_ROWS)))")
    env = {**os.environ, "PYTHONPATH": src}
    done = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    args = sys.argv[1:]
    against = args[args.index("--against") + 1] if "--against" in args else None
    header(f"2D shear and inherit: fk of ({POSES}, {BONES}) poses, clip.sample at "
           f"{TIMES} times")
    with busy(busy_from_argv()):
        here = measure(ROWS)
        for row in ROWS:
            base = here["fk plain" if row.startswith("fk") else "sample plain"][0]
            print(f"  {row:<18} {spread(here[row], 1e3, 'ms')}   "
                  f"x{here[row][0] / base:.2f} of plain")
        if against is None:
            return
        mine_src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
        runs: dict[str, dict[str, list[float]]] = {"this tree": {}, "against": {}}
        for _ in range(3):   # interleaved, so load changes hit both alike
            for label, src in (("this tree", mine_src), ("against", against)):
                for row, value in _in_subprocess(src).items():
                    runs[label].setdefault(row, []).append(value[0])
        print(f"  plain rows, this tree against {against} (medians of 3 interleaved runs):")
        for row in PLAIN_ROWS:
            a = float(np.median(runs["this tree"][row]))
            b = float(np.median(runs["against"][row]))
            print(f"  {row:<18} {a * 1e3:8.2f} ms vs {b * 1e3:8.2f} ms   x{a / b:.3f}")


if __name__ == "__main__":
    main()
