"""The particle-world diagnostics: what a trained agent's action and value say, for any learner."""
import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from research.particle_diagnostics import (
    action_jacobian,
    alignment,
    diagnose,
    discounted_return,
    particle_dynamics,
    q_action_gradient,
    q_gradient_measures,
    refused_moves,
    world_model_factors,
)
from torchrl_mbae.modules import PolicyStateValue
from torchrl_mbae.pipeline.env import observation_norm_stats
from torchrl_mbae.pipeline.load import load_run, run_config
from torchrl_mbae_envs.particle import ParticleEnv

from conftest import train_tiny_2d

pytestmark = pytest.mark.research


def test_alignment_of_a_move_toward_the_target_and_away_from_it():
    torch.manual_seed(0)
    to_target = torch.randn(64, 10) * 5
    assert alignment(to_target / 16, to_target) == (pytest.approx(1.0), 1.0)
    assert alignment(-to_target / 16, to_target) == (pytest.approx(-1.0), 0.0)
    # one coordinate in ten of the wrong sign
    wrong_one = to_target.clamp(-1, 1) * torch.tensor([-1.0] + [1.0] * 9)
    assert alignment(wrong_one, to_target)[1] == pytest.approx(0.9)


def test_refused_moves_are_the_env_s_refused_moves():
    env = ParticleEnv(n_dims=10, batch_size=[64], obstacles=False, seed=0)
    start = env.reset()
    torch.manual_seed(0)
    action = torch.rand(64, 10) - 0.5
    # the first half start at the wall, their first coordinate pushing out of the box; the second half far
    # from their targets, accepted moves rewarded below -1.9 (the distance is 49, the reward -3.1)
    position, target = torch.zeros(64, 10), torch.full((64, 10), 7.9)
    position[:32, 0] = 8.0
    action[:32, 0] = 0.5
    position[32:] = -7.6
    action[32:] = action[32:].abs()  # towards the target, inside the box
    start.update({"position": position, "target": target, "observation": target - position})
    stepped = env.step(start.set("action", action))
    assert torch.equal(refused_moves(stepped), torch.arange(64) < 32)
    assert (stepped["next", "reward"][32:] < -1.9).all()


def _quadratic_q(best_action):
    """A PolicyStateValue whose Q is -|a - best_action(s)|^2 (the actor is never called here)."""
    actor = TensorDictModule(lambda s: torch.zeros_like(s), in_keys=["observation"], out_keys=["action"])
    qvalue = TensorDictModule(lambda s, a: -((a - best_action(s)) ** 2).sum(-1, keepdim=True),
                              in_keys=["observation", "action"], out_keys=["state_action_value"])
    return PolicyStateValue(actor, qvalue)


def test_q_action_gradient_points_at_the_best_action():
    torch.manual_seed(0)
    observation, action = torch.randn(16, 3), torch.randn(16, 3)
    gradient = q_action_gradient(_quadratic_q(lambda s: s), observation, action)
    torch.testing.assert_close(gradient, 2 * (observation - action))


def test_q_gradient_measures_count_the_wrong_sign_coordinates_it_turns():
    # the observation is target - position; two states, the second's move refused, with its first
    # coordinate pushing the wrong way (into the wall) at the bound and its second the right way
    to_target = torch.tensor([[1.0, 1.0], [-1.0, 1.0]])
    rows = TensorDict(observation=to_target, target=to_target, position=torch.zeros(2, 2),
                      action=torch.tensor([[0.5, 0.5], [1.0, 0.5]]), batch_size=[2])
    refused = torch.tensor([False, True])
    # Q's best action is the way to the target: its slope turns the wrong-sign coordinate around
    turning = q_gradient_measures(_quadratic_q(lambda s: s), rows[:1], rows, refused, torch.ones(2))
    assert turning["refused_wrong_sign_turned"] == 1.0
    assert turning["q_action_gradient_sign_agreement"] == 1.0 and turning["cos_q_action_gradient"] > 0.99
    assert turning["refused_at_bound"] == 0.5
    # at the start, Q's best action (1, 1) lies beyond the action (0.5, 0.5): its slope pushes both outward;
    # at the refused move it pulls the first coordinate back from the wall and the second on towards 1
    assert turning["q_action_gradient_outward"] == 1.0
    assert turning["q_action_gradient_outward_refused"] == 0.5
    # Q's best action pushes every coordinate up, the way out of the wall: nothing is turned
    pushing = q_gradient_measures(_quadratic_q(lambda s: torch.full_like(s, 2.0)), rows[:1], rows, refused,
                                  torch.ones(2))
    assert pushing["refused_wrong_sign_turned"] == 0.0
    assert pushing["q_action_gradient_sign_agreement_refused"] == 0.5
    assert pushing["q_action_gradient_outward_refused"] == 1.0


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


def test_particle_dynamics_is_the_world_s_step_in_the_normalised_space(particle2d_mbae_run):
    torch.manual_seed(0)
    env, agent, _ = load_run(particle2d_mbae_run, num_envs=32, seed=5)
    _, scale = observation_norm_stats(env)
    assert not torch.allclose(scale, torch.ones_like(scale))  # the normalisation is exercised
    start = env.reset()
    # a tenth of the way to the target (within the action bound) stays in the box; the rare move into an
    # obstacle is left out
    action = (0.1 * (start["target"] - start["position"])).clamp(-1, 1)
    transition = env.step(start.clone().set("action", action))
    stepped, accepted = transition["next"], ~refused_moves(transition)
    assert accepted.sum() >= 24
    model = particle_dynamics(agent.mbae, scale)
    predicted = model(TensorDict(observation=start["observation"], action=action, batch_size=[32]))
    torch.testing.assert_close(predicted["next_observation"][accepted], stepped["observation"][accepted])
    # its slope in the action: the offset falls by the action, over the normalisation's scale
    jacobian = action_jacobian(model, start["observation"], action)
    torch.testing.assert_close(jacobian, -(torch.eye(2) / scale).expand(32, 2, 2))


def test_world_model_factors_restore_the_learned_model(particle2d_mbae_run):
    env, agent, _ = load_run(particle2d_mbae_run, num_envs=16, seed=5)
    exploration, learned = agent.mbae, agent.mbae.world_model
    true_model = particle_dynamics(exploration, observation_norm_stats(env)[1])
    start = env.reset()
    to_target = start["target"] - start["position"]
    action = torch.zeros_like(to_target)
    factors = world_model_factors(exploration, true_model, start["observation"], action, to_target)
    assert exploration.world_model is learned
    assert -1 <= factors["cos_world_model_step"] <= 1 and -1 <= factors["cos_mbae_delta_true_model"] <= 1
    # a learned model that is the true one makes the same step as it
    exploration.world_model = true_model
    try:
        same = world_model_factors(exploration, true_model, start["observation"], action + 0.1, to_target)
    finally:
        exploration.world_model = learned
    assert same["cos_world_model_step"] == pytest.approx(1.0)
    assert same["cos_world_model_jacobian"] == pytest.approx(1.0)
    assert same["cos_world_model_jacobian_at_zero"] == pytest.approx(1.0)
    assert -1 <= factors["cos_world_model_jacobian"] <= 1


def test_diagnose_a_cacla_mbae_run(particle2d_mbae_run):
    result = diagnose(particle2d_mbae_run, episodes=8, seed=3)
    _check_bounds(result)
    for key in ("cos_mbae_delta_true_model", "cos_world_model_step", "cos_world_model_jacobian",
                "cos_world_model_jacobian_accepted"):
        assert -1 - 1e-6 <= result[key] <= 1 + 1e-6, key
    assert run_config(particle2d_mbae_run).env.n_dims == 2
    assert result["episodes"] == 8 and len(result["value_along_rays"]) == 5


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_diagnose_an_off_policy_mbae_run(tmp_path, algo):
    # their actors write the deterministic action and no mean: MBAE's direction is taken at that action
    run = train_tiny_2d(tmp_path / algo, f"algo={algo}", "preset=none", "mbae=on", "network.actor_hidden=[16]",
                        "network.value_hidden=[16]")
    result = diagnose(run, episodes=8, seed=3)
    _check_bounds(result)
    assert math.isfinite(result["cos_mbae_delta"])
    # the slope of Q in the action, which these actors climb
    assert -1 - 1e-6 <= result["cos_q_action_gradient"] <= 1 + 1e-6
    assert 0 <= result["q_action_gradient_sign_agreement"] <= 1
    assert 0 <= result["q_action_gradient_outward"] <= 1
