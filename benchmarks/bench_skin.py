"""Skinning speed, side by side in one run: vertices per second and ratios.

V vertices (100,000 and 1,000,000 by default), 4 influences each, 64 bones, float32,
positions only (and one line with normals too):

- ours: ``Skin.deform`` (Numba kernel, the default: each vertex's matrices blended, then one
  transform), allocating and with ``out=``, LBS and DQS, LBS held to one thread and to all
  cores, and ``Skin.deformer()`` (prepared once, buffers kept);
- a plain Numba kernel, the 30 lines anyone would write (each influence's matrix applied to
  the point, then the results weighted; ``prange`` over vertices), on the same arrays;
- naive NumPy: gather every influence's matrix, then einsum (``bones.skin.reference``);
- PyTorch on the CPU the way smplx does it: dense (V, J) weights times the bone matrices,
  then a batched 4×4 matmul (skipped with a message if torch is missing);
- Panda3D's CPU vertex animation (``GeomVertexData.animate_vertices`` with a
  TransformBlendTable) (skipped with a message if panda3d is missing);
- the memory bound: the bytes one skinned vertex must move (position in 12, ids 4 as
  uint8, weights 16, position out 12: 44 bytes, the layout the kernel prepares once per
  skin; the user's int64 ids would make it 72) over this machine's streaming bandwidth,
  measured by a Numba kernel that reads one 256 MiB float32 array and writes another
  (bytes read + bytes written per second, the convention the 44 bytes use) on one thread,
  on the free cores and on every core, and by ``np.copyto``; the bound is the best, the
  most vertices per second any kernel could stream from DRAM. (At 100,000 vertices the
  4.4 MB a pass touches fit in the last-level cache, so a kernel can beat a DRAM bound
  there.)

Each figure is the median (and range) of three runs of the best of five calls.

    python benchmarks/bench_skin.py [--vertices 100000] [--large 1000000] [--threads N]
    python benchmarks/bench_skin.py --busy 2     # beside two processes that keep a core busy
"""

from __future__ import annotations

import argparse
import functools
import os
from collections.abc import Callable

import numpy as np

from common import best_time, busy, busy_from_argv, header, spread, three_runs

BONES = 64
INFLUENCES = 4
BYTES_PER_VERTEX = 12 + INFLUENCES * 1 + INFLUENCES * 4 + 12
#: The same vertex in the layout the user hands in (float32 positions and weights, int64 bone
#: ids): what a kernel reading the user's arrays as they are would move.
BYTES_USER_LAYOUT = 12 + INFLUENCES * 8 + INFLUENCES * 4 + 12
#: The issue's aim: this fraction of the memory bound.
AIM = 0.5
#: With normals in one pass: a normal in (12) and out (12) more.
BYTES_WITH_NORMALS = BYTES_PER_VERTEX + 24
WITH_NORMALS = "ours deformer + normals"
OURS = "ours lbs out="
ONE_THREAD = "ours lbs out= 1 thread"
PLAIN = "plain numba kernel"
BOUND_PREFIX = "memory bound: "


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
    normals = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    skin = bones.Skin(positions, ids, w, np.tile(np.eye(4), (BONES, 1, 1)), normals=normals)
    out = np.empty((n_vertices, 3), dtype=np.float32)
    mats = np.ascontiguousarray(world[None, :, :3, :])
    ids32 = ids.astype(np.int32)
    pos32 = positions
    found: dict[str, Callable[[], object]] = {
        "ours lbs": lambda: skin.deform(world),
        "ours lbs out=": lambda: skin.deform(world, out=out),
        "ours deformer (prepared)": functools.partial(skin.deformer(dtype=np.float32), world),
        WITH_NORMALS: functools.partial(skin.deformer(dtype=np.float32, normals=True), world),
        "ours dqs out=": lambda: skin.deform(world, "dqs", out=out),
        ONE_THREAD: lambda: _fixed_threads(1, lambda: skin.deform(world, out=out)),
        "ours lbs out= all cores": lambda: _fixed_threads(_cores(),
                                                          lambda: skin.deform(world, out=out)),
        PLAIN: _plain_peer(positions, ids, w, world, out),
        "naive numpy": lambda: reference.lbs(mats, ids32, w, pos32),
    }
    torch_peer = _torch_peer(positions, ids, w, world)
    if torch_peer is not None:
        found["pytorch cpu (smplx)"] = torch_peer
    panda = _panda_peer(positions, ids, w, world) if n_vertices <= 200_000 else None
    if panda is not None:
        found["panda3d cpu"] = panda
    return found


def _cores() -> int:
    from bones import _threads

    return _threads.usable_cores()


def _fixed_threads(n: int, fn: Callable[[], object]) -> object:
    """fn() with bones' thread count fixed to n (whatever the load)."""
    from bones import _threads

    before = _threads._fixed
    _threads.set_threads(n)
    try:
        return fn()
    finally:
        _threads.set_threads(before)


def _plain_peer(positions, ids, w, world, out):
    """The straightforward kernel: per vertex, each influence's 3×4 matrix times the point,
    weighted and summed; parallel over vertices."""
    from numba import njit, prange

    @njit(parallel=True, fastmath=True, cache=True)
    def plain_lbs(mats, ids, weights, points, out):
        for v in prange(points.shape[0]):
            x, y, z = points[v, 0], points[v, 1], points[v, 2]
            ax = ay = az = np.float32(0.0)
            for k in range(ids.shape[1]):
                m = mats[ids[v, k]]
                wk = weights[v, k]
                ax += wk * (m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3])
                ay += wk * (m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3])
                az += wk * (m[2, 0] * x + m[2, 1] * y + m[2, 2] * z + m[2, 3])
            out[v, 0] = ax
            out[v, 1] = ay
            out[v, 2] = az

    mats = np.ascontiguousarray(world[:, :3, :])
    ids8 = ids.astype(np.uint8)
    own = np.empty_like(out)
    return lambda: plain_lbs(mats, ids8, w, positions, own)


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


def _stream_kernel():
    from numba import njit, prange

    @njit(parallel=True, cache=True)
    def scale(src, dst):
        for i in prange(src.shape[0]):
            dst[i] = np.float32(1.5) * src[i]

    return scale


def bandwidths(n_bytes: int = 256 * 2**20) -> dict[str, float]:
    """Streaming bandwidth in bytes/s (read + written): a Numba read-one-write-one kernel on
    one thread, on the free cores and on every core, and ``np.copyto``; each the best of
    five calls."""
    from bones import _threads

    src = np.ones(n_bytes // 4, dtype=np.float32)
    dst = np.empty_like(src)
    kernel = _stream_kernel()
    found = {}
    for threads in sorted({1, _threads.free_cores(), _threads.usable_cores()}):
        seconds = best_time(lambda t=threads: _threads.run_parallel(kernel, t, src, dst,
                                                                    chunk=1 << 16), repeat=5)
        found[f"stream, {threads} thread{'s' if threads > 1 else ''}"] = 2 * n_bytes / seconds
    found["np.copyto"] = 2 * n_bytes / best_time(lambda: np.copyto(dst, src), repeat=5)
    return found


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


def measure(n_vertices: int) -> dict[str, tuple[float, float, float]]:
    """Vertices/s (median, low, high over three runs) of every peer and of the copy bound."""
    rates = {}
    for name, fn in peers(n_vertices).items():
        med, lo, hi = three_runs(fn, repeat=5)
        rates[name] = (n_vertices / med, n_vertices / hi, n_vertices / lo)
    runs = [bandwidths() for _ in range(3)]
    for name in runs[0]:
        per_vertex = [r[name] / BYTES_PER_VERTEX for r in runs]
        rates[f"{BOUND_PREFIX}{name}"] = (float(np.median(per_vertex)), min(per_vertex),
                                           max(per_vertex))
    return rates


def report(title: str, rates: dict[str, tuple[float, float, float]]) -> None:
    print(f"\n{title}")
    bounds = {k: rates.pop(k) for k in list(rates) if k.startswith(BOUND_PREFIX)}
    bound = max(b[0] for b in bounds.values())
    ours = rates[OURS][0]
    print(f"  {'peer':28s} {'M vertices/s (range)':>26s} {'ours / peer':>12s} "
          f"{'of memory bound':>16s}")
    for name, rate in sorted(rates.items(), key=lambda kv: -kv[1][0]):
        print(f"  {name:28s} {spread(rate, 1e-6):>26s} {ours / rate[0]:12.2f} "
              f"{rate[0] / bound:15.0%}")
    for name, rate in bounds.items():
        gbs = rate[0] * BYTES_PER_VERTEX * 1e-9
        print(f"  {name:28s} {spread(rate, 1e-6):>26s} {ours / rate[0]:12.2f}   "
              f"({gbs:.1f} GB/s)")
    print(f"  memory bound: {bound * 1e-6:.0f} M vertices/s ({BYTES_PER_VERTEX} bytes a vertex, "
          f"best streaming bandwidth above); {OURS!r} reaches {ours / bound:.0%} of it (aim "
          f"{AIM:.0%}: {AIM * bound * 1e-6:.0f} M/s), {ours / rates[PLAIN][0]:.2f}x the plain "
          f"kernel, {ours / rates[ONE_THREAD][0]:.2f}x itself on one thread")
    cached = max(v[0] for k, v in bounds.items() if "stream" in k)
    user = bound * BYTES_PER_VERTEX / BYTES_USER_LAYOUT
    print(f"  other bounds: the stream kernel's (stores through the cache, as ours) "
          f"{cached * 1e-6:.0f} M/s, reached {ours / cached:.0%}; the user's own layout "
          f"(int64 ids, {BYTES_USER_LAYOUT} bytes) {user * 1e-6:.0f} M/s, reached "
          f"{ours / user:.0%}")
    normals_bound = bound * BYTES_PER_VERTEX / BYTES_WITH_NORMALS
    print(f"  {WITH_NORMALS!r} (positions and normals, {BYTES_WITH_NORMALS} bytes a vertex): "
          f"{rates[WITH_NORMALS][0] / normals_bound:.0%} of its bound "
          f"({normals_bound * 1e-6:.0f} M vertices/s)")
    print(f"  dqs cost relative to lbs: {rates[OURS][0] / rates['ours dqs out='][0]:.2f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vertices", type=int, default=100_000)
    parser.add_argument("--large", type=int, default=1_000_000)
    parser.add_argument("--threads", type=int, default=None,
                        help="fix the thread count (default: bones._threads' choice)")
    parser.add_argument("--busy", type=int, default=0)
    args = parser.parse_args()
    from bones import _threads

    header("Skinning: vertices per second against peers and the memory bound")
    _threads.set_threads(args.threads)
    os.environ["BENCH_THREADS"] = str(args.threads or _threads.usable_cores())
    n_busy = busy_from_argv()
    print(f"{INFLUENCES} influences, {BONES} bones, float32, positions only; busy processes "
          f"beside the run: {n_busy}; threads: "
          f"{args.threads or 'automatic'} (free cores now {_threads.free_cores()})")
    _check(10_000)
    with busy(n_busy):
        report(f"V = {args.vertices:,}", measure(args.vertices))
        report(f"V = {args.large:,} (DRAM-resident)", measure(args.large))


if __name__ == "__main__":
    main()
