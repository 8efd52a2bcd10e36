"""Numba skinning kernels, each compiled serial and parallel over (matrix set, block of
vertices) from one source (:func:`bones._threads.kernel_pair`).

Every kernel works in 3D (2D skins are embedded in the z = 0 plane by the caller) and in the
dtype of its arrays (float32 or float64), accumulating in that dtype. Influences are padded:
an unused slot has weight 0 and a valid bone id, so no kernel branches on padding. N is the
flattened batch of poses. Per-bone data come as flat rows (one row per matrix set) indexed
by bone id times a stride: this keeps each gather to one multiply-add.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.math import _scalar as qv
from bones.skin import _lanes as lanes


def vectorized(dispatcher: Any) -> Any:
    """Make a Numba dispatcher compile with LLVM's SLP (straight-line code) vectorizer on and
    its loop vectorizer off; calls that find a compiled kernel pay nothing.

    Numba's defaults are the other way round (``numba.core.config.SLP_VECTORIZE``,
    ``LOOP_VECTORIZE``): the loop vectorizer turns the loop over a vertex's few influences
    into 8-wide emulated gathers, while the SLP vectorizer packs a vertex's straight-line
    sums (the dual quaternion kernel's eight; the LBS kernel's sixteen are explicit 8-lane
    vectors, :mod:`bones.skin._lanes`, which neither setting changes). The settings are
    only read while compiling, which Numba's dispatcher does in its ``_compile_for_args``
    on a call with argument types it has no kernel for; that step runs here under Numba's
    compiler lock, so that no other thread compiles with the settings. Kernels loaded from
    the cache were compiled this way."""
    from numba.core import config
    from numba.core.compiler_lock import global_compiler_lock

    compile_for_args = dispatcher._compile_for_args

    def compile_vectorized(*args: Any, **kwargs: Any) -> Any:
        with global_compiler_lock:
            before = config.SLP_VECTORIZE, config.LOOP_VECTORIZE
            config.SLP_VECTORIZE, config.LOOP_VECTORIZE = 1, 0
            try:
                return compile_for_args(*args, **kwargs)
            finally:
                config.SLP_VECTORIZE, config.LOOP_VECTORIZE = before

    dispatcher._compile_for_args = compile_vectorized
    return dispatcher


#: Vertices per parallel task.
BLOCK = 4096
#: Vertex influences (vertices × influences) per thread below which a kernel runs serially.
MIN_INFLUENCES_PER_THREAD = 1 << 16
#: The same for linear blend skinning, whose vertices cost about 3 ns each: 100,000 vertices
#: of 4 influences take 0.31 ms of CPU on one thread and 1.16x that on two (a parallel call
#: costs about 25 µs more), and a second thread that another process preempts holds the call
#: up for a time slice, several times the whole work; 1M take 3.4 ms, 1.05x on two.
MIN_LBS_INFLUENCES_PER_THREAD = 1 << 19


@njit(cache=True, inline="always")
def _task_range(task, n_blocks, n_vertices):
    """Task -> (matrix set, first vertex, end vertex) of its block."""
    start = (task % n_blocks) * BLOCK
    return task // n_blocks, start, min(start + BLOCK, n_vertices)


@njit(cache=True, inline="always")
def _blend_transform(m, ids, weights, points, v, n_k):
    """Vertex v's blended matrix Σ_k weights[v, k] · M[ids[v, k]] (k < n_k) times its
    point, as four numbers (x, y, z, then Σ_k weights[v, k], a padding lane).

    m (16·J,): each bone's 4×4 matrix column by column (its transpose, row-major), so
    that one bone is sixteen contiguous numbers, two 8-lane vectors
    (:mod:`bones.skin._lanes`): the blend is two vector multiply-adds per influence.
    Inlined where n_k is a constant, the loop over influences unrolls."""
    b = np.intp(ids[v, 0]) * 16
    w = lanes.splat(weights[v, 0])
    low = lanes.mul(w, lanes.load(m, b))
    high = lanes.mul(w, lanes.load(m, b + 8))
    for k in range(1, n_k):
        b = np.intp(ids[v, k]) * 16
        w = lanes.splat(weights[v, k])
        low = lanes.muladd(w, lanes.load(m, b), low)
        high = lanes.muladd(w, lanes.load(m, b + 8), high)
    return lanes.affine(low, high, points[v, 0], points[v, 1], points[v, 2])


@kernel_pair(MIN_LBS_INFLUENCES_PER_THREAD, fastmath=True)
def _lbs(mats, influences, out, normal_mats, normals, out_normals):
    """Linear blend skinning: out[n, v] = (Σ_k weights[v, k] · M[n, ids[v, k]]) · points[v],
    and in the same pass over the influences, where normal_mats has N rows (0 for positions
    only), the unit normals.

    The matrices are blended first (sixteen multiply-adds per influence), then the blend
    transforms the point once. mats (N, 16·J): each bone's 4×4 matrix transposed and
    flattened (columns L₀, L₁, L₂, t, each with its last-row entry); influences:
    :class:`bones.skin.skin.Influences` (ids (V, K) unsigned ints, weights (V, K), points
    (V, 3)); out (N, 3·V), the (N, V, 3) result flattened per pose. Each vertex but the
    last of a block stores its result as one 4-wide vector whose fourth lane lands on the
    next vertex's x, which that vertex then overwrites; the block's last vertex stores three
    numbers, so blocks never write into each other. normal_mats (N, 16·J) the bones'
    normal matrices in that layout (zero translation), normals (V, 3) unit normals,
    out_normals (N, 3·V): each blended normal scaled back to unit length (a zero one stays
    zero).
    """
    ids, weights, points = influences
    n_vertices = ids.shape[0]
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(mats.shape[0] * n_blocks):
        n, start, stop = _task_range(task, n_blocks, n_vertices)
        _lbs_block(mats[n], ids[start:stop], weights[start:stop], points[start:stop],
                   out[n, 3 * start:3 * stop])
        if normal_mats.shape[0]:
            _lbs_block(normal_mats[n], ids[start:stop], weights[start:stop],
                       normals[start:stop], out_normals[n, 3 * start:3 * stop])
            _unit_lengths(out_normals[n, 3 * start:3 * stop],
                          np.empty(BLOCK, out_normals.dtype))


@njit(cache=True, inline="always")
def _lbs_block(m, ids, weights, points, o):
    """:func:`_lbs` on one block of vertices (views from 0, so that LLVM sees indices that
    cannot be negative and merges the stores into vectors): blended points into o (3·B,).
    Four influences,
    the common case (glTF's JOINTS_0), get the rows' loop with the count as a constant, so
    that it unrolls (about 11 cycles a vertex against 15 for the loop; each unrolled count
    adds about 2.5 s to the kernel's first compile, so the others share the loop)."""
    n_k = ids.shape[1]
    if n_k == 4:
        _lbs_rows(m, ids, weights, points, o, 4)
    else:
        _lbs_rows(m, ids, weights, points, o, n_k)


@njit(cache=True, inline="always")
def _lbs_rows(m, ids, weights, points, o, n_k):
    """The vertices of one block with n_k influences each: each vertex but the last stores
    its result as four numbers whose fourth lands on the next vertex's x (one vector store),
    which that vertex then overwrites; the last stores three."""
    last = ids.shape[0] - 1
    for v in range(last):
        x, y, z, spill = _blend_transform(m, ids, weights, points, v, n_k)
        o[3 * v] = x
        o[3 * v + 1] = y
        o[3 * v + 2] = z
        o[3 * v + 3] = spill
    if last >= 0:
        x, y, z, _ = _blend_transform(m, ids, weights, points, last, n_k)
        o[3 * last] = x
        o[3 * last + 1] = y
        o[3 * last + 2] = z


@njit(cache=True, inline="always")
def _unit_lengths(o, scale):
    """Each vector (x, y, z) of o (3·B,) scaled to unit length (a zero one stays zero);
    scale: scratch for B numbers rounded up to whole 8-lane vectors. The scales are taken
    eight at a time (one vector square root and division for eight vertices: a scalar pair
    took about as long as blending the vertex)."""
    n = o.shape[0] // 3
    for v in range(n):
        scale[v] = o[3 * v] * o[3 * v] + o[3 * v + 1] * o[3 * v + 1] + o[3 * v + 2] * o[3 * v + 2]
    for i in range(0, n, lanes.WIDTH):
        lanes.store(scale, i, lanes.unit_scale(lanes.load(scale, i)))
    for v in range(n):
        s = scale[v]
        o[3 * v] *= s
        o[3 * v + 1] *= s
        o[3 * v + 2] *= s


@kernel_pair(MIN_INFLUENCES_PER_THREAD, fastmath=True)
def _dqs(dq, stretch, use_stretch, influences, out):
    """Dual-quaternion skinning with the antipodal sign fix.

    dq (N, 8·J): each bone's unit dual quaternion of its rigid motion, real part (w, x, y,
    z) then dual part; stretch (N, 9·J): each bone's stretch P (3×3, row-major), blended
    linearly first when use_stretch; influences: :class:`bones.skin.skin.Influences`, each
    vertex's heaviest influence first (the sign pivot); out (N, V, 3). A quaternion whose
    dot product with the pivot's is negative is negated before blending, so the blend takes
    the short way round. With a zero dual part this turns vectors (normals) by the blended
    rotation.
    """
    ids, weights, points = influences
    n_vertices = ids.shape[0]
    n_blocks = (n_vertices + BLOCK - 1) // BLOCK
    for task in prange(dq.shape[0] * n_blocks):
        n, start, stop = _task_range(task, n_blocks, n_vertices)
        _dqs_block(dq[n], stretch[n], use_stretch, ids[start:stop], weights[start:stop],
                   points[start:stop], out[n, start:stop])


@njit(cache=True, inline="always")
def _dqs_block(q, st, use_stretch, ids, weights, points, o):
    """:func:`_dqs` on one block of vertices (views from 0, as in :func:`_lbs_block`)."""
    n_k = ids.shape[1]
    for v in range(ids.shape[0]):
        px, py, pz = points[v, 0], points[v, 1], points[v, 2]
        c = np.intp(ids[v, 0]) * 8
        p0, p1, p2, p3 = q[c], q[c + 1], q[c + 2], q[c + 3]
        acc = lanes.mul(lanes.splat(weights[v, 0]), lanes.load(q, c))
        for k in range(1, n_k):
            b = np.intp(ids[v, k]) * 8
            # the antipodal sign fix, without a branch
            w = math.copysign(weights[v, k],
                              q[b] * p0 + q[b + 1] * p1 + q[b + 2] * p2 + q[b + 3] * p3)
            acc = lanes.muladd(lanes.splat(w), lanes.load(q, b), acc)
        rw, rx, ry, rz, dw, dx, dy, dz = lanes.unpack(acc)
        if use_stretch:
            zero = px - px                 # the points' dtype
            sx = sy = sz = zero
            for k in range(n_k):
                b = np.intp(ids[v, k]) * 9
                w = weights[v, k]
                sx += w * (st[b] * px + st[b + 1] * py + st[b + 2] * pz)
                sy += w * (st[b + 3] * px + st[b + 4] * py + st[b + 5] * pz)
                sz += w * (st[b + 6] * px + st[b + 7] * py + st[b + 8] * pz)
            px, py, pz = sx, sy, sz
        # With the blend (r, d) scaled to unit |r|, p' = r p r* + 2 (w_r d_v - w_d r_v +
        # r_v × d_v). Unscaled, r p r* = |r|² p + 2 w_r (r_v × p) + 2 r_v × (r_v × p), and
        # every other term is a product of two parts too, so p' = p + (the rest) / |r|²:
        # one division beside the products instead of a square root and a division before
        # them (the chain of which kept about two vertices in flight).
        u = (rx, ry, rz)
        dv = (dx, dy, dz)
        turn = qv.cross(u, (px, py, pz))
        twice = qv.cross(u, turn)
        across = qv.cross(u, dv)
        # 2 / |r|²: a float32 2 keeps float32 sums in float32 and is exact in float64
        inv2 = np.float32(2) / (rw * rw + rx * rx + ry * ry + rz * rz)
        o[v, 0] = px + inv2 * (rw * (turn[0] + dx) + twice[0] - dw * rx + across[0])
        o[v, 1] = py + inv2 * (rw * (turn[1] + dy) + twice[1] - dw * ry + across[1])
        o[v, 2] = pz + inv2 * (rw * (turn[2] + dz) + twice[2] - dw * rz + across[2])


@njit(cache=True)
def skinning_columns(world, inverse_bind, columns):
    """The LBS kernel's matrices from world matrices in one pass: columns[n, j] = (world[n, j]
    · inverse_bind[j]) transposed, in columns' dtype (the product summed in float64).

    world (N, J, 4, 4) float32 or float64; inverse_bind (J, 4, 4) float64; columns
    (N, J, 4, 4) float32 or float64, written. (For small J this replaces a batched matmul
    and a transposing copy, each costing several microseconds a call.)"""
    for n in range(world.shape[0]):
        for j in range(world.shape[1]):
            for r in range(4):
                for c in range(4):
                    s = 0.0
                    for k in range(4):
                        s += np.float64(world[n, j, r, k]) * inverse_bind[j, k, c]
                    columns[n, j, c, r] = s


@njit(cache=True)
def rigid_dual_quaternions(rotation, translation, real, dual):
    """Unit dual quaternions of rigid motions x -> R x + t.

    rotation (M, 3, 3) rotation matrices; translation (M, 3); writes real (M, 4) = the unit
    quaternion (w, x, y, z) of R with w >= 0 and dual (M, 4) = ½ (0, t) ⊗ real.
    """
    for i in range(rotation.shape[0]):
        r = rotation[i]
        q = qv.from_matrix(((r[0, 0], r[0, 1], r[0, 2]), (r[1, 0], r[1, 1], r[1, 2]),
                            (r[2, 0], r[2, 1], r[2, 2])))
        t = (0.0, translation[i, 0], translation[i, 1], translation[i, 2])
        d = qv.mul(t, q)
        for c in range(4):
            real[i, c] = q[c]
            dual[i, c] = 0.5 * d[c]


for _pair in (_lbs, _dqs):
    vectorized(_pair.serial)
    vectorized(_pair.parallel)
LBS = _lbs
DQS = _dqs
lbs = _lbs.parallel
dqs = _dqs.parallel
