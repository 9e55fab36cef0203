"""One builder per learner: ``make_<learner>_agent(cfg, env) -> Agent``, read top-down.

A new learner is a module here with its builder, an entry in :data:`LEARNERS` (whose keys are the
choices of ``algo.name``) and a file ``conf/algo/<name>.yaml``.
"""
from __future__ import annotations

from collections.abc import Callable

import torch
from omegaconf import DictConfig
from torchrl.envs import EnvBase

from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.cacla import make_cacla_agent
from torchrl_mbae.pipeline.builders.ppo import make_ppo_agent
from torchrl_mbae.pipeline.builders.sac import make_sac_agent
from torchrl_mbae.pipeline.builders.td3 import make_td3_agent

__all__ = ["LEARNERS", "make_agent", "make_seed_batch_agent"]

LEARNERS: dict[str, Callable[[DictConfig, EnvBase], Agent]] = {
    "cacla": make_cacla_agent,
    # the paper appendix's on-policy CACLA: CACLA's builder, on the collected batch only
    "cacla_on_policy": make_cacla_agent,
    "ppo": make_ppo_agent,
    "sac": make_sac_agent,
    "td3": make_td3_agent,
}


def make_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The agent of the learner ``algo.name``, built for ``env``."""
    return LEARNERS[cfg.algo.name](cfg, env)


def make_seed_batch_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """``num_seeds`` agents for ``env``'s ``num_seeds · num_envs`` envs, each built after seeding torch with its own
    seed (``seed + k``), stacked into one batched agent (:meth:`Agent.batched`); the agent alone for one seed."""
    if cfg.num_seeds == 1:
        return make_agent(cfg, env)
    agents = []
    for offset in range(cfg.num_seeds):
        torch.manual_seed(cfg.seed + offset)
        agents.append(make_agent(cfg, env))
    return Agent.batched(agents)
