"""One builder per learner: ``make_<learner>_agent(cfg, env) -> Agent``, read top-down.

A new learner is a module here with its builder, an entry in :data:`LEARNERS` (whose keys are the
choices of ``algo.name``) and a file ``conf/algo/<name>.yaml``.
"""
from __future__ import annotations

from collections.abc import Callable

from omegaconf import DictConfig
from torchrl.envs import EnvBase

from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.cacla import make_cacla_agent

__all__ = ["LEARNERS", "make_agent"]

LEARNERS: dict[str, Callable[[DictConfig, EnvBase], Agent]] = {"cacla": make_cacla_agent}


def make_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The agent of the learner ``algo.name``, built for ``env``."""
    return LEARNERS[cfg.algo.name](cfg, env)
