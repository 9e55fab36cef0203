"""Building the agent (networks, losses, optimisers, the collection policy) from the config."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import HardUpdate, LossModule, SoftUpdate

from torchrl_mbae.modules import (
    ConditionalGANDiscriminator,
    ConditionalGANGenerator,
    DenseNetMLP,
    DeterministicDynamicsModel,
    MBAEExploration,
    RewardModel,
)
from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network
from torchrl_mbae.objectives import ConditionalGANLoss, DynaValueLoss, RewardModelLoss, WorldModelLoss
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


class _WithParams(TensorDictModuleBase):
    """A module run with other parameters, such as a loss module's target parameters."""

    def __init__(self, module: TensorDictModuleBase, params: TensorDictBase) -> None:
        super().__init__()
        self.in_keys = module.in_keys
        self.out_keys = module.out_keys
        # held, not registered: the module and its parameters belong to the loss
        self.__dict__["module"] = module
        self.__dict__["params"] = params

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        with self.params.to_module(self.module):
            return self.module(tensordict)


def _target_updater(cfg: DictConfig, loss: LossModule):
    if cfg.algo.target_update == "hard":
        return HardUpdate(loss, value_network_update_interval=cfg.algo.target_update_interval)
    return SoftUpdate(loss, tau=cfg.algo.tau)


def _adam(cfg: DictConfig, groups: list[tuple[list[nn.Parameter], float]]) -> torch.optim.Adam:
    return torch.optim.Adam(
        [{"params": params, "lr": lr} for params, lr in groups], weight_decay=cfg.optim.weight_decay
    )


def _densenet(cfg: DictConfig, in_features: int, out_features: int, hidden) -> DenseNetMLP:
    return DenseNetMLP(
        in_features,
        out_features,
        num_cells=tuple(hidden),
        activation_class=ACTIVATIONS[cfg.network.activation],
        dropout=cfg.world_model.dropout,
    )


def _world_model_steps(
    cfg: DictConfig, observation_dim: int, action_dim: int
) -> tuple[TensorDictModuleBase, dict[str, LossStep], dict[str, nn.Module]]:
    """The world model, the steps that train it and the modules to checkpoint."""
    wm_cfg = cfg.world_model
    step = {"grad_clip": cfg.optim.grad_clip, "every": wm_cfg.every}
    if wm_cfg.type == "mse":
        world_model = DeterministicDynamicsModel(
            _densenet(cfg, observation_dim + action_dim, observation_dim, wm_cfg.hidden)
        )
        loss = WorldModelLoss(world_model)
        optimizer = _adam(cfg, [(trainable_parameters(world_model), wm_cfg.lr)])
        return world_model, {"world_model": LossStep(loss, optimizer, **step)}, {"world_model": world_model}
    world_model = ConditionalGANGenerator(
        _densenet(cfg, observation_dim + action_dim + wm_cfg.noise_dim, observation_dim, wm_cfg.hidden),
        noise_dim=wm_cfg.noise_dim,
    )
    discriminator = ConditionalGANDiscriminator(
        _densenet(cfg, 2 * observation_dim + action_dim, 1, wm_cfg.discriminator_hidden)
    )
    loss = ConditionalGANLoss(
        world_model, discriminator, mse_coeff=wm_cfg.mse_coeff, adversarial_coeff=wm_cfg.adversarial_coeff
    )
    # each loss term only reaches its own network, so one optimiser with two groups serves both
    optimizer = _adam(
        cfg,
        [
            (trainable_parameters(world_model), wm_cfg.lr),
            (trainable_parameters(discriminator), wm_cfg.discriminator_lr),
        ],
    )
    modules = {"world_model": world_model, "discriminator": discriminator}
    return world_model, {"world_model": LossStep(loss, optimizer, **step)}, modules


def make_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The actor, the value network, CACLA and, with ``mbae.enabled``, the world model and MBAE."""
    observation_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched
    action_dim = action_spec.shape[-1]
    activation = ACTIVATIONS[cfg.network.activation]
    actor = make_gaussian_actor(
        observation_dim,
        action_spec,
        hidden_sizes=cfg.network.actor_hidden,
        activation=activation,
        std=cfg.algo.std,
        learn_std=cfg.algo.learn_std,
    )
    value = make_value_network(observation_dim, hidden_sizes=cfg.network.value_hidden, activation=activation)
    cacla = CACLALoss(
        actor, value, weighting=cfg.algo.weighting, loss_function=cfg.algo.loss_function, var_beta=cfg.algo.var_beta
    )
    cacla.make_value_estimator(gamma=cfg.algo.gamma)
    optimizer = _adam(
        cfg,
        [
            (trainable_parameters(cacla.actor_network_params), cfg.optim.actor_lr),
            (trainable_parameters(cacla.value_network_params), cfg.optim.value_lr),
        ],
    )
    loss_steps = {
        "cacla": LossStep(cacla, optimizer, grad_clip=cfg.optim.grad_clip, target_updater=_target_updater(cfg, cacla))
    }
    modules: dict[str, nn.Module] = {"actor": actor, "value": value, "cacla": cacla}
    if not cfg.mbae.enabled:
        return Agent(
            actor=actor,
            value=value,
            policy=actor,
            loss_steps=loss_steps,
            agent_steps=("cacla",),
            modules=modules,
            transferable=("actor", "value"),
        )

    world_model, world_model_steps, world_model_modules = _world_model_steps(cfg, observation_dim, action_dim)
    loss_steps.update(world_model_steps)
    modules.update(world_model_modules)
    agent_steps = ["cacla"]
    reward_model = None
    if cfg.mbae.use_reward_model:
        reward_model = RewardModel(
            _densenet(cfg, observation_dim + action_dim, 1, cfg.world_model.reward_hidden)
        )
        loss_steps["reward_model"] = LossStep(
            RewardModelLoss(reward_model),
            _adam(cfg, [(trainable_parameters(reward_model), cfg.world_model.reward_lr)]),
            grad_clip=cfg.optim.grad_clip,
            every=cfg.world_model.every,
        )
        modules["reward_model"] = reward_model
    if cfg.dyna.every:
        dyna = DynaValueLoss(value, world_model)
        loss_steps["dyna"] = LossStep(
            dyna,
            _adam(cfg, [(trainable_parameters(dyna.value_network_params), cfg.optim.value_lr)]),
            grad_clip=cfg.optim.grad_clip,
            target_updater=_target_updater(cfg, dyna),
            every=cfg.dyna.every,
        )
        modules["dyna"] = dyna
        agent_steps.append("dyna")

    mbae_cfg = cfg.mbae
    mbae = MBAEExploration(
        world_model,
        _WithParams(value, cacla.target_value_network_params) if mbae_cfg.value_use_target else value,
        spec=action_spec,
        p=mbae_cfg.p,
        action_lr_init=mbae_cfg.action_lr_init,
        action_lr_end=mbae_cfg.action_lr_end,
        annealing_num_steps=mbae_cfg.annealing_num_steps or cfg.collector.total_frames,
        normalize=mbae_cfg.normalize,
        random_length=mbae_cfg.random_length,
        num_samples=mbae_cfg.num_samples,
        start_from=mbae_cfg.start_from,
        reward_model=reward_model,
        gamma=cfg.algo.gamma,
        policy_scale_key="scale" if mbae_cfg.step_scale == "policy_std" else None,
        schedule=mbae_cfg.schedule,
        temperature_exponent=mbae_cfg.temperature_exponent,
        temperature_min=mbae_cfg.temperature_min,
    )
    modules["mbae"] = mbae
    return Agent(
        actor=actor,
        value=value,
        policy=TensorDictSequential(actor, mbae),
        loss_steps=loss_steps,
        agent_steps=tuple(agent_steps),
        modules=modules,
        transferable=("actor", "value", *world_model_modules, *(("reward_model",) if reward_model else ())),
        exploration=mbae,
    )
