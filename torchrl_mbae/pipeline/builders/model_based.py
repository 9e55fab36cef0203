"""The model-based part any learner with a state-value network can add: world model, reward model,
DYNA and the MBAE exploration module, with the loss steps that train them."""
from __future__ import annotations

from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictParams
from torch import nn
from torchrl.data import TensorSpec

from torchrl.objectives import LossModule

from torchrl_mbae.modules import (
    ConditionalGANDiscriminator,
    ConditionalGANGenerator,
    DeterministicDynamicsModel,
    MBAEExploration,
    PolicyStateValue,
    RewardModel,
    TemperatureSchedule,
)
from torchrl_mbae.modules.held import Held
from torchrl_mbae.objectives import ConditionalGANLoss, DynaValueLoss, RewardModelLoss, WorldModelLoss
from torchrl_mbae.pipeline.agent import Agent, ModelBasedParts
from torchrl_mbae.pipeline.builders.common import make_adam, make_densenet, make_temperature_schedule
from torchrl_mbae.pipeline.loss_step import LossStep

__all__ = [
    "make_world_model", "make_model_based_parts", "with_q_value_mbae",
]


class _WithParams(TensorDictModuleBase):
    """A module run with other parameters, such as a loss module's target parameters.

    ``params`` is registered, so a collector's weight sync (``TensorDict.from_module(policy)``) carries
    them to its workers; the module is held only as a structure: every value it uses is swapped in.
    """

    def __init__(self, module: TensorDictModuleBase, params: TensorDictParams) -> None:
        super().__init__()
        self.in_keys = module.in_keys
        self.out_keys = module.out_keys
        # held, not registered: the module (and its own parameters) belongs to the loss
        self._module = Held(module)
        self.params = params
        # the loss saves and loads the parameters: a checkpoint holds them once, and one written
        # before they were registered here still loads
        self._register_state_dict_hook(_drop_params)
        self._register_load_state_dict_pre_hook(_keep_params, with_module=True)

    @property
    def module(self) -> TensorDictModuleBase:
        return self._module.value

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        with self.params.to_module(self.module):
            return self.module(tensordict)


def _drop_params(module: _WithParams, state_dict: dict, prefix: str, local_metadata: dict) -> None:
    for key in [key for key in state_dict if key.startswith(prefix + "params.")]:
        del state_dict[key]


def _keep_params(module: _WithParams, state_dict: dict, prefix: str, *args) -> None:
    for key, value in module.params.state_dict(prefix=prefix + "params.", keep_vars=True).items():
        state_dict.setdefault(key, value)


def make_world_model(cfg: DictConfig, observation_dim: int, action_dim: int) -> tuple[TensorDictModuleBase, LossStep, dict[str, nn.Module]]:
    """The world model ``world_model.type`` names, the step that trains it, and its modules by name."""
    wm_cfg = cfg.world_model
    network = {"activation": cfg.network.activation, "dropout": wm_cfg.dropout}
    step = {"grad_clip": cfg.optim.grad_clip, "every": wm_cfg.every, "batch_size": wm_cfg.batch_size}
    if wm_cfg.type == "mse":
        world_model = DeterministicDynamicsModel(
            make_densenet(observation_dim + action_dim, observation_dim, hidden=wm_cfg.hidden, **network)
        )
        optimizer = make_adam([(world_model, wm_cfg.lr)], weight_decay=cfg.optim.weight_decay)
        return world_model, LossStep(WorldModelLoss(world_model), optimizer, **step), {"world_model": world_model}
    world_model = ConditionalGANGenerator(
        make_densenet(observation_dim + action_dim + wm_cfg.noise_dim, observation_dim, hidden=wm_cfg.hidden, **network),
        noise_dim=wm_cfg.noise_dim,
    )
    discriminator = ConditionalGANDiscriminator(
        make_densenet(2 * observation_dim + action_dim, 1, hidden=wm_cfg.discriminator_hidden, **network)
    )
    loss = ConditionalGANLoss(
        world_model, discriminator, mse_coeff=wm_cfg.mse_coeff, adversarial_coeff=wm_cfg.adversarial_coeff
    )
    # each loss term only reaches its own network, so one optimiser with two groups serves both
    optimizer = make_adam(
        [(world_model, wm_cfg.lr), (discriminator, wm_cfg.discriminator_lr)], weight_decay=cfg.optim.weight_decay
    )
    return world_model, LossStep(loss, optimizer, **step), {"world_model": world_model, "discriminator": discriminator}


def make_model_based_parts(
    cfg: DictConfig,
    *,
    value: TensorDictModuleBase | None,
    target_value_params: TensorDictBase | None = None,
    exploration_value: TensorDictModuleBase | None = None,
    observation_dim: int,
    action_spec: TensorSpec,
    temperature_schedule: TemperatureSchedule | None = None,
) -> ModelBasedParts:
    """The world model, the reward model (``mbae.use_reward_model``), DYNA (``dyna.every``) and MBAE.

    Args:
        cfg: the composed config; reads ``mbae``, ``world_model``, ``dyna``, ``network``, ``optim``,
            ``algo.gamma`` and ``collector.total_frames``.

    Keyword Args:
        value: the learner's state-value network ``V(s)``, which MBAE and DYNA use; ``None`` for a
            learner whose MBAE value is ``exploration_value`` (TD3, SAC, PPO), which has no DYNA
            (``pipeline/config/checks.py`` rejects ``dyna.every`` for it).
        target_value_params: its target parameters (DYNA's target, and MBAE's with ``mbae.value_use_target``).
        exploration_value: the value MBAE climbs when it is not ``value`` (or its target): TD3's and
            SAC's :class:`~torchrl_mbae.modules.PolicyStateValue`, PPO's critic.
        observation_dim: the observation size.
        action_spec: the unbatched action spec (MBAE's bounds and step scale).
        temperature_schedule: the exploration gate's τ, which ``mbae.schedule=temperature`` follows; by
            default one made from the ``exploration`` section (a learner without a gate).
    """
    action_dim = action_spec.shape[-1]
    world_model, world_model_step, modules = make_world_model(cfg, observation_dim, action_dim)
    loss_steps = {"world_model": world_model_step}
    transferable = list(modules)
    agent_steps = []

    reward_model = None
    if cfg.mbae.use_reward_model:
        reward_model = RewardModel(
            make_densenet(
                observation_dim + action_dim,
                1,
                hidden=cfg.world_model.reward_hidden,
                activation=cfg.network.activation,
                dropout=cfg.world_model.dropout,
            )
        )
        loss_steps["reward_model"] = LossStep(
            RewardModelLoss(reward_model),
            make_adam([(reward_model, cfg.world_model.reward_lr)], weight_decay=cfg.optim.weight_decay),
            grad_clip=cfg.optim.grad_clip,
            every=cfg.world_model.every,
            batch_size=cfg.world_model.batch_size,
        )
        modules["reward_model"] = reward_model
        transferable.append("reward_model")

    if cfg.dyna.every:
        # towards the learner's own target critic, which the learner's target updater moves
        dyna = DynaValueLoss(value, world_model, target_value_network_params=target_value_params)
        loss_steps["dyna"] = LossStep(
            dyna,
            make_adam([(dyna.value_network_params, cfg.dyna.lr)], weight_decay=cfg.optim.weight_decay),
            grad_clip=cfg.optim.grad_clip,
            every=cfg.dyna.every,
        )
        modules["dyna"] = dyna
        agent_steps.append("dyna")

    mbae_cfg = cfg.mbae
    mbae = MBAEExploration(
        world_model,
        exploration_value or (_WithParams(value, target_value_params) if mbae_cfg.value_use_target else value),
        spec=action_spec,
        p=mbae_cfg.p,
        action_lr_init=mbae_cfg.action_lr_init,
        action_lr_end=mbae_cfg.action_lr_end,
        annealing_num_steps=mbae_cfg.annealing_num_steps or cfg.collector.total_frames,
        normalize=mbae_cfg.normalize,
        random_length=mbae_cfg.random_length,
        num_samples=mbae_cfg.num_samples,
        max_step=mbae_cfg.max_step,
        start_from=mbae_cfg.start_from,
        reward_model=reward_model,
        gamma=cfg.algo.gamma,
        policy_scale_key="scale" if mbae_cfg.step_scale == "policy_std" else None,
        schedule=mbae_cfg.schedule,
        # one τ with the exploration gate's
        temperature_schedule=(temperature_schedule or make_temperature_schedule(cfg))
        if mbae_cfg.schedule == "temperature" else None,
        # only the rows the exploration gate let explore (the reference's ω of the exploring actions)
        mask_key="exploratory" if mbae_cfg.gated else None,
        use_compile=mbae_cfg.compile,
    )
    modules["mbae"] = mbae
    return ModelBasedParts(
        mbae=mbae,
        loss_steps=loss_steps,
        agent_steps=tuple(agent_steps),
        modules=modules,
        transferable=tuple(transferable),
        heldout_steps=("world_model",),
    )


def with_q_value_mbae(
    cfg: DictConfig, agent: Agent, loss: LossModule, *, observation_dim: int, action_spec: TensorSpec
) -> Agent:
    """``agent`` with MBAE after its policy when ``mbae.enabled``, for a learner with Q-networks (TD3, SAC).

    MBAE climbs ``V(s') = min_i Q_i(s', π(s'))``: ``agent.value`` (the loss's online Q-networks), or with
    ``mbae.value_use_target`` the same over the loss's target Q-networks.
    """
    if not cfg.mbae.enabled:
        return agent
    value = agent.value
    if cfg.mbae.value_use_target:
        value = PolicyStateValue(agent.actor, loss.qvalue_network, qvalue_params=loss.target_qvalue_network_params)
    parts = make_model_based_parts(
        cfg, value=None, exploration_value=value, observation_dim=observation_dim, action_spec=action_spec
    )
    return agent.with_model_based_parts(parts)
