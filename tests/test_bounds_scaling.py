"""Tests of the state and reward scaling by given bounds (the reference's ``state_normalization: given``)."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, SamplerWithoutReplacement, TensorDictReplayBuffer
from torchrl.envs import TransformedEnv

from torchrl_mbae.transforms import bounds_to_loc_scale, observation_norm_from_bounds, reward_scaling_from_bounds
from torchrl_mbae_envs.particle import ParticleEnv


def test_loc_scale_maps_the_bounds_to_minus_one_and_one():
    low, high = torch.tensor([-8.0, 0.0, 2.0]), torch.tensor([8.0, 1.0, 10.0])
    loc, scale = bounds_to_loc_scale(low, high)
    torch.testing.assert_close((low - loc) / scale, -torch.ones(3))
    torch.testing.assert_close((high - loc) / scale, torch.ones(3))


def test_scalar_bound_broadcasts():
    loc, scale = bounds_to_loc_scale(-8.0, torch.full((10,), 8.0))
    assert loc.shape == scale.shape == (10,)
    assert torch.equal(scale, torch.full((10,), 8.0)) and torch.equal(loc, torch.zeros(10))


@pytest.mark.parametrize("low, high", [(1.0, 1.0), (0.0, float("inf")), ([0.0, 2.0], [1.0, 1.0])])
def test_bad_bounds_are_rejected(low, high):
    with pytest.raises(ValueError, match="need finite bounds with high > low"):
        bounds_to_loc_scale(low, high)


def test_observation_norm_in_the_particle_env():
    env = TransformedEnv(ParticleEnv(n_dims=3, batch_size=[2], seed=0), observation_norm_from_bounds(-8.0, 8.0))
    td = env.rollout(4)
    torch.testing.assert_close(td["observation"], (td["target"] - td["position"]) / 8.0)
    torch.testing.assert_close(td["next", "observation"], (td["next", "target"] - td["next", "position"]) / 8.0)


def test_reward_scaling_as_a_replay_transform_keeps_the_stored_reward():
    reward = torch.tensor([[-5.0], [0.0], [2.5], [-10.0]])
    data = TensorDict({"observation": torch.zeros(4, 1), ("next", "reward"): reward.clone()}, [4])
    replay = TensorDictReplayBuffer(
        storage=LazyTensorStorage(10), batch_size=4, sampler=SamplerWithoutReplacement(),
        transform=reward_scaling_from_bounds(-5.0, 5.0, discount_factor=0.8),
    )
    replay.extend(data)
    batch = replay.sample()
    # one sample without replacement holds every row, in some order
    expected = sorted((reward / 5.0 * 0.2).squeeze(-1).tolist())
    assert sorted(batch["next", "reward"].squeeze(-1).tolist()) == pytest.approx(expected)
    assert torch.equal(replay.storage.get(torch.arange(4))["next", "reward"], reward)


def test_reward_scaling_off_centre_without_discount():
    scaling = reward_scaling_from_bounds(0.0, 4.0)
    torch.testing.assert_close(scaling._apply_transform(torch.tensor([0.0, 2.0, 4.0])), torch.tensor([-1.0, 0.0, 1.0]))


def test_reward_scaling_rejects_bad_options():
    with pytest.raises(ValueError, match=r"discount_factor=1.0: must be in \[0, 1\)"):
        reward_scaling_from_bounds(-5.0, 5.0, discount_factor=1.0)
    with pytest.raises(ValueError, match="reward bounds must be scalars"):
        reward_scaling_from_bounds(torch.tensor([-1.0, -2.0]), torch.tensor([1.0, 2.0]))
