"""Inverse kinematics: CCD, FABRIK, analytic two-bone and aim solvers on any chain, in 2D and
3D, within joint limits; IK constraints applied to sampled poses; batched solving."""

from bones.ik.chain import METHODS, Chain, IKResult, solve
from bones.ik.constraint import MIX_CHANNELS, IKConstraint, apply_constraints, sample_with_ik
from bones.ik.limits import with_angle_limits, with_ball_socket, with_hinge

__all__ = ["METHODS", "MIX_CHANNELS", "Chain", "IKConstraint", "IKResult", "apply_constraints",
           "sample_with_ik", "solve", "with_angle_limits", "with_ball_socket", "with_hinge"]
