"""Planar terrain profiles for the high-speed vehicle: cubic splines (§3.3.3) and a library.

This module never imports gymnasium.
"""

from __future__ import annotations

import csv
import dataclasses
import inspect
import math
import os
import stat
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numba import njit
from scipy.interpolate import CubicSpline

from rough_terrain_gym.envs.params import checked_number

SEGMENT_LENGTH = 0.05
"""Spacing of the polyline the physics reads the spline through, m: 1/10 of the car's wheel radius."""
LEAD_IN = 10.0
"""Flat ground before x = 0, m, so that a vehicle placed at the start has ground under both wheels."""
MAX_LENGTH = 5000.0
"""Longest profile, m (100,000 polyline points)."""
MAX_HEIGHT = 1000.0
"""Largest |height|, m, of the points and of the spline through them."""
RUN_OUT = 20.0
"""Flat ground past the profile's last point, m: the vehicle can cross the goal and stop."""
MAX_POINTS = 100_000
"""Most points of a profile: a polyline point every ``SEGMENT_LENGTH`` over ``MAX_LENGTH``.

Points any denser than the polyline add nothing the physics can see, and the cap keeps a
mistaken input (a 10-million-row file) from costing seconds and gigabytes before its refusal.
"""
MIN_SPACING = 1e-6
"""Smallest x step between points, m. The spline's equations divide by the steps: closer points
make them near-singular (a subnormal step overflows them), and 1 µm is far below any ground detail."""
MAX_SEED = 2**63 - 1
"""Largest seed: an int64, as numpy's integer seeds are; the RNG's set-up time grows with a seed's digits."""
MAX_CSV_LINE = 1000
"""Longest line of a CSV profile, characters: an x,y row is a few dozen, and the cap bounds a
read to ``MAX_POINTS`` such lines, even for a file with no line breaks."""


def _label(value: float) -> str:
    """``value`` as short as it reads back exactly, so that a profile's name replays it."""
    short = f"{value:g}"
    return short if float(short) == value else repr(float(value))


def _points(key: str, value: Any) -> np.ndarray:
    """``value`` as a 1D float array, its size checked before any conversion."""
    if isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise ValueError(f"terrain {key!r} must be a flat list of numbers, got an array of shape {value.shape}")
        size = value.size
    elif isinstance(value, (str, bytes, Mapping)):
        raise ValueError(f"terrain {key!r} must be a list of numbers, got {type(value).__name__} {value!r:.40}")
    else:
        try:
            size = len(value)
        except TypeError:
            raise ValueError(f"terrain {key!r} must be a list of numbers, got {type(value).__name__}") from None
    if size > MAX_POINTS:
        raise ValueError(f"terrain {key!r} has {size} points; at most {MAX_POINTS} are supported")
    if not isinstance(value, np.ndarray) and any(isinstance(v, (bool, np.bool_)) for v in value):
        raise ValueError(f"terrain {key!r} must be a list of numbers, not of bools")
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise ValueError(f"terrain {key!r} must be a flat list of numbers") from None
    if array.dtype.kind not in "iuf":
        raise ValueError(f"terrain {key!r} must be a list of numbers, got {array.dtype.name} values")
    if array.ndim != 1:
        raise ValueError(f"terrain {key!r} must be a flat list of numbers, got shape {array.shape}")
    return array.astype(np.float64)


def _peak(spline: CubicSpline) -> tuple[float, float]:
    """Largest |height| the spline reaches, and its x: at a knot or where its slope is zero.

    Each piece is ``c0 t³ + c1 t² + c2 t + c3`` for ``t`` in ``[0, h]``; the roots of its
    derivative come from the quadratic formula in its cancellation-free form.
    """
    c0, c1, c2, c3 = spline.c
    h = np.diff(spline.x)
    a, b, c = 3.0 * c0, 2.0 * c1, c2
    disc = b * b - 4.0 * a * c
    q = -0.5 * (b + np.copysign(np.sqrt(np.maximum(disc, 0.0)), b))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = [q / a, c / q]
    best, where = -1.0, math.nan
    for t in [np.zeros_like(h), h, *roots]:
        # A root off the piece (or none, or one of a degenerate quadratic) falls back to an end.
        t = np.where(np.isfinite(t) & (disc >= 0.0), np.clip(t, 0.0, h), 0.0)
        values = np.abs(((c0 * t + c1) * t + c2) * t + c3)
        if not np.all(np.isfinite(values)):
            return math.inf, float(spline.x[0])
        k = int(np.argmax(values))
        if values[k] > best:
            best, where = float(values[k]), float(spline.x[k] + t[k])
    return best, where


@dataclasses.dataclass(frozen=True)
class TerrainProfile:
    """A ground height y(x) through the given points, interpolated by a cubic spline.

    :ivar x: shape (n,), strictly increasing by at least ``MIN_SPACING``, m; 2 to ``MAX_POINTS``
        points spanning at most ``MAX_LENGTH``.
    :ivar y: shape (n,), m; the spline through them (not only the points) stays within ``MAX_HEIGHT``.
    :ivar goal_x: where the traverse ends, m: finite, past the first point and at most the last
        (default the last point), so that the vehicle reaches it on the mapped ground, with the
        run-out still ahead of it to stop on.
    :ivar name: a label that replays this profile.
    """

    x: np.ndarray
    y: np.ndarray
    goal_x: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        x = _points("x", self.x)
        y = _points("y", self.y)
        if y.shape != x.shape:
            raise ValueError(f"terrain x and y must be of equal length, got {x.size} and {y.size} points")
        if x.size < 2:
            raise ValueError(f"a terrain profile needs at least 2 points, got {x.size}")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            bad = int(np.flatnonzero(~(np.isfinite(x) & np.isfinite(y)))[0])
            raise ValueError(f"terrain point {bad} is not finite: x={float(x[bad])!r}, y={float(y[bad])!r}")
        if x[-1] - x[0] > MAX_LENGTH:
            raise ValueError(f"terrain spans {x[-1] - x[0]:.4g} m of x; at most {MAX_LENGTH:g} m is supported")
        if np.abs(y).max() > MAX_HEIGHT:
            raise ValueError(f"terrain height {np.abs(y).max():.4g} m is out of range (|y| <= {MAX_HEIGHT:g} m)")
        steps = np.diff(x)
        if np.any(steps <= 0):
            bad = int(np.flatnonzero(steps <= 0)[0])
            before, after = float(x[bad]), float(x[bad + 1])
            raise ValueError(f"terrain x must increase strictly: x[{bad}]={before!r} then x[{bad + 1}]={after!r}")
        if np.any(steps < MIN_SPACING):
            bad = int(np.flatnonzero(steps < MIN_SPACING)[0])
            raise ValueError(
                f"terrain x[{bad}]={float(x[bad])!r} and x[{bad + 1}]={float(x[bad + 1])!r} are closer than "
                f"the {MIN_SPACING:g} m that the spline needs"
            )
        if self.goal_x is None:
            goal = float(x[-1])
        else:
            lo, hi = float(x[0]), float(x[-1])
            goal = checked_number("terrain goal_x", self.goal_x, lo, hi, lo_open=True, unit="m (the profile's x)")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "goal_x", goal)
        # Flat lead-in and run-out, joined with zero slope so the spline stays calm at the ends.
        xs = np.concatenate([[x[0] - LEAD_IN, x[0] - 0.5 * LEAD_IN], x, [x[-1] + 0.5 * RUN_OUT, x[-1] + RUN_OUT]])
        ys = np.concatenate([[y[0], y[0]], y, [y[-1], y[-1]]])
        spline = CubicSpline(xs, ys, bc_type="clamped") if x.size > 2 else None
        object.__setattr__(self, "_spline", spline)
        object.__setattr__(self, "_ext", (xs, ys))
        if spline is not None:
            # Points within the limit can still swing the spline far past it between them: bound
            # what the physics reads (the polyline) and what height() returns anywhere (the
            # renderer, the look-ahead), the spline's extrema.
            peak, where = _peak(spline)
            _x0, _dx, line = self.polyline()
            line_peak = float(np.abs(line).max()) if np.all(np.isfinite(line)) else math.inf
            if not max(peak, line_peak) <= MAX_HEIGHT:
                raise ValueError(
                    f"the terrain spline through these points reaches height {max(peak, line_peak):.4g} m "
                    f"(near x = {where:.6g} m), beyond the limit |y| <= {MAX_HEIGHT:g} m: "
                    "add points or spread them more evenly"
                )

    def height(self, x: float | np.ndarray) -> np.ndarray | float:
        xs, ys = self._ext
        if self._spline is None:
            return np.interp(x, xs, ys)
        return self._spline(np.clip(x, xs[0], xs[-1]))

    def pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """``height`` as cubic pieces, for compiled code (:func:`heights_at`): ``(breaks, c)``
        with ``y = sum_k c[k, i] (x - breaks[i])^(3 - k)`` on ``[breaks[i], breaks[i + 1]]``
        (scipy's PPoly layout), x clipped to the ends."""
        xs, ys = self._ext
        if self._spline is None:
            coefficients = np.zeros((4, xs.size - 1))
            coefficients[2] = np.diff(ys) / np.diff(xs)
            coefficients[3] = ys[:-1]
            return np.array(xs, dtype=np.float64), coefficients
        return np.array(self._spline.x, dtype=np.float64), np.ascontiguousarray(self._spline.c, dtype=np.float64)

    def slope(self, x: float | np.ndarray) -> np.ndarray | float:
        """dy/dx."""
        xs, _ys = self._ext
        if self._spline is None:
            return np.zeros_like(np.asarray(x, dtype=np.float64)) + (self.y[-1] - self.y[0]) / (self.x[-1] - self.x[0])
        return self._spline(np.clip(x, xs[0], xs[-1]), 1)

    def polyline(self) -> tuple[float, float, np.ndarray]:
        """The surface as (x0, dx, heights) at ``SEGMENT_LENGTH`` spacing, from the lead-in to the run-out."""
        xs, _ys = self._ext
        n = int(math.ceil((xs[-1] - xs[0]) / SEGMENT_LENGTH)) + 1
        grid = xs[0] + SEGMENT_LENGTH * np.arange(n)
        return float(xs[0]), SEGMENT_LENGTH, np.asarray(self.height(grid), dtype=np.float64)


@njit(cache=True)
def heights_at(breaks, coefficients, xs, out):  # pragma: no cover  (compiled)
    """The heights at ``xs`` of the pieces of :meth:`TerrainProfile.pieces`, into ``out``: as
    scipy evaluates them (the interval holding x, then the powers of x - break summed from the
    constant up), so the numbers are the same as ``height``'s."""
    n = breaks.shape[0]
    for j in range(xs.shape[0]):
        x = min(max(xs[j], breaks[0]), breaks[n - 1])
        i = min(max(np.searchsorted(breaks, x, side="right") - 1, 0), n - 2)
        s = x - breaks[i]
        value = 0.0
        power = 1.0
        for k in range(4):
            value += coefficients[3 - k, i] * power
            power *= s
        out[j] = value
    return out


def _hill(x: np.ndarray, centre: float, height: float, width: float) -> np.ndarray:
    return height * np.exp(-0.5 * ((x - centre) / width) ** 2)


def _length(name: str, length: Any, shortest: float) -> float:
    return checked_number(f"{name} length", length, shortest, MAX_LENGTH, unit="m")


def flat(length: float = 100.0) -> TerrainProfile:
    """Level ground ``length`` m long."""
    length = _length("flat", length, MIN_SPACING)
    return TerrainProfile(np.array([0.0, length]), np.array([0.0, 0.0]), name=_name("flat", length=length))


def incline(angle_deg: float = 20.0, length: float = 60.0) -> TerrainProfile:
    """Flat for 10 m, then a straight incline: with a spline, a 3 m rounded transition."""
    angle_deg = checked_number("incline angle_deg", angle_deg, -60.0, 60.0, lo_open=True, hi_open=True, unit="deg")
    length = _length("incline", length, 0.5)  # 2 points of the 0.5 m grid below
    t = math.tan(math.radians(angle_deg))
    # The ramp-in integrates to half its 3 m of full grade: past 13 m the rise is t * (length - 11.5).
    rise = abs(t) * max(length - 11.5, 0.0)
    if rise > MAX_HEIGHT:
        raise ValueError(
            f"incline angle_deg={angle_deg!r} over length={length!r} m rises {rise:.4g} m, "
            f"beyond the limit |y| <= {MAX_HEIGHT:g} m"
        )
    xs = np.linspace(0.0, length, int(length / 0.5) + 1)
    # A smooth ramp-in of the slope over 3 m keeps the spline from overshooting at the corner.
    blend = np.clip((xs - 10.0) / 3.0, 0.0, 1.0)
    grade = t * blend * blend * (3.0 - 2.0 * blend)
    ys = np.concatenate([[0.0], np.cumsum(0.5 * (grade[1:] + grade[:-1]) * np.diff(xs))])
    return TerrainProfile(xs, ys, name=_name("incline", angle_deg, length=length))


def single_hill() -> TerrainProfile:
    """Fig 38: a large hill and a smaller second one.

    The big hill's face reaches 26 deg, past the 23.8 deg that full torque holds the Table 1 car
    on, so that its minimum-velocity trajectory needs a running start (Fig 39).
    """
    xs = np.linspace(0.0, 100.0, 401)
    ys = _hill(xs, 35.0, 6.5, 8.0) + _hill(xs, 65.0, 1.5, 5.0)
    return TerrainProfile(xs, ys, name="single_hill")


def two_ramps() -> TerrainProfile:
    """Figs 32–33: two take-off ramps; the second must be jumped from or over."""
    xs = np.linspace(0.0, 80.0, 641)
    ys = np.zeros_like(xs)
    for start, length, height in ((20.0, 8.0, 1.6), (40.0, 8.0, 1.6)):
        inside = (xs >= start) & (xs <= start + length)
        ys[inside] = height * (xs[inside] - start) / length
    # Each ramp's face drops straight back to the ground: smooth it over one segment.
    return TerrainProfile(xs, np.convolve(ys, np.ones(3) / 3, mode="same"), name="two_ramps")


def two_ramps_thesis() -> TerrainProfile:
    """Figs 31–33's island of inadmissibility: two ramps, the second dropping to a landing hill.

    Follows the thesis's description of Figs 32–33 (§3.3): the minimum-velocity trajectory jumps
    (drops off, a wheel leaving the ground) the first ramp, lands at the foot of the second and
    jumps off it; the maximum-velocity trajectory leaps the second ramp whole and lands safely;
    a profile between them lands on its rear wheels only and flips. 40 m of run-up; ramp 1 rises
    1.2 m over 8 m (x = 40–48 m); a 5 m gap; ramp 2 rises 1.2 m over 2.5 m (x = 53–55.5 m, 26
    deg) and drops 1.5 m at its lip, so that a car whose rear wheels land on it with the front
    past the lip has nothing under the front and pitches over; beyond the drop, a landing hill
    (grade easing in over 8 m to 0.2, out again over 15–25 m past the lip, 3.2 m of fall) like a
    ski-jump's, on which the leaping car lands nose-down. The faces drop straight back: smoothed
    over one 0.125 m point, as in :func:`two_ramps`.
    """
    xs = np.linspace(0.0, 105.5, 845)  # 0.125 m apart
    ys = np.zeros_like(xs)
    for start, length, height in ((40.0, 8.0, 1.2), (53.0, 2.5, 1.2)):
        inside = (xs >= start) & (xs <= start + length)
        ys[inside] = height * (xs[inside] - start) / length
    past = xs > 55.5
    u = xs[past] - 55.5
    ease_in = np.clip(u / 8.0, 0.0, 1.0)
    ease_out = np.clip((u - 15.0) / 10.0, 0.0, 1.0)
    grade = 0.2 * ease_in * ease_in * (3.0 - 2.0 * ease_in) * (1.0 - ease_out * ease_out * (3.0 - 2.0 * ease_out))
    fall = np.concatenate([[0.0], np.cumsum(0.5 * (grade[1:] + grade[:-1]) * np.diff(u))])
    ys[past] = 1.2 - 1.5 - fall
    ys = np.convolve(ys, np.ones(3) / 3, mode="same")
    ys[-1] = ys[-2]  # "same" mode pads with zero: keep the run-out level
    return TerrainProfile(xs, ys, name="two_ramps_thesis")


def hill_ditch() -> TerrainProfile:
    """Fig 26: a hill up to a ledge, a ditch too deep to drive through, and a landing slope.

    Leaving the ledge (5 m up, at x = 34 m) the vehicle must clear 6 m to the far lip, 1.5 m
    lower: about 13 m/s or more on take-off.
    """
    xs = np.linspace(0.0, 90.0, 721)
    rise = np.clip((xs - 10.0) / 20.0, 0.0, 1.0)
    ys = 5.0 * rise * rise * (3.0 - 2.0 * rise)
    ditch = (xs > 34.0) & (xs < 40.0)
    ys[ditch] = 5.0 - 4.0 * np.sin(np.pi * (xs[ditch] - 34.0) / 6.0) ** 0.5
    far = xs >= 40.0
    ys[far] = np.maximum(3.5 - 3.5 * (xs[far] - 40.0) / 20.0, 0.0)
    return TerrainProfile(xs, ys, name="hill_ditch")


def slip_hill() -> TerrainProfile:
    """Fig 39's claim: a simple hill that is untraversable if slip is not allowed.

    A 2 m hill after a 10 m run-up: its face rises at up to 31 deg, past the 23.8 deg that full
    torque holds the Table 1 car on (below atan(mu) = 35 deg), so it takes a running start at
    full torque; its back drops 2 m at up to 56 deg. Crawled over, the car noses down past its
    pitch limit or grounds its body on the crest; it crosses only by leaving the crest fast and
    flying, and the landing slips while the tires spin the wheels to the ground's speed.
    """
    xs = np.linspace(0.0, 40.0, 161)
    up = np.clip((xs - 10.0) / 5.0, 0.0, 1.0)
    down = np.clip((xs - 15.0) / 2.0, 0.0, 1.0)
    ys = 2.0 * (up * up * (3.0 - 2.0 * up) - down * down * (3.0 - 2.0 * down))
    return TerrainProfile(xs, ys, name="slip_hill")


ROUGH_START = 15.0
"""Where ``rough``'s hills may begin, m; they end 5 m before its end, so it is at least 20 m long."""


def rough(seed: int, difficulty: float = 0.5, length: float = 100.0) -> TerrainProfile:
    """Random rolling hills and bumps: amplitude and density scale with ``difficulty`` in [0, 1]."""
    seed = checked_number("terrain seed", seed, 0, MAX_SEED, integer=True)
    difficulty = checked_number("terrain difficulty", difficulty, 0.0, 1.0)
    length = _length("rough", length, ROUGH_START + 5.0)
    xs = np.linspace(0.0, length, int(length / 0.25) + 1)
    ys = _calm_start(xs, _rough_heights(np.random.default_rng(seed), xs, difficulty, length))
    return TerrainProfile(xs, ys, name=_name("rough", seed, difficulty, length=length))


def _rough_heights(rng: np.random.Generator, xs: np.ndarray, difficulty: float, length: float) -> np.ndarray:
    ys = np.zeros_like(xs)
    for _ in range(int(3 + 10 * difficulty)):
        ys += _hill(
            xs,
            rng.uniform(ROUGH_START, length - 5),
            rng.uniform(0.2, 0.5 + 4.5 * difficulty) * rng.choice([-1, 1]),
            rng.uniform(2.0, 8.0),
        )
    for _ in range(int(20 * difficulty)):
        ys += _hill(
            xs, rng.uniform(ROUGH_START, length - 5), rng.uniform(0.05, 0.1 + 0.3 * difficulty), rng.uniform(0.3, 1.0)
        )
    return ys


def _calm_start(xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    ys[xs < 12.0] *= np.clip(xs[xs < 12.0] / 12.0, 0, 1) ** 2  # the rough hills' tails eased to 0 at the start
    return ys


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _big_hill(rng: np.random.Generator, xs: np.ndarray, x0: float) -> np.ndarray:
    """A hill like Fig 38's, 2-7 m high with its face at most 26 deg (Fig 38's own steepest): a
    raised cosine, so that it begins at ``x0``, where a Gaussian's tails would reach the start."""
    height = rng.uniform(2.0, 7.0)
    # A raised cosine's steepest grade is height * pi / (2 * half_width): <= 0.49 from 3.2 heights.
    half_width = max(8.0, height * rng.uniform(3.2, 3.9))
    u = np.clip((xs - x0 - half_width) / half_width, -1.0, 1.0)
    return 0.5 * height * (1.0 + np.cos(np.pi * u))


def _ramps(rng: np.random.Generator, xs: np.ndarray, x0: float) -> np.ndarray:
    """One or two take-off ramps like Figs 32-33's, each dropping straight back to the ground."""
    ys = np.zeros_like(xs)
    start = x0
    for _ in range(int(rng.integers(1, 3))):
        run, height = rng.uniform(5.0, 10.0), rng.uniform(0.8, 2.0)
        inside = (xs >= start) & (xs <= start + run)
        ys[inside] = height * (xs[inside] - start) / run
        start += run + rng.uniform(10.0, 20.0)
    return np.convolve(ys, np.ones(3) / 3, mode="same")


LEDGE_SIZES = {"rise": (2.0, 5.0), "gap": (2.0, 6.0), "drop": (0.0, 1.5)}
"""The ranges, m, that :func:`features`' ledge and ditch draws its rise, the ditch's width and
the far lip's drop below the ledge from."""
BIG_LEDGE_SIZES = {"rise": (4.0, 6.0), "gap": (5.0, 7.0), "drop": (1.0, 2.0)}
"""The same for :func:`ledges`' big ledge and ditch: centred on Fig 26's own (5, 6, 1.5), where
:data:`LEDGE_SIZES` has them at its corner."""


def ledge_draw(rng: np.random.Generator, sizes: Mapping[str, tuple[float, float]]) -> tuple[float, float, float]:
    """A ledge and ditch's rise, gap and drop, m, each uniform in its range of ``sizes``."""
    return rng.uniform(*sizes["rise"]), rng.uniform(*sizes["gap"]), rng.uniform(*sizes["drop"])


def _ledge_ditch(
    rng: np.random.Generator, xs: np.ndarray, x0: float, sizes: Mapping[str, tuple[float, float]] = LEDGE_SIZES
) -> np.ndarray:
    """Fig 26's shape: a rise to a ledge, a ditch to jump and a lower far lip, then down again.

    The rise is over 20 m, the ditch up to 4 m deep, the sizes drawn from ``sizes``' ranges
    (:data:`LEDGE_SIZES`: a rise of 2-5 m, 2-6 m across, the far lip 0-1.5 m below the ledge);
    at Fig 26's own sizes (5, 6, 1.5) it takes about 13 m/s to clear.
    """
    rise, gap, drop = ledge_draw(rng, sizes)
    lip = x0 + 20.0 + rng.uniform(2.0, 6.0)
    ys = rise * _smoothstep((xs - x0) / 20.0)
    ditch = (xs > lip) & (xs < lip + gap)
    ys[ditch] = rise - min(4.0, rise) * np.sin(np.pi * (xs[ditch] - lip) / gap) ** 0.5
    far = xs >= lip + gap
    ys[far] = (rise - drop) * (1.0 - _smoothstep((xs[far] - lip - gap) / 20.0))
    return ys


def _big_ledge_ditch(rng: np.random.Generator, xs: np.ndarray, x0: float) -> np.ndarray:
    """:func:`_ledge_ditch` at :data:`BIG_LEDGE_SIZES`: a rise of 4-6 m, 5-7 m across, the far
    lip 1-2 m below the ledge."""
    return _ledge_ditch(rng, xs, x0, BIG_LEDGE_SIZES)


CLIMB_RUN_M = (10.0, 30.0)
"""The range, m, that :func:`features`' and :func:`ledges`' climbs draw their run from."""
LONG_CLIMB_RUN_M = (10.0, 60.0)
"""The same for :func:`ledges_long_climbs`: up to the library's :func:`incline`, 50 m of grade
from a 10 m run-up to its goal."""


def _climb(rng: np.random.Generator, xs: np.ndarray, x0: float, run_m: tuple[float, float] = CLIMB_RUN_M) -> np.ndarray:
    """A straight climb of 8-25 deg for a run drawn from ``run_m`` (10-30 m) to a plateau, eased in
    and out over 3 m each."""
    grade = math.tan(math.radians(rng.uniform(8.0, 25.0)))
    return climb_heights(xs, x0, grade, rng.uniform(*run_m))


def _long_climb(rng: np.random.Generator, xs: np.ndarray, x0: float) -> np.ndarray:
    """:func:`_climb` with its run drawn from :data:`LONG_CLIMB_RUN_M` (10-60 m)."""
    return _climb(rng, xs, x0, LONG_CLIMB_RUN_M)


def climb_heights(xs: np.ndarray, x0: float, grade: float, run: float) -> np.ndarray:
    """The rise at ``xs`` (m) of a straight climb at ``grade`` (rise over run) from ``x0`` for
    ``run`` m to a plateau, its slope eased in and out over 3 m each: :func:`features`' climbs."""
    slope = grade * _smoothstep((xs - x0) / 3.0) * (1.0 - _smoothstep((xs - x0 - run) / 3.0))
    return np.concatenate([[0.0], np.cumsum(0.5 * (slope[1:] + slope[:-1]) * np.diff(xs))])


FEATURES = {"none": 0.4, "hill": 0.15, "ramps": 0.15, "ledge_ditch": 0.15, "climb": 0.15}
"""The features :func:`features` draws from, with their probabilities (``none``: rough ground alone)."""
LEDGE_FEATURES = {"none": 0.2, "hill": 0.1, "ramps": 0.1, "ledge_ditch": 0.1, "big_ledge_ditch": 0.4, "climb": 0.1}
"""The features :func:`ledges` draws from: :data:`FEATURES` with four profiles in ten holding a
ledge and ditch sized around Fig 26's (:func:`_big_ledge_ditch`)."""
LONG_CLIMB_FEATURES = {**{k: p for k, p in LEDGE_FEATURES.items() if k != "climb"}, "long_climb": 0.1}
"""The features :func:`ledges_long_climbs` draws from: :data:`LEDGE_FEATURES` with its climbs'
runs drawn from :data:`LONG_CLIMB_RUN_M` (kept last, so that the kinds are drawn as ``ledges``' are)."""
_FEATURE_MAKERS = {
    "hill": _big_hill,
    "ramps": _ramps,
    "ledge_ditch": _ledge_ditch,
    "big_ledge_ditch": _big_ledge_ditch,
    "climb": _climb,
    "long_climb": _long_climb,
}
FEATURE_SPAN = 55.0
"""Longest stretch a feature takes, m: a ledge and ditch (20 m up, 6 m to the lip, 7 m across, 20 m
down: 53 m)."""
FEATURE_SPANS = {"long_climb": LONG_CLIMB_RUN_M[1] + 3.0}
"""The kinds whose stretch can pass :data:`FEATURE_SPAN`, m, with theirs: a long climb's run and
its 3 m easing out. Their start is drawn so that they end 5 m before the profile does."""


def features(seed: int, difficulty: float = 0.5, length: float = 100.0) -> TerrainProfile:
    """:func:`rough` ground with, at a random place, one of the library's kinds of feature, drawn
    with :data:`FEATURES`' probabilities: a big hill, take-off ramps, a ledge and ditch, a climb.

    A training distribution: each feature's sizes are drawn around the library's own
    (:func:`single_hill`, :func:`two_ramps`, :func:`hill_ditch`, :func:`incline`), so that a
    policy meets ledges and ramps before a held-out suite's, not those profiles themselves.
    Nothing checks that a profile can be crossed; some cannot, as some ``rough`` ones cannot.
    """
    return _with_feature("features", FEATURES, seed, difficulty, length)


def ledges(seed: int, difficulty: float = 0.5, length: float = 100.0) -> TerrainProfile:
    """:func:`features` with :data:`LEDGE_FEATURES`' probabilities: four profiles in ten hold a
    ledge and ditch sized around Fig 26's own (rise 4-6 m, 5-7 m across, the far lip 1-2 m lower).

    In ``features`` :func:`hill_ditch`'s sizes (5, 6, 1.5) are the corner of the ledge's ranges:
    one of its ledges in 288 comes within 0.5 m of that rise and width and 0.25 m of that drop,
    one of these in 8. A training distribution; nothing checks that a profile can be crossed.
    """
    return _with_feature("ledges", LEDGE_FEATURES, seed, difficulty, length)


def ledges_long_climbs(seed: int, difficulty: float = 0.5, length: float = 100.0) -> TerrainProfile:
    """:func:`ledges` with its climbs 10-60 m long (:data:`LONG_CLIMB_RUN_M`) instead of 10-30 m.

    A ``ledges`` policy that sees 40 m ahead can hold half torque up a climb it has seen end
    within 30 m, and roll back on the library's 25 deg incline, 50 m of grade. The kinds are
    drawn as ``ledges``' are, so a profile whose kind is not a climb is its ``ledges`` profile of
    the same seed and difficulty. A training distribution; nothing checks that a profile can be
    crossed (a 60 m climb at 25 deg is past what the car's torque holds).
    """
    return _with_feature("ledges_long_climbs", LONG_CLIMB_FEATURES, seed, difficulty, length)


def _with_feature(
    generator: str, kinds: Mapping[str, float], seed: int, difficulty: float, length: float
) -> TerrainProfile:
    """Rough ground at ``difficulty`` with one feature drawn from ``kinds`` (name: probability)."""
    seed = checked_number("terrain seed", seed, 0, MAX_SEED, integer=True)
    difficulty = checked_number("terrain difficulty", difficulty, 0.0, 1.0)
    longest = max(FEATURE_SPAN, *(FEATURE_SPANS.get(kind, FEATURE_SPAN) for kind in kinds))
    length = _length(generator, length, ROUGH_START + 5.0 + longest)
    rng = np.random.default_rng(seed)
    xs, ys, kind, x0 = drawn_feature(rng, kinds, difficulty, length)
    if kind != "none":
        ys = ys + _FEATURE_MAKERS[kind](rng, xs, x0)
    return TerrainProfile(xs, _calm_start(xs, ys), name=_name(generator, seed, difficulty, length=length))


def drawn_feature(
    rng: np.random.Generator, kinds: Mapping[str, float], difficulty: float, length: float
) -> tuple[np.ndarray, np.ndarray, str, float]:
    """A feature profile's first draws, in its generator's order: the points' x, the rough
    ground's heights, the feature's kind and where it starts (nan for ``none``). Its maker draws
    its sizes from ``rng`` next."""
    xs = np.linspace(0.0, length, int(length / 0.25) + 1)
    ys = _rough_heights(rng, xs, difficulty, length)
    kind = str(rng.choice(list(kinds), p=list(kinds.values())))
    span = FEATURE_SPANS.get(kind, FEATURE_SPAN)
    x0 = rng.uniform(ROUGH_START, length - 5.0 - span) if kind != "none" else math.nan
    return xs, ys, kind, x0


LIBRARY = {
    "flat": flat,
    "incline": incline,
    "single_hill": single_hill,
    "two_ramps": two_ramps,
    "two_ramps_thesis": two_ramps_thesis,
    "hill_ditch": hill_ditch,
    "slip_hill": slip_hill,
    "rough": rough,
    "features": features,
    "ledges": ledges,
    "ledges_long_climbs": ledges_long_climbs,
}
"""Named profiles; parameters follow the name after colons, e.g. ``incline:25`` or ``rough:7:0.8``."""
RANDOM_GENERATORS = ("rough", "features", "ledges", "ledges_long_climbs")
"""The generators of random profiles: ``name:seed:difficulty``, drawn afresh at each reset when named alone."""
TRAIN_SEEDS = range(0, 1_000_000)
TEST_SEEDS = range(1_000_000, 2_000_000)


def _name(generator: str, *args: float, length: float) -> str:
    """The spec that replays a library profile: the length only where it is not the default."""
    default = inspect.signature(LIBRARY[generator]).parameters["length"].default
    values = [*args, length] if length != default else list(args)
    return ":".join([generator, *(str(v) if isinstance(v, int) else _label(v) for v in values)])


def make_profile(spec: str | Mapping[str, Any] | TerrainProfile | Path) -> TerrainProfile:
    """A library name (with ``:``-separated parameters), ``{"x": [...], "y": [...]}``, or a CSV path (columns x,y)."""
    if isinstance(spec, TerrainProfile):
        return spec
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - {"x", "y", "goal_x"})
        if unknown or "x" not in spec or "y" not in spec:
            raise ValueError(f"an explicit profile takes 'x', 'y' and optional 'goal_x', got keys {sorted(spec)}")
        return TerrainProfile(spec["x"], spec["y"], spec.get("goal_x"))
    if isinstance(spec, Path) or (isinstance(spec, str) and spec.lower().endswith(".csv")):
        return _from_csv(Path(spec))
    if isinstance(spec, str):
        name, *args = spec.split(":")
        if name not in LIBRARY:
            raise ValueError(f"unknown terrain {spec!r}; library: {sorted(LIBRARY)}, or a CSV path")
        try:
            values = [
                int(a) if a.lstrip("-").isdigit() and name in RANDOM_GENERATORS and k == 0 else float(a)
                for k, a in enumerate(args)
            ]
        except ValueError:
            raise ValueError(f"malformed terrain parameters in {spec!r}") from None
        generator = LIBRARY[name]
        try:
            inspect.signature(generator).bind(*values)
        except TypeError:
            raise ValueError(f"wrong number of parameters in terrain {spec!r}") from None
        return generator(*values)
    raise ValueError(f"cannot make a terrain from {spec!r}")


def _lines(handle: TextIO, where: str) -> Iterator[str]:
    """The file's lines, refusing one past ``MAX_CSV_LINE`` before it is read whole."""
    while line := handle.readline(MAX_CSV_LINE + 1):
        if len(line) > MAX_CSV_LINE:
            raise ValueError(f"{where} has a line longer than {MAX_CSV_LINE} characters")
        yield line


def _from_csv(path: Path) -> TerrainProfile:
    where = f"terrain file {str(path)!r}"
    try:
        mode = path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        raise ValueError(f"{where} does not exist") from None
    except OSError as err:
        raise ValueError(f"{where} cannot be read: {err.strerror}") from None
    except ValueError:  # a NUL in the path
        raise ValueError(f"{where} is not a valid path") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{where} is not a regular file")
    try:
        # Non-blocking, so that a FIFO swapped in since the check above cannot hang the open.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise ValueError(f"{where} cannot be read: {err.strerror}") from None
    # utf-8-sig: spreadsheets often start a CSV with a byte-order mark, which would hide the header.
    with open(fd, encoding="utf-8-sig", newline="") as handle:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ValueError(f"{where} is not a regular file")
        reader = csv.reader(_lines(handle, where))
        try:
            xs, ys = _read_points(reader, where)
        except UnicodeDecodeError as err:
            raise ValueError(f"{where} is not UTF-8 text: byte 0x{err.object[err.start]:02x} is not valid") from None
        except csv.Error as err:
            raise ValueError(f"{where} line {reader.line_num}: {err}") from None
    return TerrainProfile(np.array(xs), np.array(ys), name=str(path))


def _read_points(reader: Any, where: str) -> tuple[list[float], list[float]]:
    """x and y of each row, stopping at the first row past ``MAX_POINTS``."""
    header = next(reader, None)
    if header is None or "x" not in header or "y" not in header:
        raise ValueError(f"{where} must have a header with columns x,y")
    if header.count("x") > 1 or header.count("y") > 1:
        raise ValueError(f"{where} has more than one x or y column: {header}")
    ix, iy = header.index("x"), header.index("y")
    xs: list[float] = []
    ys: list[float] = []
    for row in reader:
        if not row:  # a blank line: skipped, but a file of nothing else must not be read to its end
            if reader.line_num > 2 * MAX_POINTS:
                raise ValueError(f"{where} has more than {2 * MAX_POINTS} lines")
            continue
        if len(xs) == MAX_POINTS:
            raise ValueError(f"{where} has more than {MAX_POINTS} points")
        if len(row) > len(header):
            raise ValueError(f"{where} line {reader.line_num} has more cells than the header's columns")
        if len(row) <= max(ix, iy):
            raise ValueError(f"{where} line {reader.line_num} has no cell under its x or y column")
        try:
            xs.append(float(row[ix]))
            ys.append(float(row[iy]))
        except ValueError as err:
            raise ValueError(f"{where} line {reader.line_num} has a non-numeric value: {err}") from None
    return xs, ys
