"""The examples run: RLlib's PPO on both ids, scored on the frozen suites (with the 'ray'
extra and ray[rllib], which pins gymnasium==1.2.2; .ci/run has a venv for it)."""

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("ray.rllib", reason="needs ray[rllib]: pip install '.[ray]' 'ray[rllib]'")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def rllib_example():
    import ray

    spec = importlib.util.spec_from_file_location("rllib_ppo", EXAMPLES / "rllib_ppo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield module
    ray.shutdown()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["SRRReconfig-v0", "HighSpeedTraverse-v0"])
def test_rllib_ppo_trains_on_the_id_and_scores_on_its_suite(rllib_example, env_id):
    from rough_terrain_gym.agents.suites import load_suite

    report = rllib_example.train_and_score(env_id, iterations=2, episodes=3)
    suite = load_suite(rllib_example.SUITES[env_id])
    assert report["suite"] == suite.name and len(report["train_episode_return_mean"]) == 2
    assert [e["id"] for e in report["episodes"]] == [e.id for e in suite.episodes[:3]]
    for episode in report["episodes"]:
        assert episode["length"] > 0 and isinstance(episode["return"], float)
