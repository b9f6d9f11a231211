"""The vectorizable sin/cos and atan2 against the C library, and that they do vectorize."""

import math

import numpy as np
import pytest
from numba import njit

from rough_terrain_gym.planners.lane_math import atan2, sincos


@njit(error_model="numpy")
def _sincos_all(x, s, c):
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])


@njit(error_model="numpy")
def _atan2_all(y, x, out):
    for i in range(x.shape[0]):
        out[i] = atan2(y[i], x[i])


def test_sincos_matches_libm_over_many_periods():
    rng = np.random.default_rng(0)
    # Quadrant edges (multiples of pi/4) are where a wrong reduction would show.
    edges = np.array([k * np.pi / 4 + d for k in range(-40, 41) for d in (-1e-12, 0.0, 1e-12)])
    x = np.concatenate([rng.uniform(-30.0, 30.0, 200_000), edges, [0.0, -0.0, 1e-300]])
    s = np.empty_like(x)
    c = np.empty_like(x)
    _sincos_all(x, s, c)
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=2.3e-16)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=2.3e-16)


def test_atan2_matches_libm_in_every_octant():
    rng = np.random.default_rng(1)
    y = rng.normal(size=200_000) * np.exp(rng.normal(0, 4, 200_000))
    x = rng.normal(size=200_000) * np.exp(rng.normal(0, 4, 200_000))
    # Octant edges: |y| = |x|, the axes, and t = 0.66 where the reduction switches.
    y = np.concatenate([y, [1.0, -1.0, 1.0, -1.0, 0.0, 0.0, 2.0, -2.0, 0.66, 0.66 * (1 + 1e-15)]])
    x = np.concatenate([x, [1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 0.0, 0.0, 1.0, 1.0]])
    out = np.empty_like(x)
    _atan2_all(y, x, out)
    reference = np.arctan2(y, x)
    assert np.max(np.abs(out - reference) / np.spacing(np.maximum(np.abs(reference), 1e-300))) <= 2.0
    assert atan2(0.0, 0.0) == 0.0


@pytest.mark.parametrize("kernel", ["sincos", "atan2"])
def test_loops_over_them_vectorize(kernel):
    """The point of these functions: a loop calling them compiles to vector instructions."""

    @njit(error_model="numpy")
    def loop(a, b, out):
        for i in range(a.shape[0]):
            if kernel == "sincos":
                s, c = sincos(a[i])
                out[i] = s + b[i] * c
            else:
                out[i] = atan2(a[i], b[i])

    a = np.linspace(-3.0, 3.0, 64)
    out = np.empty_like(a)
    loop(a, a[::-1].copy(), out)
    assembly = loop.inspect_asm(loop.signatures[0])
    assert "ymm" in assembly or "zmm" in assembly
    assert math.isfinite(out.sum())
