"""PPO (Schulman et al. 2017) with TorchRL's ClipPPOLoss and GAE, optionally with MBAE: the agent, read top-down."""
from __future__ import annotations

import dataclasses

from omegaconf import DictConfig
from tensordict.nn import TensorDictSequential
from torchrl.envs import EnvBase
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from torchrl_mbae.modules import BehaviourLogProb, make_gaussian_actor, make_value_network
from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.common import ACTIVATIONS, make_adam
from torchrl_mbae.pipeline.builders.model_based import make_model_based_parts
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.on_policy import OnPolicyUpdate

__all__ = ["make_ppo_agent"]


def make_ppo_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The Gaussian actor (learned std), the critic, ClipPPOLoss over GAE advantages, epochs of
    minibatches over each collected batch and, with ``mbae.enabled``, MBAE on the critic; the stored
    log-probability is recomputed after MBAE (:class:`~torchrl_mbae.modules.BehaviourLogProb`).

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> from torchrl_mbae.pipeline.env import make_env
        >>> cfg = compose_config(["algo=ppo", "preset=none", "env.obs_norm=false", "mbae.enabled=false"])
        >>> agent = make_ppo_agent(cfg, make_env(cfg.env))
        >>> agent.on_policy.name, agent.on_policy.num_epochs, agent.on_policy.minibatch_size
        ('ppo', 10, 64)
    """
    observation_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched

    # the networks; the policy is our Gaussian (a tanh-bounded mean, a state-independent learned std)
    # rather than sota's TanhNormal, whose log-probability diverges at the bounds MBAE projects onto
    activation = ACTIVATIONS[cfg.network.activation]
    algo = cfg.algo
    actor = make_gaussian_actor(
        observation_dim,
        action_spec,
        hidden_sizes=cfg.network.actor_hidden,
        activation=activation,
        std=algo.std,
        learn_std=algo.learn_std,
        return_log_prob=True,
    )
    value = make_value_network(observation_dim, hidden_sizes=cfg.network.value_hidden, activation=activation)

    # the loss, GAE (recomputed before each epoch) and the on-policy update over the fresh batch
    loss = ClipPPOLoss(
        actor,
        value,
        clip_epsilon=algo.clip_epsilon,
        entropy_coeff=algo.entropy_coeff,
        critic_coeff=algo.critic_coeff,
        loss_critic_type=algo.loss_function,
        normalize_advantage=True,
    )
    advantage = GAE(gamma=algo.gamma, lmbda=algo.gae_lambda, value_network=value, average_gae=False)
    optimizer = make_adam(
        [(loss.actor_network_params, cfg.optim.actor_lr), (loss.critic_network_params, cfg.optim.value_lr)],
        weight_decay=cfg.optim.weight_decay,
    )
    step = LossStep(loss, optimizer, grad_clip=cfg.optim.grad_clip)
    agent = Agent(
        actor=actor,
        value=value,
        policy=actor,
        loss_steps={"ppo": step},
        agent_steps=("ppo",),
        modules={"actor": actor, "value": value, "ppo": loss},
        transferable=("actor", "value"),
        on_policy=OnPolicyUpdate(
            "ppo", step, advantage=advantage, num_epochs=algo.num_epochs, minibatch_size=algo.minibatch_size
        ),
    )
    if cfg.mbae.enabled:
        # MBAE climbs the critic; PPO has no target network, so neither DYNA nor mbae.value_use_target
        parts = make_model_based_parts(
            cfg, value=None, exploration_value=value, observation_dim=observation_dim, action_spec=action_spec
        )
        agent = agent.with_model_based_parts(parts)
    # the ratio needs the log-probability of the action taken: MBAE's, or the sample the spec clipped
    return dataclasses.replace(agent, policy=TensorDictSequential(agent.policy, BehaviourLogProb(actor)))
