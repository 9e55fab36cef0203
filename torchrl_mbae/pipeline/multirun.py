"""Resumable sweeps: what a multirun job does when its run directory already holds a checkpoint.

A sweep's run directories have deterministic names (``hydra.sweep.subdir`` is the job's overrides, see
``conf/config.yaml`` and :func:`~torchrl_mbae.pipeline.config.resolvers.job_dir_name`), so running the same
sweep again into the same ``hydra.sweep.dir`` finds each job's earlier directory: a finished job is
skipped, an unfinished one resumes from its checkpoint with the existing ``resume`` machinery.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from torchrl_mbae.pipeline.checkpoint import load_plain_file
from torchrl_mbae.pipeline.config import CHECKPOINT_NAME, seed_dirs
from torchrl_mbae.pipeline.logger import drop_rows_after

__all__ = ["checkpoint_frames", "continue_run", "seed_overrides", "SweepSummary", "SWEEP_SUMMARY_NAME", "write_seed_overrides"]

SWEEP_SUMMARY_NAME = "sweep_summary.json"


def checkpoint_frames(run_dir: str | Path) -> int | None:
    """The frame count of ``run_dir``'s checkpoint, or ``None`` if it has none."""
    path = Path(run_dir) / "checkpoints" / CHECKPOINT_NAME
    if not path.is_file():
        return None
    # memory-mapped: only the counter is read, not the replay buffer
    return int(load_plain_file(path, mmap=True)["frames"])


def continue_run(cfg: DictConfig, run_dir: str | Path) -> DictConfig | None:
    """The config that carries on the job of ``run_dir``, or ``None`` if it has finished.

    A directory without a checkpoint starts afresh (``cfg`` as given); what an earlier attempt logged there
    before it stopped, short of its first checkpoint, is dropped (it says so on stderr), since the new
    attempt logs the same frames again from 0. One whose checkpoint holds ``collector.total_frames``
    frames has finished. Otherwise the job resumes from its checkpoint (``resume=<run_dir>``), in place:
    the trainer drops the CSV rows logged after the checkpoint, since training logs them again, and
    truncates a transition log to the checkpoint's batches.

    Examples:
        >>> import tempfile
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> continue_run(compose_config(), tempfile.mkdtemp()).resume is None
        True
    """
    frames = checkpoint_frames(run_dir)
    if cfg.resume is not None:
        return cfg
    if frames is None:
        # a single run's logs, or each seed's of a seed batch
        dropped = sum(drop_rows_after(seed_dir / cfg.logger.exp_name, -1)
                      for seed_dir in seed_dirs(run_dir, cfg.num_seeds))
        if dropped:
            print(f"{run_dir}: an earlier attempt stopped before its first checkpoint; the job starts again from "
                  f"frame 0, and the {dropped} rows that attempt logged are dropped", file=sys.stderr)
        return cfg
    if frames >= cfg.collector.total_frames:
        return None
    resumed = cfg.copy()
    resumed.resume = str(run_dir)
    return resumed


def seed_overrides(overrides: list[str], *, seed: int) -> list[str]:
    """The overrides of one seed of a seed batch (``num_seeds > 1``): those of the batch, with ``seed`` set to
    the seed's own and no ``num_seeds``; that is, the overrides a run of that seed alone would have.

    Examples:
        >>> seed_overrides(["mbae.enabled=false", "num_seeds=5", "seed=10"], seed=12)
        ['mbae.enabled=false', 'seed=12']
    """
    kept = [override for override in overrides if override.split("=", 1)[0].lstrip("+~") not in ("seed", "num_seeds")]
    return [*kept, f"seed={seed}"]


def write_seed_overrides(run_dir: str | Path, overrides: list[str], *, seed: int, num_seeds: int) -> None:
    """Writes ``<run_dir>/seed_<k>/.hydra/overrides.yaml`` for each seed of a batch (:func:`seed_overrides`), so that
    the tools that read runs by their Hydra overrides (``compare``, ``plot_curves --multirun``) find each seed as
    a run of its own, in the arm a run of that seed alone would be in."""
    for offset in range(num_seeds):
        hydra_dir = Path(run_dir) / f"seed_{offset}" / ".hydra"
        hydra_dir.mkdir(parents=True, exist_ok=True)
        (hydra_dir / "overrides.yaml").write_text(yaml.safe_dump(seed_overrides(overrides, seed=seed + offset)))


class SweepSummary(Callback):
    """At the end of a sweep, writes ``<sweep dir>/sweep_summary.json`` (each job's overrides and the summary it
    wrote) and prints a table of them; conf/config.yaml registers it as a Hydra callback."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        jobs = []
        for overrides_file in sorted(sweep_dir.glob("**/.hydra/overrides.yaml")):
            job_dir = overrides_file.parent.parent
            if (job_dir.parent / ".hydra").is_dir():
                # a seed of a job's seed batch: the job's own summary covers it
                continue
            summary_file = job_dir / "summary.json"
            summary = json.loads(summary_file.read_text()) if summary_file.is_file() else None
            jobs.append({"job": str(job_dir.relative_to(sweep_dir)), "overrides": yaml.safe_load(overrides_file.read_text()),
                         "summary": summary})
        if not jobs:
            return
        (sweep_dir / SWEEP_SUMMARY_NAME).write_text(json.dumps(jobs, indent=2) + "\n")
        width = max(len(job["job"]) for job in jobs)
        print(f"{'job':<{width}}  {'frames':>9}  {'eval':>9}  {'fps':>8}")
        for job in jobs:
            summary = job["summary"] or {}
            reward, fps = summary.get("eval_reward"), summary.get("fps")
            reward_text = "-" if reward is None else f"{reward:.2f}"
            fps_text = "-" if fps is None else f"{fps:.0f}"
            print(f"{job['job']:<{width}}  {summary.get('frames', '-')!s:>9}  {reward_text:>9}  {fps_text:>8}")
        print(f"{len(jobs)} jobs; {sweep_dir / SWEEP_SUMMARY_NAME}")
