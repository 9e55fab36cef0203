"""What a learner's builder returns: everything that learns, and the policy that collects data."""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn

from torchrl_mbae.modules import MBAEExploration, TemperatureGateModule
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.on_policy import OnPolicyUpdate
from torchrl_mbae.pipeline.seed_batch import SeedBatch, SeedBatchedPolicy

__all__ = ["Agent", "ModelBasedParts"]


@dataclass
class ModelBasedParts:
    """What MBAE adds to a learner's agent (see :meth:`Agent.with_model_based_parts`).

    Attributes:
        mbae: the MBAE module, to run after the actor.
        loss_steps: the world model's step, and the reward model's and DYNA's when they are on.
        agent_steps: the names in ``loss_steps`` that train the agent (DYNA), which wait for
            ``world_model.pretrain_frames``.
        modules: every new module with state, by name.
        transferable: the names in ``modules`` that ``init_from`` loads.
        heldout_steps: the names in ``loss_steps`` whose loss :meth:`Agent.metrics` reports on each new
            batch before it trains on it (the world model's error on unseen transitions).
    """

    mbae: MBAEExploration
    loss_steps: dict[str, LossStep]
    agent_steps: tuple[str, ...]
    modules: dict[str, nn.Module]
    transferable: tuple[str, ...]
    heldout_steps: tuple[str, ...] = ()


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
        heldout_steps: the names in ``loss_steps`` whose loss :meth:`metrics` reports on a batch not yet
            trained on.
        seeds: for S seeds trained as one batch (:meth:`batched`), the batch; ``None`` for one seed.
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
    heldout_steps: tuple[str, ...] = ()
    seeds: SeedBatch | None = None

    @property
    def num_seeds(self) -> int:
        return 1 if self.seeds is None else self.seeds.num_seeds

    @classmethod
    def batched(cls, agents: Sequence[Agent]) -> Agent:
        """S agents of one config as one: the first, holding all their tensors stacked (a :class:`SeedBatch`),
        whose policy and actor run on ``S · num_envs`` env rows and whose loss steps take ``[S, B]`` batches.
        The others are read and can be dropped. Not for an on-policy learner."""
        first = agents[0]
        if first.on_policy is not None:
            raise ValueError(f"Agent.batched: the on-policy update {first.on_policy.name!r} is not batched")
        seeds = SeedBatch([agent.tensor_holders for agent in agents])
        return dataclasses.replace(
            first,
            actor=SeedBatchedPolicy(first.actor, seeds),
            policy=SeedBatchedPolicy(first.policy, seeds),
            loss_steps={name: step.batched(seeds) for name, step in first.loss_steps.items()},
            seeds=seeds,
        )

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
            heldout_steps=(*self.heldout_steps, *parts.heldout_steps),
        )

    @property
    def tensor_holders(self) -> dict[str, nn.Module]:
        """``modules`` and each loss step's loss module not among them: every module that holds a reference
        to a parameter or buffer the agent's calls read (what a :class:`~torchrl_mbae.pipeline.seed_batch.SeedBatch`
        stacks and swaps)."""
        holders = dict(self.modules)
        held = {id(module) for module in holders.values()}
        for name, step in self.loss_steps.items():
            if id(step.loss) not in held:
                holders[f"{name}_loss"] = step.loss
        return holders

    def step_schedules(self, frames: int) -> None:
        """Advances the exploration gate's and MBAE's schedules by ``frames`` frames (each seed's)."""

        def step(seed: int | None = None) -> None:
            for annealed in (self.gate, self.mbae):
                if annealed is not None:
                    annealed.step(frames)

        if self.seeds is None:
            step()
        else:
            self.seeds.per_seed(step)

    def seed_metrics(self, batch: TensorDictBase) -> list[dict[str, float]]:
        """:meth:`metrics` of each seed on its rows of a collected batch (flat, seed-major)."""
        if self.seeds is None:
            return [self.metrics(batch)]
        rows = batch.reshape(self.num_seeds, -1)
        return self.seeds.per_seed(lambda seed: self.metrics(rows[seed]))

    def metrics(self, batch: TensorDictBase) -> dict[str, float]:
        """What the agent's exploration did on a collected batch (flat), and its models' error on it.

        The gate's temperature and share of exploring actions; MBAE's share of the actions, its mean
        step, its non-finite fallbacks and its step size; and the loss of each of ``heldout_steps`` on
        ``batch``, which the step has not trained on yet (``"<step>/heldout_<key>"``).
        """
        metrics = {}
        if self.gate is not None:
            metrics["explore/temperature"] = self.gate.temperature.item()
            metrics["explore/exploratory_fraction"] = batch.get("exploratory").float().mean().item()
        if self.mbae is not None:
            metrics |= {
                "mbae/fraction": batch.get("mbae").float().mean().item() if "mbae" in batch.keys() else 0.0,
                "mbae/delta_norm": self.mbae.last_mean_delta_norm.item(),
                "mbae/nonfinite_total": self.mbae.num_nonfinite.item(),
                "mbae/action_lr": self.mbae.action_lr.item(),
            }
        for name in self.heldout_steps:
            loss = self.loss_steps[name].loss
            # eval mode: no dropout or batch-statistics update from a batch the step has not trained on
            loss.eval()
            with torch.no_grad():
                heldout = loss(batch)
            loss.train()
            metrics |= {f"{name}/heldout_{key}": value.item() for key, value in heldout.items()}
        return metrics
