"""Rotations between the launch frame and the body frame (docs/conventions.md).

Attitude sequence: yaw `psi` about the launch `y` axis, then pitch `theta` about the new
`z` axis, then roll `phi` about the body `x` axis. The body-to-launch matrix is therefore
the product of the three active rotations in that order, R_LB = Ry(psi) Rz(theta) Rx(phi);
launch-to-body is its transpose.
"""

from __future__ import annotations

import math

import numpy as np


def rotation_body_to_launch(phi: float, theta: float, psi: float) -> np.ndarray:
    """Matrix R_LB (3, 3) with v_launch = R_LB @ v_body.

    Its first column, the body x axis in the launch frame, is
    [cos(theta) cos(psi), sin(theta), -cos(theta) sin(psi)]: theta > 0 lifts the nose.
    """
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    # Ry(psi) @ Rz(theta) @ Rx(phi), multiplied out by hand to keep this cheap: the cavity
    # and the vehicle call it every step.
    return np.array(
        [
            [cp * ct, -cp * st * cf + sp * sf, cp * st * sf + sp * cf],
            [st, ct * cf, -ct * sf],
            [-sp * ct, sp * st * cf + cp * sf, -sp * st * sf + cp * cf],
        ]
    )


def rotation_launch_to_body(phi: float, theta: float, psi: float) -> np.ndarray:
    """Matrix R_BL = R_LB^T (3, 3) with v_body = R_BL @ v_launch."""
    return rotation_body_to_launch(phi, theta, psi).T.copy()
