"""Morph targets then skinning, side by side in one run: vertices per second and ratios.

A face of V vertices (50,000 by default) with T targets (50), each moving a random 10% of
the vertices, 4 bone influences per vertex from 64 bones, skinned in F poses (1,000), each
with its own weights for every target (all targets weighted in every frame: the worst case
for sparse targets), float32:

- ours: ``Skin.deform(world, morph_weights=w)``: the fused Numba kernel (per block of
  vertices, the targets' sparse deltas added to a scratch copy of the block, which the LBS
  block step then skins);
- NumPy dense: ``base + weights @ deltas`` with the dense (T, 3V) delta matrix (one BLAS
  matmul per chunk of frames), then NumPy LBS (``bones.skin.reference.lbs`` generalised to
  per-frame points: blend the influences' matrices, apply them), in chunks of frames so
  that memory stays bounded;
- NumPy dense morph + our LBS: the dense matmul, then bones' LBS kernel on each frame's
  morphed points (what composing the existing parts gives, frame by frame);
- morph alone: ``Morphs.apply`` (the sparse Numba kernel) against the dense matmul alone.

Each figure is the median (and range) of three runs of the best of `--repeat` calls.

    python benchmarks/bench_morph.py [--vertices 50000] [--targets 50] [--frames 1000]
    python benchmarks/bench_morph.py --busy 2     # beside two processes that keep a core busy
"""

from __future__ import annotations

import argparse

import numpy as np

from common import busy, busy_from_argv, header, spread, three_runs

BONES = 64
INFLUENCES = 4
SHARE = 0.10
#: Frames per chunk of the NumPy peers (bounded memory).
CHUNK = 50
#: The issue's aim for ours against NumPy dense.
AIM = 5.0


def face(n_vertices: int, n_targets: int, seed: int = 0):
    """(skin with morphs, dense deltas (T, V, 3) float32)."""
    from bones.skin import Morphs, Skin

    rng = np.random.default_rng(seed)
    positions = rng.normal(size=(n_vertices, 3))
    ids = rng.integers(0, BONES, size=(n_vertices, INFLUENCES))
    w = rng.random((n_vertices, INFLUENCES))
    w /= w.sum(axis=1, keepdims=True)
    moved = int(SHARE * n_vertices)
    offsets = np.arange(n_targets + 1) * moved
    indices = np.concatenate([np.sort(rng.choice(n_vertices, moved, replace=False))
                              for _ in range(n_targets)])
    deltas = 0.01 * rng.normal(size=(len(indices), 3))
    morphs = Morphs(n_vertices, offsets, indices, deltas)
    skin = Skin(positions, ids, w, np.tile(np.eye(4), (BONES, 1, 1)), morphs=morphs)
    return skin, morphs.dense().astype(np.float32)


def poses(n_frames: int, n_targets: int, seed: int = 1):
    """(world matrices (F, J, 4, 4) float32, weights (F, T) float32)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    world = np.tile(np.eye(4), (n_frames, BONES, 1, 1))
    world[..., :3, :3] = Rotation.random(n_frames * BONES, random_state=seed).as_matrix(
        ).reshape(n_frames, BONES, 3, 3)
    world[..., :3, 3] = rng.normal(size=(n_frames, BONES, 3))
    return world.astype(np.float32), rng.random((n_frames, n_targets)).astype(np.float32)


def numpy_dense(skin, dense, world, weights, out):
    """base + weights @ deltas, then LBS, in NumPy, chunk by chunk of frames, into out."""
    base = skin.positions.astype(np.float32).reshape(-1)
    flat = dense.reshape(len(dense), -1)
    ids, w = skin.bone_ids, skin.weights.astype(np.float32)
    for start in range(0, len(world), CHUNK):
        part = slice(start, start + CHUNK)
        points = (base + weights[part] @ flat).reshape(-1, skin.n_vertices, 3)
        mats = world[part, :, :3, :]
        blended = np.einsum("vk,nvkij->nvij", w, mats[:, ids])
        out[part] = np.einsum("nvij,nvj->nvi", blended[..., :3], points) + blended[..., 3]


def dense_then_our_lbs(skin, dense, world, weights, out):
    """base + weights @ deltas (NumPy, per chunk of frames), then bones' LBS kernel on each
    frame's morphed points, into out."""
    from bones.skin.skin import kernel_inputs, run_lbs

    base = skin.positions.astype(np.float32).reshape(-1)
    flat = dense.reshape(len(dense), -1)
    inputs = kernel_inputs(skin, np.dtype(np.float32), False)
    mats = (world.astype(np.float64) @ skin.inverse_bind)
    for start in range(0, len(world), CHUNK):
        part = slice(start, start + CHUNK)
        points = (base + weights[part] @ flat).reshape(-1, skin.n_vertices, 3)
        for k, n in enumerate(range(start, min(start + CHUNK, len(world)))):
            run_lbs(mats[n:n + 1], inputs._replace(points=points[k]), np.dtype(np.float32),
                    "numba", False, out[n:n + 1])


def numpy_dense_morph(skin, dense, weights, out):
    base = skin.positions.astype(np.float32).reshape(-1)
    flat = dense.reshape(len(dense), -1)
    for start in range(0, len(weights), CHUNK):
        part = slice(start, start + CHUNK)
        out[part] = (base + weights[part] @ flat).reshape(-1, skin.n_vertices, 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vertices", type=int, default=50_000)
    parser.add_argument("--targets", type=int, default=50)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--busy", type=int, default=0)
    args = parser.parse_args()
    header(f"morph + skin: {args.vertices} vertices, {args.targets} targets moving "
           f"{SHARE:.0%} each, {args.frames} frames, {BONES} bones, float32")
    skin, dense = face(args.vertices, args.targets)
    world, weights = poses(args.frames, args.targets)
    out = np.empty((args.frames, args.vertices, 3), np.float32)
    out.fill(0.0)           # its pages faulted in once, before any timing
    base = skin.positions
    morphs = skin.morphs
    # (call, best of how many calls, warm-up calls): the NumPy peers take seconds a call
    runs = {
        "ours morph+skin": (lambda: skin.deform(world, morph_weights=weights, out=out),
                            args.repeat, 1),
        "numpy dense morph+skin": (lambda: numpy_dense(skin, dense, world, weights, out), 1,
                                   0),
        "numpy dense morph + our lbs": (lambda: dense_then_our_lbs(skin, dense, world,
                                                                   weights, out), 1, 1),
        "ours morph alone": (lambda: morphs.apply(base, weights, backend="numba", out=out),
                             args.repeat, 1),
        "numpy dense morph alone": (lambda: numpy_dense_morph(skin, dense, weights, out), 1,
                                    0),
    }
    vertices = args.frames * args.vertices
    with busy(busy_from_argv()):
        results = {name: three_runs(call, repeat, warmup)
                   for name, (call, repeat, warmup) in runs.items()}
    for name, r in results.items():
        print(f"{name:36s} {spread(r, 1e3, 'ms')}   "
              f"{spread(tuple(vertices / x for x in (r[0], r[2], r[1])), 1e-6, 'M vertices/s')}")
    ratio = results["numpy dense morph+skin"][0] / results["ours morph+skin"][0]
    alone = results["numpy dense morph alone"][0] / results["ours morph alone"][0]
    composed = results["numpy dense morph + our lbs"][0] / results["ours morph+skin"][0]
    print(f"ours / numpy dense, morph+skin: {ratio:.3g}x (aim >= {AIM:g}x)")
    print(f"ours / numpy dense morph + our lbs: {composed:.3g}x")
    print(f"ours / numpy dense, morph alone: {alone:.3g}x")
    check = skin.deform(world[:3], morph_weights=weights[:3])
    want = np.empty_like(check)
    numpy_dense(skin, dense, world[:3], weights[:3], want)
    print(f"largest difference from NumPy dense (3 frames): {np.abs(check - want).max():.3g}")
    dense_then_our_lbs(skin, dense, world[:3], weights[:3], want)
    print(f"largest difference from NumPy dense + our LBS (3 frames): "
          f"{np.abs(check - want).max():.3g}")


if __name__ == "__main__":
    main()
