"""Loading parameter dataclasses strictly, and the one rule for numeric and boolean settings:
a typo must raise, never fall back to a default, and ``True`` is not a number.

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


MAX_PARAMETER_FILE_BYTES = 2**16
"""A parameter file is a few dozen lines; anything larger is not one (and is not read whole)."""


def read_parameter_file(path: Any, what: str) -> str:
    """The text of a YAML parameter file: a regular file of at most ``MAX_PARAMETER_FILE_BYTES``,
    in UTF-8; else ValueError naming it."""
    import os
    import stat

    name = str(path)
    try:
        info = os.stat(name)
    except OSError:
        raise ValueError(f"{what} parameter file {name!r} does not exist") from None
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f"{what} parameter file {name!r} is not a regular file")
    if info.st_size > MAX_PARAMETER_FILE_BYTES:
        raise ValueError(f"{what} parameter file {name!r} is {info.st_size} bytes; at most {MAX_PARAMETER_FILE_BYTES}")
    try:
        with open(name, encoding="utf-8") as handle:
            return handle.read(MAX_PARAMETER_FILE_BYTES + 1)
    except UnicodeDecodeError:
        raise ValueError(f"{what} parameter file {name!r} is not UTF-8 text") from None


def is_real(value: Any) -> bool:
    """A finite real number: Python's or numpy's, but not a bool (``True`` is no difficulty)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)) and math.isfinite(value)


def shown(value: Any) -> str:
    """``value`` for an error message: numpy scalars as the plain numbers they hold."""
    return repr(value.item() if isinstance(value, np.generic) else value)


def checked_number(
    name: str,
    value: Any,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    integer: bool = False,
    unit: str = "",
) -> Any:
    """``value`` as a plain ``float`` (``int`` if ``integer``) in ``[lo, hi]``, either end open on request.

    Any real number is taken, numpy scalars included, but not a bool: ``True`` is a typo for a
    number, not the number 1. NaN fails every bound, so it is refused with the rest.

    :raises ValueError: naming ``name`` and the bad value.
    """
    kind = numbers.Integral if integer else numbers.Real
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, kind):
        shown = value.item() if isinstance(value, np.generic) else value  # True, not np.True_
        raise ValueError(f"{name} must be {'an int' if integer else 'a number'}, got {shown!r}")
    try:
        plain = int(value) if integer else float(value)
    except OverflowError:  # a Fraction or Decimal beyond float's range
        plain = math.inf if value > 0 else -math.inf
    if not ((lo < plain if lo_open else lo <= plain) and (plain < hi if hi_open else plain <= hi)):
        ends = f"{lo}, {hi}" if integer else f"{lo:g}, {hi:g}"
        interval = f"{'(' if lo_open else '['}{ends}{')' if hi_open else ']'}"
        raise ValueError(f"{name} must lie in {interval}{' ' + unit if unit else ''}, got {plain!r}")
    return plain


def flag_setting(name: str, value: Any) -> bool:
    """``value`` if it is a bool (Python's or numpy's); else ValueError: ``"no"`` is not False."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {shown(value)}")
    return bool(value)
