"""Deterministic evaluation of a policy."""
from __future__ import annotations

import math

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.pipeline.seed_batch import seed_share

__all__ = ["evaluate", "evaluate_seeds"]


def evaluate(
    env: EnvBase,
    policy: TensorDictModuleBase,
    *,
    episodes: int,
    max_steps: int,
) -> dict[str, float]:
    """Mean return and length of ``episodes`` episodes of ``policy`` under ``DETERMINISTIC`` exploration.

    ``"terminated"`` is the share of episodes that ended by termination rather than truncation
    (in the Membrane stack task: stacked).

    The env's batch runs in parallel; each of its environments contributes its first episode per round,
    and rounds repeat until ``episodes`` episodes are complete. An episode still running after
    ``max_steps`` steps counts as ended there.

    Examples:
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env = ParticleEnv(n_dims=2, batch_size=[4], max_steps=20, seed=0)
        >>> result = evaluate(env, RandomPolicy(env.action_spec), episodes=6, max_steps=20)
        >>> sorted(result), result["episodes"]
        (['episode_length', 'episodes', 'reward', 'reward_std', 'terminated'], 6)
    """
    return evaluate_seeds(env, policy, episodes=episodes, max_steps=max_steps, num_seeds=1)[0]


@torch.no_grad()
def evaluate_seeds(
    env: EnvBase,
    policy: TensorDictModuleBase,
    *,
    episodes: int,
    max_steps: int,
    num_seeds: int,
) -> list[dict[str, float]]:
    """:func:`evaluate` of each seed of a seed batch: ``env`` holds ``num_seeds`` equal shares of envs, seed
    ``k``'s at rows ``k · share …``, and each seed's ``episodes`` episodes come from its own share.

    Examples:
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env = ParticleEnv(n_dims=2, batch_size=[6], max_steps=20, seed=0)
        >>> results = evaluate_seeds(env, RandomPolicy(env.action_spec), episodes=4, max_steps=20, num_seeds=3)
        >>> len(results), results[2]["episodes"]
        (3, 4)
    """
    batch = max(env.batch_size.numel(), 1)
    share = seed_share(batch, num_seeds)
    returns, lengths, terminated = [], [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(math.ceil(episodes / share)):
            rollout = env.rollout(max_steps, policy, break_when_any_done=False, auto_cast_to_device=True)
            reward = rollout.get(("next", "reward")).reshape(batch, -1)
            done = rollout.get(("next", "done")).reshape(batch, -1)
            # steps up to and including each env's first done
            before_done = (done.long().cumsum(-1) - done.long()) == 0
            returns.append((reward * before_done).sum(-1).reshape(num_seeds, share))
            lengths.append(before_done.sum(-1).reshape(num_seeds, share))
            ended_by = rollout.get(("next", "terminated")).reshape(batch, -1) & done & before_done
            terminated.append(ended_by.any(-1).reshape(num_seeds, share))
    # [seeds, episodes]: each seed's first episodes, round after round
    returns, lengths, terminated = (
        torch.cat(rounds, dim=1)[:, :episodes].float() for rounds in (returns, lengths, terminated)
    )
    return [
        {
            "reward": returns[seed].mean().item(),
            "reward_std": returns[seed].std().item() if episodes > 1 else 0.0,
            "episode_length": lengths[seed].mean().item(),
            "episodes": episodes,
            "terminated": terminated[seed].mean().item(),
        }
        for seed in range(num_seeds)
    ]
