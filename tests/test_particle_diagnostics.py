"""The particle-world diagnostics: what a trained agent's action and value say, for any learner."""
import math

import pytest
import torch

from torchrl_mbae.experiments.particle_diagnostics import action_alignment, diagnose, discounted_return
from torchrl_mbae.pipeline.load import run_config

from conftest import train_tiny_2d


def test_alignment_of_a_move_toward_the_target_and_away_from_it():
    torch.manual_seed(0)
    to_target = torch.randn(64, 10) * 5
    toward = action_alignment(to_target / 16, to_target)
    assert toward["cos_action"] == pytest.approx(1.0) and toward["sign_agreement"] == 1.0
    away = action_alignment(-to_target / 16, to_target)
    assert away["cos_action"] == pytest.approx(-1.0) and away["sign_agreement"] == 0.0
    # one coordinate in ten of the wrong sign
    wrong_one = to_target.clamp(-1, 1) * torch.tensor([-1.0] + [1.0] * 9)
    assert action_alignment(wrong_one, to_target)["sign_agreement"] == pytest.approx(0.9)


def test_discounted_return_stops_at_the_first_termination():
    reward = torch.ones(3, 5)
    terminated = torch.zeros(3, 5, dtype=torch.bool)
    terminated[0, 2] = True
    terminated[2, 0] = terminated[2, 3] = True
    returns = discounted_return(reward, terminated, 0.5)
    assert returns.tolist() == [1.75, 1.9375, 1.0]


def _check_bounds(result: dict) -> None:
    for key in ("cos_value_gradient", "cos_action", "cos_mbae_delta"):
        assert -1 - 1e-6 <= result[key] <= 1 + 1e-6, key
    for key in ("sign_agreement", "refused_fraction", "stuck_episodes"):
        assert 0 <= result[key] <= 1, key
    assert result["median_final_distance"] >= 0 and 0 <= result["mean_abs_action"] <= 1
    # every reward is at most 0 but the +2 of reaching the target, which ends the episode
    assert math.isfinite(result["value_at_start"]) and result["discounted_return"] <= 2


def test_diagnose_a_cacla_mbae_run(particle2d_mbae_run):
    result = diagnose(particle2d_mbae_run, episodes=8, seed=3)
    _check_bounds(result)
    assert run_config(particle2d_mbae_run).env.n_dims == 2
    assert result["episodes"] == 8 and len(result["value_along_rays"]) == 5


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_diagnose_an_off_policy_mbae_run(tmp_path, algo):
    # their actors write the deterministic action and no mean: MBAE's direction is taken at that action
    run = train_tiny_2d(tmp_path / algo, f"algo={algo}", "mbae=on", "network.actor_hidden=[16]",
                        "network.value_hidden=[16]")
    result = diagnose(run, episodes=8, seed=3)
    _check_bounds(result)
    assert math.isfinite(result["cos_mbae_delta"])
