"""The shipped PPO models: present, hash-checked, loaded weights-only, and as good as claimed
on a few held-out episodes."""

import shutil

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs
from rough_terrain_gym.agents.artifacts import ModelFileError, bundle_paths, sha256_of
from rough_terrain_gym.agents.evaluation import make_policy, run_episode
from rough_terrain_gym.agents.shipped import SHIPPED, load_shipped
from rough_terrain_gym.agents.training import load_agent


def test_every_env_has_a_shipped_model_whose_files_match_the_listed_checksums():
    assert set(SHIPPED) == set(envs.ENV_IDS)
    for entry in SHIPPED.values():
        zip_path, npz_path, json_path = bundle_paths(entry.model_path.with_suffix(""))
        assert sha256_of(zip_path) == entry.model_sha256
        assert sha256_of(npz_path) == entry.normalization_sha256
        assert json_path.is_file()
        assert entry.command.startswith(f"rtg train {entry.env_id}")


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_a_changed_copy_of_a_shipped_model_is_refused_by_the_listed_checksum(env_id, tmp_path):
    """Even with a sidecar rewritten to vouch for it: the listed checksums are what count."""
    import json

    entry = SHIPPED[env_id]
    for path in bundle_paths(entry.model_path.with_suffix("")):
        shutil.copy(path, tmp_path / path.name)
    model = tmp_path / entry.model_path.name
    data = bytearray(model.read_bytes())
    data[-100] ^= 0x01
    model.write_bytes(bytes(data))
    sidecar_path = tmp_path / entry.model_path.with_suffix(".json").name
    sidecar = json.loads(sidecar_path.read_text())
    sidecar["model_sha256"] = sha256_of(model)
    sidecar_path.write_text(json.dumps(sidecar))
    expected = {"model": entry.model_sha256, "normalization": entry.normalization_sha256}
    with pytest.raises(ModelFileError, match="does not match its checksum"):
        load_agent(model, expected_sha256=expected)


def test_unknown_env_has_no_shipped_model():
    with pytest.raises(ValueError, match="no shipped PPO model"):
        load_shipped("Nope-v0")


def test_shipped_srr_agent_keeps_the_rover_up_and_more_stable_than_the_fixed_pose():
    env = gym.make("SRRReconfig-v0", terrain_split="test")
    ppo, fixed = make_policy("ppo", env), make_policy("fixed", env)
    ours = [run_episode(env, ppo, seed) for seed in range(3)]
    theirs = [run_episode(env, fixed, seed) for seed in range(3)]
    assert all(r.failure is None for r in ours)
    assert np.mean([np.mean(r.min_stability_deg) for r in ours]) > np.mean(
        [np.mean(r.min_stability_deg) for r in theirs]
    )


def test_shipped_traverse_agent_reaches_the_goal_on_held_out_profiles():
    from rough_terrain_gym.agents.compare import TRAVERSE_ENV_KWARGS

    env = gym.make("HighSpeedTraverse-v0", terrain_split="test", **TRAVERSE_ENV_KWARGS)
    ppo = make_policy("ppo", env)
    results = [run_episode(env, ppo, seed) for seed in range(3)]
    assert sum(r.success for r in results) >= 2


def test_every_shipped_sidecar_matches_its_listed_checksum():
    for entry in SHIPPED.values():
        json_path = bundle_paths(entry.model_path.with_suffix(""))[2]
        assert sha256_of(json_path) == entry.sidecar_sha256
        assert entry.expected_sha256 == {
            "model": entry.model_sha256,
            "normalization": entry.normalization_sha256,
            "sidecar": entry.sidecar_sha256,
        }


def _shipped_copy(entry, folder):
    """``entry`` with its files copied to ``folder``, as :func:`load_shipped` would find them."""
    import dataclasses

    from rough_terrain_gym.agents.shipped import ShippedModel

    class Copied(ShippedModel):
        @property
        def folder(self):
            return folder

    folder.mkdir()
    for path in bundle_paths(entry.model_path.with_suffix("")):
        shutil.copy(path, folder / path.name)
    return Copied(**{f.name: getattr(entry, f.name) for f in dataclasses.fields(entry)})


SIDECAR_CHANGES = {
    "env_id": lambda s: s.update(env_id="evil:Evil-v0"),
    "env_kwargs": lambda s: s.update(env_kwargs={**s["env_kwargs"], "terrain_split": "test"}),
    "net_arch": lambda s: s["hyperparams"]["policy_kwargs"].update(net_arch=[60000, 60000]),
    "normalization off": lambda s: s.update(normalization=None, normalization_sha256=None),
    "whitespace only": None,
}


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
@pytest.mark.parametrize("change", sorted(SIDECAR_CHANGES))
def test_a_changed_shipped_sidecar_is_refused_before_it_is_read(env_id, change, tmp_path, monkeypatch):
    """Whatever the sidecar would steer (the env made, its kwargs, the net built), a shipped one
    that is not byte for byte the listed one is refused, before anything in it is used; an
    ``evil.py`` on sys.path that a changed env id would name is never imported."""
    import json
    import sys

    marker = tmp_path / "imported"
    (tmp_path / "evil.py").write_text(f"from pathlib import Path\nPath({str(marker)!r}).touch()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    entry = _shipped_copy(SHIPPED[env_id], tmp_path / "copy")
    sidecar_path = entry.model_path.with_suffix(".json")
    if SIDECAR_CHANGES[change] is None:
        sidecar_path.write_text(sidecar_path.read_text() + " ")
    else:
        sidecar = json.loads(sidecar_path.read_text())
        SIDECAR_CHANGES[change](sidecar)
        sidecar_path.write_text(json.dumps(sidecar, indent=2, sort_keys=True) + "\n")
    monkeypatch.setitem(SHIPPED, env_id, entry)
    with pytest.raises(ModelFileError, match="sidecar .* does not match its checksum"):
        load_shipped(env_id)
    assert not marker.exists() and "evil" not in sys.modules


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_an_unchanged_copy_of_a_shipped_model_loads_through_load_shipped(env_id, tmp_path, monkeypatch):
    """The copying of the test above is sound: untouched, the copy loads."""
    monkeypatch.setitem(SHIPPED, env_id, _shipped_copy(SHIPPED[env_id], tmp_path / "copy"))
    assert load_shipped(env_id).sidecar["env_id"] == env_id
