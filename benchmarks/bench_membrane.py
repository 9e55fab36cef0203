"""Throughput of the simulated Membrane robot on one CPU core.

Measures, for ``MembraneTarget-v0`` and ``MembraneStack-v1``:

- ``sim``: bare :class:`~torchrl_mbae_envs.membrane.sim.MembraneSim` control steps (what the device emulator
  drives);
- ``gym``: ``gymnasium.make(id)`` steps with uniformly random actions, resetting at episode ends
  (:func:`~benchmarks.bench_envs.raw_run`);
- ``torchrl``: ``torchrl.envs.GymEnv(id).rollout`` with random actions
  (:func:`~benchmarks.bench_envs.bare_torchrl_run`);
- ``draw``: state-drawn 640x480 camera-view frames (the emulator's synthetic camera).

Each figure is the best of ``--repeats`` timed runs (the machine may be shared; the best run is
the least disturbed). Prints a table and writes JSON::

    python -m benchmarks.bench_membrane --steps 5000 --output docs/membrane_benchmark.json
"""
from __future__ import annotations

import argparse
import json
import platform
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from torchrl_mbae_envs.membrane.sim import MembraneSim
from benchmarks.bench_envs import bare_torchrl_run, raw_run
from benchmarks.timing import best_rate

# task -> (gymnasium id, Hydra env config)
ENVS = {"target": ("MembraneTarget-v0", "membrane_target"), "stack": ("MembraneStack-v1", "membrane_stack")}
DEFAULT_OUTPUT = Path("outputs") / "membrane_benchmark.json"


def sim_run(task: str, steps: int) -> Callable[[], int]:
    """A run of ``steps`` random control steps of a bare simulation, resetting every 256."""
    sim = MembraneSim(task, seed=0)
    commands = np.random.default_rng(0).uniform(-1, 1, size=(steps, 5))

    def run() -> int:
        for i, command in enumerate(commands):
            if i % 256 == 0:
                sim.reset()
            sim.step(command)
        return steps

    return run


def draw_run(task: str, frames: int) -> Callable[[], int]:
    """A run drawing ``frames`` 640x480 camera-view frames."""
    sim = MembraneSim(task, seed=0)

    def run() -> int:
        for _ in range(frames):
            sim.draw(640, 480, view="camera")
        return frames

    return run


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="env steps per timed run")
    parser.add_argument("--frames", type=int, default=500, help="drawn frames per timed run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per figure; the best is kept")
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help="JSON file to write")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    results: dict = {
        "unit": "steps/s (draw: frames/s), best of repeats, one thread",
        "steps": args.steps, "frames": args.frames, "repeats": args.repeats,
        "machine": platform.processor() or platform.machine(), "python": platform.python_version(),
        "torch": torch.__version__, "envs": {},
    }
    for task, (env_id, config) in ENVS.items():
        results["envs"][env_id] = {
            "sim": best_rate(sim_run(task, args.steps), repeats=args.repeats),
            "gym": best_rate(raw_run(config, args.steps), repeats=args.repeats),
            "torchrl": best_rate(bare_torchrl_run(config, args.steps), repeats=args.repeats),
            "draw": best_rate(draw_run(task, args.frames), repeats=args.repeats),
        }
    print(f"{'env':<20}{'sim':>10}{'gym':>10}{'torchrl':>10}{'draw':>10}")
    for env_id, rates in results["envs"].items():
        print(f"{env_id:<20}" + "".join(f"{rates[k]:>10.0f}" for k in ("sim", "gym", "torchrl", "draw")))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.output}")
    return results


if __name__ == "__main__":
    main()
