"""What a resumed run checks against its checkpoint, and how it gets the replay buffer back."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from torchrl.data import ReplayBuffer

from torchrl_mbae.pipeline.checkpoint import config_changes
from torchrl_mbae.pipeline.config import ConfigError, TrainConfig
from torchrl_mbae.pipeline.config.learners import ALGO_SCHEMAS
from torchrl_mbae.pipeline.replay_state import load_replay_state
from torchrl_mbae.pipeline.transition_log import TransitionLog

__all__ = ["RESUME_MAY_CHANGE", "check_resumable", "restore_replay"]

#: The config keys (and key prefixes) a resumed run may set differently from the run it resumes:
#: how long it runs, how it reports, how often it evaluates and checkpoints. They change no
#: learning, so the guarantee of docs/guide.md ("Reliability") holds across them.
RESUME_MAY_CHANGE = (
    "collector.total_frames",
    "eval",
    "checkpoint",
    "logger",
    "progress_bar",
    "num_threads",
    "resume",
    "resume_force",
    "init_from",
    "guard",
)


def check_resumable(cfg: DictConfig, checkpoint: dict[str, Any]) -> None:
    """Raises :class:`ConfigError` (one line) if ``cfg`` may not resume ``checkpoint``: a key outside
    :data:`RESUME_MAY_CHANGE` differs (unless ``resume_force``), ``num_seeds`` differs (even then), or the frame
    budget is already spent."""
    if not cfg.resume_force:
        current = OmegaConf.to_container(cfg, resolve=True)
        # the learner's own algo keys have defaults too: a checkpoint written before one was added resumes
        schema_defaults = OmegaConf.to_container(OmegaConf.structured(TrainConfig))
        schema_defaults["algo"] = OmegaConf.to_container(OmegaConf.structured(ALGO_SCHEMAS[cfg.algo.name]))
        changes = config_changes(checkpoint["config"], current, may_change=RESUME_MAY_CHANGE, defaults=schema_defaults)
        if changes:
            more = [change.partition(":")[0] for change in changes[4:]]
            shown = "; ".join(changes[:4]) + (f"; and in {', '.join(more)}" if more else "")
            raise ConfigError(
                f"resume={cfg.resume}: the config differs from the checkpoint's in {shown}. On resume only "
                f"{', '.join(RESUME_MAY_CHANGE)} may change; resume_force=true resumes anyway"
            )
    # a checkpoint's tensors are stacked over its seeds, even with resume_force
    saved_seeds = checkpoint["config"].get("num_seeds", 1)
    if cfg.num_seeds != saved_seeds:
        raise ConfigError(f"num_seeds={cfg.num_seeds} is invalid: resume={cfg.resume} holds a batch of {saved_seeds} "
                          f"seed{'s' if saved_seeds > 1 else ''}, and a resumed run keeps it")
    if cfg.collector.total_frames < checkpoint["frames"]:
        raise ConfigError(
            f"collector.total_frames={cfg.collector.total_frames} is below the {checkpoint['frames']} frames of the "
            f"checkpoint resumed (resume={cfg.resume}): a resumed run continues to a larger collector.total_frames"
        )


def restore_replay(
    replay_buffer: ReplayBuffer,
    checkpoint: dict[str, Any],
    *,
    capacity: int,
    resume_dir: str | Path,
    transition_log: TransitionLog | None,
) -> None:
    """Fills ``replay_buffer`` (of ``capacity`` rows) exactly as it was at ``checkpoint``: from the checkpoint's rows or, for a run
    with a transition log, from the log of the run in ``resume_dir`` (which may have been moved).

    ``transition_log``, this run's log, then holds the same batches up to the checkpoint: the log's own,
    cut back to the checkpoint when the run resumes in its own directory (a killed run may have logged
    batches after its last checkpoint, which are collected again), else a copy.
    """
    saved = checkpoint["transition_log"]
    if saved is None:
        load_replay_state(replay_buffer, checkpoint["replay_buffer"], capacity=capacity)
        return
    if isinstance(saved, str):
        # a checkpoint from before the log's place and count were saved: its absolute path, every batch
        source, batches = TransitionLog.existing(saved), None
    else:
        batches = saved["batches"]
        source = TransitionLog.existing(Path(resume_dir) / saved["path"], batches=batches)
    if transition_log is not None:
        if transition_log.directory.resolve() == source.directory.resolve():
            transition_log.truncate(batches)
        else:
            transition_log.copy_from(source, batches)
    rows = source.load(max_frames=capacity, batches=batches)
    if rows is None:
        return
    rows = rows[-capacity:]
    if isinstance(saved, str) or checkpoint["replay_buffer"] is None:
        replay_buffer.extend(rows)
    else:
        load_replay_state(replay_buffer, checkpoint["replay_buffer"], capacity=capacity, log_rows=rows,
                          rows_before=checkpoint["frames"] - rows.numel())
