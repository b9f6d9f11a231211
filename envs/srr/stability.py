"""Papadopoulos–Rey force–angle stability measure (thesis §2.4, eqs 1–10).

Contacts are ordered clockwise seen from above (z up); tipover axis i runs from contact i to
contact i + 1 and the last back to the first (eqs 1–2). The signed angle of eq 4 is computed
as ``atan2(-(l x f)·a_hat, l·f)`` of the axis normal ``l`` (eq 3) and the net force projected
off the axis (eq 6): its magnitude is eq 4's ``acos(f_hat·l_hat)`` and its sign is eq 5's,
which the thesis text lost: positive when the force line passes inside the support polygon
with respect to that axis, negative when the rover is tipping about it. ``atan2`` keeps the
angle accurate near 0 and near 180 deg, where ``acos`` loses digits.

This module never imports gymnasium.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rough_terrain_gym.envs.srr.rover import (
    APPENDIX_B_NORMALIZING_DEG,
    NORMALIZATIONS,
    RoverParams,
    forward_kinematics,
)


def normalizing_angles(params: RoverParams, normalization: str = "nominal") -> np.ndarray:
    """gamma'_j, what eq 12's stability terms divide by, shape (4,), rad (axis order as
    :func:`force_angle_stability`'s for the clockwise wheels).

    :param normalization: ``"nominal"``: the stability angles of the nominal pose on level
        ground (what Appendix B's ``theta_k_nom`` are meant to be); ``"appendix_b"``: Appendix
        B's hard-coded constants (:data:`~rough_terrain_gym.envs.srr.rover.APPENDIX_B_NORMALIZING_DEG`),
        which are not its nominal pose's, for running eq 12 as printed.
    """
    if normalization == "appendix_b":
        return np.radians(np.asarray(APPENDIX_B_NORMALIZING_DEG, dtype=np.float64))
    if normalization != "nominal":
        raise ValueError(f"normalization must be one of {list(NORMALIZATIONS)}, got {normalization!r}")
    geo = forward_kinematics(params, params.joint_nominal)
    return force_angle_stability(geo.contacts, geo.com, np.array([0.0, 0.0, -params.weight]))


def force_angle_stability(
    contacts: np.ndarray,
    com: np.ndarray,
    force: np.ndarray,
    moment: np.ndarray | None = None,
) -> np.ndarray:
    """Signed stability angle of each tipover axis, in rad.

    :param contacts: shape (..., m, 3), ground contact points in the world frame, in m,
        clockwise seen from above, m >= 3.
    :param com: shape (..., 3), centre of mass, in m.
    :param force: shape (..., 3), net force on the centre of mass (gravity plus any
        manipulation force, eq 8), in N.
    :param moment: shape (..., 3), net moment about the centre of mass (eqs 9–10), in N m;
        ``None`` for none.
    :return: shape (..., m): angle i belongs to the axis from contact i to contact i + 1.
    """
    contacts = np.asarray(contacts, dtype=np.float64)
    com = np.asarray(com, dtype=np.float64)
    force = np.asarray(force, dtype=np.float64)
    if contacts.ndim < 2 or contacts.shape[-1] != 3 or contacts.shape[-2] < 3:
        raise ValueError(f"contacts must have shape (..., m>=3, 3), got {contacts.shape}")
    if com.shape[-1:] != (3,) or force.shape[-1:] != (3,):
        raise ValueError(f"com and force must end in a length-3 axis, got {com.shape} and {force.shape}")
    p = contacts - com[..., None, :]  # vectors from the centre of mass, as in eq 1
    p_next = np.roll(p, -1, axis=-2)
    axis = p_next - p  # eqs 1-2
    length = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(length <= 1e-12):
        raise ValueError("two consecutive contact points coincide: a tipover axis has zero length")
    a_hat = axis / length
    normal = p_next - np.sum(p_next * a_hat, axis=-1, keepdims=True) * a_hat  # eq 3
    f = np.broadcast_to(force[..., None, :], normal.shape)
    if moment is not None:
        moment = np.asarray(moment, dtype=np.float64)
        if moment.shape[-1:] != (3,):
            raise ValueError(f"moment must end in a length-3 axis, got {moment.shape}")
        n_axis = np.sum(moment[..., None, :] * a_hat, axis=-1, keepdims=True) * a_hat  # eq 10
        l_sq = np.sum(normal * normal, axis=-1, keepdims=True)
        f = f + np.cross(normal, n_axis) / l_sq  # eq 9: (l_hat x n_i) / |l|
    f_perp = f - np.sum(f * a_hat, axis=-1, keepdims=True) * a_hat  # eq 6
    sin_part = -np.sum(np.cross(normal, f_perp) * a_hat, axis=-1)
    cos_part = np.sum(normal * f_perp, axis=-1)
    return np.arctan2(sin_part, cos_part)


@njit(cache=True, inline="always")
def axis_sin_cos(px, py, pz, qx, qy, qz, fx, fy, fz, mx, my, mz):
    """The signed angle of one tipover axis as the two arguments of ``atan2`` (compiled).

    ``p`` and ``q`` are the axis's contacts relative to the centre of mass, ``f`` the net force
    and ``m`` the net moment. Straight-line arithmetic, so that a caller looping over poses
    is vectorized by the compiler.

    :return: ``(sin_part, cos_part)``: the angle is ``atan2(sin_part, cos_part)``.
    """
    ax = qx - px
    ay = qy - py
    az = qz - pz
    inv = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    ax *= inv
    ay *= inv
    az *= inv
    d = qx * ax + qy * ay + qz * az
    lx = qx - d * ax
    ly = qy - d * ay
    lz = qz - d * az
    # eq 9: the moment's axial part, as a force couple at the axis normal (adds zero without one).
    dn = mx * ax + my * ay + mz * az
    nx = dn * ax
    ny = dn * ay
    nz = dn * az
    inv_l_sq = 1.0 / (lx * lx + ly * ly + lz * lz)
    fx += (ly * nz - lz * ny) * inv_l_sq
    fy += (lz * nx - lx * nz) * inv_l_sq
    fz += (lx * ny - ly * nx) * inv_l_sq
    d = fx * ax + fy * ay + fz * az
    fx -= d * ax
    fy -= d * ay
    fz -= d * az
    cx = ly * fz - lz * fy
    cy = lz * fx - lx * fz
    cz = lx * fy - ly * fx
    return -(cx * ax + cy * ay + cz * az), lx * fx + ly * fy + lz * fz


@njit(cache=True)
def stability_angles_kernel(contacts, com, force, moment, out):
    """Compiled :func:`force_angle_stability` for one pose with four contacts.

    :param contacts: shape (4, 3); :param com: (3,); :param force: (3,);
    :param moment: (3,), zeros for none; :param out: (4,), written.
    """
    for i in range(4):
        j = (i + 1) % 4
        s, c = axis_sin_cos(
            contacts[i, 0] - com[0],
            contacts[i, 1] - com[1],
            contacts[i, 2] - com[2],
            contacts[j, 0] - com[0],
            contacts[j, 1] - com[1],
            contacts[j, 2] - com[2],
            force[0],
            force[1],
            force[2],
            moment[0],
            moment[1],
            moment[2],
        )
        out[i] = math.atan2(s, c)
