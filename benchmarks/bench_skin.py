"""Skinning speed, side by side in one run: vertices per second and ratios.

V vertices (100,000 by default), 4 influences each, 64 bones, float32, positions only:

- ours: ``Skin.deform`` (Numba kernel, the default), allocating and with ``out=``, LBS and DQS,
  and LBS on one thread (ozz-animation's SIMD job is single-threaded);
- naive NumPy: gather every influence's matrix, then einsum (``bones.skin.reference``);
- PyTorch on the CPU the way smplx does it: dense (V, J) weights times the bone matrices,
  then a batched 4×4 matmul (skipped if torch is missing: ``pip install bones[bench]``);
- Panda3D's CPU vertex animation (``GeomVertexData.animate_vertices`` with a
  TransformBlendTable) (skipped if panda3d is missing);
- the memory-bandwidth bound: a large ``np.copyto`` gives bytes/s; divided by the bytes
  one skinned vertex moves (position 12, ids 4 as uint8, weights 16, result 12) it is the
  most vertices per second any kernel could stream from DRAM.

Every peer (the copy too) is timed in interleaved rounds and the best call is kept, which is
fairest on a shared machine. Then the same for a 1,000,000-vertex mesh (DRAM-resident).

    python benchmarks/bench_skin.py [--vertices 100000] [--rounds 7] [--threads 2]
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable

import numpy as np

from common import best_time

BONES = 64
INFLUENCES = 4
BYTES_PER_VERTEX = 12 + INFLUENCES * 1 + INFLUENCES * 4 + 12


def _data(n_vertices: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    ids = np.argsort(rng.random((n_vertices, BONES)), axis=1)[:, :INFLUENCES]
    w = rng.random((n_vertices, INFLUENCES)).astype(np.float32) + 0.05
    w /= w.sum(axis=1, keepdims=True)
    positions = rng.normal(size=(n_vertices, 3)).astype(np.float32)
    from bones.math import quaternion

    q = quaternion.normalize(rng.normal(size=(BONES, 4)))
    world = np.tile(np.eye(4), (BONES, 1, 1))
    world[:, :3, :3] = quaternion.to_matrix(q)
    world[:, :3, 3] = rng.normal(size=(BONES, 3))
    return positions, ids, w, world.astype(np.float32)


def peers(n_vertices: int) -> dict[str, Callable[[], object]]:
    """The contenders for one mesh size, each a no-argument callable doing one skinning."""
    import bones
    from bones.skin import reference

    positions, ids, w, world = _data(n_vertices)
    skin = bones.Skin(positions, ids, w, np.tile(np.eye(4), (BONES, 1, 1)))
    out = np.empty((n_vertices, 3), dtype=np.float32)
    mats = np.ascontiguousarray(world[None, :, :3, :])
    ids32 = ids.astype(np.int32)
    pos32 = positions
    found: dict[str, Callable[[], object]] = {
        "ours lbs": lambda: skin.deform(world),
        "ours lbs out=": lambda: skin.deform(world, out=out),
        "ours dqs out=": lambda: skin.deform(world, "dqs", out=out),
        "ours lbs out= 1 thread": lambda: _one_thread(lambda: skin.deform(world, out=out)),
        "naive numpy": lambda: reference.lbs(mats, ids32, w, pos32),
    }
    torch_peer = _torch_peer(positions, ids, w, world)
    if torch_peer is not None:
        found["pytorch cpu (smplx)"] = torch_peer
    panda = _panda_peer(positions, ids, w, world) if n_vertices <= 200_000 else None
    if panda is not None:
        found["panda3d cpu"] = panda
    return found


def _one_thread(fn: Callable[[], object]) -> object:
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return fn()
    finally:
        numba.set_num_threads(before)


def _torch_peer(positions, ids, w, world):
    try:
        import torch
    except ImportError:
        print("  (pytorch not installed: skipped)")
        return None
    torch.set_num_threads(int(os.environ.get("BENCH_THREADS", "2")))
    n = len(positions)
    dense = np.zeros((n, BONES), dtype=np.float32)
    np.put_along_axis(dense, ids, w, axis=1)
    weights = torch.from_numpy(dense)[None]                       # (1, V, J) as smplx keeps
    a = torch.from_numpy(np.ascontiguousarray(world))[None]       # (1, J, 4, 4)
    v_homo = torch.cat([torch.from_numpy(positions), torch.ones(n, 1)], dim=1)[None]

    def run():
        with torch.no_grad():
            t = torch.matmul(weights, a.view(1, BONES, 16)).view(1, -1, 4, 4)
            return torch.matmul(t, v_homo.unsqueeze(-1))[:, :, :3, 0]

    return run


def _panda_peer(positions, ids, w, world):
    try:
        from panda3d import core as p3
    except ImportError:
        print("  (panda3d not installed: skipped)")
        return None
    n = len(positions)
    column = p3.GeomVertexArrayFormat()
    column.add_column(p3.InternalName.get_vertex(), 3, p3.Geom.NT_float32, p3.Geom.C_point)
    column.add_column(p3.InternalName.get_transform_blend(), 1, p3.Geom.NT_uint32,
                      p3.Geom.C_index)
    fmt = p3.GeomVertexFormat()
    fmt.add_array(column)
    spec = p3.GeomVertexAnimationSpec()
    spec.set_panda()
    fmt.set_animation(spec)
    fmt = p3.GeomVertexFormat.register_format(fmt)
    vdata = p3.GeomVertexData("skin", fmt, p3.Geom.UH_dynamic)
    joints = [p3.UserVertexTransform(f"j{j}") for j in range(BONES)]
    table = p3.TransformBlendTable()
    for v in range(n):                       # the peer's API has no bulk call for blends
        blend = p3.TransformBlend()
        for k in range(INFLUENCES):
            blend.add_transform(joints[ids[v, k]], float(w[v, k]))
        table.add_blend(blend)
    table.set_rows(p3.SparseArray.lower_on(n))
    vdata.set_transform_blend_table(table)
    vdata.set_num_rows(n)
    rows = np.zeros(n, dtype=[("p", "<f4", 3), ("b", "<u4")])
    rows["p"], rows["b"] = positions, np.arange(n)
    memoryview(vdata.modify_array(0)).cast("B")[:] = rows.tobytes()
    # Panda3D multiplies row vectors: its matrices are our transposes. Two sets of matrices
    # alternate, so every call really recomputes the vertices.
    sets = [[p3.LMatrix4f(*(world[j] + d).T.ravel().tolist()) for j in range(BONES)]
            for d in (0.0, 1e-3 * np.eye(4)[0, None].T * np.array([0, 0, 0, 1]))]
    thread = p3.Thread.get_current_thread()
    calls = [0]

    def run():
        calls[0] += 1
        for joint, m in zip(joints, sets[calls[0] % 2], strict=True):
            joint.set_matrix(m)
        return vdata.animate_vertices(True, thread)

    return run


def memory_bound(n_bytes: int = 256 * 2**20) -> float:
    """Vertices/s a kernel streaming BYTES_PER_VERTEX from DRAM could reach, from a copy."""
    src = np.ones(n_bytes // 4, dtype=np.float32)
    dst = np.empty_like(src)
    seconds = best_time(lambda: np.copyto(dst, src), repeat=5)
    return 2 * n_bytes / seconds / BYTES_PER_VERTEX


def _check(n_vertices: int) -> None:
    """Our kernel agrees with the reference before anything is timed."""
    import bones
    from bones.skin import reference

    positions, ids, w, world = _data(n_vertices)
    skin = bones.Skin(positions, ids, w, np.tile(np.eye(4), (BONES, 1, 1)))
    ref = reference.lbs(np.ascontiguousarray(world[None, :, :3, :]).astype(np.float64),
                        ids, w.astype(np.float64), positions.astype(np.float64))[0]
    err = np.abs(skin.deform(world) - ref).max()
    assert err < 1e-4, err


def measure(n_vertices: int, rounds: int) -> dict[str, float]:
    """Best vertices/s of every peer over interleaved rounds."""
    contenders = peers(n_vertices)
    best = dict.fromkeys(contenders, 0.0)
    best["memory bound (copy)"] = 0.0
    for _ in range(rounds):
        for name, fn in contenders.items():
            best[name] = max(best[name], n_vertices / best_time(fn, repeat=5))
        best["memory bound (copy)"] = max(best["memory bound (copy)"], memory_bound())
    return best


def report(title: str, rates: dict[str, float]) -> None:
    print(f"\n{title}")
    bound = rates.pop("memory bound (copy)")
    ours = rates["ours lbs out="]
    print(f"  {'peer':24s} {'M vertices/s':>13s} {'ours / peer':>12s} {'of memory bound':>16s}")
    for name, rate in sorted(rates.items(), key=lambda kv: -kv[1]):
        print(f"  {name:24s} {rate / 1e6:13.1f} {ours / rate:12.2f} {rate / bound:15.0%}")
    print(f"  {'memory bound (copy)':24s} {bound / 1e6:13.1f} {ours / bound:12.2f}")
    print(f"  dqs cost relative to lbs: {rates['ours lbs out='] / rates['ours dqs out=']:.2f}×")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--large", type=int, default=1_000_000)
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    os.environ["BENCH_THREADS"] = str(args.threads)
    import numba

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    print(f"skinning: {INFLUENCES} influences, {BONES} bones, float32, positions only; "
          f"{numba.get_num_threads()} threads; os load {os.getloadavg()[0]:.2f}")
    _check(10_000)
    report(f"V = {args.vertices:,}", measure(args.vertices, args.rounds))
    report(f"V = {args.large:,} (DRAM-resident)", measure(args.large, max(2, args.rounds // 2)))


if __name__ == "__main__":
    main()
