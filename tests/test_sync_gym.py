"""SyncGymEnv: several gymnasium envs as one TorchRL env, step for step the numbers of a SerialEnv of GymEnvs."""
import re

import pytest
import torch
from torchrl.envs import GymEnv, SerialEnv

import torchrl_mbae_envs  # noqa: F401  (registers the project's gymnasium ids)
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.sync_gym import SyncGymEnv

KEYS = [("next", "observation"), ("next", "reward"), ("next", "done"), ("next", "terminated"), ("next", "truncated")]


@pytest.mark.parametrize("env_id", ["MembraneStack-v1", "Reacher-v5"])
def test_it_steps_resets_and_seeds_as_a_serial_env_of_gym_envs(env_id):
    num_envs, steps = 4, 300
    serial = SerialEnv(num_envs, lambda: GymEnv(env_id))
    batched = SyncGymEnv.from_id(env_id, num_envs)
    assert serial.set_seed(3) == batched.set_seed(3)
    serial_td, batched_td = serial.reset(), batched.reset()
    assert torch.equal(serial_td["observation"], batched_td["observation"])
    actions = torch.Generator().manual_seed(0)
    ends = 0
    for step in range(steps):
        if step == 30:
            # TorchRL's partial reset of some rows, as a collector makes it
            mask = torch.tensor([[True], [False], [True], [False]])
            serial_td = serial.reset(serial_td.set("_reset", mask.clone()))
            batched_td = batched.reset(batched_td.set("_reset", mask.clone()))
        action = torch.rand(num_envs, *serial.action_spec.shape[1:], generator=actions) * 2 - 1
        serial_out, serial_td = serial.step_and_maybe_reset(serial_td.set("action", action.clone()))
        batched_out, batched_td = batched.step_and_maybe_reset(batched_td.set("action", action.clone()))
        for key in KEYS:
            assert torch.equal(serial_out[key], batched_out[key]), (step, key)
        assert torch.equal(serial_td["observation"], batched_td["observation"]), step
        ends += int(serial_out["next", "done"].sum())
    # rows ended at different steps (after the partial reset), and each was reset in both
    assert ends >= num_envs


def test_the_pipeline_batches_several_gym_envs_in_one_vector_env():
    cfg = compose_config(["env=membrane_target"]).env
    assert isinstance(make_env(cfg, num_envs=2, seed=0).base_env, SyncGymEnv)
    assert not isinstance(make_env(cfg, num_envs=1, seed=0).base_env, SyncGymEnv)


def test_a_bad_count_is_one_line():
    with pytest.raises(ValueError, match=re.escape("num_envs=0 is invalid: a positive integer")):
        SyncGymEnv.from_id("MembraneTarget-v0", 0)
