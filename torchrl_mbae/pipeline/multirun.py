"""Resumable sweeps: what a multirun job does when its run directory already holds a checkpoint.

A sweep's run directories have deterministic names (``hydra.sweep.subdir`` is the job's overrides,
see ``conf/config.yaml``), so running the same sweep again into the same ``hydra.sweep.dir`` finds
each job's earlier directory: a finished job is skipped, an unfinished one resumes from its
checkpoint with the existing ``resume`` machinery.
"""
from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any

import yaml
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from torchrl_mbae.pipeline.checkpoint import load_plain_file
from torchrl_mbae.pipeline.config import CHECKPOINT_NAME

__all__ = ["checkpoint_frames", "continue_run", "job_dir_name", "SweepSummary", "SWEEP_SUMMARY_NAME"]

SWEEP_SUMMARY_NAME = "sweep_summary.json"
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
# longer job folder names are cut and end in a hash of the whole
_MAX_NAME = 80


def checkpoint_frames(run_dir: str | Path) -> int | None:
    """The frame count of ``run_dir``'s checkpoint, or ``None`` if it has none."""
    path = Path(run_dir) / "checkpoints" / CHECKPOINT_NAME
    if not path.is_file():
        return None
    # memory-mapped: only the counter is read, not the replay buffer
    return int(load_plain_file(path, mmap=True)["frames"])


def continue_run(cfg: DictConfig, run_dir: str | Path) -> DictConfig | None:
    """The config that carries on the job of ``run_dir``, or ``None`` if it has finished.

    A directory without a checkpoint starts afresh (``cfg`` as given). One whose checkpoint holds
    ``collector.total_frames`` frames has finished. Otherwise the job resumes from its checkpoint
    (``resume=<run_dir>``), in place: the trainer drops the CSV rows logged after the checkpoint, since
    training logs them again, and truncates a transition log to the checkpoint's batches.

    Examples:
        >>> import tempfile
        >>> from torchrl_mbae.pipeline.compose import compose_config
        >>> continue_run(compose_config(), tempfile.mkdtemp()).resume is None
        True
    """
    frames = checkpoint_frames(run_dir)
    if frames is None or cfg.resume is not None:
        return cfg
    if frames >= cfg.collector.total_frames:
        return None
    resumed = cfg.copy()
    resumed.resume = str(run_dir)
    return resumed


def job_dir_name(override_dirname: str) -> str:
    """A sweep job's folder name from its overrides: file-system safe (letters, digits, ``.``, ``_``, ``-``),
    deterministic, so that running the sweep again finds each job's folder, and at most 80 characters.

    Each ``key=value`` becomes ``key-value``, and they are joined by ``__``; a longer name is cut and ends in
    a hash of the overrides. The job's ``.hydra/overrides.yaml`` keeps them as given.

    Examples:
        >>> job_dir_name("mbae.enabled=False,seed=1")
        'mbae.enabled-False__seed-1'
        >>> job_dir_name("+experiment=smoke,env.kwargs={a: 1}")
        'experiment-smoke__env.kwargs-a-1-'
        >>> len(job_dir_name(",".join(f"key{i}=value{i}" for i in range(20))))
        80
    """
    if not override_dirname:
        return "default"
    name = "__".join(re.sub("-+", "-", _UNSAFE.sub("-", item.replace("=", "-", 1))).lstrip("-")
                     for item in override_dirname.split(","))
    if len(name) <= _MAX_NAME:
        return name
    digest = hashlib.sha256(override_dirname.encode()).hexdigest()[:10]
    return f"{name[: _MAX_NAME - len(digest) - 1]}-{digest}"


class SweepSummary(Callback):
    """At the end of a sweep, writes ``<sweep dir>/sweep_summary.json`` (each job's overrides and the summary it
    wrote) and prints a table of them; conf/config.yaml registers it as a Hydra callback."""

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        jobs = []
        for overrides_file in sorted(sweep_dir.glob("**/.hydra/overrides.yaml")):
            job_dir = overrides_file.parent.parent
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
