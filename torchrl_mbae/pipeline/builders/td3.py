"""TD3 (Fujimoto et al. 2018) with TorchRL's TD3Loss, optionally with MBAE: the agent, read top-down."""
from __future__ import annotations

from omegaconf import DictConfig
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.envs import EnvBase
from torchrl.modules import MLP, TanhModule
from torchrl.objectives import SoftUpdate, TD3Loss

from torchrl_mbae.modules import ClampedGaussianNoise, PolicyStateValue, make_qvalue_network
from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders.common import ACTIVATIONS, make_adam
from torchrl_mbae.modules.held import Held
from torchrl_mbae.pipeline.builders.model_based import with_q_value_mbae
from torchrl_mbae.pipeline.loss_step import LossStep

__all__ = ["make_td3_agent"]


class _TD3Term(nn.Module):
    """One of TD3Loss's two terms (``"value"`` or ``"actor"``), so that the critic and the delayed actor
    are separate steps with their own optimisers, as in TorchRL's sota TD3 loop."""

    def __init__(self, loss: TD3Loss, term: str) -> None:
        super().__init__()
        # held, not registered: the loss module is checkpointed under its own name
        self._loss = Held(loss)
        self.term = term

    @property
    def loss(self) -> TD3Loss:
        return self._loss.value

    def forward(self, batch: TensorDictBase) -> TensorDictBase:
        value, _ = getattr(self.loss, f"{self.term}_loss")(batch)
        return TensorDict({f"loss_{'qvalue' if self.term == 'value' else 'actor'}": value}, batch_size=[])


def make_td3_agent(cfg: DictConfig, env: EnvBase) -> Agent:
    """The deterministic actor, twin Q-networks, TD3Loss, Gaussian action noise and, with
    ``mbae.enabled``, MBAE climbing ``V(s') = min_i Q_i(s', π(s'))`` after the noise.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> from torchrl_mbae.pipeline.env import make_env
        >>> cfg = compose_config(["algo=td3", "preset=none", "env.obs_norm=false", "mbae.enabled=false"])
        >>> agent = make_td3_agent(cfg, make_env(cfg.env))
        >>> sorted(agent.loss_steps), agent.loss_steps["td3_actor"].every
        (['td3_actor', 'td3_critic'], 2)
    """
    observation_dim = env.observation_spec["observation"].shape[-1]
    action_spec = env.action_spec_unbatched
    action_dim = action_spec.shape[-1]

    # the networks: a tanh-squashed deterministic actor and a Q-network (TorchRL's sota TD3)
    activation = ACTIVATIONS[cfg.network.activation]
    actor = TensorDictSequential(
        TensorDictModule(
            MLP(in_features=observation_dim, out_features=action_dim, num_cells=list(cfg.network.actor_hidden),
                activation_class=activation),
            in_keys=["observation"],
            out_keys=["param"],
        ),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec),
    )
    qvalue = make_qvalue_network(observation_dim, action_dim, hidden_sizes=cfg.network.value_hidden,
                                 activation=activation)

    # the loss (it trains two resampled copies of qvalue) and two steps: the critic on every update,
    # the actor and the target networks every `policy_update_delay` updates
    algo = cfg.algo
    loss = TD3Loss(
        actor,
        qvalue,
        action_spec=action_spec,
        num_qvalue_nets=2,
        policy_noise=algo.policy_noise,
        noise_clip=algo.noise_clip,
        loss_function=algo.loss_function,
    )
    loss.make_value_estimator(gamma=algo.gamma)
    weight_decay = cfg.optim.weight_decay
    loss_steps = {
        "td3_critic": LossStep(
            _TD3Term(loss, "value"),
            make_adam([(loss.qvalue_network_params, cfg.optim.value_lr)], weight_decay=weight_decay),
            grad_clip=cfg.optim.grad_clip,
        ),
        "td3_actor": LossStep(
            _TD3Term(loss, "actor"),
            make_adam([(loss.actor_network_params, cfg.optim.actor_lr)], weight_decay=weight_decay),
            grad_clip=cfg.optim.grad_clip,
            target_updater=SoftUpdate(loss, tau=algo.tau),
            every=algo.policy_update_delay,
        ),
    }
    # exploration: constant Gaussian noise on the action (std as a fraction of the half-range), clamped into
    # the bounds (a seed batch runs it under vmap)
    noise = ClampedGaussianNoise(action_spec, sigma_init=1.0, sigma_end=1.0, std=algo.std)
    value = PolicyStateValue(actor, loss.qvalue_network, qvalue_params=loss.qvalue_network_params)
    agent = Agent(
        actor=actor,
        value=value,
        policy=TensorDictSequential(actor, noise),
        loss_steps=loss_steps,
        agent_steps=tuple(loss_steps),
        modules={"actor": actor, "td3": loss},
        transferable=("actor", "td3"),
    )
    # MBAE, when on, runs after the noise
    return with_q_value_mbae(cfg, agent, loss, observation_dim=observation_dim, action_spec=action_spec)
