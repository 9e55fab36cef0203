"""The seed batch's replay: each seed samples its own column, and a checkpoint's replay state round-trips."""
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

from torchrl_mbae.pipeline.replay_state import load_replay_state, replay_state
from torchrl_mbae.pipeline.seed_sampler import SeedColumnSampler, seed_columns

NUM_SEEDS, NUM_ENVS, STEPS = 3, 2, 50


def _collected() -> TensorDict:
    """A ``[S · num_envs, time]`` batch whose entry names its seed, env and step: ``1000·seed + 100·env + step``."""
    seed = torch.arange(NUM_SEEDS).repeat_interleave(NUM_ENVS)
    env = torch.arange(NUM_ENVS).repeat(NUM_SEEDS)
    step = torch.arange(STEPS)
    tag = 1000 * seed[:, None] + 100 * env[:, None] + step[None, :]
    return TensorDict(tag=tag, batch_size=[NUM_SEEDS * NUM_ENVS, STEPS])


def _buffer() -> TensorDictReplayBuffer:
    return TensorDictReplayBuffer(storage=LazyTensorStorage(1000), sampler=SeedColumnSampler(NUM_SEEDS))


def test_each_seed_samples_its_own_rows_alone():
    buffer = _buffer()
    buffer.extend(seed_columns(_collected(), NUM_SEEDS))
    torch.manual_seed(0)
    sample = buffer.sample(256)
    assert sample.shape == (NUM_SEEDS, 256)
    tags = sample["tag"]
    assert ((tags // 1000) == torch.arange(NUM_SEEDS)[:, None]).all()
    # 256 uniform draws of a seed's 100 rows reach about 92 of them; and the seeds draw apart
    for seed in range(NUM_SEEDS):
        assert len(tags[seed].unique()) >= 80
    assert not torch.equal(tags[0] % 1000, tags[1] % 1000)


def test_seed_columns_refuses_an_uneven_split():
    with pytest.raises(ValueError, match="cannot be split into 4 seeds"):
        seed_columns(_collected(), 4)


def test_replay_state_round_trip():
    buffer = _buffer()
    buffer.extend(seed_columns(_collected(), NUM_SEEDS))
    state = replay_state(buffer)
    restored = _buffer()
    load_replay_state(restored, state, capacity=1000)
    assert len(restored) == len(buffer) == NUM_ENVS * STEPS
    torch.manual_seed(1)
    first = buffer.sample(32)
    torch.manual_seed(1)
    assert torch.equal(restored.sample(32)["tag"], first["tag"])


def test_num_seeds_must_be_positive():
    with pytest.raises(ValueError, match="num_seeds=0 is invalid"):
        SeedColumnSampler(0)
