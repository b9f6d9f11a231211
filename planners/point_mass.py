"""Shiller and Gwo's point-mass time-optimal velocity profile, in the plane (thesis §1.3.2, Fig 44).

The vehicle is a point mass m on the profile y(x), at arc length s, with slope angle theta and
signed curvature kappa (positive in a hollow). Per unit mass the normal force is
``n = g cos(theta) + kappa v²`` and the tangential acceleration is
``a = F_t / m - g sin(theta)``. The limits on the speed v at each point:

* contact: ``n >= 0``, so on a crest ``v² <= g cos(theta) / -kappa``;
* sliding: holding the speed must need no more traction than ``mu n``:
  ``g |sin(theta)| <= mu n``;
* engine: the drive torque net of bearing damping must hold the speed uphill:
  ``2 (tau_max - c_b v / r) / r >= m g sin(theta)``;
* tip-over: the force ratio ``|F_t| / N`` stays under half the wheelbase over the CoM height,
  the same inequality as sliding with that ratio for mu.

The maximum velocity curve (MVC) is the pointwise minimum of the contact, sliding and tip-over
limits. The engine's curve is the speed it can hold there, reported beside them but not a
bound on the MVC: short of it the point mass still passes, decelerating, on its momentum (the
forward pass below accounts for that). The time-optimal profile under the MVC
comes from a forward pass at the largest admissible acceleration and a backward pass at the
largest admissible deceleration, each capped by the MVC; the profile is the smaller of the two.

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rough_terrain_gym.envs.traverse.terrain import TerrainProfile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams

MVC_LIMITS = ("contact", "sliding", "tipover")
"""The limits that bound the MVC (the engine's only bounds the accelerations)."""
SPEED_CAP = 100.0
"""m/s: the curves are clipped here where a limit does not bind (flat, straight ground)."""


@dataclasses.dataclass
class PointMassProfile:
    """The MVC, each limit curve, and the time-optimal profile; arrays of shape (k,)."""

    x: np.ndarray
    s: np.ndarray
    mvc: np.ndarray
    limits: dict[str, np.ndarray]
    v: np.ndarray
    t: np.ndarray

    def as_json(self) -> dict:
        xs = self.x.tolist()
        return {
            "mvc": {"x": xs, "v": self.mvc.tolist()},
            "optimal": {"x": xs, "v": self.v.tolist(), "t": self.t.tolist()},
            "limits": {name: {"x": xs, "v": curve.tolist()} for name, curve in self.limits.items()},
        }


def _geometry(terrain: TerrainProfile, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    dy = np.asarray(terrain.slope(x), dtype=np.float64)
    xs, _ys = terrain._ext
    spline = terrain._spline
    ddy = np.zeros_like(dy) if spline is None else np.asarray(spline(np.clip(x, xs[0], xs[-1]), 2))
    theta = np.arctan(dy)
    kappa = ddy / (1.0 + dy * dy) ** 1.5
    return theta, kappa


def velocity_limits(
    params: VehicleParams, theta: np.ndarray, kappa: np.ndarray, cg_height: float
) -> dict[str, np.ndarray]:
    """Each limit curve of the module docstring at the given slope angles and curvatures, m/s."""
    g = params.gravity
    m = params.total_mass
    r = params.wheel_radius
    cap = np.full(theta.shape, SPEED_CAP)
    c, s = np.cos(theta), np.abs(np.sin(theta))
    crest = kappa < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        contact = np.where(crest, np.sqrt(g * c / -kappa), cap)

        def ratio_limit(ratio: float) -> np.ndarray:
            # ratio (g cos + kappa v²) >= g |sin|: on a crest an upper bound on v; past the ratio's
            # angle no speed holds.
            slack = ratio * g * c - g * s
            bound = np.where(crest, np.sqrt(np.maximum(slack, 0.0) / (ratio * -kappa)), cap)
            return np.where(slack < 0.0, 0.0, bound)

        sliding = ratio_limit(params.mu)
        tipover = ratio_limit(0.5 * params.wheelbase / cg_height)
    uphill = np.sin(theta)
    engine = (
        r * (params.max_torque - 0.5 * m * g * r * uphill) / params.bearing_damping
        if params.bearing_damping > 0
        else np.where(0.5 * m * g * r * uphill > params.max_torque, 0.0, cap)
    )
    engine = np.clip(engine, 0.0, SPEED_CAP)
    return {
        name: np.minimum(np.nan_to_num(curve, nan=SPEED_CAP, posinf=SPEED_CAP), SPEED_CAP)
        for name, curve in (("contact", contact), ("sliding", sliding), ("engine", engine), ("tipover", tipover))
    }


def _accelerations(
    params: VehicleParams, theta: float, kappa: float, v: float, tip_ratio: float
) -> tuple[float, float]:
    g = params.gravity
    m = params.total_mass
    r = params.wheel_radius
    normal = max(g * math.cos(theta) + kappa * v * v, 0.0)
    grip = min(params.mu, tip_ratio) * normal
    drive = 2.0 * (params.max_torque - params.bearing_damping * v / r) / (r * m)
    brake = 2.0 * (params.max_torque + params.bearing_damping * v / r) / (r * m)
    a_max = min(grip, max(drive, 0.0)) - g * math.sin(theta)
    a_min = -min(grip, brake) - g * math.sin(theta)
    return a_max, a_min


def time_optimal_profile(
    params: VehicleParams,
    terrain: TerrainProfile,
    start_x: float = 0.0,
    start_speed: float = 0.0,
    ds: float = 0.1,
    cg_height: float | None = None,
) -> PointMassProfile:
    """The MVC and the time-optimal profile from ``start_x`` (at ``start_speed``) to the goal.

    :param cg_height: height of the CoM over the ground, m; default the passenger car's static
        height (wheel radius plus suspension and mount).
    """
    if cg_height is None:
        cg_height = params.wheel_radius + params.suspension_length - params.mount_height
    x = np.arange(start_x, terrain.goal_x + 0.5 * ds, ds)
    theta, kappa = _geometry(terrain, x)
    step = ds * np.sqrt(1.0 + np.tan(theta) ** 2)  # arc length of each x step
    s = np.concatenate([[0.0], np.cumsum(0.5 * (step[1:] + step[:-1]))])
    limits = velocity_limits(params, theta, kappa, cg_height)
    mvc = np.minimum.reduce([limits[name] for name in MVC_LIMITS])
    tip_ratio = 0.5 * params.wheelbase / cg_height
    v = mvc.copy()
    v[0] = min(start_speed, mvc[0])
    for i in range(len(x) - 1):  # forward: as hard as allowed
        a_max, _ = _accelerations(params, theta[i], kappa[i], v[i], tip_ratio)
        dsi = s[i + 1] - s[i]
        v[i + 1] = min(v[i + 1], math.sqrt(max(v[i] ** 2 + 2.0 * a_max * dsi, 0.0)))
    for i in range(len(x) - 1, 0, -1):  # backward: able to brake in time for what follows
        _, a_min = _accelerations(params, theta[i], kappa[i], v[i], tip_ratio)
        dsi = s[i] - s[i - 1]
        v[i - 1] = min(v[i - 1], math.sqrt(max(v[i] ** 2 - 2.0 * a_min * dsi, 0.0)))
    mean = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-6)
    t = np.concatenate([[0.0], np.cumsum(np.diff(s) / mean)])
    return PointMassProfile(x=x, s=s, mvc=mvc, limits=limits, v=v, t=t)
