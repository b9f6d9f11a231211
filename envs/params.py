"""Loading parameter dataclasses strictly: a typo must raise, never fall back to a default.

No gymnasium here: the physics modules use it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np


def strict_fields(cls: type, values: Mapping[str, Any], what: str) -> dict[str, Any]:
    """``values`` as keyword arguments for dataclass ``cls``; ValueError naming any unknown key.

    Lists become tuples, so that YAML sequences fit tuple-typed fields.
    """
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown {what} parameter(s) {unknown}; known: {sorted(known)}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}


def is_real(value: Any) -> bool:
    """A finite real number: Python's or numpy's, but not a bool (``True`` is no difficulty)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)) and math.isfinite(value)


def shown(value: Any) -> str:
    """``value`` for an error message: numpy scalars as the plain numbers they hold."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def real_setting(name: str, value: Any, low: float, high: float, unit: str = "", *, above_low: bool = False) -> float:
    """``value`` as a float, if it is a finite number in ``[low, high]`` (``(low, high]`` with
    ``above_low``); else ValueError naming the setting, its range and the value.

    The one rule for every numeric setting: numpy scalars count as numbers, bools and strings do not.
    """
    ok = is_real(value) and (low < value if above_low else low <= value) and value <= high
    if not ok:
        bounds = f"({low:g}, {high:g}]" if above_low else f"[{low:g}, {high:g}]"
        raise ValueError(f"{name} must be a number in {bounds}{' ' + unit if unit else ''}, got {shown(value)}")
    return float(value)


def flag_setting(name: str, value: Any) -> bool:
    """``value`` if it is a bool (Python's or numpy's); else ValueError: ``"no"`` is not False."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {shown(value)}")
    return bool(value)
