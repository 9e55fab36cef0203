"""Building the agent (networks, losses, optimisers, the collection policy) from the config."""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from omegaconf import DictConfig
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import HardUpdate, SoftUpdate

from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network
from torchrl_mbae.objectives.cacla import CACLALoss
from torchrl_mbae.pipeline.loss_step import LossStep, trainable_parameters

__all__ = ["Agent", "make_agent", "ACTIVATIONS"]

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
    "leaky_relu": nn.LeakyReLU,
}


@dataclass
class Agent:
    """Everything that learns, and the policy that collects data.

    Attributes:
        actor: the Gaussian policy; evaluation runs it under ``DETERMINISTIC`` exploration.
        value: the state-value network.
        policy: what the collector runs (the actor, followed by MBAE when it is on).
        loss_steps: the optimisation steps run on each replay batch, by name (the log prefix).
        modules: every module with state, by name, for checkpoints.
        transferable: the names in ``modules`` that ``init_from`` loads.
    """

    actor: ProbabilisticActor
    value: ValueOperator
    policy: TensorDictModuleBase
    loss_steps: dict[str, LossStep]
    modules: dict[str, nn.Module]
    transferable: tuple[str, ...] = ("actor", "value")
    exploration: TensorDictModuleBase | None = field(default=None)


def _target_updater(cfg: DictConfig, loss: CACLALoss):
    if cfg.algo.target_update == "hard":
        return HardUpdate(loss, value_network_update_interval=cfg.algo.target_update_interval)
    return SoftUpdate(loss, tau=cfg.algo.tau)


def make_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The actor, the value network and the CACLA learner for ``env``."""
    observation_dim = env.observation_spec["observation"].shape[-1]
    activation = ACTIVATIONS[cfg.network.activation]
    actor = make_gaussian_actor(
        observation_dim,
        env.action_spec_unbatched,
        hidden_sizes=cfg.network.actor_hidden,
        activation=activation,
        std=cfg.algo.std,
        learn_std=cfg.algo.learn_std,
    )
    value = make_value_network(observation_dim, hidden_sizes=cfg.network.value_hidden, activation=activation)
    cacla = CACLALoss(
        actor,
        value,
        weighting=cfg.algo.weighting,
        loss_function=cfg.algo.loss_function,
        var_beta=cfg.algo.var_beta,
    )
    cacla.make_value_estimator(gamma=cfg.algo.gamma)
    optimizer = torch.optim.Adam(
        [
            {"params": trainable_parameters(cacla.actor_network_params), "lr": cfg.optim.actor_lr},
            {"params": trainable_parameters(cacla.value_network_params), "lr": cfg.optim.value_lr},
        ],
        weight_decay=cfg.optim.weight_decay,
    )
    loss_steps = {
        "cacla": LossStep(
            cacla, optimizer, grad_clip=cfg.optim.grad_clip, target_updater=_target_updater(cfg, cacla)
        )
    }
    return Agent(
        actor=actor,
        value=value,
        policy=actor,
        loss_steps=loss_steps,
        modules={"actor": actor, "value": value, "cacla": cacla},
    )
