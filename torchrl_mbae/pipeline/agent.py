"""What a learner's builder returns: everything that learns, and the policy that collects data."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.modules import ProbabilisticActor, ValueOperator

from torchrl_mbae.modules import MBAEExploration
from torchrl_mbae.pipeline.loss_step import LossStep

if TYPE_CHECKING:
    from torchrl_mbae.pipeline.builders.mbae import ModelBasedParts

__all__ = ["Agent"]


@dataclass
class Agent:
    """Everything that learns, and the policy that collects data.

    Attributes:
        actor: the Gaussian policy; evaluation runs it under ``DETERMINISTIC`` exploration.
        value: the state-value network.
        policy: what the collector runs (the actor, followed by MBAE when it is on).
        loss_steps: the optimisation steps run on each replay batch, by name (the log prefix).
        agent_steps: the names in ``loss_steps`` that wait for ``world_model.pretrain_frames``.
        modules: every module with state, by name, for checkpoints.
        transferable: the names in ``modules`` that ``init_from`` loads.
        exploration: the MBAE module, or ``None``.
    """

    actor: ProbabilisticActor
    value: ValueOperator
    policy: TensorDictModuleBase
    loss_steps: dict[str, LossStep]
    agent_steps: tuple[str, ...]
    modules: dict[str, nn.Module]
    transferable: tuple[str, ...]
    exploration: MBAEExploration | None = None

    def with_model_based_parts(self, parts: ModelBasedParts) -> Agent:
        """This agent with MBAE after its actor and the world model's steps and modules added."""
        return dataclasses.replace(
            self,
            policy=TensorDictSequential(self.actor, parts.exploration),
            loss_steps={**self.loss_steps, **parts.loss_steps},
            agent_steps=(*self.agent_steps, *parts.agent_steps),
            modules={**self.modules, **parts.modules},
            transferable=(*self.transferable, *parts.transferable),
            exploration=parts.exploration,
        )
