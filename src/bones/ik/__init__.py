"""Inverse kinematics: damped least squares, CCD, FABRIK, analytic two-bone and aim solvers on
any chain, in 2D and 3D, within joint limits; IK constraints applied to sampled poses; batched
solving.

The constraint names (which need :mod:`bones.anim`) load on first use, so solving a chain
imports no more than it needs.
"""

from typing import Any

from bones.ik.chain import DEFAULT_ITERATIONS, METHODS, OPTIONS, Chain, IKResult, solve
from bones.ik.limits import with_angle_limits, with_ball_socket, with_hinge

_CONSTRAINT_NAMES = ("MIX_CHANNELS", "IKConstraint", "apply_constraints", "sample_with_ik")

__all__ = ["DEFAULT_ITERATIONS", "METHODS", "MIX_CHANNELS", "OPTIONS", "Chain", "IKConstraint",
           "IKResult", "apply_constraints", "sample_with_ik", "solve", "with_angle_limits",
           "with_ball_socket", "with_hinge"]


def __getattr__(name: str) -> Any:
    if name in _CONSTRAINT_NAMES:
        from bones.ik import constraint

        return getattr(constraint, name)
    raise AttributeError(f"module 'bones.ik' has no attribute {name!r}")
