"""The evaluation's share of episodes that ended by termination (not truncation)."""
from torchrl.envs.utils import RandomPolicy

from torchrl_mbae.pipeline.evaluate import evaluate
from torchrl_mbae_envs.particle import ParticleEnv


def _towards_the_target(td):
    # the observation is target - position, and a step moves by the (clamped) action
    return td.set("action", td["observation"].clamp(-1.0, 1.0))


def test_episodes_that_reach_the_goal_count_as_terminated():
    env = ParticleEnv(n_dims=2, batch_size=[4], obstacles=False, bound=1.0, goal_radius=0.5, max_steps=20, seed=0)
    result = evaluate(env, _towards_the_target, episodes=6, max_steps=20)
    assert result["terminated"] == 1.0 and result["episode_length"] < 20


def test_truncated_episodes_do_not():
    env = ParticleEnv(n_dims=2, batch_size=[4], obstacles=False, goal_radius=1.0e-6, max_steps=5, seed=0)
    result = evaluate(env, RandomPolicy(env.action_spec), episodes=6, max_steps=5)
    assert result["terminated"] == 0.0 and result["episode_length"] == 5.0
