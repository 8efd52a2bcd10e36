"""Numba kernels of :func:`bones.retarget.fit.fit_pose`: local rotations fitted to joint
positions, frame by frame and bone by bone in parent-first order.

Every bone is solved from the bones hanging from it ("constraint children", listed in CSR
form: ``child_start[j]:child_start[j + 1]`` indexes ``child_ids`` and ``child_offsets``):
the child's rest offset (a unit vector in the bone's own frame) must point where the child's
observed head lies from the bone's observed head, seen in the frame of the bone's parent.
One child: the shortest turn from the reference rotation (rest, or the previous frame's:
minimal twist) that does it, optionally turned about the bone so that a local up axis leans
toward a world up vector. Several children: that start turned about the first child's
direction by the twist that best aligns the others (a closed form, exact for exact data
however close to a line the children lie), then refined to the best-fit rotation of all
child directions (the maximum of sum (q a_k) . v_k, the Kabsch objective, by the iteration
of Müller et al., "A Robust Method to Extract the Rotational Part of Deformations", 2016).
Bones without constraint children keep the reference rotation. Each result is projected
into the bone's joint limits (:func:`bones.ik._limits.project`, the IK layer's rule) before
its children are solved, so they make up for what a limit held back.

Inputs are C-contiguous float64 (ids int64); a kernel that meets a non-finite position or a
child head on its parent's stops and says where in its status array. The 3D kernel is
compiled serial and parallel over frames; the minimal-twist mode (each frame starts from the
last) runs the serial one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from bones._threads import kernel_pair
from bones.ik import _limits
from bones.math import _scalar as qv
from bones.retarget.fit import ZERO_FRACTION

#: Twist modes: from the rest rotation, from the previous frame's, toward a world up vector.
TWIST_REST, TWIST_PREVIOUS, TWIST_UP = 0, 1, 2
#: Refinement steps of a bone with several children, at most, and the step (radians) below
#: which it has converged.
REFINE_STEPS = 64
REFINE_DONE = 1e-15
#: A bone whose quaternion stays this close to its rest one in every frame (rounding of a
#: rest pose: about 2e-12 radians) counts as not moving: its clip gets no track.
UNMOVED = 1e-12
#: Frames a thread takes at a time from the parallel loop.
FRAMES_PER_CHUNK = 256
#: Bone-frames per thread below which the fit runs serially.
MIN_BONE_FRAMES_PER_THREAD = 20_000


@njit(cache=True)
def _twist_toward(q, direction, axis, up):
    """q turned about the unit `direction` so that `axis` (local) rotated by it leans toward
    `up` (both seen in the parent's frame); q itself where either is along `direction`."""
    a = qv.rotate(q, axis)
    a = qv.sub(a, qv.scaled(direction, qv.dot(direction, a)))
    u = qv.sub(up, qv.scaled(direction, qv.dot(direction, up)))
    na, nu = qv.norm(a), qv.norm(u)
    if na < 1e-6 or nu < 1e-6:
        return q
    angle = math.atan2(qv.dot(direction, qv.cross(a, u)), qv.dot(a, u))
    return qv.normalized(qv.mul(qv.axis_angle(direction, angle), q))


@njit(cache=True)
def _best_twist(q, direction, offsets, first, targets, count):
    """q turned about the unit `direction` (where offsets[first] already points) by the
    angle that best aligns all count offsets with their targets: the maximum of
    A cos(angle) + B sin(angle) + C, angle = atan2(B, A); q itself where the offsets all lie
    along `direction` (A and B vanish)."""
    a_sum = b_sum = 0.0
    for k in range(count):
        a = qv.rotate(q, qv.row3(offsets, first + k))
        across = qv.sub(a, qv.scaled(direction, qv.dot(direction, a)))
        b = qv.row3(targets, k)
        a_sum += qv.dot(across, b)
        b_sum += qv.dot(qv.cross(direction, across), b)
    if math.sqrt(a_sum * a_sum + b_sum * b_sum) < 1e-12 * count:
        return q
    return qv.normalized(qv.mul(qv.axis_angle(direction, math.atan2(b_sum, a_sum)), q))


@njit(cache=True)
def _refine(q, offsets, first, targets, count):
    """The rotation maximising sum_k (q offsets[first + k]) . targets[k] (unit vectors),
    reached from q by Müller's iteration: turn by the summed torque over the summed
    alignment."""
    for _ in range(REFINE_STEPS):
        tx = ty = tz = 0.0
        along = 0.0
        for k in range(count):
            a = qv.rotate(q, qv.row3(offsets, first + k))
            b = qv.row3(targets, k)
            c = qv.cross(a, b)
            tx += c[0]
            ty += c[1]
            tz += c[2]
            along += qv.dot(a, b)
        scale = 1.0 / (abs(along) + 1e-12)
        omega = (tx * scale, ty * scale, tz * scale)
        angle = qv.norm(omega)
        if angle < REFINE_DONE:
            break
        q = qv.normalized(qv.mul(qv.axis_angle(qv.scaled(omega, 1.0 / angle), angle), q))
    return q


#: Status codes a kernel writes in status[0] (frame in status[1], bone in status[2]).
OK, NOT_FINITE, ZERO_LENGTH = 0, 1, 2


@njit(cache=True)
def _finite_frame(positions, t, status):
    """Whether every position of frame t is finite; else status says where (the caller
    finds the first bad one again to name it)."""
    for j in range(positions.shape[1]):
        for i in range(positions.shape[2]):
            if not math.isfinite(positions[t, j, i]):
                status[0], status[1], status[2] = NOT_FINITE, t, j
                return False
    return True


@njit(cache=True)
def _fit_frame3(t, positions, parents, absolute_angle, child_start, child_ids,
                child_offsets, child_length, rest, mode, up, up_axis, packed_limits, limited,
                out, world, targets, status):
    bones = parents.shape[0]
    lim = _limits.unpack(packed_limits)
    up_t = t if up.shape[0] > 1 else 0
    for j in range(bones):
        p = parents[j]
        if p < 0 or absolute_angle[j]:
            frame = (1.0, 0.0, 0.0, 0.0)
        else:
            frame = (world[p, 0], world[p, 1], world[p, 2], world[p, 3])
        if mode == TWIST_PREVIOUS and t > 0:
            ref = (out[j, t - 1, 0], out[j, t - 1, 1], out[j, t - 1, 2], out[j, t - 1, 3])
        else:
            ref = (rest[j, 0], rest[j, 1], rest[j, 2], rest[j, 3])
        first, end = child_start[j], child_start[j + 1]
        q = ref
        if end > first:
            inverse = qv.conj(frame)
            head = qv.vec3(positions, t, j)
            for k in range(first, end):
                v = qv.sub(qv.vec3(positions, t, child_ids[k]), head)
                n = qv.norm(v)
                if not n > ZERO_FRACTION * child_length[k]:
                    status[0], status[1], status[2] = ZERO_LENGTH, t, child_ids[k]
                    return
                v = qv.rotate(inverse, qv.scaled(v, 1.0 / n))
                targets[k - first, 0] = v[0]
                targets[k - first, 1] = v[1]
                targets[k - first, 2] = v[2]
            v0 = qv.row3(targets, 0)
            q = qv.normalized(qv.mul(qv.arc(qv.rotate(ref, qv.row3(child_offsets, first)), v0),
                                     ref))
            if mode == TWIST_UP:
                u = qv.rotate(inverse, qv.vec3(up, up_t, j if up.shape[1] > 1 else 0))
                q = _twist_toward(q, v0, qv.row3(up_axis, j), u)
            if end - first > 1:
                q = _best_twist(q, v0, child_offsets, first, targets, end - first)
                q = _refine(q, child_offsets, first, targets, end - first)
        if limited[j]:
            q = _limits.project(q, lim, j)
        for i in range(4):
            out[j, t, i] = q[i]
        w = qv.normalized(qv.mul(frame, q))
        for i in range(4):
            world[j, i] = w[i]


@njit(cache=True)
def _continuous(out, rest, moved):
    """Flip each bone's quaternions out (J, T, 4) to lie within 90 degrees (in 4D) of the
    frame before (frame 0: of rest (J, 4)); moved[j] = 1 where bone j differs from rest by
    more than UNMOVED in some frame."""
    bones, frames = out.shape[0], out.shape[1]
    for j in range(bones):
        last = (rest[j, 0], rest[j, 1], rest[j, 2], rest[j, 3])
        differs = 0
        for t in range(frames):
            q = (out[j, t, 0], out[j, t, 1], out[j, t, 2], out[j, t, 3])
            if qv.qdot(last, q) < 0.0:
                q = (-q[0], -q[1], -q[2], -q[3])
                for i in range(4):
                    out[j, t, i] = q[i]
            for i in range(4):
                if abs(q[i] - rest[j, i]) > UNMOVED:
                    differs = 1
            last = q
        moved[j] = differs


@kernel_pair(min_per_thread=MIN_BONE_FRAMES_PER_THREAD, chunk=FRAMES_PER_CHUNK)
def fit3d(positions, parents, absolute_angle, child_start, child_ids, child_offsets,
          child_length, rest, mode, up, up_axis, packed_limits, limited, max_children, out,
          moved, status):
    """Local rotations out (J, T, 4) (bone-major: each bone's keys contiguous) of the
    skeleton fitted to positions (T, J, 3), sign-continuous over frames.

    parents (J,) int64, absolute_angle (J,) int64 (1 where a bone's rotation is its world
    one); child_start (J + 1,), child_ids (K,) int64, child_offsets (K, 3) unit vectors and
    child_length (K,) their rest lengths: the constraint children (module docstring); rest
    (J, 4) unit quaternions; mode one of TWIST_*; up (U, V, 3) world up vectors with U in
    {1, T} frames and V in {1, J} bones (mode TWIST_UP); up_axis (J, 3) each bone's local
    axis that leans toward up; packed_limits (J, 11)
    (:func:`bones.ik._bundles.pack_limits`), limited (J,) int64 (1 where a bone has a
    limit); max_children: the most constraint children of one bone. Writes moved (J,) (1
    where a bone leaves its rest rotation) and status (3,) int64 (code, frame, bone: a
    frame with a non-finite position or a child head on its parent's; out is then partly
    written).
    """
    frames, bones = positions.shape[0], positions.shape[1]
    for t in prange(frames):
        if status[0] != OK or not _finite_frame(positions, t, status):
            continue
        world = np.empty((bones, 4))
        targets = np.empty((max(max_children, 1), 3))
        _fit_frame3(np.int64(t), positions, parents, absolute_angle, child_start, child_ids,
                    child_offsets, child_length, rest, mode, up, up_axis, packed_limits,
                    limited, out, world, targets, status)
    if status[0] == OK:
        _continuous(out, rest, moved)


@njit(cache=True)
def fit2d(positions, parents, absolute_angle, child_start, child_ids, child_offsets,
          child_length, rest, mode, lo, hi, out, moved, status):
    """Local angles out (J, T) of a 2D skeleton fitted to positions (T, J, 2): per bone the
    angle taking its children's rest offsets (unit (K, 2)) nearest their observed directions
    (for several children the closed-form best fit, atan2 of the summed cross and dot
    products), the turn nearest the reference angle (rest, or the previous frame's in mode
    TWIST_PREVIOUS), then moved into [lo, hi] by :func:`bones.math._scalar.clamp_angle`.
    Arguments as :func:`fit3d`; rest, lo, hi (J,) radians."""
    frames, bones = positions.shape[0], positions.shape[1]
    world = np.empty(bones)
    for j in range(bones):
        moved[j] = 0
    for t in range(frames):
        if not _finite_frame(positions, t, status):
            return
        for j in range(bones):
            p = parents[j]
            frame = 0.0 if p < 0 or absolute_angle[j] else world[p]
            ref = out[j, t - 1] if mode == TWIST_PREVIOUS and t > 0 else rest[j]
            first, end = child_start[j], child_start[j + 1]
            angle = ref
            if end > first:
                s = c = 0.0
                hx, hy = positions[t, j, 0], positions[t, j, 1]
                for k in range(first, end):
                    dx = positions[t, child_ids[k], 0] - hx
                    dy = positions[t, child_ids[k], 1] - hy
                    n = math.sqrt(dx * dx + dy * dy)
                    if not n > ZERO_FRACTION * child_length[k]:
                        status[0], status[1], status[2] = ZERO_LENGTH, t, child_ids[k]
                        return
                    ox, oy = child_offsets[k, 0], child_offsets[k, 1]
                    s += (ox * dy - oy * dx) / n
                    c += (ox * dx + oy * dy) / n
                angle = math.atan2(s, c) - frame
                angle = ref + qv.wrap(angle - ref)
            if hi[j] - lo[j] < 2.0 * math.pi:
                angle = qv.clamp_angle(angle, lo[j], hi[j])
            out[j, t] = angle
            if abs(angle - rest[j]) > UNMOVED:
                moved[j] = 1
            world[j] = frame + angle
