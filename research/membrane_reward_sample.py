"""The Membrane target's per-step reward under uniform random actions, and the reward bounds it suggests.

Runs ``--episodes`` episodes of ``MembraneTarget-v0`` at each ``distance_weight`` given (gym seeds
``0 … episodes − 1``, the action space seeded the same, uniform random actions, the task's 256 steps),
and prints each weight's per-step reward mean, std, range, and the mean ± 2 std that the
authors' code uses as its running reward bounds (``keep_running_mean_std_for_scaling``): the
``replay_buffer.reward_bounds`` that the Membrane diagnosis runs with.

Usage::

    python -m research.membrane_reward_sample --weights 1.0 178.2 --json sample.json

Example:
    >>> sample = reward_sample(distance_weight=1.0, episodes=1, steps=8)
    >>> sample["steps"], sample["low"] <= sample["mean"] <= sample["high"]
    (8, True)
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import torchrl_mbae_envs  # noqa: F401  (registers MembraneTarget-v0)

__all__ = ["reward_sample"]


def reward_sample(*, distance_weight: float = 1.0, episodes: int = 8, steps: int = 256) -> dict:
    """Per-step reward statistics of uniform random actions over ``episodes`` seeded episodes of ``steps`` steps."""
    rewards = []
    env = gym.make("MembraneTarget-v0", distance_weight=distance_weight)
    try:
        for seed in range(episodes):
            env.reset(seed=seed)
            env.action_space.seed(seed)
            for _ in range(steps):
                _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
                rewards.append(float(reward))
                if terminated or truncated:
                    break
    finally:
        env.close()
    sample = np.asarray(rewards)
    mean, std = float(sample.mean()), float(sample.std())
    return {"distance_weight": distance_weight, "episodes": episodes, "steps": int(sample.size),
            "mean": mean, "std": std, "low": float(sample.min()), "high": float(sample.max()),
            "bounds": [mean - 2 * std, mean + 2 * std]}


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", type=float, nargs="+", default=[1.0], help="distance_weight values")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--json", type=Path, default=None, help="also write the samples here")
    args = parser.parse_args(argv)
    samples = [reward_sample(distance_weight=weight, episodes=args.episodes) for weight in args.weights]
    print("| distance_weight | steps | mean | std | range | mean ± 2 std |")
    print("|---|---|---|---|---|---|")
    for s in samples:
        print(f"| {s['distance_weight']:g} | {s['steps']} | {s['mean']:.2f} | {s['std']:.2f} "
              f"| [{s['low']:.1f}, {s['high']:.1f}] | [{s['bounds'][0]:.1f}, {s['bounds'][1]:.1f}] |")
    if args.json is not None:
        args.json.write_text(json.dumps(samples, indent=2) + "\n")
    return samples


if __name__ == "__main__":
    main()
