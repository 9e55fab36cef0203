"""What a learner's builder returns: everything that learns, and the policy that collects data."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn

from torchrl_mbae.modules import MBAEExploration, TemperatureGateModule
from torchrl_mbae.pipeline.loss_step import LossStep

if TYPE_CHECKING:
    from torchrl_mbae.pipeline.builders.mbae import ModelBasedParts
    from torchrl_mbae.pipeline.on_policy import OnPolicyUpdate

__all__ = ["Agent"]


@dataclass
class Agent:
    """Everything that learns, and the policy that collects data.

    Attributes:
        actor: the policy; evaluation runs it under ``DETERMINISTIC`` exploration.
        value: the state value MBAE climbs (a critic, or TD3's and SAC's ``PolicyStateValue``).
        policy: what the collector runs (the actor and its exploration, or the exploration gate,
            followed by MBAE when it is on).
        loss_steps: the optimisation steps run on each replay batch, by name (the log prefix), but for
            ``on_policy.name``.
        agent_steps: the names in ``loss_steps`` that wait for ``world_model.pretrain_frames``.
        modules: every module with state, by name, for checkpoints.
        transferable: the names in ``modules`` that ``init_from`` loads.
        mbae: the MBAE module, or ``None``.
        on_policy: for an on-policy learner (PPO, on-policy CACLA), the update run on each collected
            ``[envs, time]`` batch instead of replay steps; ``None`` for an off-policy one.
        gate: the :class:`~torchrl_mbae.modules.TemperatureGateModule` after the actor
            (``exploration.gate=temperature``), or ``None``.
    """

    actor: TensorDictModuleBase
    value: TensorDictModuleBase
    policy: TensorDictModuleBase
    loss_steps: dict[str, LossStep]
    agent_steps: tuple[str, ...]
    modules: dict[str, nn.Module]
    transferable: tuple[str, ...]
    mbae: MBAEExploration | None = None
    on_policy: OnPolicyUpdate | None = None
    gate: TemperatureGateModule | None = None

    def with_model_based_parts(self, parts: ModelBasedParts) -> Agent:
        """This agent with MBAE after its policy and the world model's steps and modules added."""
        return dataclasses.replace(
            self,
            policy=TensorDictSequential(self.policy, parts.mbae),
            loss_steps={**self.loss_steps, **parts.loss_steps},
            agent_steps=(*self.agent_steps, *parts.agent_steps),
            modules={**self.modules, **parts.modules},
            transferable=(*self.transferable, *parts.transferable),
            mbae=parts.mbae,
        )
