"""``sin``/``cos`` and ``atan2`` in straight-line arithmetic, for loops that run across poses.

numba compiles ``math.sin`` and ``math.atan2`` to calls into the C library, one value at a
time, and LLVM cannot vectorize a loop that contains such a call: numba ships no vector math
library on these machines. These versions are polynomials and selects only, so the loop that
calls them runs four or eight poses per instruction. They agree with the C library within
2.3e-16 (sin, cos) and 2 ulp (atan2) (``tests/planners/test_lane_math.py``).

Each function must be called from an ``njit`` function compiled with ``error_model="numpy"``:
numba's default error model tests every division for zero, and that test alone keeps LLVM
from vectorizing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_TWO_OVER_PI = 0.63661977236758134308
# pi/2 split in two (fdlibm's pio2_1, pio2_1t): k * _PIO2_HI is exact for the |k| < 2**20 met here.
_PIO2_HI = 1.57079632673412561417e00
_PIO2_LO = 6.07710050650619224932e-11
_PI = 3.14159265358979323846
_PI_2 = 1.57079632679489661923
_PI_4 = 0.78539816339744830962
_PI_4_LO = 3.061616997868383e-17  # pi/4 - _PI_4 (Cephes MOREBITS / 2)


@njit(cache=True, inline="always", error_model="numpy")
def sincos(x):
    """``(sin x, cos x)`` for |x| < 1e5 rad: reduced to [-pi/4, pi/4] by multiples of pi/2,
    then Cephes's minimax polynomials for double precision."""
    k = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - k * _PIO2_HI) - k * _PIO2_LO
    z = r * r
    ps = 1.58962301576546568060e-10 * z - 2.50507477628578072866e-8
    ps = (ps * z + 2.75573136213857245213e-6) * z - 1.98412698295895385996e-4
    ps = (ps * z + 8.33333333332211858878e-3) * z - 1.66666666666666307295e-1
    s = r + r * z * ps
    pc = -1.13585365213876817300e-11 * z + 2.08757008419747316778e-9
    pc = (pc * z - 2.75573141792967388112e-7) * z + 2.48015872888517045348e-5
    pc = (pc * z - 1.38888888888730564116e-3) * z + 4.16666666666665929218e-2
    c = 1.0 - 0.5 * z + z * z * pc
    quadrant = k - 4.0 * np.floor(k * 0.25)  # k mod 4, as a float so that it stays in the vector lanes
    sin_x = s if quadrant == 0.0 else (c if quadrant == 1.0 else (-s if quadrant == 2.0 else -c))
    cos_x = c if quadrant == 0.0 else (-s if quadrant == 1.0 else (-c if quadrant == 2.0 else s))
    return sin_x, cos_x


@njit(cache=True, inline="always", error_model="numpy")
def atan2(y, x):
    """The angle of (x, y) in (-pi, pi], C's ``atan2`` for finite arguments (0 for the origin).

    The ratio t of the smaller to the larger magnitude lies in [0, 1]; above 0.66 it is moved
    next to 0 by ``atan t = pi/4 + atan((t - 1) / (t + 1))``, then Cephes's rational
    approximation of ``atan`` on |t| <= 0.66 applies, and the octant is restored by selects.
    """
    ax = abs(x)
    ay = abs(y)
    small = min(ax, ay)
    large = max(ax, ay) + 1e-300
    big = small > 0.66 * large  # t = small / large > 0.66: u = (t - 1) / (t + 1), in one division
    u = (small - large if big else small) / (small + large if big else large)
    z = u * u
    num = (-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z - 7.500855792314704667340e1
    num = (num * z - 1.228866684490136173410e2) * z - 6.485021904942025371773e1
    den = (z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2
    den = ((den * z + 4.328810604912902668951e2) * z + 4.853903996359136964868e2) * z + 1.945506571482613964425e2
    r = u + u * z * num / den
    r = r + ((_PI_4 + _PI_4_LO) if big else 0.0)
    r = (_PI_2 - r) if ay > ax else r
    r = (_PI - r) if x < 0.0 else r
    return -r if y < 0.0 else r
