"""Collection frames/s of each collector kind against its number of workers, MBAE on and off.

For each env, MBAE setting and ``KIND:WORKERS`` pair it builds the pipeline's env and policy
(``make_env``, ``make_agent``; no observation normalisation, so no random warm-up rollout), a
collector from :func:`~torchrl_mbae.pipeline.collector.make_collector` whose every worker steps
``--num-envs`` envs for ``--frames-per-worker`` frames per batch, collects one batch to warm up
(the workers' start is not timed), then times ``--batches`` batches, syncing the weights after
each as training does (no updates run). The rows run one after another, each in a fresh Python
process that this command starts, so that no row inherits another's threads or Ray instance.

Usage::

    python -m benchmarks.bench_collectors --envs particle membrane_target \
        --runs single:1 multi_sync:1 multi_sync:2 multi_async:2

It prints a table and writes JSON (``--out``, default ``outputs/bench_collectors.json``) with the
machine's load average before and after. The numbers are wall-clock on whatever machine runs this.
"""
from __future__ import annotations

import argparse
import functools
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import torch

from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.choices import COLLECTOR_KINDS
from torchrl_mbae.pipeline.collector import make_collector
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env

__all__ = ["collection_rate", "main"]


def collection_rate(*, env: str, mbae: bool, kind: str, num_workers: int, num_envs: int, frames_per_worker: int,
                    batches: int, seed: int = 0) -> dict[str, Any]:
    """Frames per second of ``batches`` batches of the ``kind`` collector after a warm-up batch.

    Examples:
        >>> row = collection_rate(env="particle", mbae=True, kind="single", num_workers=1, num_envs=2,
        ...                       frames_per_worker=20, batches=1)
        >>> row["frames"], row["frames_per_s"] > 0
        (20, True)
    """
    cfg = compose_config([f"env={env}", f"mbae={'on' if mbae else 'off'}", "env.obs_norm=false",
                          f"collector.num_envs={num_envs}"])
    torch.manual_seed(seed)
    local_env = make_env(cfg.env, num_envs=num_envs, seed=seed)
    agent = make_agent(cfg, local_env)
    make_worker_env = functools.partial(make_env, cfg.env, num_envs=num_envs)
    frames_per_batch = frames_per_worker * (num_workers if kind == "multi_sync" else 1)
    start = time.perf_counter()
    collector = make_collector(local_env if kind == "single" else make_worker_env, agent.policy, kind=kind,
                               num_workers=num_workers, frames_per_batch=frames_per_batch, seed=seed)
    try:
        iterator = iter(collector)
        next(iterator)  # the workers start and compile here
        setup_s = time.perf_counter() - start
        frames, start = 0, time.perf_counter()
        for _ in range(batches):
            frames += next(iterator).numel()
            collector.update_policy_weights_()
        elapsed = time.perf_counter() - start
    finally:
        collector.shutdown()
        local_env.close()
    return {"env": env, "mbae": mbae, "kind": kind, "num_workers": num_workers, "num_envs": num_envs,
            "frames": frames, "seconds": round(elapsed, 3), "frames_per_s": round(frames / elapsed, 1),
            "setup_s": round(setup_s, 2)}


def _in_own_process(**options: Any) -> dict[str, Any]:
    """:func:`collection_rate` in a new Python process (the threads and Ray instance of a collector
    outlive its ``shutdown``, and would slow the rows after it)."""
    code = ("import json, sys, torch; from benchmarks.bench_collectors import collection_rate; "
            "torch.set_num_threads(1); print(json.dumps(collection_rate(**json.loads(sys.argv[1]))))")
    result = subprocess.run([sys.executable, "-c", code, json.dumps(options)], capture_output=True, text=True,
                            check=True, env={**os.environ, "RL_WARNINGS": "0"})
    return json.loads(result.stdout.strip().splitlines()[-1])


def _run_spec(text: str) -> tuple[str, int]:
    kind, _, workers = text.partition(":")
    if kind not in COLLECTOR_KINDS or not workers.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not KIND:WORKERS with KIND one of {', '.join(COLLECTOR_KINDS)}")
    return kind, int(workers)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["particle", "membrane_target"])
    parser.add_argument("--runs", type=_run_spec, nargs="+",
                        default=[("single", 1), ("multi_sync", 1), ("multi_sync", 2), ("multi_async", 2)])
    parser.add_argument("--num-envs", type=int, nargs="+", default=[10, 1],
                        help="envs per worker, one value per --envs entry")
    parser.add_argument("--frames-per-worker", type=int, nargs="+", default=[500, 256],
                        help="frames per worker batch, one value per --envs entry")
    parser.add_argument("--batches", type=int, default=6)
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_collectors.json"))
    args = parser.parse_args(argv)
    if not len(args.envs) == len(args.num_envs) == len(args.frames_per_worker):
        parser.error("--num-envs and --frames-per-worker need one value per --envs entry")
    torch.set_num_threads(1)  # as the trainer runs (num_threads: 1)
    load_before = os.getloadavg()
    rows = []
    for env, num_envs, frames_per_worker in zip(args.envs, args.num_envs, args.frames_per_worker):
        for mbae in (True, False):
            for kind, workers in args.runs:
                row = _in_own_process(env=env, mbae=mbae, kind=kind, num_workers=workers, num_envs=num_envs,
                                      frames_per_worker=frames_per_worker, batches=args.batches)
                rows.append(row)
                print(f"{env:16s} mbae={'on ' if mbae else 'off'} {kind:12s} workers={workers} "
                      f"{row['frames_per_s']:9.1f} frames/s  (setup {row['setup_s']} s)", flush=True)
    result = {"machine": platform.platform(), "cpus": os.cpu_count(), "torch_threads": torch.get_num_threads(),
              "load_average_before": load_before, "load_average_after": os.getloadavg(),
              "batches": args.batches, "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"load average before {load_before}, after {result['load_average_after']}; wrote {args.out}")


if __name__ == "__main__":
    main()
