"""Benchmark: what MBAE costs a TorchRL Collector, as a ratio of frames per second.

Builds the pipeline's env and agent (by default the 10-D particle world with 64 environments and the
cGAN world model), then times a ``Collector`` running the actor alone (``mbae=off``) and the actor
followed by MBAE (``mbae=on``, ``p=0.25``) in alternating rounds, so that both see the same machine
load. Prints the frames per second of each and their ratio, and writes them to a JSON file.

Usage::

    python -m benchmarks.bench_exploration --out docs/results/bench_exploration.json
    python -m benchmarks.bench_exploration --override world_model=mse --override mbae.p=1.0
"""
from __future__ import annotations

import argparse
import json
import platform
import statistics
from pathlib import Path

import torch

from benchmarks.bench_speed import collector_rates
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env


def run(*, overrides: list[str], frames: int, rounds: int) -> dict:
    """Median frames/s with MBAE off and on over ``rounds`` alternating rounds, and their ratio."""
    cfg = compose_config(["mbae=on", *overrides])
    torch.manual_seed(cfg.seed)
    env = make_env(cfg.env, num_envs=cfg.collector.num_envs, seed=cfg.seed)
    agent = make_agent(cfg, env)
    frames_per_batch = cfg.collector.frames_per_batch
    policies = {"mbae_off": agent.actor, "mbae_on": agent.policy}
    # one warm-up round each, not timed
    for policy in policies.values():
        collector_rates(env, policy, frames=frames_per_batch, frames_per_batch=frames_per_batch,
                        num_threads=cfg.num_threads)
    fps: dict[str, list[float]] = {name: [] for name in policies}
    for _ in range(rounds):
        for name, policy in policies.items():
            fps[name].append(collector_rates(env, policy, frames=frames, frames_per_batch=frames_per_batch,
                                             num_threads=cfg.num_threads)["wall"])
    median = {name: statistics.median(values) for name, values in fps.items()}
    return {
        "overrides": overrides,
        "num_envs": cfg.collector.num_envs,
        "frames_per_round": frames,
        "rounds": rounds,
        "fps_mbae_off": median["mbae_off"],
        "fps_mbae_on": median["mbae_on"],
        "ratio_on_over_off": median["mbae_on"] / median["mbae_off"],
        "fps_all_rounds": fps,
        "mbae_changed_fraction_last_call": agent.mbae.last_changed_fraction.item(),
        "torch_threads": cfg.num_threads,  # each timed run's (collector_rates sets it)
        "machine": platform.platform(),
        "processor": platform.processor(),
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--override", action="append", default=[], help="a config override, repeatable")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--frames", type=int, default=64_000, help="frames per timed round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_exploration.json"))
    args = parser.parse_args(argv)
    overrides = [
        f"collector.num_envs={args.num_envs}",
        f"collector.frames_per_batch={args.num_envs * 100}",
        *args.override,
    ]
    result = run(overrides=overrides, frames=args.frames, rounds=args.rounds)
    print(
        f"collector frames/s with {result['num_envs']} envs: mbae=off {result['fps_mbae_off']:.0f}, "
        f"mbae=on {result['fps_mbae_on']:.0f}, ratio {result['ratio_on_over_off']:.3f}"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"written to {args.out}")
    return result


if __name__ == "__main__":
    main()
