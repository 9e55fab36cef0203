"""Small factories the learners' builders share: activations, optimisers, target updaters, DenseNets, the replay."""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer, TensorSpec
from torchrl.envs import Transform
from torchrl.objectives import HardUpdate, LossModule, SoftUpdate
from torchrl.objectives.utils import TargetNetUpdater

from torchrl_mbae.modules import DenseNetMLP, TemperatureGateModule, TemperatureSchedule
from torchrl_mbae.transforms import RunningRewardScaling, reward_scaling_from_bounds
from torchrl_mbae.pipeline.loss_step import trainable_parameters
from torchrl_mbae.pipeline.seed_sampler import SeedColumnSampler

__all__ = [
    "ACTIVATIONS",
    "make_temperature_schedule",
    "make_adam",
    "make_target_updater",
    "make_densenet",
    "make_exploration_gate",
    "make_replay_buffer",
    "make_reward_scaling",
]

# the classes of the activations in torchrl_mbae.choices.ACTIVATIONS
ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
    "leaky_relu": nn.LeakyReLU,
}


def make_adam(
    groups: Iterable[tuple[TensorDictBase | nn.Module, float]], *, weight_decay: float = 0.0
) -> torch.optim.Adam:
    """One Adam optimiser with a parameter group (and learning rate) per module or ``*_params`` tensordict.

    Examples:
        >>> actor, value = nn.Linear(2, 2), nn.Linear(2, 1)
        >>> optimizer = make_adam([(actor, 1e-4), (value, 1e-3)])
        >>> [group["lr"] for group in optimizer.param_groups]
        [0.0001, 0.001]
    """
    # foreach: the same numbers as PyTorch's CPU default (a loop over the tensors), in fewer kernel calls
    return torch.optim.Adam(
        [{"params": trainable_parameters(params), "lr": lr} for params, lr in groups], weight_decay=weight_decay,
        foreach=True,
    )


def make_target_updater(algo_cfg: DictConfig, loss: LossModule) -> TargetNetUpdater:
    """``HardUpdate`` every ``algo.target_update_interval`` updates, or ``SoftUpdate`` with ``algo.tau``."""
    if algo_cfg.target_update == "hard":
        return HardUpdate(loss, value_network_update_interval=algo_cfg.target_update_interval)
    return SoftUpdate(loss, tau=algo_cfg.tau)


def make_densenet(
    in_features: int, out_features: int, *, hidden: Sequence[int], activation: str, dropout: float
) -> DenseNetMLP:
    """The world models' network, with the activation named in the config.

    Examples:
        >>> make_densenet(4, 2, hidden=[8, 8], activation="tanh", dropout=0.1)(torch.zeros(3, 4)).shape
        torch.Size([3, 2])
    """
    return DenseNetMLP(
        in_features, out_features, num_cells=tuple(hidden), activation_class=ACTIVATIONS[activation], dropout=dropout
    )


def make_temperature_schedule(cfg: DictConfig) -> TemperatureSchedule:
    """The exploration temperature τ of the ``exploration`` section, which the gate and MBAE's
    ``mbae.schedule=temperature`` share.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> make_temperature_schedule(compose_config([]))  # the particle world's reference settings
        TemperatureSchedule(log, annealing_num_steps=500000, exponent=3.0, minimum=0.35)
    """
    explore = cfg.exploration
    return TemperatureSchedule(
        explore.schedule,
        annealing_num_steps=explore.annealing_num_steps or cfg.collector.total_frames,
        exponent=explore.temperature_exponent,
        initial=explore.initial_temperature,
        round_frames=explore.round_frames,
        minimum=explore.temperature_min,
    )


def make_exploration_gate(
    cfg: DictConfig, action_spec: TensorSpec, schedule: TemperatureSchedule
) -> TemperatureGateModule | None:
    """The ``exploration.gate=temperature`` module that explores with probability τ of ``schedule``, else ``None``."""
    if cfg.exploration.gate == "always":
        return None
    return TemperatureGateModule(spec=action_spec, schedule=schedule)


def make_reward_scaling(cfg: DictConfig) -> Transform | None:
    """The replay buffer's reward transform: running bounds with ``replay_buffer.running_reward_bounds``, the fixed
    ``replay_buffer.reward_bounds`` without, else ``None``.

    Examples:
        >>> import torch
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> cfg = compose_config(["replay_buffer.reward_bounds=[-5,5]", "replay_buffer.reward_discount_scale=true",
        ...                       "algo.gamma=0.8"])
        >>> make_reward_scaling(cfg)._apply_transform(torch.tensor([-5.0]))
        tensor([-0.2000])
        >>> make_reward_scaling(compose_config(["replay_buffer.running_reward_bounds=true", "num_seeds=3"])).num_seeds
        3
    """
    replay = cfg.replay_buffer
    discount = cfg.algo.gamma if replay.reward_discount_scale else None
    if replay.running_reward_bounds:
        return RunningRewardScaling(num_seeds=cfg.num_seeds, initial_bounds=replay.reward_bounds,
                                    discount_factor=discount)
    if replay.reward_bounds is None:
        return None
    return reward_scaling_from_bounds(*replay.reward_bounds, discount_factor=discount)


def make_replay_buffer(cfg: DictConfig) -> TensorDictReplayBuffer:
    """The trainer's replay buffer: ``replay_buffer.size`` rows on ``device``, read through ``make_reward_scaling``;
    with ``num_seeds > 1``, rows of every seed's transitions, sampled by :class:`SeedColumnSampler`.

    It has no batch size of its own: each update samples the rows its due steps need.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> buffer = make_replay_buffer(compose_config(["replay_buffer.size=100"]))
        >>> buffer._storage.max_size
        100
    """
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(cfg.replay_buffer.size, device=cfg.device),
        # num_seeds > 1: a row holds every seed's transition of one env step, and each seed samples its own
        sampler=SeedColumnSampler(cfg.num_seeds) if cfg.num_seeds > 1 else None,
        # reward_bounds or running_reward_bounds: the learners see scaled rewards; the storage keeps the env's
        transform=make_reward_scaling(cfg),
    )
