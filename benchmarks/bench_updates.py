"""Benchmark: milliseconds per optimisation step of each of the pipeline's losses.

Builds the pipeline's env and agent from the config (by default the 10-D particle world with MBAE
and the cGAN world model), fills a replay batch with a short rollout of the collection policy,
and times every loss step (CACLA, the world model, DYNA, the reward model when on) on it. Prints
the table and writes it to a JSON file.

Usage::

    python -m benchmarks.bench_updates --out docs/results/bench_updates.json
    python -m benchmarks.bench_updates --override world_model=mse
"""
from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import torch

from benchmarks.timing import median_seconds
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.compose import compose_config
from torchrl_mbae.pipeline.env import make_env


def run(*, overrides: list[str], repeats: int, number: int) -> dict:
    """Milliseconds per step of each loss, by name, on one replay-sized batch."""
    cfg = compose_config(overrides)
    torch.set_num_threads(cfg.num_threads)
    torch.manual_seed(cfg.seed)
    env = make_env(cfg.env, num_envs=cfg.collector.num_envs, seed=cfg.seed)
    agent = make_agent(cfg, env)
    batch_size = cfg.replay_buffer.batch_size
    steps = -(-batch_size // cfg.collector.num_envs)
    with torch.no_grad():
        batch = env.rollout(steps, agent.policy, break_when_any_done=False).reshape(-1)[:batch_size]
    milliseconds = {
        name: 1e3 * median_seconds(lambda step=step: step(batch), repeats=repeats, number=number)
        for name, step in agent.loss_steps.items()
    }
    every = {name: step.every for name, step in agent.loss_steps.items()}
    per_update = sum(milliseconds[name] / every[name] for name in milliseconds)
    return {
        "overrides": overrides,
        "batch_size": batch_size,
        "ms_per_step": milliseconds,
        "every": every,
        "ms_per_agent_update": per_update,
        "torch_threads": torch.get_num_threads(),
        "machine": platform.platform(),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--override", action="append", default=[], help="a config override, repeatable")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--number", type=int, default=50)
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_updates.json"))
    args = parser.parse_args(argv)
    result = run(overrides=args.override, repeats=args.repeats, number=args.number)
    for name, value in result["ms_per_step"].items():
        print(f"{name:14s} {value:6.2f} ms per step, every {result['every'][name]} update(s)")
    print(f"{'per update':14s} {result['ms_per_agent_update']:6.2f} ms (batch {result['batch_size']})")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
