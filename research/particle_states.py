"""Placing a loaded particle run's env at chosen states and stepping it, in the agent's normalised observations.

A ``TransformedEnv``'s reset does not pass a placed state on to its base env, so these helpers use the
base :class:`~torchrl_mbae_envs.particle.ParticleEnv` directly and apply the run's observation
normalisation themselves.
"""
from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import Compose, ObservationNorm, TransformedEnv

__all__ = ["observation_norm", "place", "step"]


def observation_norm(env: TransformedEnv) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``(loc, scale)`` of the env's observation normalisation; ``(0, 1)`` without one."""
    transforms = env.transform if isinstance(env.transform, Compose) else [env.transform]
    for transform in transforms:
        if isinstance(transform, ObservationNorm):
            return transform.loc, transform.scale
    return torch.zeros(()), torch.ones(())


def _normalized(env: TransformedEnv, state: TensorDictBase) -> TensorDictBase:
    loc, scale = observation_norm(env)
    return state.set("observation", (state["observation"] - loc) / scale)


def place(env: TransformedEnv, position: torch.Tensor, target: torch.Tensor) -> TensorDictBase:
    """The base env reset to ``position`` (one row per env of the batch) and ``target`` (broadcast).

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from torchrl_mbae.transforms import observation_norm_from_bounds
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> env = TransformedEnv(ParticleEnv(n_dims=2, batch_size=[2]), observation_norm_from_bounds(-8.0, 8.0))
        >>> state = place(env, torch.tensor([[0.0, 0.0], [4.0, -2.0]]), torch.tensor([2.0, 2.0]))
        >>> state["observation"]  # (target - position) / 8
        tensor([[ 0.2500,  0.2500],
                [-0.2500,  0.5000]])
        >>> step(env, state.set("action", torch.tensor([[1.0, 0.0], [0.0, 1.0]])))["position"]
        tensor([[ 1.,  0.],
                [ 4., -1.]])
    """
    base = env.base_env
    placed = TensorDict(position=position, target=target.expand_as(position).clone(), batch_size=base.batch_size)
    return _normalized(env, base.reset(placed, set_state=True))


def step(env: TransformedEnv, state: TensorDictBase) -> TensorDictBase:
    """The base env's next state after ``state["action"]`` (with ``reward``, ``terminated``, ...), normalised."""
    return _normalized(env, env.base_env.step(state.clone())["next"])
