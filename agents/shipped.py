"""The PPO models shipped with rough-terrain-gym, loaded by hash-checked path, weights only.

Each lives in ``agents/models/ENV_ID/`` as a bundle of :mod:`agents.artifacts`. The checksums
below are the ones that count: a shipped file that does not match them is refused before it is
read, whatever its sidecar says. ``command`` is how each was trained (from a clone, on the
two-core CPU machine), and the bundle is that run's final ``model.*`` copied here.
"""

from __future__ import annotations

import dataclasses
from importlib.resources import files
from pathlib import Path
from typing import Any


@dataclasses.dataclass(frozen=True)
class ShippedModel:
    env_id: str
    model_sha256: str
    normalization_sha256: str
    command: str
    """The ``rtg train`` command that produced it."""

    @property
    def folder(self) -> Path:
        return Path(str(files("agents").joinpath("models", self.env_id)))

    @property
    def model_path(self) -> Path:
        return self.folder / "model.zip"


SHIPPED: dict[str, ShippedModel] = {
    "SRRReconfig-v0": ShippedModel(
        env_id="SRRReconfig-v0",
        model_sha256="5ce2865505d1cf35ff1e53014a193ba2a3f5e922ec4afa6e278560aab9ae8934",
        normalization_sha256="bc0bcfcd65d6d3603e3eb7fad188cf64d11363d763294065d559c624b0e15c52",
        command="rtg train SRRReconfig-v0 --seed 0",
    ),
}
"""The shipped model of each env id."""


def load_shipped(env_id: str, env: Any = None) -> Any:
    """The shipped PPO agent for ``env_id`` (an :class:`~agents.training.PPOAgent`)."""
    from agents.training import load_agent

    if env_id not in SHIPPED:
        raise ValueError(f"no shipped PPO model for {env_id!r}; shipped: {sorted(SHIPPED)}")
    entry = SHIPPED[env_id]
    expected = {"model": entry.model_sha256, "normalization": entry.normalization_sha256}
    return load_agent(entry.model_path, env, expected_sha256=expected)
