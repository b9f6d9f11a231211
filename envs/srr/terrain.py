"""3D heightmap terrain for the SRR: seeded rough fields and the thesis's named scenarios.

The rover drives along the x axis from ``x = 0`` at ``y = 0``; a heightmap covers
``x`` in ``[-MARGIN, length + MARGIN]`` and ``y`` in ``[-half_width, half_width]``. Every
random terrain is a pure function of its seed and difficulty, so an episode's terrain can be
replayed from the ``terrain`` entry of the env's ``info``.

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from importlib import resources
from typing import Any

import numpy as np
import yaml
from numba import njit

from rough_terrain_gym.envs.params import checked_number

MARGIN = 1.0
"""Terrain beyond the path's ends, in m, so that every wheel stays on the map."""
RESOLUTION = 0.02
"""Heightmap cell size, in m (a fifth of the wheel radius)."""
HALF_WIDTH = 1.5
"""Half-width of the map across the path, in m."""

TRAIN_SEEDS = range(0, 1_000_000)
"""Terrain seeds that training draws from."""
TEST_SEEDS = range(1_000_000, 2_000_000)
"""Held-out terrain seeds for evaluation; disjoint from ``TRAIN_SEEDS``."""
MAX_SEED = 2**63 - 1
"""Largest seed: an int64, as numpy's integer seeds are; the RNG's set-up time grows with a seed's digits."""
MIN_LENGTH, MAX_LENGTH = 3.0, 200.0
"""Shortest and longest path of a random terrain, m: its ditch lies at least 1.5 m from either end."""
MAX_CELLS = 4_000_000
"""Most cells of a heightmap (32 MB): the longest random terrain has 1.5 million, and the cap
refuses a mistaken map before it is copied."""
MAX_HEIGHT = 1000.0
"""Largest |height| of a heightmap, m: far past any ground the rover can cross, so that a map
beyond it is a mistake (wrong units, a corrupt file), refused before it reaches the physics."""
MAX_COORDINATE = 1e6
"""Largest |x0| and |y0| of a heightmap, m: the rover drives from the origin."""
MIN_RESOLUTION, MAX_RESOLUTION = 1e-4, 10.0
"""Heightmap cell sizes allowed, m: the lookup divides by the cell size, so a subnormal one would
overflow it, and a 10 m cell is already as long as the default path."""


def _label(value: float) -> str:
    """``value`` as short as it reads back exactly, so that a terrain's name replays it."""
    short = f"{value:g}"
    return short if float(short) == value else repr(float(value))


@dataclasses.dataclass(frozen=True)
class Heightmap:
    """A regular grid of terrain heights.

    :ivar heights: shape (ny, nx), in m; ``heights[j, i]`` is at ``(x0 + i*res, y0 + j*res)``.
    :ivar x0: x of the first column, in m.
    :ivar y0: y of the first row, in m.
    :ivar resolution: cell size, in m.
    :ivar name: a label that replays the terrain (a scenario name or ``random:SEED:DIFFICULTY``).
    """

    heights: np.ndarray
    x0: float
    y0: float
    resolution: float
    name: str = "custom"

    def __post_init__(self) -> None:
        # The shape first: a broadcast view costs nothing until the copy below makes it real.
        try:
            h = self.heights if isinstance(self.heights, np.ndarray) else np.asarray(self.heights)
        except (TypeError, ValueError):  # ragged rows
            raise ValueError("terrain heights must be a 2D grid of numbers") from None
        if h.ndim != 2 or min(h.shape) < 2:
            raise ValueError(f"terrain heights must be a 2D grid of at least 2x2, got shape {h.shape}")
        if h.size > MAX_CELLS:
            raise ValueError(
                f"terrain heights have {h.size} cells (shape {h.shape}); at most {MAX_CELLS} are supported"
            )
        if h.dtype.kind not in "iuf":
            raise ValueError(f"terrain heights must be numbers, got {h.dtype.name} values")
        h = np.ascontiguousarray(h, dtype=np.float64)
        # Two reductions without a temporary: a NaN makes both NaN, and an infinity one of them.
        lowest, highest = float(h.min()), float(h.max())
        if not (math.isfinite(lowest) and math.isfinite(highest)):
            raise ValueError("terrain heights contain NaN or infinite values")
        if max(-lowest, highest) > MAX_HEIGHT:
            raise ValueError(f"terrain height {max(-lowest, highest):.4g} m is out of range (|h| <= {MAX_HEIGHT:g} m)")
        for field in ("x0", "y0"):
            value = checked_number(f"terrain {field}", getattr(self, field), -MAX_COORDINATE, MAX_COORDINATE, unit="m")
            object.__setattr__(self, field, value)
        res = checked_number("terrain resolution", self.resolution, MIN_RESOLUTION, MAX_RESOLUTION, unit="m")
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "heights", h)

    def height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Bilinear height at world ``(x, y)``, in m (clamped to the map's edges)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        out = np.empty(np.broadcast(x, y).shape)
        xb, yb = np.broadcast_arrays(x, y)
        flat = out.reshape(-1)
        for k, (xi, yi) in enumerate(zip(xb.reshape(-1), yb.reshape(-1))):
            flat[k] = terrain_height(self.heights, self.x0, self.y0, 1.0 / self.resolution, xi, yi)
        return out


@njit(cache=True)
def terrain_height(heights, x0, y0, inv_res, x, y):
    """Bilinear interpolation of ``heights`` at ``(x, y)``, clamped at the edges (compiled)."""
    return terrain_height_gradient(heights, x0, y0, inv_res, x, y)[0]


def _axes(length: float) -> tuple[np.ndarray, np.ndarray]:
    """The map's column x and row y coordinates, m."""
    xs = np.arange(-MARGIN, length + MARGIN + 0.5 * RESOLUTION, RESOLUTION)
    ys = np.arange(-HALF_WIDTH, HALF_WIDTH + 0.5 * RESOLUTION, RESOLUTION)
    return xs, ys


def _grid(length: float) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(*_axes(length))


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _integrate_slope(xs: np.ndarray, slope_deg: np.ndarray) -> np.ndarray:
    """Height along x whose local slope is ``slope_deg`` (positive = rising), 0 at x = 0."""
    grad = np.tan(np.radians(slope_deg))
    h = np.concatenate([[0.0], np.cumsum(0.5 * (grad[1:] + grad[:-1]) * np.diff(xs))])
    return h - np.interp(0.0, xs, h)


def _draw_bumps(
    rng: np.random.Generator, count: int, height: tuple[float, float], sigma: tuple[float, float], length: float
) -> np.ndarray:
    """``count`` Gaussian bumps (or hollows), shape (count, 4): centre x and y (m), sigma (m) and
    signed height (m), drawn one bump at a time in the order the maps have always drawn them."""
    x_low, x_high, y_low, y_high = -0.5, length + 0.5, -0.8, 0.8
    (s_low, s_high), (a_low, a_high) = sigma, height
    bumps = []
    for _ in range(count):
        # ``low + (high - low) * random()`` is numpy's ``uniform(low, high)``, draw for draw and
        # bit for bit; four in one call cost a fifth of four calls to ``uniform``.
        ux, uy, us, ua = rng.random(4).tolist()
        # ``(-1, 1)[integers(0, 2)]`` is the draw ``rng.choice([-1.0, 1.0])`` makes, at a
        # twentieth of its cost.
        sign = _SIGNS[rng.integers(0, 2, dtype=np.int64)]
        bumps.append(
            (
                x_low + (x_high - x_low) * ux,
                y_low + (y_high - y_low) * uy,
                s_low + (s_high - s_low) * us,
                (a_low + (a_high - a_low) * ua) * sign,
            )
        )
    return np.array(bumps, dtype=np.float64).reshape(count, 4)


@njit(cache=True)
def _rough_field(xs, ys, base, cross_gradient, bumps, ditch):
    """The rough field's heights, shape (ys.size, xs.size), m, in one compiled pass per feature.

    ``base[i] + cross_gradient[i] * y`` (the slopes), plus each bump of :func:`_draw_bumps`,
    minus ``ditch[i]`` (an empty ``ditch`` for none). Each bump is separable,
    exp(-dx²/2s²)·exp(-dy²/2s²), cut off at 4 sigma (3e-4 of its height), so it costs its own
    box instead of a full-grid ``exp``. Every cell sees the floating-point operations, in the
    order, that numpy's array expressions gave it before this kernel, so maps are unchanged.
    The exponentials are the C library's, as every kernel's are: numpy's own ``exp`` is the
    same function on most CPUs, but on AVX-512 ones its vector code can differ in the last bit,
    and a map must be the same on every machine (the suites were recorded on one without).
    """
    h = np.empty((ys.size, xs.size))
    for j in range(ys.size):
        for i in range(xs.size):
            h[j, i] = base[i] + cross_gradient[i] * ys[j]
    res = xs[1] - xs[0]
    gx = np.empty(xs.size)
    gy = np.empty(ys.size)
    for b in range(bumps.shape[0]):
        cx, cy, s, amplitude = bumps[b, 0], bumps[b, 1], bumps[b, 2], bumps[b, 3]
        i0 = max(int((cx - 4 * s - xs[0]) / res), 0)
        i1 = min(int((cx + 4 * s - xs[0]) / res) + 2, xs.size)
        j0 = max(int((cy - 4 * s - ys[0]) / res), 0)
        j1 = min(int((cy + 4 * s - ys[0]) / res) + 2, ys.size)
        two_var = 2.0 * s * s
        for i in range(i0, i1):
            gx[i - i0] = math.exp(-((xs[i] - cx) ** 2) / two_var)
        for j in range(j0, j1):
            gy[j - j0] = math.exp(-((ys[j] - cy) ** 2) / two_var)
        for j in range(j1 - j0):
            for i in range(i1 - i0):
                h[j0 + j, i0 + i] += amplitude * (gy[j] * gx[i])
    if ditch.size:
        for j in range(ys.size):
            for i in range(xs.size):
                h[j, i] -= ditch[i]
    return h


_SIGNS = (-1.0, 1.0)


def rough_terrain(seed: int, difficulty: float = 0.5, length: float = 10.0) -> Heightmap:
    """A random rough field: slopes, bumps, rocks and ditches, all scaled by ``difficulty``.

    :param seed: an int in ``[0, MAX_SEED]``; the same seed and difficulty give the same map.
    :param difficulty: 0 (gentle rolling ground) to 1 (steep cross-slopes, big rocks, ditches).
    :param length: path length, in m, in ``[MIN_LENGTH, MAX_LENGTH]``.
    """
    seed = checked_number("terrain seed", seed, 0, MAX_SEED, integer=True)
    d = checked_number("terrain difficulty", difficulty, 0.0, 1.0)
    length = checked_number("terrain length", length, MIN_LENGTH, MAX_LENGTH, unit="m")
    rng = np.random.default_rng(seed)
    xs, ys = _axes(length)
    # Cross-slope (hillside) and along-path slope, varying smoothly along the path.
    # Slopes keep one sign for a stretch and then may turn: hillsides, not noise.
    knots = np.linspace(-MARGIN, length + MARGIN, 6)
    signs = np.where(rng.uniform(size=knots.size) < 0.75, 1.0, -1.0).cumprod() * rng.choice([-1.0, 1.0])
    cross = np.interp(xs, knots, signs * rng.uniform(0.6, 1.0, knots.size) * (5.0 + 25.0 * d))
    along = np.interp(xs, knots, rng.uniform(-1.0, 1.0, knots.size) * (4.0 + 14.0 * d))
    # Mounds and hollows the size of the rover, then rocks the size of a wheel.
    mounds = _draw_bumps(rng, int(8 + 12 * d), (0.02, 0.04 + 0.10 * d), (0.25, 0.6), length)
    rocks = _draw_bumps(rng, int(30 * d), (0.01, 0.02 + 0.05 * d), (0.04, 0.08), length)
    # A transverse ditch across the path, more likely and deeper the harder the terrain.
    ditch = np.empty(0)
    if rng.uniform() < d:
        cx = rng.uniform(1.5, length - 1.5)
        depth = rng.uniform(0.05, 0.05 + 0.15 * d)
        width = rng.uniform(0.3, 0.6)
        ditch = depth * np.exp(-((xs - cx) ** 2) / (2.0 * (width / 2.0) ** 2))
    slope_y = np.tan(np.radians(cross))
    h = _rough_field(xs, ys, _integrate_slope(xs, along), slope_y, np.concatenate([mounds, rocks]), ditch)
    return Heightmap(h, float(xs[0]), float(ys[0]), RESOLUTION, name=f"random:{seed}:{_label(d)}")


REVERSAL_SLOPE_DEG = 35.0
"""The cross-slope of :func:`cross_slope_reversals`, deg either way."""
REVERSAL_TRANSITION = 0.3
"""m over which the cross-slope flips: three 10 cm steps, less than the 0.66 m wheelbase. (Over
0.2 m the wheel tracks, 0.21 m either side of the centre line, rise or fall 0.29 m in 0.2 m,
and the settle's Newton fails to converge in some poses a learned policy reaches.)"""
REVERSAL_SEGMENT = (0.8, 1.6)
"""m between flips, drawn uniformly."""
REVERSAL_LEAD_IN = 1.0
"""m of level ground before the first slope: the rover starts in its nominal pose, which no
policy has had a step to change, so a slope from x = 0 would set every policy's minimum."""


def cross_slope_reversals(seed: int, length: float = 10.0) -> Heightmap:
    """A path whose cross-slope flips between +35 and -35 deg every 0.8-1.6 m, each flip over
    0.3 m, after 1 m of level ground (issue 14's task where sequence matters).

    Each flip asks the rover to swing its shoulders and arm from one side to the other. Where
    the joints are slow (``shoulder_rate_deg_s=1.5, arm_rate_deg_s=3``, a quarter of the
    defaults) the swing takes longer than the flip, so a policy has to begin it before the flip
    arrives: a greedy per-step optimizer (CG) keeps less than a degree of margin, a lookahead
    search several (``scripts/srr-sequence-gap.py``). ``random`` and ``reversals`` seeds are
    separate streams.

    :param seed: an int in ``[0, MAX_SEED]``; the same seed gives the same map.
    """
    seed = checked_number("terrain seed", seed, 0, MAX_SEED, integer=True)
    rng = np.random.default_rng(seed)
    xs, ys = _axes(length)
    edges, x = [], 0.5 + REVERSAL_LEAD_IN
    while x < length:
        x += rng.uniform(*REVERSAL_SEGMENT)
        edges.append(x)
    side = rng.choice([-1.0, 1.0])
    half = REVERSAL_TRANSITION / 2
    level = side * REVERSAL_SLOPE_DEG * _smoothstep((xs - (REVERSAL_LEAD_IN - half)) / REVERSAL_TRANSITION)
    for edge in edges:
        level = level - 2 * side * REVERSAL_SLOPE_DEG * _smoothstep((xs - (edge - half)) / REVERSAL_TRANSITION)
        side = -side
    h = np.tan(np.radians(level))[None, :] * ys[:, None]
    return Heightmap(h, float(xs[0]), float(ys[0]), RESOLUTION, name=f"reversals:{seed}")


SCENARIOS = ("flat", "hillside", "ditch_hill", "forward_descent")
"""The named scenarios: flat ground and the thesis's Figs 9, 11 and 19."""
_SCENARIO_KEYS = {
    "flat": {"length"},
    "hillside": {
        "length",
        "ramp_start",
        "peak_start",
        "peak_end",
        "ramp_end",
        "max_cross_slope_deg",
        "bump_height",
        "bump_wavelength",
    },
    "ditch_hill": {
        "length",
        "ditch_x",
        "ditch_depth",
        "ditch_sigma",
        "hill_x",
        "hill_height",
        "hill_sigma",
        "cross_slope_deg",
    },
    "forward_descent": {"length", "start", "full", "max_slope_deg"},
}
"""The parameters each scenario's generator reads from the YAML."""


def _scenario_specs() -> dict[str, dict[str, Any]]:
    text = resources.files("rough_terrain_gym.configs").joinpath("srr_terrain.yml").read_text()
    return _checked_scenarios(yaml.safe_load(text), "configs/srr_terrain.yml")


def _checked_scenarios(specs: Any, where: str) -> dict[str, dict[str, Any]]:
    """The YAML's scenarios, checked lightly: the file is ours, but a typo in it must fail by
    name, not as a KeyError or a NaN map at some later reset."""
    if not isinstance(specs, dict):
        raise ValueError(f"{where} must map scenario names to parameters, got {type(specs).__name__}")
    for name, spec in specs.items():
        if not isinstance(spec, dict):
            raise ValueError(f"{where}: scenario {name!r} must map parameters to numbers, got {spec!r}")
        expected = _SCENARIO_KEYS.get(name)
        if expected is not None and set(spec) != expected:
            raise ValueError(f"{where}: scenario {name!r} takes {sorted(expected)}, got {sorted(map(str, spec))}")
        for key, value in spec.items():
            low, high = (MIN_LENGTH, MAX_LENGTH) if key == "length" else (-MAX_HEIGHT, MAX_HEIGHT)
            checked_number(f"{where}: {name}.{key}", value, low, high)
    return specs


def scenario(name: str) -> Heightmap:
    """A named terrain whose parameters live in ``configs/srr_terrain.yml``.

    * ``flat``: level ground.
    * ``hillside`` (Fig 9): a cross-slope that rises to its steepest and eases off again.
    * ``ditch_hill`` (Fig 11): a ditch across the path, then a hill; one calls for closing
      the shoulders and the other for opening them.
    * ``forward_descent`` (Fig 19): a descent that steepens beyond the fixed rover's
      forward tipover angle.
    """
    specs = _scenario_specs()
    if name not in specs:
        raise ValueError(f"unknown SRR terrain scenario {name!r}; known: {sorted(specs)}")
    spec = {key: float(value) for key, value in specs[name].items()}
    length = spec.pop("length", 10.0)
    X, Y = _grid(length)
    xs = X[0]
    if name == "flat":
        h = np.zeros_like(X)
    elif name == "hillside":
        ramp = _smoothstep((xs - spec["ramp_start"]) / (spec["peak_start"] - spec["ramp_start"]))
        ramp *= 1.0 - _smoothstep((xs - spec["peak_end"]) / (spec["ramp_end"] - spec["peak_end"]))
        cross = spec["max_cross_slope_deg"] * ramp
        h = np.tan(np.radians(cross))[None, :] * Y
        h = h + spec["bump_height"] * np.sin(2 * np.pi * X / spec["bump_wavelength"]) * np.cos(
            2 * np.pi * Y / spec["bump_wavelength"]
        )
    elif name == "ditch_hill":
        ditch = -spec["ditch_depth"] * np.exp(-((X - spec["ditch_x"]) ** 2) / (2 * spec["ditch_sigma"] ** 2))
        hill = spec["hill_height"] * np.exp(-((X - spec["hill_x"]) ** 2) / (2 * spec["hill_sigma"] ** 2))
        h = ditch + hill + np.tan(np.radians(spec["cross_slope_deg"])) * Y
    elif name == "forward_descent":
        slope = -spec["max_slope_deg"] * _smoothstep((xs - spec["start"]) / (spec["full"] - spec["start"]))
        h = np.broadcast_to(_integrate_slope(xs, slope)[None, :], X.shape).copy()
    else:  # a scenario listed in the YAML but without a generator
        raise ValueError(f"SRR terrain scenario {name!r} has no generator")
    return Heightmap(h, float(xs[0]), float(Y[0, 0]), RESOLUTION, name=name)


def make_terrain(
    spec: str | Mapping[str, Any] | Heightmap, default_difficulty: float = 0.5, length: float = 10.0
) -> Heightmap:
    """Resolve a terrain spec: a :class:`Heightmap`, a scenario name, ``"random:SEED[:DIFFICULTY]"``,
    ``"reversals:SEED"`` (:func:`cross_slope_reversals`) or a mapping ``{"seed": int, "difficulty": float}``."""
    if isinstance(spec, Heightmap):
        return spec
    if isinstance(spec, str):
        if spec.startswith("reversals:"):
            try:
                seed = int(spec[len("reversals:") :])
            except ValueError:
                raise ValueError(f"malformed reversals terrain spec {spec!r}; use 'reversals:SEED'") from None
            return cross_slope_reversals(seed, length)
        if spec.startswith("random:"):
            parts = spec.split(":")
            try:
                if len(parts) > 3:
                    raise ValueError
                seed = int(parts[1])
                difficulty = float(parts[2]) if len(parts) > 2 else default_difficulty
            except ValueError:
                raise ValueError(f"malformed random terrain spec {spec!r}; use 'random:SEED[:DIFFICULTY]'") from None
            return rough_terrain(seed, difficulty, length)
        return scenario(spec)
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - {"seed", "difficulty"})
        if unknown or "seed" not in spec:
            raise ValueError(f"a terrain mapping takes 'seed' and optional 'difficulty', got keys {sorted(spec)}")
        return rough_terrain(spec["seed"], spec.get("difficulty", default_difficulty), length)
    raise ValueError(f"cannot make a terrain from {spec!r}")


@njit(cache=True)
def terrain_height_gradient(heights, x0, y0, inv_res, x, y):
    """Bilinear height and its gradient (dh/dx, dh/dy) at ``(x, y)`` (compiled; zero slope off the map)."""
    ny, nx = heights.shape
    u = (x - x0) * inv_res
    v = (y - y0) * inv_res
    if u != u or v != v:  # NaN: the clamps below would pass it, and int(NaN) indexes anywhere
        return math.nan, math.nan, math.nan
    gx_on = 1.0
    gy_on = 1.0
    if u < 0.0:
        u = 0.0
        gx_on = 0.0
    elif u > nx - 1.000001:
        u = nx - 1.000001
        gx_on = 0.0
    if v < 0.0:
        v = 0.0
        gy_on = 0.0
    elif v > ny - 1.000001:
        v = ny - 1.000001
        gy_on = 0.0
    i = int(u)
    j = int(v)
    fu = u - i
    fv = v - j
    h00 = heights[j, i]
    h01 = heights[j, i + 1]
    h10 = heights[j + 1, i]
    h11 = heights[j + 1, i + 1]
    h = (h00 * (1.0 - fu) + h01 * fu) * (1.0 - fv) + (h10 * (1.0 - fu) + h11 * fu) * fv
    dx = gx_on * inv_res * ((h01 - h00) * (1.0 - fv) + (h11 - h10) * fv)
    dy = gy_on * inv_res * ((h10 - h00) * (1.0 - fu) + (h11 - h01) * fu)
    return h, dx, dy
