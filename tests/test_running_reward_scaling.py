"""RunningRewardScaling: the reference's running reward bounds, per seed, in the replay buffer and its checkpoint."""
import re

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_mbae.pipeline.builders.common import make_replay_buffer
from torchrl_mbae.pipeline.checkpoint import load_checkpoint
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.seed_sampler import SeedColumnSampler, seed_columns
from torchrl_mbae.pipeline.trainer import Trainer
from torchrl_mbae.transforms import RunningRewardScaling

from conftest import short_run
from test_reliability import all_tensors, stop_at_update


def _rows(rewards: torch.Tensor) -> TensorDict:
    return TensorDict({("next", "reward"): rewards.unsqueeze(-1)}, batch_size=rewards.shape)


def _one_at_a_time(rewards: list[float]) -> tuple[float, float]:
    """The recursion of the reference's ExperienceMemory.updateScalling, one insert at a time, for n > 2, started
    from the first two rewards' exact sample variance (the reference's own n = 2 step is not it; the start's
    weight in the variance decays as 1/n)."""
    mean, variance = rewards[0], 0.0
    for n, reward in enumerate(rewards[1:], start=2):
        old = mean
        mean = mean + (reward - mean) / n
        variance = ((n - 2) * variance + (n - 1) * (old - mean) ** 2 + (reward - mean) ** 2) / (n - 1)
    return mean, variance


def test_batched_updates_equal_the_references_insert_at_a_time_statistics():
    rewards = torch.randn(1000, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 30 - 7
    scaling = RunningRewardScaling()
    for start, stop in ((0, 1), (1, 300), (300, 301), (301, 1000)):
        scaling.inv(_rows(rewards[start:stop]))
    mean, variance = _one_at_a_time(rewards.tolist())
    low, high = scaling.bounds()[0].tolist()
    assert (low + high) / 2 == pytest.approx(mean, rel=1e-12)
    assert (high - low) / 4 == pytest.approx(variance ** 0.5, rel=1e-12)


def test_samples_read_through_the_bounds_of_the_moment_times_one_minus_gamma():
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100),
                                    transform=RunningRewardScaling(discount_factor=0.8))
    buffer.extend(_rows(torch.tensor([0.0, 4.0])))  # mean 2, std 2·√2: bounds 2 ± 4√2
    first = buffer[:]["next", "reward"].reshape(-1)
    assert first.tolist() == pytest.approx([-2 / (4 * 2 ** 0.5) * 0.2, 2 / (4 * 2 ** 0.5) * 0.2])
    buffer.extend(_rows(torch.tensor([100.0])))  # the stored rows are read through the new bounds
    assert buffer[:2]["next", "reward"].reshape(-1).abs().max() < first.abs().max()
    assert buffer._storage[:]["next", "reward"].reshape(-1).tolist() == [0.0, 4.0, 100.0]


def test_before_two_different_rewards_the_initial_bounds_or_the_raw_reward_apply():
    with_bounds = RunningRewardScaling(initial_bounds=[-10.0, 30.0])
    raw = RunningRewardScaling()
    for scaling in (with_bounds, raw):
        scaling.inv(_rows(torch.tensor([5.0, 5.0])))
    reward = torch.tensor([[30.0]])
    assert with_bounds._apply_transform(reward).item() == 1.0
    assert raw._apply_transform(reward).item() == 30.0


def test_each_seed_keeps_its_own_bounds_and_a_perturbed_seed_moves_no_other():
    def seed_batch_buffer(perturb: float) -> TensorDictReplayBuffer:
        buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=SeedColumnSampler(3),
                                        transform=RunningRewardScaling(num_seeds=3))
        rewards = torch.arange(30, dtype=torch.float32).reshape(10, 3) * torch.tensor([1.0, 10.0, 100.0])
        rewards[:, 1] += perturb * torch.arange(10)
        buffer.extend(_rows(rewards))
        return buffer

    plain, perturbed = seed_batch_buffer(0.0), seed_batch_buffer(7.0)
    bounds, moved = plain._transform[0].bounds(), perturbed._transform[0].bounds()
    assert torch.equal(bounds[[0, 2]], moved[[0, 2]]) and not torch.equal(bounds[1], moved[1])
    # a sampled [S, B] batch: each seed's rows lie within its own bounds' image of its own column
    torch.manual_seed(0)
    sample = plain.sample(50)["next", "reward"]
    assert sample.shape == (3, 50, 1)
    for seed in range(3):
        column = torch.arange(10.0) * 3 + seed
        column = column * [1.0, 10.0, 100.0][seed]
        low, high = bounds[seed].tolist()
        expected = (column - (low + high) / 2) / ((high - low) / 2)
        distance = (sample[seed].reshape(-1, 1).double() - expected.reshape(1, -1)).abs().min(dim=1).values
        assert distance.max() < 1e-6


def test_seed_columns_of_a_seed_batch_give_each_seed_the_statistics_of_a_single_seed_run():
    batched = RunningRewardScaling(num_seeds=2)
    singles = [RunningRewardScaling(), RunningRewardScaling()]
    rewards = torch.randn(2, 40, generator=torch.Generator().manual_seed(1))
    batched.inv(seed_columns(_rows(rewards.reshape(-1)), 2))
    for seed, single in enumerate(singles):
        single.inv(_rows(rewards[seed]))
        assert torch.allclose(batched.bounds()[seed], single.bounds()[0], rtol=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    ({"num_seeds": 0}, "num_seeds=0 is invalid: a positive integer"),
    ({"num_std": 0.0}, "num_std=0.0 is invalid: a positive number"),
    ({"discount_factor": 1.0}, "discount_factor=1.0: must be in [0, 1)"),
    ({"initial_bounds": [2.0, 1.0]}, "bounds low=[2.0] high=[1.0]: need finite bounds with high > low"),
    ({"in_keys": [("next", "reward"), "reward"]}, "in_keys=[('next', 'reward'), 'reward'] is invalid: one reward key"),
])
def test_bad_options_are_one_line(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        RunningRewardScaling(**kwargs)


def test_the_config_builds_it_with_the_fixed_bounds_as_its_start():
    cfg = compose_config(["preset=none", "replay_buffer.running_reward_bounds=true",
                          "replay_buffer.reward_bounds=[-4,6]", "num_seeds=2"])
    scaling = make_replay_buffer(cfg)._transform[0]
    assert isinstance(scaling, RunningRewardScaling) and scaling.num_seeds == 2
    assert scaling.bounds().tolist() == [[-4.0, 6.0], [-4.0, 6.0]]


RUN = short_run({"collector.total_frames": 2000, "replay_buffer.running_reward_bounds": True, "num_seeds": 2})


def test_a_run_with_running_bounds_resumes_bit_for_bit_with_its_statistics(tmp_path):
    Trainer(compose_config(RUN), tmp_path / "finished").train()
    stopped = Trainer(compose_config(RUN), tmp_path / "stopped")
    stop_at_update(stopped, 13)
    assert stopped.train()["stopped_by"] == "SIGINT"
    Trainer(compose_config([*RUN, f"resume={tmp_path / 'stopped'}"]), tmp_path / "resumed").train()
    expected = load_checkpoint(tmp_path / "finished" / "checkpoints" / "last.pt")
    got = load_checkpoint(tmp_path / "resumed" / "checkpoints" / "last.pt")
    statistics = expected["replay_buffer"]["_transforms"]
    # every seed stored all 2,000 frames' rewards, and the statistics came back from the checkpoint, not recounted
    counts = [value for key, value in statistics.items() if key.endswith("count")]
    assert len(counts) == 1 and counts[0].tolist() == [2000.0, 2000.0]
    for part in ("modules", "optimizers", "replay_buffer"):
        want, have = all_tensors(expected[part]), all_tensors(got[part])
        assert want.keys() == have.keys(), part
        for key in want:
            assert torch.equal(want[key], have[key]), f"{part}{key}"
