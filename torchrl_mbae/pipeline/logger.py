"""The run's scalar logger, from the ``logger`` config section."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig
from torchrl.record.loggers import Logger, get_logger

__all__ = ["make_logger", "drop_rows_after"]


def make_logger(logger_cfg: DictConfig, run_dir: str | Path, *, config: dict[str, Any] | None = None) -> Logger:
    """TorchRL's logger for ``logger.backend``, writing under ``<run_dir>/<logger.exp_name>``.

    Args:
        logger_cfg: the ``logger`` section.
        run_dir: the run directory.

    Keyword Args:
        config: the resolved config, which W&B stores with the run.

    Examples:
        >>> import tempfile
        >>> from omegaconf import OmegaConf
        >>> run_dir = tempfile.mkdtemp()
        >>> logger = make_logger(OmegaConf.create({"backend": "csv", "exp_name": "logs"}), run_dir)
        >>> logger.log_scalar("eval/reward", 1.5, step=0)
        >>> (Path(run_dir) / "logs" / "scalars" / "eval" / "reward.csv").read_text()
        '0,1.5\\n'
    """
    kwargs: dict[str, Any] = {}
    if logger_cfg.backend == "wandb":
        kwargs["wandb_kwargs"] = {
            "project": logger_cfg.project,
            "offline": logger_cfg.mode == "offline",
            "config": config,
        }
    return get_logger(logger_cfg.backend, logger_name=str(run_dir), experiment_name=logger_cfg.exp_name, **kwargs)


def drop_rows_after(log_dir: str | Path, step: int) -> int:
    """Removes the rows past ``step`` from every CSV scalar file under ``log_dir``; returns how many.

    A run resumed in its own directory continues from its checkpoint's frame count, and the CSV
    logger appends: without this, what was logged between the checkpoint and the interruption would
    appear twice.

    Examples:
        >>> import tempfile
        >>> log_dir = Path(tempfile.mkdtemp())
        >>> (log_dir / "scalars" / "eval").mkdir(parents=True)
        >>> _ = (log_dir / "scalars" / "eval" / "reward.csv").write_text("0,1.0\\n500,2.0\\n1000,3.0\\n")
        >>> drop_rows_after(log_dir, 500), (log_dir / "scalars" / "eval" / "reward.csv").read_text()
        (1, '0,1.0\\n500,2.0\\n')
    """
    dropped = 0
    for path in sorted(Path(log_dir).glob("scalars/**/*.csv")):
        rows = path.read_text().splitlines()
        kept = [row for row in rows if int(row.split(",", 1)[0]) <= step]
        if len(kept) < len(rows):
            dropped += len(rows) - len(kept)
            path.write_text("".join(f"{row}\n" for row in kept))
    return dropped
