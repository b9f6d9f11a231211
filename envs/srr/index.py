"""The stability terms of the thesis's performance index (eq 11/12), shared by the env's reward
and the CG reference policy so that both score a pose the same way.

Each stability angle is divided by its value in the nominal pose on level ground, which is what
Appendix B's ``theta_k_nom`` stand for, so that the weights compare like with like (Appendix B's
hard-coded values are another pose's: :func:`~rough_terrain_gym.envs.srr.stability.normalizing_angles`
offers them as ``"appendix_b"``). The thesis's
1/gamma has a pole at gamma = 0; below ``BARRIER_EPS`` it is continued by its second-order
Taylor expansion, so that the index stays finite and smooth through a tipover and the
optimizer's line search never sees infinity.

This module never imports gymnasium.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rough_terrain_gym.envs.srr.rover import RoverParams
from rough_terrain_gym.envs.srr.stability import normalizing_angles

BARRIER_EPS = 0.05
"""Normalized stability angle below which 1/gamma is continued quadratically."""


def nominal_stability_angles(params: RoverParams) -> np.ndarray:
    """gamma'_j: stability angles of the nominal pose on level ground, shape (4,), rad."""
    return normalizing_angles(params, "nominal")


@njit(cache=True, inline="always", error_model="numpy")
def barrier_derivatives(g):
    """``(barrier(g), barrier'(g), barrier''(g))``, branch-free so that loops over poses vectorize."""
    e = BARRIER_EPS
    d = g - e
    inv = 1.0 / (g if g >= e else e)
    value = inv if g >= e else 1.0 / e - d / (e * e) + d * d / (e * e * e)
    slope = -inv * inv if g >= e else -1.0 / (e * e) + 2.0 * d / (e * e * e)
    curvature = 2.0 * inv * inv * inv
    return value, slope, curvature


@njit(cache=True)
def barrier(g):
    """1/g above ``BARRIER_EPS``; its quadratic Taylor continuation below."""
    return barrier_derivatives(g)[0]


@njit(cache=True)
def stability_terms(gamma, gamma_nom, weights, cap):
    """sum_j K_j * min(barrier(gamma_j / gamma'_j), cap): the stability part of Phi."""
    total = 0.0
    for j in range(gamma.shape[0]):
        total += weights[j] * min(barrier(gamma[j] / gamma_nom[j]), cap)
    return total
