"""The scripted stack planner (research/membrane_stack_scripted.py): the stack task can be solved."""
import gymnasium as gym
import numpy as np
import pytest

import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)
from research.membrane_stack_scripted import StackPlanner, run_episode

pytestmark = pytest.mark.research


@pytest.mark.slow
def test_the_planner_stacks_from_a_random_start():
    env = gym.make("MembraneStack-v1")
    episode = run_episode(env, StackPlanner(seed=0), seed=0)
    assert episode["stacked"] and episode["length"] < 256
    # every step before the stack costs, so the return is only compared with zero actions from the same start
    env.reset(seed=0)
    zero_return, done = 0.0, False
    while not done:
        _, reward, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        zero_return += reward
        done = terminated or truncated
    assert episode["return"] > zero_return
