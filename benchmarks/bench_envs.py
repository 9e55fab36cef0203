"""Throughput of the HalfCheetah, Reacher, dm_control and 2D biped envs, raw and through TorchRL.

For each config in ``conf/env/`` (``halfcheetah``, ``reacher``, ``dmc``, ``biped2d``) it measures
env steps per second with uniformly random actions, resetting at episode ends:

- ``raw``: the simulator's own API, ``gymnasium.make(id).step`` or dm_control's ``suite.load``
  ``.step``;
- ``torchrl_bare``: ``rollout`` of TorchRL's wrapper alone (``GymEnv``, or ``DMControlEnv``);
- ``torchrl``: ``env.rollout`` of the env as the pipeline builds it (``make_env``: base env,
  ``DoubleToFloat``, ``StepCounter``, ``RewardSum``, ``ObservationNorm``);
- ``serial_<n>`` and ``parallel_<n>``: the same with ``collector.num_envs=n`` in a ``SerialEnv``
  and in a ``ParallelEnv`` (``env.parallel=true``), counting the frames of all ``n`` envs; the
  worker start-up is not timed.

Each figure is the best of ``--repeats`` timed runs, on one torch thread. The machine may be
shared: the best run is the least disturbed. Prints a table and writes JSON::

    python -m benchmarks.bench_envs --steps 5000 --output docs/env_benchmark.json
"""
from __future__ import annotations

import argparse
import json
import os
import platform
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from benchmarks.timing import best_rate
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env

ENV_CONFIGS = ("halfcheetah", "reacher", "dmc", "biped2d")
DEFAULT_OUTPUT = Path("outputs") / "env_benchmark.json"


def raw_run(name: str, steps: int) -> Callable[[], int]:
    """A run of ``steps`` random steps of the config's env through its simulator's own API.

    >>> run = raw_run("reacher", 10)
    >>> run()
    10
    """
    env_cfg = compose_config([f"env={name}"]).env
    rng = np.random.default_rng(0)
    if env_cfg.backend == "dmc":
        from dm_control import suite

        env = suite.load(env_cfg.domain, env_cfg.task, task_kwargs={"random": 0})
        spec = env.action_spec()
        actions = rng.uniform(spec.minimum, spec.maximum, size=(steps, *spec.shape))

        def run() -> int:
            env.reset()
            for action in actions:
                if env.step(action).last():
                    env.reset()
            return steps

        return run

    import gymnasium as gym

    import torchrl_mbae_envs  # noqa: F401  (registers the project's gymnasium ids)

    env = gym.make(env_cfg.id, **env_cfg.kwargs)
    env.reset(seed=0)
    space = env.action_space
    actions = rng.uniform(space.low, space.high, size=(steps, *space.shape)).astype(space.dtype)

    def run() -> int:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return steps

    return run


def bare_torchrl_run(name: str, steps: int) -> Callable[[], int]:
    """A random-action ``rollout`` of TorchRL's wrapper of the config's env, without transforms.

    >>> bare_torchrl_run("reacher", 10)()
    10
    """
    env_cfg = compose_config([f"env={name}"]).env
    if env_cfg.backend == "dmc":
        from torchrl.envs import DMControlEnv

        env = DMControlEnv(env_cfg.domain, env_cfg.task, **env_cfg.kwargs)
    else:
        from torchrl.envs import GymEnv

        import torchrl_mbae_envs  # noqa: F401  (registers the project's gymnasium ids)

        env = GymEnv(env_cfg.id, **env_cfg.kwargs)
    env.set_seed(0)
    return lambda: env.rollout(steps, break_when_any_done=False).numel()


def torchrl_run(name: str, steps: int, *, num_envs: int = 1, parallel: bool = False) -> tuple[Callable[[], int], Callable[[], None]]:
    """A random-action ``rollout`` of the env the pipeline builds, and a function closing it.

    ``steps`` counts frames over all ``num_envs`` envs.

    >>> run, close = torchrl_run("reacher", 10)
    >>> run()
    10
    >>> close()
    """
    cfg = compose_config([f"env={name}", "env.obs_norm_init_steps=100", f"env.parallel={parallel}"])
    env = make_env(cfg.env, num_envs=num_envs, seed=0)
    per_env = max(steps // num_envs, 1)
    return lambda: env.rollout(per_env, break_when_any_done=False).numel(), env.close


def measure(name: str, *, steps: int, repeats: int, batch: int) -> dict[str, float]:
    """Steps per second of one config: raw, through TorchRL, and batched ``batch`` times."""
    rates = {
        "raw": best_rate(raw_run(name, steps), repeats=repeats),
        "torchrl_bare": best_rate(bare_torchrl_run(name, steps), repeats=repeats),
    }
    for label, num_envs, parallel in (("torchrl", 1, False), (f"serial_{batch}", batch, False),
                                      (f"parallel_{batch}", batch, True)):
        run, close = torchrl_run(name, steps, num_envs=num_envs, parallel=parallel)
        run()  # warm-up: starts the workers of a ParallelEnv
        rates[label] = best_rate(run, repeats=repeats)
        close()
    return rates


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="env steps per timed run")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per figure; the best is kept")
    parser.add_argument("--batch", type=int, default=4, help="envs in the SerialEnv / ParallelEnv runs")
    parser.add_argument("--envs", nargs="+", default=list(ENV_CONFIGS), choices=ENV_CONFIGS)
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help="JSON file to write")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    results: dict = {
        "unit": "env steps/s (batched: frames/s over all envs), best of repeats, one torch thread",
        "steps": args.steps, "repeats": args.repeats, "batch": args.batch,
        "cpus": os.cpu_count(), "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(), "torch": torch.__version__, "envs": {},
    }
    for name in args.envs:
        results["envs"][name] = measure(name, steps=args.steps, repeats=args.repeats, batch=args.batch)
    columns = list(next(iter(results["envs"].values())))
    print(f"{'env':<14}" + "".join(f"{column:>14}" for column in columns))
    for name, rates in results["envs"].items():
        print(f"{name:<14}" + "".join(f"{rates[column]:>14.0f}" for column in columns))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.output}")
    return results


if __name__ == "__main__":
    main()
