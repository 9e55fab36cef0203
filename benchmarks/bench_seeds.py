"""Benchmark: training throughput of S seeds in one process (``num_seeds=S``) against one seed a process.

Each arm trains ``--frames`` frames a seed on ``--task`` (the 10-D particle world at the reference preset,
or the Membrane target at its defaults, S · 10 env copies; the first 1,000 frames of random actions), CACLA +
MBAE and CACLA alone (``mbae.enabled=false``), with no checkpoint and no evaluation but the two a run always
makes (at its start and end; one episode a seed here), in this one process on one thread. The throughput is
the frames of all seeds per second; the speed-up of S seeds is their throughput over one seed's, by clock:
the wall clock, and this process's CPU time (``time.process_time``), the stable one on a shared, loaded
machine. Each run also records the wall-clock seconds spent in each loss step (by the loss class: the forward,
the backward and the optimiser step) and their share of the run, so that what a batch of seeds does not speed up
shows. Prints a table and writes it, with the raw timings, to a JSON file.

Usage::

    python -m benchmarks.bench_seeds --out docs/results/bench_seeds.json
    python -m benchmarks.bench_seeds --task membrane_target --out docs/results/bench_seeds_membrane_target.json
    python -m benchmarks.bench_seeds --seeds 1 5 --frames 5000
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import tempfile
import time
from collections import defaultdict
from collections.abc import Iterator, Sequence
from pathlib import Path

from benchmarks.bench_speed import CLOCKS, timed
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.threads import keep_num_threads
from torchrl_mbae.pipeline.trainer import Trainer

ARMS = {"cacla_mbae": [], "cacla": ["mbae.enabled=false"]}
TASKS = {"particle": ["preset=particle10d_reference"], "membrane_target": ["env=membrane_target"]}


@contextlib.contextmanager
def seconds_in_loss_steps() -> Iterator[dict[str, float]]:
    """Inside the block, the wall-clock seconds of every :class:`LossStep` call go to the yielded dict, by the
    step's loss class (a benchmark's instrument: one clock read before and after each step)."""
    seconds: dict[str, float] = defaultdict(float)
    call = LossStep.__call__

    def timed_call(step: LossStep, batch):
        start = time.perf_counter()
        try:
            return call(step, batch)
        finally:
            seconds[type(step.loss).__name__] += time.perf_counter() - start

    LossStep.__call__ = timed_call
    try:
        yield seconds
    finally:
        LossStep.__call__ = call


def run(*, seeds: Sequence[int], frames: int, task: str = "particle", overrides: Sequence[str] = ()) -> dict:
    """The throughput of each arm at each number of seeds, and each S's speed-up over S=1 (if measured)."""
    common = [
        *TASKS[task],
        f"collector.total_frames={frames}",
        # the updates start after one batch, so that the run is at its steady-state update ratio
        "collector.init_random_frames=1000",
        "eval.every_frames=0",
        "eval.episodes=1",
        "eval.num_envs=1",
        "checkpoint.every_frames=0",
        "progress_bar=false",
        *overrides,
    ]
    result: dict = {"task": task, "frames_per_seed": frames, "overrides": list(overrides), "arms": {}}
    for arm, arm_overrides in ARMS.items():
        rates, steps = {}, {}
        for num_seeds in seeds:
            cfg = compose_config([*common, *arm_overrides, f"num_seeds={num_seeds}"])
            # TorchRL's env and collector shutdowns raise the thread count: every arm is timed on one thread
            with keep_num_threads(1), tempfile.TemporaryDirectory() as run_dir:
                trainer = Trainer(cfg, run_dir)
                with seconds_in_loss_steps() as in_steps:
                    seconds = timed(trainer.train)
            rates[num_seeds] = {clock: num_seeds * frames / value for clock, value in seconds.items()}
            steps[num_seeds] = {name: {"seconds": value, "share": value / seconds["wall"]}
                                for name, value in sorted(in_steps.items())}
        result["arms"][arm] = {
            "frames_per_s": {str(num_seeds): rate for num_seeds, rate in rates.items()},
            "loss_steps": {str(num_seeds): by_loss for num_seeds, by_loss in steps.items()},
            "speedup_over_one_seed": {
                str(num_seeds): {clock: rate[clock] / rates[1][clock] for clock in CLOCKS}
                for num_seeds, rate in rates.items() if 1 in rates
            },
        }
    return result


def _table(result: dict) -> str:
    lines = [f"{result['task']}, frames a seed: {result['frames_per_seed']}",
             "arm          seeds  frames/s (wall, cpu)   speed-up (wall, cpu)   share of the wall time in each loss step"]
    for arm, numbers in result["arms"].items():
        for num_seeds, rate in numbers["frames_per_s"].items():
            speedup = numbers["speedup_over_one_seed"].get(num_seeds)
            shown = f"{speedup['wall']:5.2f}, {speedup['cpu']:5.2f}" if speedup else "  —"
            shares = ", ".join(f"{name.removesuffix('Loss')} {entry['share']:.0%}"
                               for name, entry in numbers["loss_steps"][num_seeds].items())
            lines.append(f"{arm:12} {num_seeds:>5}  {rate['wall']:8.0f}, {rate['cpu']:8.0f}     {shown}   {shares}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 5, 10], help="the numbers of seeds to time")
    parser.add_argument("--frames", type=int, default=20_000, help="frames a seed, each run")
    parser.add_argument("--task", choices=sorted(TASKS), default="particle", help="the task (default particle)")
    parser.add_argument("--override", action="append", default=[], help="a config override for every arm")
    parser.add_argument("--out", type=Path, help="write the result to this JSON file")
    args = parser.parse_args(argv)
    result = run(seeds=args.seeds, frames=args.frames, task=args.task, overrides=args.override)
    result["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count()}
    print(_table(result))
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
