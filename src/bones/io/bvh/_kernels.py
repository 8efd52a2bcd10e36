"""Numba kernel turning BVH channel values into local translations and quaternions."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def channels_to_trs(values, pos_cols, rot_cols, rot_axes, translation, rotation):
    """Fill translation (F, J, 3) and rotation (F, J, 4) from raw values (F, C).

    pos_cols (J, 3): the column of each position axis, -1 where the joint has none (the
    translation keeps what it holds, the OFFSET). rot_cols / rot_axes (J, 3): the columns and
    axes (0 x, 1 y, 2 z) of the rotation channels in CHANNELS order, -1 padded; the angles
    are degrees and compose intrinsically, R = R_a0 · R_a1 · R_a2.
    """
    frames = values.shape[0]
    joints = pos_cols.shape[0]
    half = np.pi / 360.0
    for f in range(frames):
        for j in range(joints):
            for a in range(3):
                c = pos_cols[j, a]
                if c >= 0:
                    translation[f, j, a] = values[f, c]
            w, x, y, z = 1.0, 0.0, 0.0, 0.0
            for k in range(3):
                c = rot_cols[j, k]
                if c < 0:
                    break
                h = values[f, c] * half
                cs = np.cos(h)
                sn = np.sin(h)
                axis = rot_axes[j, k]
                # q * (cs, sn e_axis)
                if axis == 0:
                    w, x, y, z = w * cs - x * sn, x * cs + w * sn, y * cs + z * sn, z * cs - y * sn
                elif axis == 1:
                    w, x, y, z = w * cs - y * sn, x * cs - z * sn, y * cs + w * sn, z * cs + x * sn
                else:
                    w, x, y, z = w * cs - z * sn, x * cs + y * sn, y * cs - x * sn, z * cs + w * sn
            rotation[f, j, 0] = w
            rotation[f, j, 1] = x
            rotation[f, j, 2] = y
            rotation[f, j, 3] = z
