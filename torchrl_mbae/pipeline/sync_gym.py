"""Several gymnasium envs as one TorchRL env in this process, stepped as a ``SerialEnv`` of ``GymEnv``s steps them."""
from __future__ import annotations

import functools

import gymnasium as gym
from torchrl._utils import seed_generator
from torchrl.envs import GymWrapper

__all__ = ["SyncGymEnv"]


class SyncGymEnv(GymWrapper):
    """Copies of a gymnasium env as one TorchRL env of batch size ``[num_envs]``.

    A gymnasium :class:`~gymnasium.vector.SyncVectorEnv` without autoreset, behind TorchRL's
    :class:`~torchrl.envs.GymWrapper`: the copies step in one loop and make one TensorDict per step, where a
    :class:`~torchrl.envs.SerialEnv` of :class:`~torchrl.envs.GymEnv` wraps, checks and stacks each copy on
    its own; the rows that end are reset by TorchRL, through the vector env's reset mask. Seeding follows
    ``SerialEnv.set_seed`` (copy ``k`` gets the ``k``-th seed of TorchRL's seed chain), so the two give the
    same observations, rewards and ends step for step (tests/test_sync_gym.py).

    Build it with :meth:`from_id`; wrapping another vector env needs ``autoreset_mode`` ``DISABLED``.

    Examples:
        >>> import torch
        >>> import torchrl_mbae_envs  # registers the project's gymnasium ids
        >>> env = SyncGymEnv.from_id("MembraneTarget-v0", 3)
        >>> _ = env.set_seed(0)
        >>> env.rollout(4)["next", "observation"].shape
        torch.Size([3, 4, 16])
    """

    @classmethod
    def from_id(cls, env_id: str, num_envs: int, *, device: str = "cpu", **kwargs) -> SyncGymEnv:
        """``num_envs`` copies of ``gymnasium.make(env_id, **kwargs)``, on TorchRL device ``device``."""
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r} is invalid: a positive integer")
        make = functools.partial(gym.make, env_id, **kwargs)
        vector = gym.vector.SyncVectorEnv([make] * num_envs, autoreset_mode=gym.vector.AutoresetMode.DISABLED)
        return cls(vector, device=device)

    def set_seed(self, seed: int | None = None, static_seed: bool = False) -> int | None:
        """Seeds copy ``k`` as ``SerialEnv.set_seed`` seeds its ``k``-th env, and returns the next seed as it does."""
        if seed is None:
            # an unseeded reset of every copy, as SerialEnv's GymEnvs make it
            return super().set_seed(seed, static_seed)
        seeds = [seed]
        for _ in range(self.batch_size[0] - 1):
            seeds.append(seeds[-1] if static_seed else seed_generator(seeds[-1]))
        self._env.reset(seed=seeds)
        return seeds[-1] if static_seed else seed_generator(seeds[-1])
