"""CACLA (van Hasselt & Wiering 2007) off-policy, or on-policy (``algo=cacla_on_policy``, the paper's
appendix), optionally with MBAE: the agent, read top-down."""
from __future__ import annotations

from omegaconf import DictConfig
from tensordict.nn import TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.objectives.utils import ValueEstimators

from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network
from torchrl_mbae.objectives.cacla import CACLALoss
from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.common import (
    ACTIVATIONS,
    make_adam,
    make_exploration_gate,
    make_target_updater,
    make_temperature_schedule,
)
from torchrl_mbae.pipeline.builders.model_based import make_model_based_parts
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.on_policy import OnPolicyUpdate

__all__ = ["make_cacla_agent"]


def make_cacla_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The Gaussian actor, the value network, CACLA and, with ``mbae.enabled``, MBAE and its world model.

    ``algo.name=cacla_on_policy`` trains on each collected batch only (``algo.num_epochs`` full-batch
    steps, :class:`~torchrl_mbae.pipeline.on_policy.OnPolicyUpdate`) with TD(λ) advantages and no
    target network.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> from torchrl_mbae.pipeline.env import make_env
        >>> cfg = compose_config(["env.obs_norm=false", "mbae.enabled=false"])
        >>> agent = make_cacla_agent(cfg, make_env(cfg.env))
        >>> sorted(agent.loss_steps), agent.mbae is None
        (['cacla'], True)
    """
    observation_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched

    # the networks
    activation = ACTIVATIONS[cfg.network.activation]
    actor = make_gaussian_actor(
        observation_dim,
        action_spec,
        hidden_sizes=cfg.network.actor_hidden,
        activation=activation,
        std=cfg.algo.std,
        learn_std=cfg.algo.learn_std,
        mean_output=cfg.network.actor_mean_output,
    )
    value = make_value_network(observation_dim, hidden_sizes=cfg.network.value_hidden, activation=activation)

    # the loss, its optimiser (a parameter group per network) and its target network; on-policy CACLA
    # (paper appendix) has no target network and TD(λ) advantages, which are GAE's on the fresh batch
    on_policy = cfg.algo.name == "cacla_on_policy"
    loss = CACLALoss(
        actor,
        value,
        weighting=cfg.algo.weighting,
        loss_function=cfg.algo.loss_function,
        var_beta=cfg.algo.var_beta,
        normalize_advantage=cfg.algo.normalize_advantage,
        exploratory_only=cfg.algo.actor_exploratory_only,
        balance_row_groups=cfg.algo.balance_row_groups,
        decoupled_scoring=cfg.algo.decoupled_scoring,
        delay_value=not on_policy,
    )
    if on_policy:
        loss.make_value_estimator(ValueEstimators.TDLambda, gamma=cfg.algo.gamma, lmbda=cfg.algo.gae_lambda)
    else:
        loss.make_value_estimator(gamma=cfg.algo.gamma)
    critics = [loss.value_network_params] + ([loss.scoring_network_params] if cfg.algo.decoupled_scoring else [])
    optimizer = make_adam(
        [(loss.actor_network_params, cfg.optim.actor_lr), *((critic, cfg.optim.value_lr) for critic in critics)],
        weight_decay=cfg.optim.weight_decay,
    )
    step = LossStep(
        loss, optimizer, grad_clip=cfg.optim.grad_clip,
        target_updater=None if on_policy else make_target_updater(cfg.algo, loss),
    )
    loss_steps = {"cacla": step}
    modules = {"actor": actor, "value": value, "cacla": loss}
    # exploration.gate=temperature: the actor's sample with probability τ, else its mean; MBAE's
    # mbae.schedule=temperature follows the same τ
    temperature = make_temperature_schedule(cfg)
    gate = make_exploration_gate(cfg, action_spec, temperature)
    if gate is not None:
        modules["gate"] = gate
    agent = Agent(
        actor=actor,
        value=value,
        policy=actor if gate is None else TensorDictSequential(actor, gate),
        loss_steps=loss_steps,
        agent_steps=("cacla",),
        modules=modules,
        transferable=("actor", "value"),
        on_policy=OnPolicyUpdate("cacla", step, num_epochs=cfg.algo.num_epochs) if on_policy else None,
        gate=gate,
    )
    if not cfg.mbae.enabled:
        return agent

    # MBAE: the world model (and its training steps) and the exploration module after the actor
    parts = make_model_based_parts(
        cfg,
        value=value,
        target_value_params=loss.target_value_network_params,
        observation_dim=observation_dim,
        action_spec=action_spec,
        temperature_schedule=temperature,
    )
    return agent.with_model_based_parts(parts)
