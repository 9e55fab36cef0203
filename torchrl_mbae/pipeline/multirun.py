"""Resumable sweeps: what a multirun job does when its run directory already holds a checkpoint.

A sweep's run directories have deterministic names (``hydra.sweep.subdir`` is the job's overrides,
see ``conf/config.yaml``), so running the same sweep again into the same ``hydra.sweep.dir`` finds
each job's earlier directory: a finished job is skipped, an unfinished one resumes from its
checkpoint with the existing ``resume`` machinery.
"""
from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from torchrl_mbae.pipeline.checkpoint import load_plain_file
from torchrl_mbae.pipeline.config import CHECKPOINT_NAME

__all__ = ["checkpoint_frames", "continue_run"]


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
