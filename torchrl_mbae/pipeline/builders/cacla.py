"""CACLA (van Hasselt & Wiering 2007), optionally with MBAE: the agent, read top-down."""
from __future__ import annotations

from omegaconf import DictConfig
from tensordict.nn import TensorDictSequential
from torchrl.envs import EnvBase

from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network
from torchrl_mbae.objectives.cacla import CACLALoss
from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.common import ACTIVATIONS, make_adam, make_target_updater
from torchrl_mbae.pipeline.builders.mbae import make_model_based_parts
from torchrl_mbae.pipeline.loss_step import LossStep

__all__ = ["make_cacla_agent"]


def make_cacla_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The Gaussian actor, the value network, CACLA and, with ``mbae.enabled``, MBAE and its world model.

    Examples:
        >>> from torchrl_mbae.pipeline.compose import compose_config
        >>> from torchrl_mbae.pipeline.env import make_env
        >>> cfg = compose_config(["env.obs_norm=false", "mbae.enabled=false"])
        >>> agent = make_cacla_agent(cfg, make_env(cfg.env))
        >>> sorted(agent.loss_steps), agent.exploration is None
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
    )
    value = make_value_network(observation_dim, hidden_sizes=cfg.network.value_hidden, activation=activation)

    # the loss, its optimiser (a parameter group per network) and its target network
    loss = CACLALoss(
        actor,
        value,
        weighting=cfg.algo.weighting,
        loss_function=cfg.algo.loss_function,
        var_beta=cfg.algo.var_beta,
        normalize_advantage=cfg.algo.normalize_advantage,
        exploratory_only=cfg.algo.exploratory_only,
    )
    loss.make_value_estimator(gamma=cfg.algo.gamma)
    optimizer = make_adam(
        [(loss.actor_network_params, cfg.optim.actor_lr), (loss.value_network_params, cfg.optim.value_lr)],
        weight_decay=cfg.optim.weight_decay,
    )
    loss_steps = {
        "cacla": LossStep(loss, optimizer, grad_clip=cfg.optim.grad_clip, target_updater=make_target_updater(cfg.algo, loss))
    }
    agent = Agent(
        actor=actor,
        value=value,
        policy=actor,
        loss_steps=loss_steps,
        agent_steps=("cacla",),
        modules={"actor": actor, "value": value, "cacla": loss},
        transferable=("actor", "value"),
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
    )
    return agent.with_model_based_parts(parts)
