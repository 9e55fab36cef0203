"""Composing the Hydra config from Python, the way ``train.py`` composes it from the command line."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig

from torchrl_mbae.pipeline.config import validate_group_choices

__all__ = ["CONFIG_DIR", "compose_config"]

CONFIG_DIR = Path(__file__).resolve().parents[2] / "conf"


def compose_config(overrides: Sequence[str] = ()) -> DictConfig:
    """The training config for these command-line style overrides.

    Examples:
        >>> cfg = compose_config(["env=particle", "collector.total_frames=1000"])
        >>> cfg.env.backend, cfg.collector.total_frames
        ('particle', 1000)
    """
    validate_group_choices(overrides, CONFIG_DIR)
    if GlobalHydra.instance().is_initialized():
        return compose(config_name="config", overrides=list(overrides))
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
        return compose(config_name="config", overrides=list(overrides))
