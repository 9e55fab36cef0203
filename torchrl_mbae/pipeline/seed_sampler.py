"""A replay sampler for a seed batch: each seed's rows come from its own column of the storage."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data.replay_buffers import RandomSampler
from torchrl.data.replay_buffers.storages import Storage

from torchrl_mbae.pipeline.seed_batch import seed_share

__all__ = ["SeedColumnSampler", "seed_columns"]


def seed_columns(data: TensorDictBase, num_seeds: int) -> TensorDictBase:
    """A collected ``[S · num_envs, time]`` batch (seed ``k``'s envs are rows ``k·num_envs …``) as
    ``[num_envs · time, S]``: one storage row per env step, one column per seed.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> data = TensorDict(x=torch.arange(12).reshape(4, 3), batch_size=[4, 3])  # 2 seeds, 2 envs, 3 steps
        >>> seed_columns(data, 2)["x"][:, 1].tolist()  # seed 1's 6 steps
        [6, 7, 8, 9, 10, 11]
    """
    seed_share(data.shape[0], num_seeds)
    return data.reshape(num_seeds, -1).transpose(0, 1)


class SeedColumnSampler(RandomSampler):
    """Draws ``[S, batch_size]`` rows from a storage whose rows hold the S seeds' transitions of one env
    step side by side (``[size, S]``, see :func:`seed_columns`): seed ``k``'s draws index column ``k``
    alone, uniformly and independently of the other seeds' draws, so no seed trains on another's data.

    Args:
        num_seeds (int): the seed batch's size S.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(100), sampler=SeedColumnSampler(3))
        >>> _ = buffer.extend(TensorDict(seed=torch.arange(3).expand(10, 3), batch_size=[10, 3]))
        >>> sample = buffer.sample(4)
        >>> sample.shape, sample["seed"][:, 0].tolist()
        (torch.Size([3, 4]), [0, 1, 2])
    """

    def __init__(self, num_seeds: int) -> None:
        if num_seeds < 1:
            raise ValueError(f"num_seeds={num_seeds!r} is invalid: a positive integer")
        super().__init__()
        self.num_seeds = num_seeds

    def sample(self, storage: Storage, batch_size: int) -> tuple[tuple[torch.Tensor, torch.Tensor], dict]:
        if len(storage) == 0:
            raise RuntimeError("SeedColumnSampler: the storage is empty")
        rows = torch.randint(len(storage), (self.num_seeds, batch_size))
        columns = torch.arange(self.num_seeds).unsqueeze(-1).expand_as(rows)
        return (rows, columns), {}
