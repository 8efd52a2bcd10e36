"""The 3D ragdoll engine on MuJoCo: the MJCF model of :mod:`bones.physics.mjcf`, stepped.

Poses go in as joint positions (``qpos``): a free root's world position and quaternion, a
hinge's angle about its axis, a ball's rotation from the setup pose; velocities from two
poses through ``mj_differentiatePos``. Bodies come out as ``xpos`` / ``xmat``, the bones'
world frames.

Joint motors are generalised forces (``qfrc_applied``): per degree of freedom
``strength · (2π f)² · M · Δq`` toward the target (``Δq`` from ``mj_differentiatePos``, so a
ball joint turns the short way) plus ``c · q̇*`` feeding the target's velocity forward, and
a damping ``c = √strength · 2 (2π f) · M`` that MuJoCo integrates implicitly
(``dof_damping``, the ``implicitfast`` integrator); M is the diagonal of the joint-space
inertia in the setup pose (the subtree each joint carries). Roots use ``root_strength``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bones.math.quaternion import conjugate, from_matrix, multiply
from bones.physics.mjcf import mjcf_model
from bones.physics.ragdoll import BodyShapes, require, world_shapes
from bones.skeleton.skeleton import Skeleton

TAU = 2.0 * np.pi


def _dense_inertia(mujoco: Any, model: Any, data: Any) -> NDArray[np.float64]:
    """The joint-space inertia matrix (nv, nv) (``mj_fullM`` takes ``data`` from MuJoCo
    3.3 on, the sparse ``qM`` before)."""
    full = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, full)
    except TypeError:
        mujoco.mj_fullM(model, full, data.qM)
    return full


class MujocoEngine:
    """The MuJoCo back-end of :class:`bones.physics.Ragdoll` for a 3D skeleton.

    ``model`` / ``data`` are MuJoCo's ``MjModel`` / ``MjData``, ``xml`` the MJCF text,
    ``body_id`` (J,) the MuJoCo body of every bone.
    """

    def __init__(self, skeleton: Skeleton, shapes: BodyShapes, rest: NDArray[np.float64], *,
                 colliders: Sequence[Any], gravity: NDArray[np.float64], frequency: float,
                 iterations: int, friction: float, joint_damping: float) -> None:
        mujoco = require("mujoco")
        self.mj = mujoco
        self.skeleton = skeleton
        self.shapes = shapes
        self.xml = mjcf_model(skeleton, shapes, world_shapes(colliders, 3), gravity=gravity,
                              timestep=0.002, iterations=iterations, friction=friction)
        model = mujoco.MjModel.from_xml_string(self.xml)
        self.model, self.data = model, mujoco.MjData(model)
        names = skeleton.names
        self.body_id = np.array([model.body(n).id for n in names])
        self.kinematic = shapes.kinematic
        joint = np.array([-1 if k else model.joint(n).id
                          for n, k in zip(names, self.kinematic, strict=True)])
        self.joint_type = np.where(joint >= 0, model.jnt_type[joint], -1)
        self.qadr = np.where(joint >= 0, model.jnt_qposadr[joint], -1)
        self.mocap = model.body_mocapid[self.body_id]
        self.parent = shapes.joint_parent
        self.body_quat = np.array(model.body_quat[self.body_id])
        self.axis = np.array(model.jnt_axis[joint])
        self.dof_bone = np.full(model.nv, -1)
        bone_of_body = {int(b): i for i, b in enumerate(self.body_id)}
        self.dof_bone = np.array([bone_of_body.get(int(b), -1) for b in model.dof_bodyid])
        self.root_dof = self.parent[self.dof_bone] < 0
        mujoco.mj_forward(model, self.data)
        self.inertia = np.diag(_dense_inertia(mujoco, model, self.data)).copy()
        self.omega = TAU * frequency
        self.base_damping = joint_damping * self.inertia * ~self.root_dof
        model.dof_damping[:] = self.base_damping
        self._drive: tuple[NDArray, ...] | None = None
        self.place(rest, None, 1.0)

    # ----------------------------------------------------------------- poses <-> qpos
    def qpos_of(self, world: NDArray[np.float64]) -> NDArray[np.float64]:
        """MuJoCo joint positions (nq,) of body frames `world` (J, 4, 4)."""
        mj = self.mj
        rot = from_matrix(world[:, :3, :3])
        p = np.maximum(self.parent, 0)
        local = multiply(conjugate(rot[p]), rot)
        delta = multiply(conjugate(self.body_quat), local)
        qpos = np.array(self.model.qpos0)
        for i in range(len(rot)):
            a = int(self.qadr[i])
            kind = self.joint_type[i]
            if a < 0:
                continue
            if kind == mj.mjtJoint.mjJNT_FREE:
                qpos[a:a + 3] = world[i, :3, 3]
                qpos[a + 3:a + 7] = rot[i]
            elif kind == mj.mjtJoint.mjJNT_BALL:
                qpos[a:a + 4] = delta[i]
            else:
                d = delta[i]
                qpos[a] = 2.0 * np.arctan2(np.dot(d[1:], self.axis[i]), d[0])
        return qpos

    def _move_mocap(self, world: NDArray[np.float64]) -> None:
        """Kinematic top-level bodies (MuJoCo mocap bodies) to their frames in `world`."""
        for i in np.flatnonzero(self.mocap >= 0):
            self.data.mocap_pos[self.mocap[i]] = world[i, :3, 3]
            self.data.mocap_quat[self.mocap[i]] = from_matrix(world[i, :3, :3])

    def _velocity(self, before: NDArray[np.float64], after: NDArray[np.float64],
                  dt: float) -> NDArray[np.float64]:
        qvel = np.zeros(self.model.nv)
        self.mj.mj_differentiatePos(self.model, qvel, dt, before, after)
        return qvel

    # ----------------------------------------------------------------- the Engine protocol
    def place(self, world: NDArray[np.float64], previous: NDArray[np.float64] | None,
              dt: float) -> None:
        d = self.data
        self._move_mocap(world)
        d.qpos[:] = self.qpos_of(world)
        d.qvel[:] = 0.0 if previous is None else self._velocity(self.qpos_of(previous),
                                                                 d.qpos, dt)
        d.qacc_warmstart[:] = 0.0
        self.mj.mj_forward(self.model, d)

    def drive(self, target: NDArray[np.float64] | None, previous: NDArray[np.float64] | None,
              dt: float, strength: float, root_strength: float) -> None:
        if target is not None:
            self._move_mocap(target)
        if target is None or (strength <= 0 and root_strength <= 0):
            self._drive = None
            self.model.dof_damping[:] = self.base_damping
            return
        goal = self.qpos_of(target)
        speed = np.zeros(self.model.nv)
        if previous is not None:
            speed = self._velocity(self.qpos_of(previous), goal, dt)
        gain = np.where(self.root_dof, root_strength, strength)
        kp = gain * self.omega ** 2 * self.inertia
        kd = np.sqrt(gain) * 2.0 * self.omega * self.inertia
        self.model.dof_damping[:] = self.base_damping + kd
        start = goal.copy()
        self.mj.mj_integratePos(self.model, start, speed, -dt)
        self._drive = (start, speed, kp, kd)

    def advance(self, dt: float) -> None:
        m, d = self.model, self.data
        m.opt.timestep = dt
        if self._drive is not None:
            goal, speed, kp, kd = self._drive
            self.mj.mj_integratePos(m, goal, speed, dt)
            error = np.zeros(m.nv)
            self.mj.mj_differentiatePos(m, error, 1.0, d.qpos, goal)
            d.qfrc_applied[:] = kp * error + kd * speed
        else:
            d.qfrc_applied[:] = 0.0
        self.mj.mj_step(m, d)

    def world(self) -> NDArray[np.float64]:
        d = self.data
        self.mj.mj_kinematics(self.model, d)  # mj_step leaves xpos at the step's start
        out = np.zeros((len(self.body_id), 4, 4))
        out[:, :3, :3] = d.xmat[self.body_id].reshape(-1, 3, 3)
        out[:, :3, 3] = d.xpos[self.body_id]
        out[:, 3, 3] = 1.0
        return out

    def hit(self, bone: int, impulse: NDArray[np.float64], point: NDArray[np.float64] | None
            ) -> None:
        m, d = self.model, self.data
        self.mj.mj_forward(m, d)
        body = int(self.body_id[bone])
        at = d.xipos[body] if point is None else point
        jacp = np.zeros((3, m.nv))
        self.mj.mj_jac(m, d, jacp, None, np.asarray(at, dtype=np.float64), body)
        change = np.zeros((1, m.nv))
        self.mj.mj_solveM(m, d, change, (jacp.T @ impulse)[None])
        d.qvel[:] += change[0]
        self.mj.mj_forward(m, d)

    def bad_body(self) -> int | None:
        d = self.data
        warning = d.warning[self.mj.mjtWarning.mjWARN_BADQACC]
        if warning.number:  # MuJoCo reset the state; lastinfo is the bad degree of freedom
            return int(max(self.dof_bone[min(max(warning.lastinfo, 0), self.model.nv - 1)], 0))
        speed = np.where(np.isfinite(d.qvel), np.abs(d.qvel), np.inf)
        worst = int(np.argmax(speed))
        if speed[worst] <= 1e8 and np.isfinite(d.xpos).all():
            return None
        return int(max(self.dof_bone[worst], 0))
