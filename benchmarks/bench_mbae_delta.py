"""Benchmark: the cost of MBAE on top of the Gaussian actor, per policy call.

Times, under ``torch.no_grad()`` (as a collector calls the policy), the actor
alone and ``TensorDictSequential(actor, MBAEExploration(...))`` on one batch of
observations, for a deterministic DenseNet dynamics model and a cGAN generator,
at ``p = 0.25`` and ``p = 1``. Sizes follow the 10-D particle task. Prints a
table and writes the numbers to a JSON file.

Usage::

    python -m benchmarks.bench_mbae_delta --batch 64 --out outputs/bench_mbae_delta.json

The numbers are wall-clock medians on whatever machine runs this; on a shared
machine they are noisy.
"""
from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torchrl.data import Bounded

from benchmarks.timing import median_seconds
from torchrl_mbae.modules import (
    ConditionalGANGenerator,
    DenseNetMLP,
    DeterministicDynamicsModel,
    MBAEExploration,
)
from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network


def run(*, batch: int, dim: int, noise_dim: int, repeats: int, number: int) -> dict[str, float]:
    """Seconds per call of the actor alone and of actor + MBAE, by policy name.

    Examples:
        >>> seconds = run(batch=4, dim=3, noise_dim=2, repeats=1, number=1)
        >>> sorted(seconds)[:2]
        ['actor', 'actor+mbae[cgan, p=0.25]']
    """
    torch.manual_seed(0)
    spec = Bounded(-torch.ones(dim), torch.ones(dim), (dim,))
    actor = make_gaussian_actor(dim, spec)
    value = make_value_network(dim)
    world_models = {
        "dynamics": DeterministicDynamicsModel(DenseNetMLP(2 * dim, dim)),
        "cgan": ConditionalGANGenerator(DenseNetMLP(2 * dim + noise_dim, dim), noise_dim=noise_dim),
    }
    data = TensorDict({"observation": torch.randn(batch, dim)}, [batch])

    def timed(policy) -> float:
        def call():
            with torch.no_grad():
                policy(data.clone())

        return median_seconds(call, repeats=repeats, number=number)

    results = {"actor": timed(actor)}
    for name, world_model in world_models.items():
        for p in (0.25, 1.0):
            mbae = MBAEExploration(world_model, value, spec=spec, p=p)
            results[f"actor+mbae[{name}, p={p}]"] = timed(TensorDictSequential(actor, mbae))
    return results


def main() -> None:
    """Parses the command line, runs the benchmark, prints the table and writes the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--dim", type=int, default=10, help="observation and action size")
    parser.add_argument("--noise-dim", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=200, help="calls per timed run")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_mbae_delta.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    seconds = run(
        batch=args.batch, dim=args.dim, noise_dim=args.noise_dim,
        repeats=args.repeats, number=args.number,
    )
    actor_time = seconds["actor"]
    print(f"batch {args.batch}, dim {args.dim}, {args.threads} thread(s), torch {torch.__version__}")
    print(f"{'policy':<36}{'ms / call':>12}{'x actor':>10}")
    for name, value in seconds.items():
        print(f"{name:<36}{value * 1e3:>12.3f}{value / actor_time:>10.2f}")

    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "config": {key: (str(value) if isinstance(value, Path) else value) for key, value in vars(args).items()},
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "torch": torch.__version__},
        "seconds_per_call": seconds,
        "ratio_to_actor": {name: value / actor_time for name, value in seconds.items()},
    }
    args.out.write_text(json.dumps(record, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
