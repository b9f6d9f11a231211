"""The PPO models shipped with rough-terrain-gym, loaded by hash-checked path, weights only.

Each lives in ``agents/models/ENV_ID/`` as a bundle of :mod:`agents.artifacts`. The checksums
below are the ones that count: a shipped file that does not match them is refused before it is
read, whatever its sidecar says. The sidecar has its own: it says which env, env kwargs and
architecture the weights are for, so it is checked before anything in it is parsed.
``command`` is how each was trained (from a clone, on the two-core CPU machine); the bundle is
one of that run's, copied here with the run's ``run.json``: ``stem`` says which. ``best`` is
the EvalCallback's best on the validation terrains (seeds 10,000 on, which ``rtg evaluate``
never scores); ``model`` the run's last model, as a sweep scores it.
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
    sidecar_sha256: str
    command: str
    """The ``rtg train`` command that produced it."""
    stem: str = "best"
    """Which of the run's bundles this is, and the name of its files here."""

    @property
    def folder(self) -> Path:
        return Path(str(files("rough_terrain_gym.agents").joinpath("models", self.env_id)))

    @property
    def model_path(self) -> Path:
        return self.folder / f"{self.stem}.zip"

    @property
    def expected_sha256(self) -> dict[str, str]:
        """The checksums :func:`rough_terrain_gym.agents.artifacts.read_bundle` holds the three files to."""
        return {"model": self.model_sha256, "normalization": self.normalization_sha256, "sidecar": self.sidecar_sha256}


SHIPPED: dict[str, ShippedModel] = {
    "SRRReconfig-v0": ShippedModel(
        env_id="SRRReconfig-v0",
        model_sha256="6670de3e5a93f7c3f9576ecd62b3acad76aa101b7c2bf973c873df7d462775c8",
        normalization_sha256="d49102a2161461abb35e07487134e406f8c4b7a5e80a89f7a91ef2535ec0c555",
        sidecar_sha256="1a9c2a539b25cd1fe738f6609a1bd76aa236f7fa373eab22ce0bfdb53decc0cd",
        # The clone of a reweighted CG (configs/ppo.yml), the median of the srr-reweighted
        # sweep's five bc_teacher_s8_a15 seeds by return. This command gives the same weights and
        # statistics as its sweep run (the zip differs only in stable-baselines3's start time and
        # episode wall times).
        command="rtg train SRRReconfig-v0 --seed 3",
        stem="model",
    ),
    "HighSpeedTraverse-v0": ShippedModel(
        env_id="HighSpeedTraverse-v0",
        model_sha256="2526a739204cbb040f54e3e6d5aeb26c04f9bdfe271a77a3d6cdb1662b7c2b0c",
        normalization_sha256="423e6dd2e9e16bb6dc78edf5d9f0b2b8307901d517aa6b33fd7f45c2845061e0",
        sidecar_sha256="af6e370d1389372efc32f7976903035ced3f6462bfe2a8e73515d76e2ccddbc7",
        command="rtg train HighSpeedTraverse-v0 --seed 0",
    ),
}
"""The shipped model of each env id."""


def load_shipped(env_id: str, env: Any = None) -> Any:
    """The shipped PPO agent for ``env_id`` (an :class:`~rough_terrain_gym.agents.training.Agent`)."""
    from rough_terrain_gym.agents.training import load_agent

    if env_id not in SHIPPED:
        raise ValueError(f"no shipped PPO model for {env_id!r}; shipped: {sorted(SHIPPED)}")
    entry = SHIPPED[env_id]
    return load_agent(entry.model_path, env, expected_sha256=entry.expected_sha256)
