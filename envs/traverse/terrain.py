"""Planar terrain profiles for the high-speed vehicle: cubic splines (§3.3.3) and a library.

This module never imports gymnasium.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

SEGMENT_LENGTH = 0.05
"""Spacing of the polyline the physics reads the spline through, m: 1/10 of the car's wheel radius."""
LEAD_IN = 10.0
"""Flat ground before x = 0, m, so that a vehicle placed at the start has ground under both wheels."""
MAX_LENGTH = 5000.0
"""Longest profile, m (100,000 polyline points)."""
MAX_HEIGHT = 1000.0
"""Largest |height|, m."""
RUN_OUT = 20.0
"""Flat ground past the profile's last point, m: the vehicle can cross the goal and stop."""


@dataclasses.dataclass(frozen=True)
class TerrainProfile:
    """A ground height y(x) through the given points, interpolated by a cubic spline.

    :ivar x: shape (n,), strictly increasing, m. :ivar y: shape (n,), m.
    :ivar goal_x: where the traverse ends, m (default the last point).
    :ivar name: a label that replays this profile.
    """

    x: np.ndarray
    y: np.ndarray
    goal_x: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=np.float64)
        y = np.asarray(self.y, dtype=np.float64)
        if x.ndim != 1 or y.shape != x.shape:
            raise ValueError(f"terrain x and y must be 1D and of equal length, got shapes {x.shape} and {y.shape}")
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
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        goal = float(x[-1]) if self.goal_x is None else float(self.goal_x)
        object.__setattr__(self, "goal_x", goal)
        # Flat lead-in and run-out, joined with zero slope so the spline stays calm at the ends.
        xs = np.concatenate([[x[0] - LEAD_IN, x[0] - 0.5 * LEAD_IN], x, [x[-1] + 0.5 * RUN_OUT, x[-1] + RUN_OUT]])
        ys = np.concatenate([[y[0], y[0]], y, [y[-1], y[-1]]])
        object.__setattr__(self, "_spline", CubicSpline(xs, ys, bc_type="clamped") if x.size > 2 else None)
        object.__setattr__(self, "_ext", (xs, ys))

    def height(self, x: float | np.ndarray) -> np.ndarray | float:
        xs, ys = self._ext
        if self._spline is None:
            return np.interp(x, xs, ys)
        return self._spline(np.clip(x, xs[0], xs[-1]))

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


def _hill(x: np.ndarray, centre: float, height: float, width: float) -> np.ndarray:
    return height * np.exp(-0.5 * ((x - centre) / width) ** 2)


def flat(length: float = 100.0) -> TerrainProfile:
    return TerrainProfile(np.array([0.0, length]), np.array([0.0, 0.0]), name="flat")


def incline(angle_deg: float = 20.0, length: float = 60.0) -> TerrainProfile:
    """Flat for 10 m, then a straight incline: with a spline, a 3 m rounded transition."""
    if not -60.0 < angle_deg < 60.0:
        raise ValueError(f"incline angle_deg must lie in (-60, 60), got {angle_deg!r}")
    xs = np.linspace(0.0, length, int(length / 0.5) + 1)
    t = math.tan(math.radians(angle_deg))
    # A smooth ramp-in of the slope over 3 m keeps the spline from overshooting at the corner.
    blend = np.clip((xs - 10.0) / 3.0, 0.0, 1.0)
    grade = t * blend * blend * (3.0 - 2.0 * blend)
    ys = np.concatenate([[0.0], np.cumsum(0.5 * (grade[1:] + grade[:-1]) * np.diff(xs))])
    return TerrainProfile(xs, ys, name=f"incline:{angle_deg:g}")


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


def rough(seed: int, difficulty: float = 0.5, length: float = 100.0) -> TerrainProfile:
    """Random rolling hills and bumps: amplitude and density scale with ``difficulty`` in [0, 1]."""
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ValueError(f"terrain seed must be a non-negative int, got {seed!r}")
    if not (isinstance(difficulty, (int, float)) and 0.0 <= difficulty <= 1.0):
        raise ValueError(f"terrain difficulty must lie in [0, 1], got {difficulty!r}")
    rng = np.random.default_rng(seed)
    xs = np.linspace(0.0, length, int(length / 0.25) + 1)
    ys = np.zeros_like(xs)
    for _ in range(int(3 + 10 * difficulty)):
        ys += _hill(
            xs,
            rng.uniform(15, length - 5),
            rng.uniform(0.2, 0.5 + 4.5 * difficulty) * rng.choice([-1, 1]),
            rng.uniform(2.0, 8.0),
        )
    for _ in range(int(20 * difficulty)):
        ys += _hill(xs, rng.uniform(15, length - 5), rng.uniform(0.05, 0.1 + 0.3 * difficulty), rng.uniform(0.3, 1.0))
    ys[xs < 12.0] *= np.clip(xs[xs < 12.0] / 12.0, 0, 1) ** 2  # a calm start
    return TerrainProfile(xs, ys, name=f"rough:{int(seed)}:{difficulty:g}")


LIBRARY = {
    "flat": flat,
    "incline": incline,
    "single_hill": single_hill,
    "two_ramps": two_ramps,
    "hill_ditch": hill_ditch,
    "rough": rough,
}
"""Named profiles; parameters follow the name after colons, e.g. ``incline:25`` or ``rough:7:0.8``."""
TRAIN_SEEDS = range(0, 1_000_000)
TEST_SEEDS = range(1_000_000, 2_000_000)


def make_profile(spec: str | Mapping[str, Any] | TerrainProfile | Path) -> TerrainProfile:
    """A library name (with ``:``-separated parameters), ``{"x": [...], "y": [...]}``, or a CSV path (columns x,y)."""
    if isinstance(spec, TerrainProfile):
        return spec
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - {"x", "y", "goal_x"})
        if unknown or "x" not in spec or "y" not in spec:
            raise ValueError(f"an explicit profile takes 'x', 'y' and optional 'goal_x', got keys {sorted(spec)}")
        return TerrainProfile(
            np.asarray(spec["x"], dtype=float), np.asarray(spec["y"], dtype=float), spec.get("goal_x")
        )
    if isinstance(spec, Path) or (isinstance(spec, str) and spec.lower().endswith(".csv")):
        return _from_csv(Path(spec))
    if isinstance(spec, str):
        name, *args = spec.split(":")
        if name not in LIBRARY:
            raise ValueError(f"unknown terrain {spec!r}; library: {sorted(LIBRARY)}, or a CSV path")
        try:
            values = [
                int(a) if a.lstrip("-").isdigit() and name == "rough" and k == 0 else float(a)
                for k, a in enumerate(args)
            ]
        except ValueError:
            raise ValueError(f"malformed terrain parameters in {spec!r}") from None
        try:
            profile = LIBRARY[name](*values)
        except TypeError:
            raise ValueError(f"wrong number of parameters in terrain {spec!r}") from None
        return profile
    raise ValueError(f"cannot make a terrain from {spec!r}")


def _from_csv(path: Path) -> TerrainProfile:
    if not path.is_file():
        raise ValueError(f"terrain file {str(path)!r} does not exist")
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows or not {"x", "y"} <= set(rows[0]):
        raise ValueError(f"terrain file {str(path)!r} must have a header with columns x,y")
    for line, row in enumerate(rows, start=2):
        if None in row:  # csv puts the cells beyond the header's columns under None
            raise ValueError(f"terrain file {str(path)!r} line {line} has more cells than the header's columns")
    try:
        xs = np.array([float(r["x"]) for r in rows])
        ys = np.array([float(r["y"]) for r in rows])
    except (TypeError, ValueError) as err:
        raise ValueError(f"terrain file {str(path)!r} has a non-numeric value: {err}") from None
    profile = TerrainProfile(xs, ys)
    return dataclasses.replace(profile, name=str(path))
