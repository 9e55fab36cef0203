"""SAC (Haarnoja et al. 2018) with TorchRL's SACLoss, optionally with MBAE: the agent, read top-down."""
from __future__ import annotations

from omegaconf import DictConfig
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, ProbabilisticActor
from torchrl.objectives import SACLoss, SoftUpdate

from torchrl_mbae.modules import PolicyStateValue, VmappableTanhNormal, make_qvalue_network
from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.common import ACTIVATIONS, make_adam
from torchrl_mbae.pipeline.builders.model_based import with_q_value_mbae
from torchrl_mbae.pipeline.loss_step import LossStep

__all__ = ["make_sac_agent"]


def make_sac_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The squashed-Gaussian actor, twin Q-networks, SACLoss with a learned temperature and, with
    ``mbae.enabled``, MBAE climbing ``V(s') = min_i Q_i(s', mode π(s'))`` on the policy's samples.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> from torchrl_mbae.pipeline.env import make_env
        >>> cfg = compose_config(["algo=sac", "preset=none", "env.obs_norm=false", "mbae.enabled=false"])
        >>> agent = make_sac_agent(cfg, make_env(cfg.env))
        >>> sorted(agent.loss_steps)
        ['sac']
    """
    observation_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched
    action_dim = action_spec.shape[-1]

    # the networks: loc and a softplus scale (at least 0.1) squashed by a tanh into the bounds, and a
    # Q-network (TorchRL's sota SAC)
    activation = ACTIVATIONS[cfg.network.activation]
    actor = ProbabilisticActor(
        TensorDictModule(
            nn.Sequential(
                MLP(in_features=observation_dim, out_features=2 * action_dim,
                    num_cells=list(cfg.network.actor_hidden), activation_class=activation),
                NormalParamExtractor(scale_mapping="biased_softplus_1.0", scale_lb=0.1),
            ),
            in_keys=["observation"],
            out_keys=["loc", "scale"],
        ),
        in_keys=["loc", "scale"],
        spec=action_spec,
        # TanhNormal, drawing its noise in a form a seed batch's vmap can draw per seed
        distribution_class=VmappableTanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high, "tanh_loc": False},
        default_interaction_type=ExplorationType.RANDOM,
    )
    qvalue = make_qvalue_network(observation_dim, action_dim, hidden_sizes=cfg.network.value_hidden,
                                 activation=activation)

    # the loss (two resampled copies of qvalue, the temperature α learned towards the target entropy),
    # one step over its three terms (each reaches only its own parameters), Polyak-averaged targets
    algo = cfg.algo
    loss = SACLoss(
        actor,
        qvalue,
        num_qvalue_nets=2,
        loss_function=algo.loss_function,
        alpha_init=algo.alpha_init,
        action_spec=action_spec,
    )
    loss.make_value_estimator(gamma=algo.gamma)
    # SACLoss registers its target-entropy buffer at its first use: now, so that a seed batch stacks it too
    _ = loss.target_entropy
    optimizer = make_adam(
        [(loss.actor_network_params, cfg.optim.actor_lr), (loss.qvalue_network_params, cfg.optim.value_lr)],
        weight_decay=cfg.optim.weight_decay,
    )
    optimizer.add_param_group({"params": [loss.log_alpha], "lr": cfg.optim.actor_lr, "weight_decay": 0.0})
    loss_steps = {
        "sac": LossStep(loss, optimizer, grad_clip=cfg.optim.grad_clip, target_updater=SoftUpdate(loss, tau=algo.tau))
    }
    # exploration is the policy's own sample
    value = PolicyStateValue(actor, loss.qvalue_network, qvalue_params=loss.qvalue_network_params)
    agent = Agent(
        actor=actor,
        value=value,
        policy=actor,
        loss_steps=loss_steps,
        agent_steps=("sac",),
        modules={"actor": actor, "sac": loss},
        transferable=("actor", "sac"),
    )
    return with_q_value_mbae(cfg, agent, loss, observation_dim=observation_dim, action_spec=action_spec)
