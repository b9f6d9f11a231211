"""The thesis's nine-DOF planar vehicle (Chapter 3, §3.2, Table 1, Appendix C) on pymunk.

A body (x, y, pitch) and two wheels (x, y, spin), each with its own mass and inertia. pymunk
integrates the three bodies (gravity, ballistic flight) and detects the body touching the
terrain; the force laws of Appendix C are compiled with numba and applied every physics step:

* suspension: ``F_i = K dX_i + C dX_i'`` with K and C diagonal in the body frame, rotated into
  the world, acting between the body's mount point and the wheel centre;
* tire: a spring–damper on the wheel's penetration of the terrain along the contact normal,
  pushing only, zero out of contact;
* traction: the thesis's estimate, generalized: the tangential force that keeps the contact
  point from slipping over this step, given the drive and bearing torques and every other force
  on the wheel, capped at mu N; beyond the cap the wheel slips;
* bearing damping ``tau_d = -C_bearing (omega_wheel - omega_body)``, the drive torque's
  reaction on the body.

Frames: x forward (toward the goal), y up; pitch positive nose up. Wheel 0 is the front one.

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pymunk
import yaml
from numba import njit

# pymunk's own cffi layer: the calls its Body properties make, without building a Vec2d for
# every read; the per-step Python work is what limits the env's speed.
from pymunk._chipmunk import lib as _lib

from rough_terrain_gym.envs.params import checked_number, is_real, read_parameter_file, shown, strict_fields
from rough_terrain_gym.envs.traverse import chipmunk
from rough_terrain_gym.envs.traverse.chipmunk import (
    LAYOUT_ANGLE,
    LAYOUT_FX,
    LAYOUT_FY,
    LAYOUT_PX,
    LAYOUT_PY,
    LAYOUT_SPIN,
    LAYOUT_TORQUE,
    LAYOUT_VX,
    LAYOUT_VY,
    load_word,
    space_step,
    store_word,
)
from rough_terrain_gym.envs.traverse.terrain import TerrainProfile

PARAMETER_RANGES: dict[str, tuple[float, float, str]] = {
    "gravity": (0.0, 100.0, "m/s²"),
    "body_mass": (0.0, 1e5, "kg"),
    "body_length": (0.0, 100.0, "m"),
    "body_height": (0.0, 100.0, "m"),
    "wheel_mass": (0.0, 1e4, "kg"),
    "wheel_radius": (0.0, 10.0, "m"),
    "wheelbase": (0.0, 100.0, "m"),
    "mount_height": (-10.0, 10.0, "m"),
    "suspension_length": (0.0, 10.0, "m"),
    "suspension_k_x": (0.0, 1e9, "N/m"),
    "suspension_k_y": (0.0, 1e9, "N/m"),
    "suspension_c": (0.0, 1e7, "N s/m"),
    "tire_k": (0.0, 1e9, "N/m"),
    "tire_c": (0.0, 1e7, "N s/m"),
    "mu": (0.0, 10.0, ""),
    "bearing_damping": (0.0, 1e5, "N m s/rad"),
    "max_torque": (0.0, 1e6, "N m"),
    "max_pitch_deg": (0.0, 179.0, "deg"),
}
"""Allowed range and unit of every vehicle parameter. A range that starts at 0 excludes it,
except for ``NON_NEGATIVE`` ones, where 0 is a real car (no damping, ice). The upper ends
keep every force of the model far from float overflow (a 1e300 kg body made one step a jump of
10^300 m); masses small against the springs are bounded by :func:`max_stable_dt` instead."""
NON_NEGATIVE = ("suspension_c", "tire_c", "mu", "bearing_damping")


@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """Masses, geometry, force-law constants and limits of the planar vehicle (SI units)."""

    gravity: float = 9.81
    """Gravitational acceleration, m/s²."""
    body_mass: float = 534.0
    """Body (sprung) mass, kg (Table 1)."""
    body_length: float = 4.0
    """Length of the body box, m: its inertia and its contact with the terrain."""
    body_height: float = 0.8
    """Height of the body box, m."""
    wheel_mass: float = 36.6
    """Mass of each wheel, kg (Table 1)."""
    wheel_radius: float = 0.5
    """Wheel radius, m (§3.4)."""
    wheelbase: float = 3.0
    """Distance between the suspension mounts, m (§3.4)."""
    mount_height: float = -0.3
    """Height of the suspension mounts relative to the body's CoM (L_iy), m."""
    suspension_length: float = 0.54
    """Unloaded length from mount to wheel centre, m."""
    suspension_k_x: float = 1.87e6
    """Suspension stiffness along body x, N/m (Table 1)."""
    suspension_k_y: float = 1.87e4
    """Suspension stiffness along body y, N/m (Table 1)."""
    suspension_c: float = 1398.0
    """Suspension damping, both body axes, N s/m (Table 1)."""
    tire_k: float = 1.84e5
    """Tire stiffness, N/m (Table 1)."""
    tire_c: float = 1398.0
    """Tire damping, N s/m (Table 1)."""
    mu: float = 0.7
    """Coulomb friction coefficient (§3.4)."""
    bearing_damping: float = 5.0
    """Wheel-bearing viscous damping, N m s/rad (§3.4)."""
    max_torque: float = 600.0
    """Drive/brake torque limit per wheel, N m: the Table 1 car climbs 20 deg from rest at full
    torque (it needs 509 N m), and torque alone holds it on at most asin(2 tau / (W r)) = 23.8 deg."""
    max_pitch_deg: float = 45.0
    """Pitch beyond which the vehicle has failed (§3.3.1's phi_max), deg."""

    def __post_init__(self) -> None:
        for name, (low, high, unit) in PARAMETER_RANGES.items():
            positive = low == 0.0 and name not in NON_NEGATIVE
            checked_number(f"vehicle parameter {name!r}", getattr(self, name), low, high, unit=unit, lo_open=positive)
        # A parameter set must describe a car that can stand on flat ground: otherwise its first
        # step is a launch from far inside the ground (tire_k = 1 N/m put the car 2,977 m under).
        weight = self.total_mass * self.gravity
        masses = "'body_mass', 'wheel_mass', 'gravity'"
        tire_sag = 0.5 * weight / self.tire_k
        rim_gap = (1.0 - RIM_FRACTION) * self.wheel_radius
        if tire_sag >= rim_gap:
            raise ValueError(
                f"vehicle parameters 'tire_k' ({self.tire_k:g} N/m), 'wheel_radius' and {masses} disagree: at "
                f"rest each tire would compress {tire_sag:.4g} m, past its rim at {rim_gap:.4g} m"
            )
        suspension_sag = 0.5 * self.body_mass * self.gravity / self.suspension_k_y
        if suspension_sag >= self.suspension_length:
            raise ValueError(
                f"vehicle parameters 'suspension_k_y' ({self.suspension_k_y:g} N/m), 'suspension_length' and "
                f"{masses} disagree: at rest the suspension would sag {suspension_sag:.4g} m, past its length "
                f"{self.suspension_length:g} m"
            )
        clearance = (
            -self.mount_height
            + (self.suspension_length - suspension_sag)
            + (self.wheel_radius - tire_sag)
            - 0.5 * self.body_height
        )
        if clearance <= 0.0:
            raise ValueError(
                f"vehicle parameters 'mount_height', 'suspension_length', 'wheel_radius', 'body_height' and the "
                f"sag ({masses}, 'suspension_k_y', 'tire_k') put the body {-clearance:.4g} m into flat ground at rest"
            )

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> VehicleParams:
        """Build from a mapping, refusing unknown keys."""
        return cls(**strict_fields(cls, values, "vehicle"))

    @classmethod
    def load(cls, name_or_path: str | Path = "passenger", **overrides: Any) -> VehicleParams:
        """A shipped set (``"passenger"``, ``"mars_rover"``) or a YAML path, with overrides."""
        text = None
        if isinstance(name_or_path, str) and name_or_path in VEHICLES:
            text = resources.files("rough_terrain_gym.configs").joinpath(VEHICLES[name_or_path]).read_text()
        else:
            if not isinstance(name_or_path, (str, Path)):
                raise ValueError(f"vehicle_set must be {sorted(VEHICLES)} or a YAML path, got {name_or_path!r}")
            if not Path(name_or_path).exists():
                raise ValueError(f"unknown vehicle {str(name_or_path)!r}: neither {sorted(VEHICLES)} nor a file")
            text = read_parameter_file(name_or_path, "vehicle")
        try:
            data = yaml.safe_load(text) or {}
        except yaml.YAMLError as err:
            raise ValueError(f"vehicle parameter file is not valid YAML: {str(err).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ValueError("a vehicle parameter file must hold a mapping of name: value")
        data.update(overrides)
        return cls.from_dict(data)

    @property
    def body_inertia(self) -> float:
        """Body moment of inertia about its CoM, kg m² (a uniform box)."""
        return self.body_mass * (self.body_length**2 + self.body_height**2) / 12.0

    @property
    def wheel_inertia(self) -> float:
        """Wheel moment of inertia, kg m² (a uniform disk, as the thesis's 2/3 factor assumes)."""
        return 0.5 * self.wheel_mass * self.wheel_radius**2

    @property
    def total_mass(self) -> float:
        return self.body_mass + 2 * self.wheel_mass

    def as_array(self) -> np.ndarray:
        """The flat vector the compiled force kernel reads (layout: the ``V_*`` indices)."""
        return np.array(
            [
                self.gravity,
                self.body_mass,
                self.body_inertia,
                self.wheel_mass,
                self.wheel_inertia,
                self.wheel_radius,
                0.5 * self.wheelbase,
                self.mount_height,
                self.suspension_length,
                self.suspension_k_x,
                self.suspension_k_y,
                self.suspension_c,
                self.tire_k,
                self.tire_c,
                self.mu,
                self.bearing_damping,
            ]
        )


VEHICLES = {"passenger": "vehicle_passenger.yml", "mars_rover": "vehicle_mars_rover.yml"}
"""Shipped parameter sets, by name."""

(V_G, V_MB, V_IB, V_MW, V_IW, V_R, V_HALF_WB, V_MOUNT_Y, V_L0, V_KX, V_KY, V_CS, V_KT, V_CT, V_MU, V_CB) = range(16)

# State layout: body (x, y, phi, vx, vy, omega), then each wheel (x, y, theta, vx, vy, omega).
STATE_SIZE = 18
BODY, FRONT_WHEEL, REAR_WHEEL = 0, 6, 12
"""Where each part's six entries start in the state."""
PART_X, PART_Y, PART_ANGLE, PART_VX, PART_VY, PART_SPIN = range(6)
"""Each part's entries, from its start: position, angle (pitch for the body), velocity, rate."""
BODY_X, BODY_Y, BODY_PITCH, BODY_VX, BODY_VY, BODY_PITCH_RATE = range(BODY, BODY + 6)
WHEEL_Y = (FRONT_WHEEL + PART_Y, REAR_WHEEL + PART_Y)
WHEEL_VY = (FRONT_WHEEL + PART_VY, REAR_WHEEL + PART_VY)
WHEEL_ANGLE = (FRONT_WHEEL + PART_ANGLE, REAR_WHEEL + PART_ANGLE)
WHEEL_SPIN = (FRONT_WHEEL + PART_SPIN, REAR_WHEEL + PART_SPIN)


class Failure(str, enum.Enum):
    """Why a traverse fails (§3.3.1), as the env and the planner name it."""

    PITCH = "pitch"
    REARWARD = "rearward"
    STALL = "stall"
    BODY_CONTACT = "body_contact"
    NUMERICAL = "numerical"


REARWARD_SPEED = 0.2
"""m/s backward along x that is a failure: the vehicle is moving away from the goal."""
# Diagnostics written by the force kernel, per wheel: normal force, friction force, slip velocity
# (contact point along the tangent), compression, contact flag, suspension deflection x/y (body
# frame) and its rates x/y.
D_NORMAL, D_FRICTION, D_SLIP, D_COMPRESSION, D_CONTACT, D_DEF_X, D_DEF_Y, D_RATE_X, D_RATE_Y = range(9)
DIAG_SIZE = 9


@njit(cache=True)
def nearest_on_profile(xs0, dx, ys, px, py, reach):
    """Nearest point of the polyline (x = xs0 + i dx, y = ys[i]) to (px, py) within ``reach`` in x.

    Returns ``(distance, qx, qy)``; the distance is signed, negative below the surface.
    """
    n = ys.shape[0]
    i0 = max(int((px - reach - xs0) / dx) - 1, 0)
    i1 = min(int((px + reach - xs0) / dx) + 2, n - 1)
    best = 1e300
    qx = px
    qy = py
    for i in range(i0, i1):
        ax = xs0 + i * dx
        ay = ys[i]
        ex = dx
        ey = ys[i + 1] - ay
        t = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
        t = min(max(t, 0.0), 1.0)
        cx = ax + t * ex
        cy = ay + t * ey
        d2 = (px - cx) ** 2 + (py - cy) ** 2
        if d2 < best:
            best = d2
            qx = cx
            qy = cy
    if best == 1e300:
        return 1e300, px, py  # off the mapped ground: nothing to touch
    d = math.sqrt(best)
    # Below the surface if under the polyline at px.
    j = min(max(int((px - xs0) / dx), 0), n - 2)
    f = min(max((px - xs0) / dx - j, 0.0), 1.0)
    surface = ys[j] * (1.0 - f) + ys[j + 1] * f
    return (d if py >= surface else -d), qx, qy


@njit(cache=True)
def vehicle_forces(v, s, torque, xs0, dx, ys, dt, out, diag):
    """Appendix C's force laws for state ``s`` (18,) and drive torques (2,), N m.

    Writes into ``out`` (9,) the applied force x, y and torque on the body and on each wheel
    (gravity excluded: pymunk applies it), and into ``diag`` (2, 9) the per-wheel diagnostics.
    Returns the largest slip speed of a wheel in contact, m/s.
    """
    worst_slip = 0.0
    for k in range(9):
        out[k] = 0.0
    bx, by, phi, bvx, bvy, bw = s[0], s[1], s[2], s[3], s[4], s[5]
    c = math.cos(phi)
    sn = math.sin(phi)
    r = v[V_R]
    g = v[V_G]
    m_w = v[V_MW]
    i_w = v[V_IW]
    for i in range(2):
        o = 6 + 6 * i
        wx, wy, wvx, wvy, ww = s[o], s[o + 1], s[o + 3], s[o + 4], s[o + 5]
        # --- suspension, in the body frame: mount at (+-half wheelbase, mount_y) -----------
        lx = v[V_HALF_WB] if i == 0 else -v[V_HALF_WB]
        ly = v[V_MOUNT_Y]
        mx = bx + c * lx - sn * ly
        my = by + sn * lx + c * ly
        mvx = bvx - bw * (my - by)
        mvy = bvy + bw * (mx - bx)
        relx = wx - mx
        rely = wy - my
        # Deflection of the wheel from its unloaded place (0, -L0) below the mount, body frame.
        dxb = c * relx + sn * rely
        dyb = -sn * relx + c * rely + v[V_L0]
        rvx = wvx - mvx
        rvy = wvy - mvy
        # Rate in the body frame: R^T (v_rel) - omega x (R^T rel).
        ddx = c * rvx + sn * rvy + bw * (-sn * relx + c * rely)
        ddy = -sn * rvx + c * rvy - bw * (c * relx + sn * rely)
        fbx = -(v[V_KX] * dxb + v[V_CS] * ddx)  # on the wheel, body frame
        fby = -(v[V_KY] * dyb + v[V_CS] * ddy)
        fsx = c * fbx - sn * fby  # world frame
        fsy = sn * fbx + c * fby
        diag[i, D_DEF_X] = dxb
        diag[i, D_DEF_Y] = dyb
        diag[i, D_RATE_X] = ddx
        diag[i, D_RATE_Y] = ddy
        out[0] -= fsx
        out[1] -= fsy
        out[2] -= (mx - bx) * fsy - (my - by) * fsx
        # --- bearing damping and drive torque, with their reactions on the body ----------
        # A positive drive torque turns the wheel clockwise, rolling it forward (+x).
        tau = -torque[i] - v[V_CB] * (ww - bw)
        out[2] -= tau
        fwx = fsx
        fwy = fsy
        tw = tau
        # --- tire: spring-damper on the penetration along the contact normal ---------------
        dist, qx, qy = nearest_on_profile(xs0, dx, ys, wx, wy, r)
        normal = 0.0
        friction = 0.0
        slip = 0.0
        compression = r - dist
        if compression > 0.0:
            if abs(dist) > 1e-9:
                # Signed distance: below the surface this turns the normal back up.
                nx = (wx - qx) / dist
                ny = (wy - qy) / dist
            else:  # the centre is on the surface: push straight up
                nx = 0.0
                ny = 1.0
            rate = -(wvx * nx + wvy * ny)
            normal = max(v[V_KT] * compression + v[V_CT] * rate, 0.0)
            tx = ny  # tangent, pointing forward along the ground
            ty = -nx
            lever_x = qx - wx
            lever_y = qy - wy
            # Contact-point velocity along the tangent: centre velocity plus omega x lever.
            slip = (wvx - ww * lever_y) * tx + (wvy + ww * lever_x) * ty
            # Tangential acceleration of the contact point that the other loads would cause.
            arm = lever_x * ty - lever_y * tx  # (lever x t)_z
            a_other = ((fwx + normal * nx) * tx + (fwy + normal * ny - m_w * g) * ty) / m_w + tw * arm / i_w
            inv_eff = 1.0 / m_w + arm * arm / i_w
            # The traction that stops the contact point slipping over this step, capped at mu N.
            friction = (-slip / dt - a_other) / inv_eff
            cap = v[V_MU] * normal
            friction = min(max(friction, -cap), cap)
            fwx += normal * nx + friction * tx
            fwy += normal * ny + friction * ty
            tw += lever_x * (friction * ty) - lever_y * (friction * tx)
        else:
            compression = 0.0
        diag[i, D_NORMAL] = normal
        diag[i, D_FRICTION] = friction
        diag[i, D_SLIP] = slip
        diag[i, D_COMPRESSION] = compression
        diag[i, D_CONTACT] = 1.0 if normal > 0.0 else 0.0
        out[3 + 3 * i] = fwx
        out[4 + 3 * i] = fwy
        out[5 + 3 * i] = tw
        if normal > 0.0:
            worst_slip = max(worst_slip, abs(slip))
    return worst_slip


@njit(cache=True)
def advance_compiled(
    v, bodies, layout, step_function, space, torque, xs0, dx, ys, dt, steps, s, forces, diag
):  # pragma: no cover  (compiled; tested against the cffi loop it replaces, bit for bit)
    """``steps`` physics steps inside compiled code: ``VehicleSim.advance``'s loop, reading and
    writing chipmunk's bodies at ``bodies`` (addresses) through ``layout`` (word offsets, see
    :func:`chipmunk.body_layout`) and stepping the space at ``space`` with ``cpSpaceStep`` at
    ``step_function``. Returns the sum over the steps of the largest slip speed in contact."""
    slip_total = 0.0
    for _ in range(steps):
        for k in range(3):
            b = bodies[k]
            o = 6 * k
            vx = load_word(b, layout[LAYOUT_VX])
            vy = load_word(b, layout[LAYOUT_VY])
            w = load_word(b, layout[LAYOUT_SPIN])
            s[o] = load_word(b, layout[LAYOUT_PX]) + vx * dt
            s[o + 1] = load_word(b, layout[LAYOUT_PY]) + vy * dt
            s[o + 2] = load_word(b, layout[LAYOUT_ANGLE]) + w * dt
            s[o + 3] = vx
            s[o + 4] = vy
            s[o + 5] = w
        slip_total += vehicle_forces(v, s, torque, xs0, dx, ys, dt, forces, diag)
        for k in range(3):
            b = bodies[k]
            store_word(b, layout[LAYOUT_FX], forces[3 * k])
            store_word(b, layout[LAYOUT_FY], forces[3 * k + 1])
            store_word(b, layout[LAYOUT_TORQUE], forces[3 * k + 2])
        space_step(step_function, space, dt)
    return slip_total


@njit(cache=True)
def read_state(bodies, layout, out):  # pragma: no cover  (compiled)
    """The 18-vector of the bodies at ``bodies`` into ``out``."""
    for k in range(3):
        b = bodies[k]
        o = 6 * k
        out[o] = load_word(b, layout[LAYOUT_PX])
        out[o + 1] = load_word(b, layout[LAYOUT_PY])
        out[o + 2] = load_word(b, layout[LAYOUT_ANGLE])
        out[o + 3] = load_word(b, layout[LAYOUT_VX])
        out[o + 4] = load_word(b, layout[LAYOUT_VY])
        out[o + 5] = load_word(b, layout[LAYOUT_SPIN])
    return out


@njit(cache=True)
def energy_of(v, s, xs0, dx, ys, dt, forces, diag):  # pragma: no cover  (compiled)
    """``(kinetic, gravitational, spring)`` energy of state ``s``, J; ``forces`` and ``diag``
    are scratch."""
    kinetic = 0.5 * v[V_MB] * (s[3] ** 2 + s[4] ** 2) + 0.5 * v[V_IB] * s[5] ** 2
    potential = v[V_MB] * v[V_G] * s[1]
    for i in range(2):
        o = 6 + 6 * i
        kinetic += 0.5 * v[V_MW] * (s[o + 3] ** 2 + s[o + 4] ** 2) + 0.5 * v[V_IW] * s[o + 5] ** 2
        potential += v[V_MW] * v[V_G] * s[o + 1]
    vehicle_forces(v, s, np.zeros(2), xs0, dx, ys, dt, forces, diag)
    spring = 0.0
    for i in range(2):
        spring += 0.5 * (v[V_KX] * diag[i, D_DEF_X] ** 2 + v[V_KY] * diag[i, D_DEF_Y] ** 2)
        spring += 0.5 * v[V_KT] * diag[i, D_COMPRESSION] ** 2
    return kinetic, potential, spring


NON_FINITE, TOO_FAST, OFF_GROUND = 1, 2, 3
"""What :func:`unphysical` finds wrong with a state (0: nothing)."""


@njit(cache=True)
def unphysical(s, x_start, x_end, floor, speed_limit):  # pragma: no cover  (compiled)
    """``(problem, fastest)``: 0 or what is wrong with the 18-vector ``s`` (``NON_FINITE``, then
    ``TOO_FAST``: a part faster than ``speed_limit``, then ``OFF_GROUND``: a part outside
    ``[x_start, x_end]`` or under ``floor``), and the fastest part's speed, m/s."""
    for k in range(s.shape[0]):
        if not math.isfinite(s[k]):
            return NON_FINITE, math.inf
    fastest = 0.0
    for o in range(0, s.shape[0], 6):
        fastest = max(fastest, math.hypot(s[o + 3], s[o + 4]))
    if fastest > speed_limit:
        return TOO_FAST, fastest
    for o in range(0, s.shape[0], 6):
        if s[o] < x_start or s[o] > x_end or s[o + 1] < floor:
            return OFF_GROUND, fastest
    return 0, fastest


DT_SAFETY = 1.5
"""The physics step must stay this factor inside the stiffest mode's stability limit."""


def resting_state(params: VehicleParams, terrain: TerrainProfile, x: float, speed: float = 0.0) -> np.ndarray:
    """The 18-vector of the car standing with its body CoM over ``x`` (pitched with the ground,
    suspension and tires at their static sag), moving at ``speed`` along the ground."""
    p = params
    slope = math.atan(terrain.slope(x))
    sag_susp = 0.5 * p.body_mass * p.gravity / p.suspension_k_y
    sag_tire = 0.5 * p.total_mass * p.gravity / p.tire_k
    length = p.suspension_length - sag_susp
    state = np.zeros(STATE_SIZE)
    c, s = math.cos(slope), math.sin(slope)
    for i, lx in enumerate((0.5 * p.wheelbase, -0.5 * p.wheelbase)):
        gx = x + lx * c
        gy = terrain.height(gx)
        o = 6 + 6 * i
        # Wheel centre along the ground's normal, then the mount above it.
        state[o] = gx - s * (p.wheel_radius - sag_tire)
        state[o + 1] = gy + c * (p.wheel_radius - sag_tire)
        state[o + 3] = speed * c
        state[o + 4] = speed * s
        state[o + 5] = -speed / p.wheel_radius
    # Body: pitched with the slope, mounts `length` above the wheel centres.
    mid_x = 0.5 * (state[6] + state[12])
    mid_y = 0.5 * (state[7] + state[13])
    up = length - p.mount_height
    state[0] = mid_x - s * up
    state[1] = mid_y + c * up
    state[2] = slope
    state[3] = speed * c
    state[4] = speed * s
    return state


def _step_matrix_radius(
    params: VehicleParams, ground: tuple[float, float, np.ndarray], rest: np.ndarray, h: float
) -> float:
    """Spectral radius of one physics step of length ``h``, linearized about ``rest``.

    Chipmunk moves positions first and then velocities with the forces at the new positions:
    q' = q + h v, v' = v + h M^-1 F(q + h v, v), so with K = dF/dq and C = dF/dv the step is
    [[I, h I], [h M^-1 K, I + h M^-1 (h K + C)]]. Traction depends on h itself (it stops the
    contact slipping over one step), so K and C are taken at this h, by central differences.
    """
    v = params.as_array()
    xs0, dx, ys = ground
    positions = [k for body in range(3) for k in range(6 * body, 6 * body + 3)]
    velocities = [k + 3 for k in positions]
    out, diag = np.zeros(9), np.zeros((2, DIAG_SIZE))

    def forces(state):
        vehicle_forces(v, state, np.zeros(2), xs0, dx, ys, h, out, diag)
        return out.copy()

    jac = {}
    for name, columns in (("K", positions), ("C", velocities)):
        m = np.empty((9, 9))
        for j, k in enumerate(columns):
            eps = 1e-7 * max(1.0, abs(rest[k]))
            up, down = rest.copy(), rest.copy()
            up[k] += eps
            down[k] -= eps
            m[:, j] = (forces(up) - forces(down)) / (2.0 * eps)
        jac[name] = m
    inv_mass = 1.0 / np.array(
        [params.body_mass, params.body_mass, params.body_inertia]
        + [params.wheel_mass, params.wheel_mass, params.wheel_inertia] * 2
    )
    a = np.eye(18)
    a[:9, 9:] = h * np.eye(9)
    a[9:, :9] = h * inv_mass[:, None] * jac["K"]
    a[9:, 9:] += h * inv_mass[:, None] * (h * jac["K"] + jac["C"])
    return float(np.abs(np.linalg.eigvals(a)).max())


@functools.lru_cache(maxsize=64)
def max_stable_dt(params: VehicleParams) -> float:
    """The longest physics step, s, at which the car is stable standing, sliding or flying.

    The whole linearized system, not one spring, in each contact regime: tires gripping (their
    traction holds the contact points), tires sliding (friction at its cap, a constant force)
    and wheels in the air. The stiffest are the two where the ground does not hold the wheels,
    which swing along the body's x against the body on the suspension's 1.87e6 N/m: 7.49 ms in
    the air and 7.51 ms sliding for the Table 1 car, 4.71 ms for the Mars rover (gripping: 9.1
    and 5.6 ms). Each is found by bisection on the spectral radius of one step
    (``_step_matrix_radius``).
    """
    from rough_terrain_gym.envs.traverse.terrain import flat

    profile = flat(2.0 * params.wheelbase + 10.0)
    ground = profile.polyline()
    standing = resting_state(params, profile, 0.0)
    # In the air the suspensions unload: linearized about sagging springs, the preload turning
    # with the body would read as a (false) unstable mode.
    flying = standing.copy()
    for i, lx in enumerate((0.5 * params.wheelbase, -0.5 * params.wheelbase)):
        flying[6 + 6 * i] = flying[0] + lx
        flying[7 + 6 * i] = flying[1] + params.mount_height - params.suspension_length
    flying[1::6] += 2.0 * params.wheel_radius
    regimes = ((params, standing), (dataclasses.replace(params, mu=0.0), standing), (params, flying))
    return min(_stable_limit(p, ground, rest) for p, rest in regimes)


def _stable_limit(params: VehicleParams, ground: tuple[float, float, np.ndarray], rest: np.ndarray) -> float:
    low, high = 1e-7, 0.1
    if _step_matrix_radius(params, ground, rest, high) <= 1.0 + MARGINAL:
        return high
    for _ in range(40):  # to a relative 1e-5 of the bracket
        mid = math.sqrt(low * high)
        if _step_matrix_radius(params, ground, rest, mid) <= 1.0 + MARGINAL:
            low = mid
        else:
            high = mid
    return low


MARGINAL = 1e-3
"""How far above 1 the step's spectral radius may lie and still count as stable. The free
motions (rolling along flat ground, flight) have eigenvalue 1 in Jordan blocks, which the
finite-difference Jacobian's rounding splits by about the square root of its error; an
oscillation past its limit leaves the unit circle through -1 steeply, so the limit moves by
under 1e-6 for this tolerance."""


def check_time_step(params: VehicleParams, dt: Any, name: str = "dt") -> float:
    """``dt`` as a float if it is a positive step within the car's stable range (with
    ``DT_SAFETY``) and at most 10 ms; else ValueError naming the limit."""
    limit = min(max_stable_dt(params) / DT_SAFETY, 0.01)
    if not (is_real(dt) and 0.0 < dt <= limit):
        raise ValueError(
            f"{name} must be a physics step in (0, {limit:.4g}] s for this vehicle (its stiffest mode is stable "
            f"up to {max_stable_dt(params):.4g} s, kept a factor {DT_SAFETY:g} inside), got {shown(dt)}"
        )
    return float(dt)


SPEED_LIMIT = 100.0
"""m/s: the fastest any part of the car may move. The Table 1 car's top speed on level ground is
60 m/s (full torque against bearing damping); contact is validated to 90 m/s
(``tests/envs/traverse/test_tunnelling.py``). Beyond this the state is taken for a blow-up."""
ENERGY_SLACK_FRACTION = 0.25
"""Energy a control interval may gain beyond the drive's work, as a fraction of the car's
kinetic and spring energy at its start (plus ``ENERGY_SLACK_HEIGHT``): the integrator's and the
contact solver's errors are far below this; a blow-up multiplies the energy many times over."""
ENERGY_SLACK_HEIGHT = 0.5
"""m: the slack also allows the whole car's weight raised this far (the contact solver pushing
a rim out of the ground adds potential energy)."""


RIM_FRACTION = 0.6
"""Rim radius as a fraction of the wheel radius: the tire bottoms out at 40 % compression."""
BODY_CONTACT_TOLERANCE = 0.005
"""m: the body's ground polygons follow the wheels' polyline within this."""
BODY_CONTACT_MAX_RUN = 20
"""Most polyline segments merged into one ground polygon (1 m)."""


@njit(cache=True)
def merged_surface(ys, dx, tolerance, max_run):
    """Indices of the polyline points kept when runs of segments that one chord follows within
    ``tolerance`` are merged: few polygons on smooth ground, every point on a sharp ridge."""
    n = ys.shape[0]
    keep = np.empty(n, dtype=np.int64)
    keep[0] = 0
    count = 1
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n and j + 1 - i <= max_run:
            ok = True
            slope = (ys[j + 1] - ys[i]) / (j + 1 - i)
            for k in range(i + 1, j + 1):
                if abs(ys[i] + slope * (k - i) - ys[k]) > tolerance:
                    ok = False
                    break
            if not ok:
                break
            j += 1
        keep[count] = j
        count += 1
        i = j
    return keep[:count]


_BODY_TYPE = 1
_TERRAIN_TYPE = 2


def _body_touches(arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
    data["body_contact"] = True  # a failure; chipmunk still resolves it, so nothing passes through


class VehicleSim:
    """The vehicle on a terrain profile in its own pymunk Space, stepped at a fixed dt.

    :param params: the vehicle. :param terrain: the ground profile. :param dt: physics step, s.
    :param compiled: run the physics steps in compiled code that reads and writes chipmunk's
        bodies directly (the default, where :func:`chipmunk.body_layout` can place their fields);
        False keeps the loop in Python through pymunk's cffi calls. Both compute the same numbers
        bit for bit; the compiled loop is about ten times faster.
    """

    def __init__(
        self, params: VehicleParams, terrain: TerrainProfile, dt: float = 0.002, compiled: bool = True
    ) -> None:
        self.params = params
        self.terrain = terrain
        self.dt = check_time_step(params, dt, "physics dt")
        self._v = params.as_array()
        self._xs0, self._dx, self._ys = terrain.polyline()
        self.space = pymunk.Space()
        self.space.gravity = (0.0, -params.gravity)
        # The only collision pymunk resolves is the body hitting the ground (a failure, after
        # which only not passing through matters); the wheels' contacts are the force laws'.
        self.space.iterations = 10
        self.space.collision_slop = 0.01  # m of overlap allowed (chipmunk's default 0.1 is a tenth of a wheel)
        # Push overlaps apart by a fifth per step (chipmunk's default is ~1 % at this dt): at
        # speed a single step can carry a rim or a corner centimetres into the ground.
        self.space.collision_bias = 0.8 ** (1.0 / self.dt)
        self.body = pymunk.Body(params.body_mass, params.body_inertia)
        self.wheels = [pymunk.Body(params.wheel_mass, params.wheel_inertia) for _ in range(2)]
        hl, hh = 0.5 * params.body_length, 0.5 * params.body_height
        box = pymunk.Poly(self.body, [(-hl, -hh), (hl, -hh), (hl, hh), (-hl, hh)])
        box.collision_type = _BODY_TYPE
        box.friction = params.mu
        box.elasticity = 0.0
        # The rims: where a tire has bottomed out (compressed by (1 - RIM_FRACTION) r), the
        # ground meets the rim, which pymunk resolves as a hard contact, so no impact, however
        # fast, drives a wheel into the ground. The vehicle's own parts never collide.
        rims = [pymunk.Circle(w, RIM_FRACTION * params.wheel_radius) for w in self.wheels]
        for shape in (box, *rims):
            shape.filter = pymunk.ShapeFilter(group=1)
        for rim in rims:
            rim.friction = params.mu
            rim.elasticity = 0.0
        self.space.add(self.body, box, *self.wheels, *rims)
        self._shapes = (box, *rims)
        # The ground as convex quads from the surface down to a floor: anything below the surface
        # is inside a solid, so a fast body cannot pass through it between steps.
        floor = float(self._ys.min()) - 5.0
        self._floor = floor
        xs = self._xs0 + self._dx * np.arange(self._ys.size)
        kept = merged_surface(self._ys, self._dx, BODY_CONTACT_TOLERANCE, BODY_CONTACT_MAX_RUN)
        for i, j in zip(kept[:-1], kept[1:]):
            quad = pymunk.Poly(
                self.space.static_body, [(xs[i], floor), (xs[j], floor), (xs[j], self._ys[j]), (xs[i], self._ys[i])]
            )
            quad.collision_type = _TERRAIN_TYPE
            quad.friction = 1.0  # chipmunk multiplies the two: the body slides with mu
            self.space.add(quad)
        self.contact_data = {"body_contact": False}
        self.space.on_collision(_BODY_TYPE, _TERRAIN_TYPE, begin=_body_touches, data=self.contact_data)
        self._forces = np.zeros(9)
        self._scratch_forces = np.zeros(9)
        self._scratch_diag = np.zeros((2, DIAG_SIZE))
        self.compiled = bool(compiled)
        self._bind_chipmunk()
        self.diag = np.zeros((2, DIAG_SIZE))
        self._state = np.zeros(STATE_SIZE)
        self._energy: tuple[float, float, float] | None = None
        self.time = 0.0

    # ------------------------------------------------------------------ state
    def place(self, x: float, speed: float = 0.0, settle_time: float = 0.0) -> None:
        """Put the vehicle at rest on the ground with its body CoM over ``x``, moving at ``speed``
        along x, with the static sag of suspension and tires; optionally let it settle."""
        state = resting_state(self.params, self.terrain, x, speed)
        self.set_state(state)
        self.time = 0.0
        if settle_time > 0:
            for _ in range(int(round(settle_time / self.dt))):
                self.step(np.zeros(2))
            self.time = 0.0

    def _bind_chipmunk(self) -> None:
        """The raw chipmunk pointers and addresses of this sim's bodies and space."""
        self._handles = [b._body for b in (self.body, *self.wheels)]
        layout = chipmunk.body_layout() if self.compiled else None
        self._layout = None if layout is None else np.array(layout, dtype=np.int64)
        self._body_addresses = np.array([chipmunk.address(h) for h in self._handles], dtype=np.uint64)
        self._space_address = chipmunk.address(self.space._space)
        self._step_function = chipmunk.step_function_address()

    @property
    def runs_compiled(self) -> bool:
        """Whether :meth:`advance` runs compiled (asked for, and chipmunk's layout was found)."""
        return self._layout is not None

    _UNPICKLED = ("_handles", "_layout", "_body_addresses", "_space_address", "_step_function")

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        for name in self._UNPICKLED:  # raw chipmunk pointers: rebuilt from the unpickled bodies
            del state[name]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_chipmunk()
        # pymunk before 7.3.1 drops a collision handler's data in a copy: bind ours again.
        self.space.on_collision(_BODY_TYPE, _TERRAIN_TYPE, begin=_body_touches, data=self.contact_data)

    def get_state(self) -> np.ndarray:
        """The 18-vector: body (x, y, phi, vx, vy, omega), front and rear wheels (x, y, theta, vx, vy, omega)."""
        out = np.empty(STATE_SIZE)
        if self._layout is not None:
            return read_state(self._body_addresses, self._layout, out)
        for k, b in enumerate((self.body, *self.wheels)):
            px, py = b.position
            vx, vy = b.velocity
            out[6 * k : 6 * k + 6] = (px, py, b.angle, vx, vy, b.angular_velocity)
        return out

    def set_state(self, state: np.ndarray) -> None:
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (STATE_SIZE,) or not np.all(np.isfinite(state)):
            raise ValueError(f"vehicle state must be 18 finite numbers, got shape {state.shape}")
        for k, b in enumerate((self.body, *self.wheels)):
            # The angle first: chipmunk sets a position through the body's cached transform,
            # which a non-finite state left NaN; setting the angle rebuilds its rotation.
            b.angle = state[6 * k + 2]
            b.position = (state[6 * k], state[6 * k + 1])
            b.velocity = (state[6 * k + 3], state[6 * k + 4])
            b.angular_velocity = state[6 * k + 5]
        # Removing and re-adding the shapes drops chipmunk's cached contacts: a new state must
        # not inherit the old one's impulses (warm starting), nor miss a contact's "begin"
        # because the same pair was touching before the jump.
        self.space.remove(*self._shapes)
        self.space.add(*self._shapes)
        self.contact_data["body_contact"] = False
        self._state[:] = state
        self._energy = None

    # ------------------------------------------------------------------ stepping
    def step(self, torque: np.ndarray) -> None:
        """One physics step of ``dt`` with drive torques (front, rear), N m."""
        self.advance(torque, 1)

    def advance(self, torque: np.ndarray, steps: int) -> float:
        """``steps`` physics steps at constant torque; returns the mean over them of the largest
        slip speed of a wheel in contact, m/s (for the stall criterion)."""
        if self._layout is not None:
            self.space._locked = True  # as pymunk's own step: a callback may not change the space
            try:
                slip_total = advance_compiled(
                    self._v,
                    self._body_addresses,
                    self._layout,
                    self._step_function,
                    self._space_address,
                    torque,
                    self._xs0,
                    self._dx,
                    self._ys,
                    self.dt,
                    steps,
                    self._state,
                    self._forces,
                    self.diag,
                )
            finally:
                self.space._locked = False
            self.space._removed_shapes.clear()  # pymunk's step keeps removed shapes alive until now
            self.time += steps * self.dt
            self._energy = None
            return slip_total / steps
        s = self._state
        dt = self.dt
        handles = self._handles
        slip_total = 0.0
        for _ in range(steps):
            # Chipmunk moves positions first (x += v dt) and then velocities (v += F/m dt), so
            # forces evaluated at the positions it is about to reach make the whole step
            # symplectic Euler; forces at the current positions would make it explicit Euler,
            # which pumps energy into every spring.
            for k, h in enumerate(handles):
                p = _lib.cpBodyGetPosition(h)
                v = _lib.cpBodyGetVelocity(h)
                w = _lib.cpBodyGetAngularVelocity(h)
                o = 6 * k
                s[o] = p.x + v.x * dt
                s[o + 1] = p.y + v.y * dt
                s[o + 2] = _lib.cpBodyGetAngle(h) + w * dt
                s[o + 3] = v.x
                s[o + 4] = v.y
                s[o + 5] = w
            slip_total += vehicle_forces(self._v, s, torque, self._xs0, self._dx, self._ys, dt, self._forces, self.diag)
            f = self._forces
            for k, h in enumerate(handles):
                _lib.cpBodySetForce(h, (f[3 * k], f[3 * k + 1]))
                _lib.cpBodySetTorque(h, f[3 * k + 2])
            self.space.step(dt)
        self.time += steps * dt
        self._energy = None
        return slip_total / steps

    def refresh_diagnostics(self) -> None:
        """Recompute ``diag`` for the current state (after ``set_state``, it still describes the
        step before)."""
        vehicle_forces(
            self._v, self.get_state(), np.zeros(2), self._xs0, self._dx, self._ys, self.dt, self._forces, self.diag
        )

    def energy_parts(self, state: np.ndarray | None = None) -> tuple[float, float, float]:
        """``(kinetic, gravitational, spring)`` energy of the current state, J (kept until the
        state changes: an env step asks for it before and after). ``state``: the current state,
        where the caller has just read it."""
        if self._energy is None:
            self._energy = self._compute_energy_parts(self.get_state() if state is None else state)
        return self._energy

    def _compute_energy_parts(self, state: np.ndarray) -> tuple[float, float, float]:
        return energy_of(
            self._v, state, self._xs0, self._dx, self._ys, self.dt, self._scratch_forces, self._scratch_diag
        )

    def energy(self) -> float:
        """Kinetic plus gravitational plus spring energy, J (for conservation checks)."""
        return sum(self.energy_parts())

    def blow_up(
        self,
        before: np.ndarray,
        energy_before: tuple[float, float, float],
        torque: np.ndarray,
        after: np.ndarray | None = None,
    ) -> str | None:
        """Why the motion from state ``before`` (whose ``energy_parts()`` were ``energy_before``),
        at constant drive ``torque``, to now (``after``, where the caller has just read it) is not
        physics, or None.

        Not physics: a non-finite state, a part faster than ``SPEED_LIMIT``, a part off the mapped
        ground, or more energy gained than the drive put in (plus ``ENERGY_SLACK_*``). Explicit
        integration past its step limit fails this way with finite numbers, which must not be
        taken for motion.
        """
        if after is None:
            after = self.get_state()
        x_end = self._xs0 + self._dx * (self._ys.size - 1)
        problem, fastest = unphysical(after, self._xs0, x_end, self._floor, SPEED_LIMIT)
        if problem == NON_FINITE:
            return "non-finite state"
        if problem == TOO_FAST:
            return f"a part moving at {fastest:.4g} m/s, over the {SPEED_LIMIT:g} m/s limit"
        if problem == OFF_GROUND:
            return "a part off the mapped ground"
        # The drive's work: each wheel's torque on the wheel and its reaction on the body.
        body_turned = after[BODY_PITCH] - before[BODY_PITCH]
        work = 0.0
        for wheel, angle in enumerate(WHEEL_ANGLE):
            work -= float(torque[wheel]) * ((after[angle] - before[angle]) - body_turned)
        energy_after = self.energy_parts(after)
        gained = sum(energy_after) - sum(energy_before)
        kinetic, _potential, spring = energy_before
        slack = ENERGY_SLACK_FRACTION * (kinetic + spring) + self.params.total_mass * self.params.gravity * (
            ENERGY_SLACK_HEIGHT
        )
        if gained > max(work, 0.0) + slack:
            return f"{gained:.4g} J gained against {work:.4g} J of drive work"
        return None
