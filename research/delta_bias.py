"""Does MBAE pass the CACLA filter more often than its returns justify? A particle-world measurement.

CACLA moves the policy mean towards an action where the critic's ``δ = r + γ·V_target(s') − V(s)``
is positive. MBAE picks actions that raise ``V(f(s, a))``, so it may raise ``δ`` without raising the
return. For a trained particle run this measures, at ``--states`` states visited by the run's own
exploring policy, three actions per state:

- ``greedy``: the policy mean;
- ``gaussian``: the mean plus the policy's Gaussian noise;
- ``mbae``: the mean (or the sample, as the run's MBAE starts) moved by MBAE's ``Δ``;

each executed in the real environment (the particle world is deterministic and can be placed at
any state), and compares the critic's ``δ`` with the true advantage over the mean action,
``A(s, a) = Q(s, a) − Q(s, mean)``, where ``Q(s, a) = r + γ·G(s')`` and ``G`` is the discounted
return of the deterministic mean policy, rolled out in the real environment for
``--horizon`` steps (an exact return: env and policy are deterministic). ``A(s, mean) = 0``, so
every greedy row with ``δ > 0`` passes the filter unjustified.

Reported per row type: ``delta_positive`` (the share CACLA accepts), ``advantage_positive`` (the
share that is really better than the mean), ``unjustified`` (the share of the accepted rows whose
``A ≤ 0``), ``mean_advantage_accepted`` (world reward units) and ``corr`` (Pearson, δ against A).
MBAE's bias shows as a larger ``delta_positive − advantage_positive`` and ``unjustified`` than the
Gaussian rows'.

Usage::

    python -m research.delta_bias --run outputs/particle10d/cacla_mbae/seed_0 \\
        --out docs/results/particle10d_reference/delta_bias.json
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from research.particle_states import place, step
from torchrl_mbae.pipeline.builders.common import make_reward_scaling
from torchrl_mbae.pipeline.load import load_run

__all__ = ["discounted_return", "filter_statistics", "measure", "main"]

ROW_TYPES = ("greedy", "gaussian", "mbae")


def discounted_return(rewards: torch.Tensor, terminated: torch.Tensor, gamma: float) -> torch.Tensor:
    """``Σ_t γ^t r_t`` over ``[batch, T]`` rewards, counting nothing after the first termination.

    Examples:
        >>> rewards = torch.tensor([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
        >>> terminated = torch.tensor([[False, False, False], [False, True, False]])
        >>> discounted_return(rewards, terminated, 0.5)
        tensor([1.7500, 1.5000])
    """
    # a step counts if no termination came strictly before it
    alive = torch.cat([torch.ones_like(terminated[:, :1]), ~terminated[:, :-1]], 1).cumprod(1).bool()
    discounts = gamma ** torch.arange(rewards.shape[1], dtype=rewards.dtype)
    return (rewards * alive * discounts).sum(1)


def filter_statistics(delta: torch.Tensor, advantage: torch.Tensor, *, tolerance: float = 1e-6) -> dict[str, float]:
    """How CACLA's ``δ > 0`` filter treats rows whose true advantage is ``advantage``.

    Examples:
        >>> delta = torch.tensor([1.0, 2.0, -1.0, 0.5])
        >>> advantage = torch.tensor([0.3, -0.2, 0.1, 0.0])
        >>> {key: round(value, 3) for key, value in filter_statistics(delta, advantage).items()}
        {'rows': 4, 'delta_positive': 0.75, 'advantage_positive': 0.5, 'unjustified': 0.667, 'mean_advantage_accepted': 0.033, 'corr': -0.416}
    """
    accepted = delta > 0
    better = advantage > tolerance
    centred_delta, centred_advantage = delta - delta.mean(), advantage - advantage.mean()
    spread = centred_delta.norm() * centred_advantage.norm()
    return {
        "rows": delta.numel(),
        "delta_positive": accepted.float().mean().item(),
        "advantage_positive": better.float().mean().item(),
        "unjustified": (accepted & ~better).float().sum().item() / max(int(accepted.sum()), 1),
        "mean_advantage_accepted": advantage[accepted].mean().nan_to_num(0.0).item(),
        "corr": ((centred_delta * centred_advantage).sum() / spread).item() if spread > 0 else 0.0,
    }


def _mean_policy_return(env, actor, state: TensorDict, *, gamma: float, horizon: int) -> torch.Tensor:
    """The deterministic mean policy's discounted return from each row of ``state`` (already stepped into)."""
    rewards, terminated = [], []
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for _ in range(horizon):
            state = step(env, actor(state))
            rewards.append(state["reward"].squeeze(-1))
            terminated.append(state["terminated"].squeeze(-1))
    return discounted_return(torch.stack(rewards, 1), torch.stack(terminated, 1), gamma)


def measure(run_dir: Path, *, states: int, horizon: int, seed: int) -> dict:
    """The statistics above for one run (its config's γ; the critic's reward as its replay saw it)."""
    torch.manual_seed(seed)
    env, agent, cfg = load_run(run_dir, num_envs=len(ROW_TYPES) * states, seed=seed)
    if agent.mbae is None:
        raise SystemExit(f"{run_dir}: a run with MBAE on is needed (mbae.enabled is false)")
    for module in agent.modules.values():
        module.eval()
    gamma = cfg.algo.gamma
    # states the exploring policy visits: a random step of each env's rollout
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        rollout = env.rollout(cfg.env.max_episode_steps, agent.policy, break_when_any_done=False)
    index = torch.randint(rollout.shape[1], (rollout.shape[0],))
    visited = rollout[torch.arange(rollout.shape[0]), index][:states]
    position = visited["position"].repeat(len(ROW_TYPES), 1)
    start = place(env, position, visited["target"].repeat(len(ROW_TYPES), 1))

    with torch.no_grad():
        acted = agent.actor(start.clone())
    loc, scale = acted["loc"][:states], acted["scale"][:states]
    sample = acted["action"][:states]
    mbae = agent.mbae
    mbae_start = loc if mbae.start_from == "mean" else sample
    policy_scale = scale if mbae.policy_scale_key is not None else None
    delta_mbae = mbae.action_delta(start["observation"][:states], mbae_start, policy_scale=policy_scale)
    low, high = env.action_spec_unbatched.space.low, env.action_spec_unbatched.space.high
    actions = torch.cat([loc, sample, mbae_start + delta_mbae.nan_to_num(0.0)]).clamp(low, high)
    stepped = step(env, start.clone().set("action", actions))

    with torch.no_grad():
        value = agent.value(start.clone())["state_value"].squeeze(-1)
        with agent.modules["cacla"].target_value_network_params.to_module(agent.value):
            next_value = agent.value(stepped.clone())["state_value"].squeeze(-1)
    reward = stepped["reward"].squeeze(-1)
    not_terminated = (~stepped["terminated"]).squeeze(-1).float()
    delta = _critic_reward(cfg, reward) + gamma * not_terminated * next_value - value

    future = _mean_policy_return(env, agent.actor, stepped.clone(), gamma=gamma, horizon=horizon)
    q_value = (reward + gamma * not_terminated * future).reshape(len(ROW_TYPES), states)
    advantage = q_value - q_value[0]
    delta = delta.reshape(len(ROW_TYPES), states)
    return {
        "run": str(run_dir),
        "gamma": gamma,
        "states": states,
        "horizon": horizon,
        **{name: filter_statistics(delta[i], advantage[i]) for i, name in enumerate(ROW_TYPES)},
    }


def _critic_reward(cfg, reward: torch.Tensor) -> torch.Tensor:
    """The reward as the critic was trained on it: through the run's replay transform, if any."""
    scaling = make_reward_scaling(cfg)
    return reward if scaling is None else scaling._apply_transform(reward)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="train.py run directories (particle, MBAE on)")
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--horizon", type=int, default=100, help="steps of the mean policy's return")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="a JSON file for the results")
    args = parser.parse_args(argv)
    results = [measure(run, states=args.states, horizon=args.horizon, seed=args.seed) for run in args.runs]
    for result in results:
        print(result["run"])
        for name in ROW_TYPES:
            print(f"  {name:9s}", ", ".join(f"{key}={value:.3f}" for key, value in result[name].items()))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=2) + "\n")
    return results


if __name__ == "__main__":
    main()
