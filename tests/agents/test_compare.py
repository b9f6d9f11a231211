"""agents/compare.py's robustness test: its cases, and any closed-loop policy run through them."""

import pytest

from rough_terrain_gym.agents.compare import FRICTION_CHANGE, PERTURBED_SUSPENSION_M, robustness, robustness_cases
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams


def test_the_cases_change_friction_by_a_fifth_and_the_start_by_5_cm():
    mu = VehicleParams.load("passenger").mu
    cases = list(robustness_cases().values())
    assert cases[0] == {}
    assert [c["vehicle"]["mu"] for c in cases[1:3]] == pytest.approx(
        [mu * (1 - FRICTION_CHANGE), mu * (1 + FRICTION_CHANGE)]
    )
    assert cases[3] == {"start_suspension_noise": PERTURBED_SUSPENSION_M} and PERTURBED_SUSPENSION_M == 0.05


def test_any_policy_runs_the_cases_alone():
    result = robustness(1, 0, policy="full_throttle", open_loop_dfs=False)
    assert list(result) == list(robustness_cases())
    for by_policy in result.values():
        assert list(by_policy) == ["full_throttle"]
        assert set(by_policy["full_throttle"]) == {"success_rate", "success_ci95", "mean_time_s", "failures"}
