"""``rtg warmup`` and the notice that a fresh install is compiling its kernels."""

import json
import os
import sys

from rough_terrain_gym.agents import warmup
from rough_terrain_gym.agents.cli import main


def test_warmup_leaves_no_kernel_uncompiled(capsys):
    assert main(["warmup", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["kernels"] == len(list(warmup._dispatchers())) > 20
    assert warmup.cold_kernels() == 0


def test_a_cold_cache_is_announced_before_the_work(monkeypatch, capsys):
    real_exists = os.path.exists
    monkeypatch.setattr(os.path, "exists", lambda p: False if str(p).endswith(".nbi") else real_exists(p))
    assert warmup.cold_kernels() == len(list(warmup._dispatchers()))
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # said to a person, not to a log
    assert main(["bench", "reconfig", "--poses", "4", "--vector-sizes", "none", "--json"]) == 0
    captured = capsys.readouterr()
    assert "compiling" in captured.err and "rtg warmup" in captured.err
    json.loads(captured.out)  # stdout still holds exactly the one JSON object


def test_every_module_with_cached_kernels_is_warmed():
    """A module that defines cached numba kernels but is missing from ``KERNEL_MODULES`` would
    compile inside a user's first episode, unannounced."""
    import importlib
    import pkgutil

    from numba.core.dispatcher import Dispatcher

    found = set()
    for package in ("envs", "planners", "agents"):
        root = importlib.import_module(f"rough_terrain_gym.{package}")
        for info in pkgutil.walk_packages(root.__path__, f"{root.__name__}."):
            if info.name.endswith("__main__"):
                continue
            module = importlib.import_module(info.name)
            for value in vars(module).values():
                if isinstance(value, Dispatcher) and value.__module__ == info.name and value._cache is not None:
                    found.add(info.name)
    assert found and found <= set(warmup.KERNEL_MODULES), sorted(found - set(warmup.KERNEL_MODULES))
