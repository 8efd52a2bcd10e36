"""Physics per frame: spring chains and contacts, each beside its NumPy reference in the same
run (microseconds per frame, median and range of three runs).

Springs: 1,000 characters x 10 chains x 8 bones (3D), one 60 Hz frame each call through
``Springs.step`` (a new pose each frame, as a user steps it): the Numba kernel (one pass per
character: the chains' world transforms from the local pose, the step, the output rotations)
against the NumPy reference (``backend = "numpy"``: FK, then the stages one by one), with a
full FK of the same poses beside them for scale.
Contacts: 1,000 kicking characters (the tutorial's human, each at its own
moment of the kick) against 4 colliders: the one-call kernel against the Python rounds
(``solver = "rounds"``) and the measuring kernel against its NumPy reference.

    python benchmarks/bench_physics.py [--busy N]
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

import bones
from bones.physics import Box, Contacts, Plane, Sphere, Springs
from bones.samples import ragdoll_humanoid
from bones.skeleton import SkeletonBuilder

from common import busy, busy_from_argv, header, spread, three_runs

CHARACTERS, CHAINS, CHAIN_BONES = 1000, 10, 8


def hair_skeleton() -> bones.Skeleton:
    """A root with CHAINS chains of CHAIN_BONES joints hanging from it."""
    b = SkeletonBuilder(dim=3)
    b.add_bone("Root")
    for c in range(CHAINS):
        prev = "Root"
        a = 2 * np.pi * c / CHAINS
        for i in range(CHAIN_BONES):
            offset = (0.1 * np.cos(a), 0.0, 0.1 * np.sin(a)) if i == 0 else (0.0, -0.05, 0.0)
            b.add_bone(f"C{c}_{i}", prev, translation=offset)
            prev = f"C{c}_{i}"
        b.add_bone(f"C{c}_end", prev, translation=(0.0, -0.05, 0.0))
    return b.build()


def springs_section() -> None:
    s = hair_skeleton()
    chains = [(f"C{c}_0", f"C{c}_{CHAIN_BONES - 1}", f"C{c}_end") for c in range(CHAINS)]
    phase = np.linspace(0, 2 * np.pi, CHARACTERS)
    rest = s.rest_pose().broadcast_to((CHARACTERS,))
    frames = []
    for f in range(8):
        pose = bones.Pose(rest.translation, rest.rotation, rest.scale, rest.length)
        t = f / 60
        pose.translation[:, 0, 0] = 0.2 * np.sin(3 * t + phase)
        pose.translation[:, 0, 1] = 0.05 * np.sin(7 * t + phase)
        frames.append(pose)

    def make(backend: str) -> Springs:
        sp = Springs(s, chains, stiffness=120.0, damping=5.0, gravity=(0.0, -9.8, 0.0),
                     colliders=[Sphere((0.0, -0.1, 0.0), 0.08)], hit_radius=0.01)
        sp.backend = backend
        sp.step(frames[0], 1 / 60)
        return sp

    counter = {"f": 0}

    def stepper(sp: Springs):
        def call() -> None:
            counter["f"] += 1
            sp.step(frames[counter["f"] % len(frames)], 1 / 60)
        return call

    kernel = make("numba")
    reference = make("numpy")
    fk = three_runs(lambda: bones.fk(s, frames[1]))
    fast = three_runs(stepper(kernel))
    slow = three_runs(stepper(reference), repeat=2, warmup=1)
    particles = CHARACTERS * CHAINS * CHAIN_BONES
    print(f"\nsprings: {CHARACTERS} characters x {CHAINS} chains x {CHAIN_BONES} bones "
          f"({particles} particles), one 60 Hz step per frame")
    print(f"  Numba, one pass    {spread(fast, 1e6, 'us per frame')}   "
          f"({fast[0] / particles * 1e9:.0f} ns per particle)")
    print(f"  NumPy reference    {spread(slow, 1e6, 'us per frame')}")
    print(f"  NumPy / Numba      {slow[0] / fast[0]:.1f}x   (aim: Numba <= 2000 us on 2 cores)")
    print(f"  full FK alone      {spread(fk, 1e6, 'us')}   (for scale: the one pass needs none)")


def kick_clip(s: bones.Skeleton) -> bones.Clip:
    r = s.rest_rotation
    times = np.array([0.0, 0.5, 1.0])
    thigh, shin = s.index("RThigh"), s.index("RShin")
    return bones.Clip("kick", s, [
        bones.Track("RThigh", "angle", times, [r[thigh], np.deg2rad(-35.0), r[thigh]],
                    "linear"),
        bones.Track("RShin", "angle", times, [r[shin], np.deg2rad(2.0), r[shin]], "linear"),
    ], duration=1.0)


def contacts_section() -> None:
    from bones.samples import human_skeleton

    s = human_skeleton()
    clip = kick_clip(s)
    times = np.random.default_rng(0).uniform(0.0, 1.0, CHARACTERS)
    pose = clip.sample(times)
    # a wall the kick reaches, a ball in its way, the floor the feet stand on and a crate
    # beside the other foot
    colliders = [Plane((60.0, 0.0), (-1.0, 0.0), name="wall"),
                 Sphere((35.0, -85.0), 4.0, name="ball"),
                 Plane((0.0, -102.0), (0.0, 1.0), name="floor"),
                 Box((-60.0, -92.0), (8.0, 8.0), 0.1, name="crate")]
    legs = ["RThigh", "RShin", "RFoot", "LThigh", "LShin", "LFoot"]

    def make(solver: str = "auto", backend: str = "auto", away: bool = False) -> Contacts:
        # away: the same colliders moved out of reach (the frame is all measuring)
        placed = [Plane((600.0, 0.0), (-1.0, 0.0))] * len(colliders) if away else colliders
        contacts = Contacts(s, placed, bones=legs)
        contacts.solver, contacts.backend = solver, backend
        contacts.apply(pose)
        return contacts

    kernel, rounds, away = make(), make("rounds"), make(away=True)
    touching = int((kernel.query(pose).distance < 0).any(axis=(1, 2)).sum())
    solved = three_runs(lambda: kernel.apply(pose), repeat=3)
    apart = three_runs(lambda: away.apply(pose), repeat=3)
    before = three_runs(lambda: rounds.apply(pose), repeat=3)
    share = measuring_share(rounds, pose)
    query = three_runs(lambda: kernel.query(pose))
    reference = make(backend="numpy")
    query_np = three_runs(lambda: reference.query(pose))
    print(f"\ncontacts: {CHARACTERS} kicking characters (6 capsules each) against "
          f"{len(colliders)} colliders; {touching} of them penetrate")
    print(f"  apply, one kernel call (measure + chain solves)  {spread(solved, 1e6, 'us')}"
          "   (aim: <= 5000 us per frame)")
    print(f"    the same frame with nothing in reach           {spread(apart, 1e6, 'us')}"
          "   (FK, the walk and the distances alone)")
    print(f"  apply, Python rounds (solver='rounds')           {spread(before, 1e6, 'us')}"
          f"   ({before[0] / solved[0]:.2f}x the kernel call)")
    print(f"    of which measuring (FK + distance kernel)      {100 * share:.0f}%")
    print(f"  measuring alone (query), Numba kernel            {spread(query, 1e6, 'us')}")
    print(f"  measuring alone (query), NumPy reference         {spread(query_np, 1e6, 'us')}"
          f"   ({query_np[0] / query[0]:.1f}x the kernel)")


def measuring_share(contacts: Contacts, pose: bones.Pose, calls: int = 9) -> float:
    """The fraction of the Python rounds' :meth:`Contacts.apply` time spent measuring (FK
    and the distance kernel), over `calls` calls."""
    measure = contacts._measure
    spent = [0.0]

    def timed(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return measure(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - start

    contacts._measure = timed
    try:
        start = time.perf_counter()
        for _ in range(calls):
            contacts.apply(pose)
        total = time.perf_counter() - start
    finally:
        del contacts._measure
    return spent[0] / total


def ragdoll_engine_step(ragdoll: Any) -> Callable[[], None]:
    """One 60 Hz frame of engine steps alone (no pose mapping), as Ragdoll.step takes them."""
    steps = max(1, round(ragdoll.rate / 60))
    h = 1 / 60 / steps
    engine = ragdoll.engine

    def call() -> None:
        for _ in range(steps):
            engine.advance(h)
    return call


def ragdoll_section(name: str, ragdoll: Any) -> None:
    """Bodies stepped per second on one engine, and the pose mapping beside the step."""
    for _ in range(30):  # fall a little: contacts and limits at work
        ragdoll.step(1 / 60)
    bodies = ragdoll.skeleton.n_bones
    steps = max(1, round(ragdoll.rate / 60))
    frame = three_runs(lambda: ragdoll.step(1 / 60))
    engine = three_runs(ragdoll_engine_step(ragdoll))
    mapping = three_runs(ragdoll.pose)
    print(f"\nragdoll on {name}: {bodies} bodies, {steps} engine steps per 60 Hz frame")
    print(f"  Ragdoll.step (engine + checks + pose)  {spread(frame, 1e6, 'us per frame')}")
    print(f"  engine steps alone                     {spread(engine, 1e6, 'us per frame')}")
    print(f"  pose mapping alone (world -> Pose)     {spread(mapping, 1e6, 'us per frame')}"
          f"   ({mapping[0] / engine[0]:.2f}x the engine steps)")
    print(f"  bodies stepped per second              {bodies * steps / engine[0]:,.0f}"
          f" (engine), {bodies * steps / frame[0]:,.0f} (whole step)")


def ragdolls() -> None:
    from bones.physics import Ragdoll
    from bones.samples import human_skeleton

    try:
        human = Ragdoll(human_skeleton(), colliders=[Plane((0.0, -150.0), (0.0, 1.0))],
                        gravity=(0.0, -981.0))
        figure = Ragdoll(ragdoll_humanoid(), radius=0.06,
                         colliders=[Plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))])
    except ImportError as e:
        print(f"\nragdolls skipped: {e}")
        return
    ragdoll_section("pymunk (the 2D human)", human)
    ragdoll_section("MuJoCo (a 3D figure)", figure)


def main() -> None:
    header("bench_physics: springs and contacts per frame")
    with busy(busy_from_argv()):
        springs_section()
        contacts_section()
        ragdolls()


if __name__ == "__main__":
    main()
