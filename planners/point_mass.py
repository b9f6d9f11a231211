"""Shiller and Gwo's point-mass time-optimal velocity profile, in the plane (thesis §1.3.2, Fig 44).

The vehicle is a point mass m on the profile y(x), at arc length s, with slope angle theta and
signed curvature kappa (positive in a hollow). Per unit mass, with f the tangential force the
ground exerts (forward positive) and v = s' the speed,

* the normal force is ``n = g cos(theta) + kappa v²``;
* the tangential acceleration is ``s'' = f - g sin(theta)``.

The wheels roll without slipping, so f is what the two driven wheels pass to the ground: each
wheel's torque tau in ``[-tau_max, tau_max]`` less its bearing damping ``c_b v / r``, over r.
Shiller and Gwo's limits, all on f at once:

* contact: ``n >= 0``;
* friction (Coulomb): ``|f| <= mu n``;
* torque: ``f`` in ``[2 (-tau_max - c_b v / r) / (r m), 2 (tau_max - c_b v / r) / (r m)]``.

A speed v is admissible at a point iff some f satisfies the three together; the admissible
accelerations there are then the interval ``[f_min - g sin, f_max - g sin]`` with
``f_max = min(mu n, 2 (tau_max - c_b v / r) / (r m))`` and
``f_min = max(-mu n, 2 (-tau_max - c_b v / r) / (r m))``. Zero acceleration need not be among
them: a speed is admissible where the point mass can pass, decelerating or not.

Which limit bounds the maximum velocity curve (MVC), the largest admissible speed at each point:

* contact, on crests (kappa < 0): ``v² <= g cos(theta) / -kappa``. At that speed n = 0, the
  friction cone shrinks to f = 0, and the point mass flies the ground's own curve ballistically
  (on a parabola exactly so: its contact speed is the ballistic one).
* friction never bounds the MVC alone: wherever n >= 0 its cone holds f = 0. The torque range
  holds f = 0 too while full drive torque covers the bearing damping, ``v <= tau_max r / c_b``
  (60 m/s for the passenger car). So short of that speed only contact can bind.
* torque (with friction): past ``tau_max r / c_b`` even full drive torque leaves the wheels
  braking, ``f <= 2 (tau_max - c_b v / r) / (r m) < 0``, and the ground must take that within
  ``mu n``. The speed where ``2 (c_b v / r - tau_max) / (r m) = mu n`` bounds the MVC; it is
  labelled "torque", the actuator bound that meets the friction cone. For the passenger car it
  is 164 m/s on level ground, and under the cap only on gentle crests, just below their contact
  speed (which then exceeds 60 m/s). In a hollow a faster band can be admissible again (n grows
  with v²); the MVC is the top of the band that holds v = 0, which the profile climbs through.
* speed_cap: ``SPEED_CAP`` where none of them binds under it (level or hollow ground).

Friction does bind the profile itself, through the accelerations: ``mu n`` is under the
actuator's force wherever n is low (over a crest at speed), and ``mu g cos`` bounds braking on
a descent.

Two further limits, off by default, are named options of :func:`time_optimal_profile`:

* ``sliding``: the old hold-the-speed rule, that zero acceleration be admissible within the
  grip cone: ``g |sin(theta)| <= mu n``. It is not a limit of the point-mass problem (the point
  mass may pass a crest decelerating) and bounds only the MVC, never the accelerations; on a
  slope steeper than ``atan mu`` it allows no speed at all. It slows single_hill's optimum by a
  quarter second.
* ``tipover``: with the CoM at height h over the ground and the wheels at ±L/2 (L the
  wheelbase), the moment of the tangential force about the CoM unloads one axle completely at
  ``|f| / n = L / (2 h)``. That is a ratio cone on ``|f| / n``, like friction, and it applies
  to the accelerations as well as to the MVC (where it replaces friction in the torque limit and
  is labelled "tipover" there). Only the tighter of the two cones can bind: for the passenger
  car ``L / (2 h) = 3.0 / (2 * 1.34) = 1.12 > mu = 0.7``, so it never does.

The time-optimal profile under the MVC comes from a forward pass at the largest admissible
acceleration at each (point, speed) and a backward pass at the largest admissible deceleration,
each capped by the MVC; each pass integrates ``d(v²)/ds = 2 s''`` with Heun's second-order rule.
Where the forward pass cannot reach the next point (a climb steeper than the point mass can
take at its speed) the profile drops to 0 there: the point mass stalls, and the time to the goal
is then meaningless (each stalled step counts ``ds / 1e-6`` s). Likewise where even the hardest
braking cannot slow it to a slower point ahead (a descent steeper than ``atan mu`` into one), the
backward pass sets 0 there: no profile meets the limits.

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rough_terrain_gym.envs.params import checked_number, flag_setting
from rough_terrain_gym.envs.traverse.terrain import LEAD_IN, TerrainProfile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams

LIMITS = ("contact", "friction", "torque", "speed_cap")
"""Names of the limits of the point-mass problem, as ``PointMassProfile.limit`` and ``.active``
report them; "friction" binds only the accelerations (``active``), never the MVC alone."""
OPTIONS = ("sliding", "tipover")
"""The optional limits of :func:`time_optimal_profile`, off by default, named the same in its output."""
PHASES = ("accelerate", "brake", "mvc")
"""How the optimal profile is held at a point: accelerating at the most the limits allow, braking
at the most they allow (to meet a slower point ahead in time), or at the MVC."""
SPEED_CAP = 100.0
"""m/s: the curves are clipped here where a limit does not bind (level ground, hollows)."""
STALL_SPEED = 1e-6
"""m/s: the speed a stalled step is timed at (it keeps the times finite)."""


@dataclasses.dataclass
class PointMassProfile:
    """The MVC, each limit curve, and the time-optimal profile; arrays of shape (k,).

    :ivar x: m. :ivar s: arc length from ``x[0]``, m. :ivar mvc: the maximum velocity curve, m/s.
    :ivar limits: each limit's own speed bound, m/s, clipped at ``SPEED_CAP``.
    :ivar v: the time-optimal speed, m/s. :ivar t: the time it reaches each point, s.
    :ivar limit: the limit that sets the MVC at each point (``LIMITS`` and the options on).
    :ivar phase: at each point, what holds the optimal profile there (``PHASES``).
    :ivar active: at each point, the limit that does: the MVC's on the MVC, else the bound on the
        tangential force that the acceleration or braking sits on ("torque", "friction" or
        "tipover").
    """

    x: np.ndarray
    s: np.ndarray
    mvc: np.ndarray
    limits: dict[str, np.ndarray]
    v: np.ndarray
    t: np.ndarray
    limit: np.ndarray | None = None
    phase: np.ndarray | None = None
    active: np.ndarray | None = None

    def as_json(self) -> dict:
        xs = self.x.tolist()
        mvc: dict = {"x": xs, "v": self.mvc.tolist()}
        if self.limit is not None:
            mvc["limit"] = [str(name) for name in self.limit]
        optimal: dict = {"x": xs, "v": self.v.tolist(), "t": self.t.tolist()}
        if self.phase is not None:
            optimal["phase"] = [str(name) for name in self.phase]
        if self.active is not None:
            optimal["active"] = [str(name) for name in self.active]
        return {
            "mvc": mvc,
            "optimal": optimal,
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


@dataclasses.dataclass(frozen=True)
class _Forces:
    """The limits on the tangential force per unit mass, f, as ``drive - damping v`` and cones."""

    gravity: float
    drive: float  # m/s²: full torque on both wheels, 2 tau_max / (r m)
    damping: float  # 1/s: both wheels' bearing damping, 2 c_b / (r² m)
    mu: float
    tip_ratio: float | None  # L / (2 h) when the tip-over cone is on

    @classmethod
    def of(cls, params: VehicleParams, tip_ratio: float | None) -> _Forces:
        m, r = params.total_mass, params.wheel_radius
        return cls(
            gravity=params.gravity,
            drive=2.0 * params.max_torque / (r * m),
            damping=2.0 * params.bearing_damping / (r * r * m),
            mu=params.mu,
            tip_ratio=tip_ratio,
        )

    @property
    def grip(self) -> tuple[float, str]:
        """The tighter ratio cone on |f| / n and its name."""
        if self.tip_ratio is not None and self.tip_ratio < self.mu:
            return self.tip_ratio, "tipover"
        return self.mu, "friction"

    def force_range(self, theta: float, kappa: float, v: float) -> tuple[float, float, str, str]:
        """``(f_min, f_max, what bounds f_min, what bounds f_max)`` at a speed at or under the MVC."""
        ratio, grip_name = self.grip
        # Under the MVC n >= 0 and f_min <= f_max but for rounding: clip rather than refuse.
        normal = max(self.gravity * math.cos(theta) + kappa * v * v, 0.0)
        cone = ratio * normal
        top = self.drive - self.damping * v
        bottom = -self.drive - self.damping * v
        f_max, hi_name = (cone, grip_name) if cone <= top else (top, "torque")
        f_min, lo_name = (-cone, grip_name) if -cone >= bottom else (bottom, "torque")
        if f_min > f_max:
            f_min = f_max = 0.5 * (f_min + f_max)
        return f_min, f_max, lo_name, hi_name


def _torque_limit(forces: _Forces, ratio: float, theta: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """The speed where full drive torque less damping meets the back of the cone |f| <= ratio n:
    the lowest root of ``drive - damping v + ratio (g cos + kappa v²) = 0``, m/s (inf if none)."""
    c = forces.drive + ratio * forces.gravity * np.cos(theta)
    b = forces.damping
    k = -ratio * kappa  # > 0 on a crest
    disc = b * b + 4.0 * k * c
    with np.errstate(divide="ignore", invalid="ignore"):
        # 2c / (b + sqrt(disc)) is the root -b/2k + sqrt(disc)/2k on a crest and the lower of
        # the two in a hollow, without the cancellation; it is c / b on level ground.
        root = 2.0 * c / (b + np.sqrt(np.maximum(disc, 0.0)))
    return np.where((disc < 0.0) | ~np.isfinite(root), np.inf, np.maximum(root, 0.0))


def _hold_limit(forces: _Forces, ratio: float, theta: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """The sliding option: the top speed at which ``g |sin| <= ratio n``, m/s (the old rule)."""
    g = forces.gravity
    slack = ratio * g * np.cos(theta) - g * np.abs(np.sin(theta))
    crest = kappa < 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(crest, np.sqrt(np.maximum(slack, 0.0) / (ratio * -kappa)), np.inf)
    # Past the cone's angle no speed holds (in a hollow a fast enough one would: the old rule
    # did not count it, and this option keeps the old rule).
    return np.where(slack < 0.0, 0.0, bound)


def _cg_height(params: VehicleParams, cg_height: float | None) -> float:
    if cg_height is None:
        return params.wheel_radius + params.suspension_length - params.mount_height
    return checked_number("cg_height", cg_height, 0.0, 100.0, lo_open=True, unit="m")


def velocity_limits(
    params: VehicleParams,
    theta: np.ndarray,
    kappa: np.ndarray,
    cg_height: float | None = None,
    *,
    sliding: bool = False,
    tipover: bool = False,
) -> dict[str, np.ndarray]:
    """Each limit's speed bound of the module docstring at the given slope angles (rad) and
    curvatures (1/m), m/s, unclipped (inf where it does not bind): "contact", "torque", and
    "tipover" and "sliding" when those options are on. The torque and tip-over curves are given
    only where they are under the contact speed (beyond it the cone they meet is gone).

    :param cg_height: height of the CoM over the ground, m (the tip-over cone); default the
        passenger car's static height (wheel radius plus suspension and mount).
    """
    theta = np.asarray(theta, dtype=np.float64)
    kappa = np.asarray(kappa, dtype=np.float64)
    sliding, tipover = flag_setting("sliding", sliding), flag_setting("tipover", tipover)
    tip_ratio = 0.5 * params.wheelbase / _cg_height(params, cg_height) if tipover else None
    forces = _Forces.of(params, tip_ratio)
    g = forces.gravity
    with np.errstate(divide="ignore", invalid="ignore"):
        contact = np.where(kappa < 0.0, np.sqrt(g * np.cos(theta) / -kappa), np.inf)

    def cone_limit(ratio: float) -> np.ndarray:
        # Past the contact speed n < 0 and there is no cone to meet: the root there means nothing.
        root = _torque_limit(forces, ratio, theta, kappa)
        return np.where(root < contact, root, np.inf)

    curves = {"contact": contact, "torque": cone_limit(forces.mu)}
    if tip_ratio is not None:
        curves["tipover"] = cone_limit(tip_ratio)
    if sliding:
        curves["sliding"] = _hold_limit(forces, forces.grip[0], theta, kappa)
    return curves


def _heun_step(
    forces: _Forces, v0: float, theta: tuple[float, float], kappa: tuple[float, float], ds: float, cap: float, sign: int
) -> tuple[float, str]:
    """The speed one step of ``ds`` on at the most acceleration (``sign`` 1) or, integrating
    backward, the most deceleration (``sign`` -1), and the bound it starts on."""

    def accel(i: int, v: float) -> tuple[float, str]:
        f_min, f_max, lo, hi = forces.force_range(theta[i], kappa[i], v)
        f, name = (f_max, hi) if sign > 0 else (f_min, lo)
        return f - forces.gravity * math.sin(theta[i]), name

    a0, name = accel(0, v0)
    predicted = v0 * v0 + 2.0 * sign * a0 * ds
    if predicted <= 0.0:
        return 0.0, name
    a1, _ = accel(1, min(math.sqrt(predicted), cap))
    return math.sqrt(max(v0 * v0 + sign * (a0 + a1) * ds, 0.0)), name


def time_optimal_profile(
    params: VehicleParams,
    terrain: TerrainProfile,
    start_x: float = 0.0,
    start_speed: float = 0.0,
    ds: float = 0.05,
    cg_height: float | None = None,
    *,
    sliding: bool = False,
    tipover: bool = False,
) -> PointMassProfile:
    """The MVC and the time-optimal profile from ``start_x`` (at ``start_speed``) to the goal.

    :param start_x: m, on the profile (or its flat lead-in) and short of its goal.
    :param start_speed: m/s; clipped to the MVC there.
    :param ds: the grid's step in x, m. It must resolve the terrain's curvature: on
        ``rough:1000007:0.6``, whose bumps are Gaussians down to 0.3 m wide, a 0.1 m grid misses
        their crests' contact limits and comes out 0.7 m/s too fast over one and 1.7 % too fast to
        the goal; the default (the physics' polyline spacing) is within 0.01 % of a 4 times finer grid.
    :param cg_height: height of the CoM over the ground, m (the tip-over cone only); default the
        passenger car's static height (wheel radius plus suspension and mount).
    :param sliding: add the hold-the-speed limit (module docstring); off in Shiller and Gwo.
    :param tipover: add the tip-over cone ``|f| / n <= wheelbase / (2 cg_height)``.
    """
    lead_in = float(terrain.x[0]) - LEAD_IN  # the flat the spline is extended by
    start_x = checked_number("start_x", start_x, lead_in, terrain.goal_x, hi_open=True, unit="m")
    start_speed = checked_number("start_speed", start_speed, 0.0, math.inf, hi_open=True, unit="m/s")
    ds = checked_number("ds", ds, 0.0, 10.0, lo_open=True, unit="m")
    sliding, tipover = flag_setting("sliding", sliding), flag_setting("tipover", tipover)
    height = _cg_height(params, cg_height)
    x = np.arange(start_x, terrain.goal_x + 0.5 * ds, ds)
    theta, kappa = _geometry(terrain, x)
    step = ds * np.sqrt(1.0 + np.tan(theta) ** 2)  # arc length of each x step
    s = np.concatenate([[0.0], np.cumsum(0.5 * (step[1:] + step[:-1]))])
    curves = velocity_limits(params, theta, kappa, height, sliding=sliding, tipover=tipover)
    names = [*curves, "speed_cap"]
    stack = np.stack([*curves.values(), np.full(x.shape, SPEED_CAP)])
    binding = np.argmin(stack, axis=0)  # the first of equals: speed_cap only where nothing is under it
    mvc = stack[binding, np.arange(x.size)]
    limit = np.array(names, dtype=object)[binding]
    forces = _Forces.of(params, 0.5 * params.wheelbase / height if tipover else None)

    v = mvc.copy()
    v[0] = min(start_speed, mvc[0])
    phase = np.full(x.size, "mvc", dtype=object)
    active = limit.copy()
    for i in range(len(x) - 1):  # forward: as hard as allowed
        reach, bound = _heun_step(
            forces, v[i], (theta[i], theta[i + 1]), (kappa[i], kappa[i + 1]), s[i + 1] - s[i], mvc[i + 1], 1
        )
        if reach < v[i + 1]:
            v[i + 1] = reach
            phase[i + 1], active[i + 1] = "accelerate", bound
    for i in range(len(x) - 1, 0, -1):  # backward: able to brake in time for what follows
        reach, bound = _heun_step(
            forces, v[i], (theta[i], theta[i - 1]), (kappa[i], kappa[i - 1]), s[i] - s[i - 1], mvc[i - 1], -1
        )
        if reach < v[i - 1]:
            v[i - 1] = reach
            phase[i - 1], active[i - 1] = "brake", bound
    if v[0] < mvc[0] and phase[0] == "mvc":  # the start: it leaves accelerating
        phase[0], active[0] = "accelerate", forces.force_range(theta[0], kappa[0], v[0])[3]
    mean = np.maximum(0.5 * (v[1:] + v[:-1]), STALL_SPEED)
    t = np.concatenate([[0.0], np.cumsum(np.diff(s) / mean)])
    limits = {name: np.minimum(curve, SPEED_CAP) for name, curve in curves.items()}
    return PointMassProfile(x=x, s=s, mvc=mvc, limits=limits, v=v, t=t, limit=limit, phase=phase, active=active)
