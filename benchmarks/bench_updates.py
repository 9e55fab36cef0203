"""Benchmark: milliseconds per optimisation step of each of the pipeline's losses.

Builds the pipeline's env and agent from the config (by default the 10-D particle world with MBAE
and the cGAN world model), fills a replay batch with a short rollout of the collection policy,
and times every loss step (CACLA, the world model, DYNA, the reward model when on) on it. With
``--compile``, also each step with its loss module ``torch.compile``'d (the forward in one graph, its
backward compiled ahead of time by AOTAutograd; the optimiser stays eager), and the compile time;
with ``--compile step``, the whole step compiled instead (the forward and its backward as above, with
a graph break at ``backward()``, then the gradient clip, the optimiser step and the target update).
Prints the table and writes it to a JSON file.

Usage::

    python -m benchmarks.bench_updates --out docs/results/bench_updates.json
    python -m benchmarks.bench_updates --override world_model=mse
    python -m benchmarks.bench_updates --compile --out docs/results/bench_updates_compile.json
    python -m benchmarks.bench_updates --compile step --out docs/results/bench_updates_compile_step.json
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDictBase

from benchmarks.timing import median_seconds
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.loss_step import LossStep


COMPILE_SCOPES = ("loss", "step")


def _compiled(step: LossStep, scope: str) -> Callable[[TensorDictBase], TensorDictBase]:
    """The same step (same parameters and optimiser) with its loss module, or all of it, compiled."""
    if scope == "step":
        return torch.compile(step)
    return LossStep(torch.compile(step.loss), step.optimizer, grad_clip=step.grad_clip,
                    target_updater=step.target_updater, every=step.every)


def run(*, overrides: list[str], repeats: int, number: int, compile: str | None = None) -> dict:
    """Milliseconds per step of each loss, by name, on one replay-sized batch (and compiled, with ``compile``:
    one of ``COMPILE_SCOPES``)."""
    if compile is not None and compile not in COMPILE_SCOPES:
        raise ValueError(f"compile={compile!r}: must be one of {COMPILE_SCOPES} or None")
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
    result = {
        "overrides": overrides,
        "batch_size": batch_size,
        "ms_per_step": milliseconds,
        "every": every,
        "ms_per_agent_update": _per_update(milliseconds, every),
        "torch_threads": torch.get_num_threads(),
        "machine": platform.platform(),
    }
    if compile is not None:
        compiled = {name: _compiled(step, compile) for name, step in agent.loss_steps.items()}
        compile_seconds = {}
        for name, step in compiled.items():
            start = time.perf_counter()
            step(batch)
            compile_seconds[name] = time.perf_counter() - start
        result["compiled"] = {
            "scope": compile,
            "ms_per_step": {name: 1e3 * median_seconds(lambda step=step: step(batch), repeats=repeats, number=number)
                            for name, step in compiled.items()},
            "compile_seconds": compile_seconds,
        }
        result["compiled"]["ms_per_agent_update"] = _per_update(result["compiled"]["ms_per_step"], every)
    return result


def _per_update(milliseconds: dict[str, float], every: dict[str, int]) -> float:
    return sum(milliseconds[name] / every[name] for name in milliseconds)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--override", action="append", default=[], help="a config override, repeatable")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--number", type=int, default=50)
    parser.add_argument("--compile", nargs="?", const="loss", choices=COMPILE_SCOPES,
                        help="also time each step with its loss (default) or the whole step compiled")
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_updates.json"))
    args = parser.parse_args(argv)
    result = run(overrides=args.override, repeats=args.repeats, number=args.number, compile=args.compile)
    compiled = result.get("compiled")
    for name, value in result["ms_per_step"].items():
        line = f"{name:14s} {value:6.2f} ms per step, every {result['every'][name]} update(s)"
        if compiled:
            line += f"; compiled {compiled['ms_per_step'][name]:6.2f} ms ({compiled['compile_seconds'][name]:.1f} s to compile)"
        print(line)
    line = f"{'per update':14s} {result['ms_per_agent_update']:6.2f} ms (batch {result['batch_size']})"
    if compiled:
        line += f"; compiled {compiled['ms_per_agent_update']:6.2f} ms"
    print(line)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
