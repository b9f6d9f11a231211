"""Loading parameter dataclasses strictly: a typo must raise, never fall back to a default.

No gymnasium here: the physics modules use it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any


def strict_fields(cls: type, values: Mapping[str, Any], what: str) -> dict[str, Any]:
    """``values`` as keyword arguments for dataclass ``cls``; ValueError naming any unknown key.

    Lists become tuples, so that YAML sequences fit tuple-typed fields.
    """
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown {what} parameter(s) {unknown}; known: {sorted(known)}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
