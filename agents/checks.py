"""Gymnasium's and stable-baselines3's ``check_env`` over every registered id and variant."""

from __future__ import annotations

import os
import re
import time
import warnings
from collections.abc import Callable
from typing import Any

import gymnasium as gym

from rough_terrain_gym import envs

WARNING_WHITELIST: tuple[tuple[str, str], ...] = (
    # (regex on the message, why it is harmless)
    (r"pkg_resources is deprecated", "pygame 2.6 imports setuptools' pkg_resources; nothing of ours"),
)
"""Warnings that the checkers may raise without failing; every other warning is an error."""


PARTS = ("envs", "agents", "planners", "configs")
"""The parts of rough_terrain_gym, each a folder of the repository mapped under it."""


def import_locations() -> dict[str, Any]:
    """Where ``rough_terrain_gym`` and each of its parts were imported from, and the parts that
    resolve anywhere but beside it: inside the installed package, or (a checkout's editable
    install) at the top of the clone whose ``src/`` holds the root package."""
    import importlib
    from pathlib import Path

    import rough_terrain_gym

    root = Path(rough_terrain_gym.__file__).resolve().parent
    homes = {root, root.parent.parent}
    parts, elsewhere = {}, []
    for part in PARTS:
        module = importlib.import_module(f"{rough_terrain_gym.__name__}.{part}")
        folder = Path(module.__file__).resolve().parent
        parts[part] = str(folder)
        if folder.name != part or folder.parent not in homes:
            elsewhere.append(part)
    for env_id in envs.ENV_IDS:  # the registry's entry points must load our modules too
        module_name = gym.spec(env_id).entry_point.split(":")[0]
        if not module_name.startswith(f"{rough_terrain_gym.__name__}."):
            elsewhere.append(f"{env_id} entry point {module_name}")
    return {"package": str(root), "parts": parts, "elsewhere": elsewhere}


def _whitelisted(message: str) -> bool:
    return any(re.search(pattern, message) for pattern, _why in WARNING_WHITELIST)


def run_checkers(env_id: str, kwargs: dict[str, Any]) -> list[str]:
    """Both checkers on ``env.unwrapped``; returns the non-whitelisted warnings (raises on failure)."""
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    # The render check opens every render mode, "human" included: keep SDL off any display.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    env = gym.make(envs.public_id(env_id), **kwargs)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            gym_check_env(env.unwrapped, skip_render_check=False)
            sb3_check_env(env.unwrapped, warn=True)
    finally:
        env.close()
    return [str(w.message) for w in caught if not _whitelisted(str(w.message))]


def check_all(progress: Callable[[int], Any] | None = None) -> list[dict[str, Any]]:
    """One row per (id, variant): ``{"env", "kwargs", "ok", "warnings", "error", "seconds"}``."""
    jobs = [(env_id, kw) for env_id in envs.ENV_IDS for kw in envs.VARIANTS[env_id]]
    rows = []
    bar = progress(len(jobs)) if progress is not None else None
    for env_id, kwargs in jobs:
        start = time.perf_counter()
        row: dict[str, Any] = {"env": env_id, "kwargs": kwargs, "ok": True, "warnings": [], "error": None}
        try:
            row["warnings"] = run_checkers(env_id, kwargs)
            row["ok"] = not row["warnings"]
        except Exception as err:  # noqa: BLE001 - a failing checker is the result being reported
            row["ok"] = False
            row["error"] = f"{type(err).__name__}: {err}".splitlines()[0]
        row["seconds"] = round(time.perf_counter() - start, 2)
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows


def format_check_table(rows: list[dict[str, Any]]) -> str:
    lines = ["| env | variant | result |", "|---|---|---|"]
    for row in rows:
        variant = ", ".join(f"{k}={v}" for k, v in row["kwargs"].items()) or "default"
        if row["ok"]:
            result = "pass"
        elif row["error"]:
            result = f"FAIL: {row['error']}"
        else:
            result = "FAIL: warnings: " + "; ".join(row["warnings"])
        lines.append(f"| {row['env']} | {variant} | {result} |")
    return "\n".join(lines)
