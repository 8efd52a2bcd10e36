"""IK solves per second on limited 3D hinge chains (3 and 6 hinges, ±1.5 rad, axes z and y in
turn): bones' damped least squares (the default method; one at a time and batched), FABRIK and
CCD against ikpy on the same chains and the same in-limit targets (tips of random poses within
the limits, fixed seed), from the same straight start, tolerance 1e-4; the share of targets each
reaches; and the per-call cost of one 6-bone solve through ik.solve (the plain call) and a
prepared ik.Chain, beside the same solve batched and ikpy.

    PYTHONPATH=src python benchmarks/bench_ik.py [--targets 2000] [--single 300] [--ikpy 60]
                                                 [--busy N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bones import ik
from bones.ik.samples import hinge_chain, pose_within_limits, tip_positions

from common import busy, busy_from_argv, header, spread, three_runs

LIMIT, TOL = 1.5, 1e-4
#: The per-call cost asked of one 6-bone ik.solve, microseconds.
TARGET_US = 20.0


def _ikpy_chain(bones: int):
    """The same hinge chain for ikpy, or None (with a message) where ikpy is not installed."""
    try:
        from ikpy.chain import Chain as IkpyChain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        print("ikpy is not installed (pip install ikpy): its column is left out")
        return None
    links = [OriginLink()]
    for i in range(bones):
        links.append(URDFLink(name=f"b{i}", origin_translation=[1.0 if i else 0.0, 0, 0],
                              origin_orientation=[0, 0, 0],
                              rotation=[0, 0, 1] if i % 2 == 0 else [0, 1, 0],
                              bounds=(-LIMIT, LIMIT)))
    links.append(URDFLink(name="tip", origin_translation=[1.0, 0, 0],
                          origin_orientation=[0, 0, 0], joint_type="fixed"))
    return IkpyChain(links, active_links_mask=[False] + [True] * bones + [False])


def _rate(runs: tuple[float, float, float], count: int) -> str:
    """Solves per second of `count` solves timed by three_runs: median (lowest–highest)."""
    med, lo, hi = runs
    return f"{count / med:,.0f} ({count / hi:,.0f}–{count / lo:,.0f})"


def _ikpy_row(chain, targets: np.ndarray) -> tuple[tuple[float, float, float], float]:
    """(three_runs seconds per solve, share reached) of ikpy over `targets`."""
    hits = []

    def run() -> None:
        hits.clear()
        for t in targets:
            angles = chain.inverse_kinematics(t)
            hits.append(np.linalg.norm(chain.forward_kinematics(angles)[:3, 3] - t) <= TOL)

    runs = three_runs(run, repeat=1, warmup=0)
    return tuple(r / len(targets) for r in runs), float(np.mean(hits))


def _chain_rows(n: int, args: argparse.Namespace) -> float | None:
    """Print the table of one chain length; returns ikpy's seconds per solve (None without
    ikpy)."""
    sk = hinge_chain(n, LIMIT)
    chain = ik.Chain(sk, "b0", f"b{n - 1}")
    rest = sk.rest_pose()
    targets = tip_positions(sk, pose_within_limits(sk, args.targets, np.random.default_rng(n)))
    single = targets[: args.single]
    print(f"\n{n} hinges, {len(targets)} in-limit targets (batched), {len(single)} one at a "
          f"time; solves per second, median (range) of three runs")
    print(f"{'solver':<16}{'one at a time /s':>26}{'batched /s':>34}{'reached':>9}")
    rows = {}
    for method in ("dls", "fabrik", "ccd"):
        chain.solve(rest, targets[:2], method, tolerance=TOL)

        def one_by_one(m: str = method) -> None:
            for t in single:
                chain.solve(rest, t, m, tolerance=TOL)

        one = three_runs(one_by_one, repeat=3)
        batched = three_runs(lambda m=method: chain.solve(rest, targets, m, tolerance=TOL),
                             repeat=3)
        _, result = chain.solve(rest, targets, method, tolerance=TOL)
        rows[method] = (len(single) / one[0], len(targets) / batched[0])
        print(f"bones {method:<10}{_rate(one, len(single)):>26}"
              f"{_rate(batched, len(targets)):>34}{np.mean(result.reached):>9.1%}")
    ikc = _ikpy_chain(n)
    if ikc is None:
        return None
    per, reached = _ikpy_row(ikc, targets[: args.ikpy])
    rate = 1.0 / per[0]
    print(f"{'ikpy':<16}{_rate(per, 1):>26}{'-':>34}{reached:>9.1%}   ({args.ikpy} targets)")
    for method, (one, batch) in rows.items():
        print(f"bones {method} / ikpy: {one / rate:,.0f}x one at a time, {batch / rate:,.0f}x "
              "batched")
    return per[0]


def _per_call(args: argparse.Namespace, ikpy_per_solve: float | None) -> None:
    """Microseconds per call of one 6-bone solve toward one reachable target: through ik.solve
    (the plain call, which finds the chain it prepared on its first call), a prepared ik.Chain,
    and the same solve batched 1,000 at once (the kernel's arithmetic per solve, no per-call
    cost), beside one ikpy solve of the same chain and target."""
    sk = hinge_chain(6, LIMIT)
    chain = ik.Chain(sk, "b0", "b5")
    rest = sk.rest_pose()
    target = tip_positions(sk, pose_within_limits(sk, 1, np.random.default_rng(99)))[0]
    _, result = chain.solve(rest, target)
    many = np.array(np.broadcast_to(target, (1000, 3)))
    calls = 2000

    def through_chain() -> None:
        for _ in range(calls):
            chain.solve(rest, target)

    def through_solve() -> None:
        for _ in range(calls):
            ik.solve(sk, rest, "b0", "b5", target)

    plain = three_runs(through_solve, repeat=3)
    prepared = three_runs(through_chain, repeat=3)
    batched = three_runs(lambda: chain.solve(rest, many), repeat=3)
    print(f"\none 6-hinge solve per call ({result.method}, {result.iterations} iterations, "
          f"error {result.error:.1e}), microseconds, median (range) of three runs "
          f"(aim: ik.solve <= {TARGET_US:g} us):")
    print(f"  ik.solve (plain call)    {spread(plain, 1e6 / calls, 'us')}")
    print(f"  ik.Chain.solve           {spread(prepared, 1e6 / calls, 'us')}")
    print(f"  batched, per solve       {spread(batched, 1e6 / len(many), 'us')}")
    plain_us = plain[0] * 1e6 / calls
    print(f"  ik.solve: {plain_us / TARGET_US:.2f}x the {TARGET_US:g} us aim; "
          f"{plain[0] / prepared[0]:.2f}x ik.Chain.solve; "
          f"{plain[0] / calls / (batched[0] / len(many)):.2f}x the batched cost per solve")
    cpu = {name: min(_thread_seconds(call) for _ in range(5)) * 1e6 / calls
           for name, call in (("ik.solve", through_solve), ("ik.Chain.solve", through_chain))}
    print("  the calling thread's CPU time per call, least of five runs (what a loaded "
          "machine's other processes do not add): "
          + ", ".join(f"{name} {us:.4g} us" for name, us in cpu.items()))
    if ikpy_per_solve is not None:
        ikpy = ikpy_per_solve * 1e6
        print(f"  ikpy, per solve of the 6-hinge targets above: {ikpy:,.0f} us "
              f"({ikpy / plain_us:,.0f}x ik.solve, {ikpy * calls / (prepared[0] * 1e6):,.0f}x "
              "ik.Chain.solve)")


def _thread_seconds(call) -> float:
    """Seconds of the calling thread's CPU time that one run of `call` takes."""
    start = time.thread_time()
    call()
    return time.thread_time() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", type=int, default=2000)
    ap.add_argument("--single", type=int, default=300)
    ap.add_argument("--ikpy", type=int, default=60)
    ap.add_argument("--busy", type=int, default=0, help="busy processes beside the run")
    args = ap.parse_args()
    header(__doc__.splitlines()[0])
    start = time.perf_counter()
    ik.solve(hinge_chain(2), hinge_chain(2).rest_pose(), "b0", "b1", (1.0, 1.0, 0.0))
    print(f"kernels ready in {time.perf_counter() - start:.2f} s (compiled or loaded)")
    with busy(busy_from_argv(args.busy)):
        ikpy_per_solve = None
        for n in (3, 6):
            ikpy_per_solve = _chain_rows(n, args)
        _per_call(args, ikpy_per_solve)


if __name__ == "__main__":
    main()
