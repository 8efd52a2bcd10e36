"""Inverse kinematics: CCD, FABRIK, analytic two-bone and aim solvers on any chain, in 2D and
3D, within joint limits; IK constraints applied to sampled poses; batched solving."""

from bones.ik.chain import METHODS, Chain, IKResult, solve

__all__ = ["METHODS", "Chain", "IKResult", "solve"]
