"""The Gaussian policy used by CACLA (and by any TorchRL algorithm that takes a ProbabilisticActor)."""
from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torch import nn
from torchrl.data import Bounded, TensorSpec
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, ProbabilisticActor

from torchrl_mbae.choices import MEAN_OUTPUTS
from torchrl_mbae.modules.vmappable_distributions import VmappableIndependentNormal

__all__ = ["ClampedActor", "GaussianHead", "make_gaussian_actor"]


class GaussianHead(nn.Module):
    """Maps a network's output to the ``(loc, scale)`` of a Gaussian over a (possibly bounded) action.

    With bounds, ``loc = center + half_range * tanh(x)`` stays inside them and ``scale`` is
    ``std * half_range``, so ``std`` is a fraction of the action range whatever the units. Without
    bounds, ``loc = x`` and ``scale = std``.

    ``mean_output="linear"`` drops the ``tanh``: ``loc = center + half_range * x``, the reference
    code's linear last policy layer. The mean can then leave the bounds; the actor built by
    :func:`make_gaussian_actor` clips the action it executes into them, and a loss that pulls
    ``loc`` towards executed actions still has a gradient there (a ``tanh`` saturates).

    Args:
        action_dim (int): number of action dimensions.

    Keyword Args:
        low, high (torch.Tensor, optional): the action bounds; both or neither.
        std (float): the initial standard deviation, relative to the half range. Defaults to 0.2.
        learn_std (bool): learn a state-independent std (a parameter) instead of keeping it fixed
            (a buffer). Defaults to ``False``, the fixed std of the paper's CACLA.
        mean_output (str): ``"tanh"`` squashes the mean into the bounds, ``"linear"`` does not
            (see above; the same without bounds). Defaults to ``"tanh"``.

    Examples:
        >>> import torch
        >>> head = GaussianHead(2, low=-torch.ones(2), high=torch.ones(2), std=0.1)
        >>> loc, scale = head(torch.zeros(3, 2))
        >>> loc.abs().max().item(), [round(s, 6) for s in scale[0].tolist()]
        (0.0, [0.1, 0.1])
        >>> linear = GaussianHead(1, low=torch.zeros(1), high=2 * torch.ones(1), mean_output="linear")
        >>> linear(torch.tensor([[3.0]]))[0]  # center 1 + half range 1 * 3
        tensor([[4.]])
    """

    def __init__(
        self,
        action_dim: int,
        *,
        low: torch.Tensor | None = None,
        high: torch.Tensor | None = None,
        std: float = 0.2,
        learn_std: bool = False,
        mean_output: str = "tanh",
    ) -> None:
        super().__init__()
        if mean_output not in MEAN_OUTPUTS:
            raise ValueError(f"mean_output={mean_output!r}: must be one of {', '.join(MEAN_OUTPUTS)}")
        if not std > 0:
            raise ValueError(f"std={std!r}: must be positive")
        if (low is None) != (high is None):
            raise ValueError("low and high must be given together")
        self.bounded = low is not None
        self.squash = mean_output == "tanh"
        if self.bounded:
            low = torch.as_tensor(low, dtype=torch.float32).expand(action_dim)
            high = torch.as_tensor(high, dtype=torch.float32).expand(action_dim)
            if not (high > low).all():
                raise ValueError(f"action bounds low={low.tolist()} high={high.tolist()}: need high > low")
            center, half_range = (high + low) / 2, (high - low) / 2
        else:
            center, half_range = torch.zeros(action_dim), torch.ones(action_dim)
        self.register_buffer("center", center)
        self.register_buffer("half_range", half_range)
        log_std = torch.full((action_dim,), math.log(std))
        if learn_std:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if not self.bounded:
            loc = x
        else:
            loc = self.center + self.half_range * (torch.tanh(x) if self.squash else x)
        scale = (self.half_range * self.log_std.exp()).expand_as(loc)
        return loc, scale


class ClampedActor(ProbabilisticActor):
    """A :class:`~torchrl.modules.ProbabilisticActor` whose action is clamped into its bounded spec.

    This is ``safe=True``'s projection (the same values: a clamp leaves an action inside the bounds
    as it is) without its test of the bounds first, a data-dependent branch that :func:`torch.vmap`
    cannot run; a seed batch runs the actor under vmap. It takes ``ProbabilisticActor``'s arguments
    but ``safe``, and its ``spec`` must be bounded.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.data import Bounded
        >>> from torchrl.modules import IndependentNormal
        >>> net = TensorDictModule(lambda x: (x, torch.ones_like(x)), in_keys=["observation"], out_keys=["loc", "scale"])
        >>> actor = ClampedActor(net, in_keys=["loc", "scale"], spec=Bounded(-1.0, 1.0, shape=(2,)),
        ...                      distribution_class=IndependentNormal)
        >>> actor(TensorDict(observation=torch.full((4, 2), 5.0), batch_size=[4]))["action"].max().item()
        1.0
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs, safe=False)
        # the sample's key (the entries before it are the distribution's parameters)
        self._action_key = self.module[-1].out_keys[0]
        spec = self.spec[self._action_key]
        if not isinstance(spec, Bounded):
            raise TypeError(f"ClampedActor clamps into a Bounded spec, got {type(spec).__name__}")

    def forward(self, tensordict: TensorDictBase, *args, **kwargs) -> TensorDictBase:
        tensordict = super().forward(tensordict, *args, **kwargs)
        space = self.spec[self._action_key].space
        tensordict.set(self._action_key, tensordict.get(self._action_key).clamp(space.low, space.high))
        return tensordict


def make_gaussian_actor(
    observation_dim: int,
    action_spec: TensorSpec,
    *,
    hidden_sizes: Sequence[int] = (128, 64),
    activation: type[nn.Module] = nn.ReLU,
    std: float = 0.2,
    learn_std: bool = False,
    mean_output: str = "tanh",
    in_keys: Sequence[NestedKey] = ("observation",),
    loc_key: NestedKey = "loc",
    scale_key: NestedKey = "scale",
    action_key: NestedKey = "action",
    return_log_prob: bool = False,
) -> ProbabilisticActor:
    """Builds a Gaussian policy: an MLP writing ``loc`` and ``scale``, and ``action`` drawn from them.

    ``action`` is a Gaussian sample under ``ExplorationType.RANDOM`` and ``loc`` under
    ``DETERMINISTIC``. Samples outside a bounded spec are projected back into it.

    Args:
        observation_dim (int): size of the (concatenated) inputs.
        action_spec (TensorSpec): the env's action spec; its last dimension is the action size.

    Keyword Args:
        hidden_sizes (sequence of int): hidden layer widths. Defaults to ``(128, 64)``.
        activation (type): activation class. Defaults to ``nn.ReLU``.
        std (float): standard deviation relative to the action half range. Defaults to 0.2.
        learn_std (bool): learn a state-independent std. Defaults to ``False``.
        mean_output (str): ``"tanh"`` or ``"linear"`` (see :class:`GaussianHead`). Defaults to
            ``"tanh"``.
        in_keys, loc_key, scale_key, action_key: the tensordict keys.
        return_log_prob (bool): also write the sample's log-probability (for PPO-style losses).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl.envs.utils import ExplorationType, set_exploration_type
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> actor = make_gaussian_actor(3, spec, hidden_sizes=(16,))
        >>> td = actor(TensorDict(observation=torch.randn(5, 3), batch_size=[5]))
        >>> sorted(td.keys())
        ['action', 'loc', 'observation', 'scale']
        >>> with set_exploration_type(ExplorationType.DETERMINISTIC):
        ...     td = actor(td)
        >>> bool((td["action"] == td["loc"]).all())
        True
    """
    action_dim = action_spec.shape[-1]
    bounded = isinstance(action_spec, Bounded)
    head = GaussianHead(
        action_dim,
        low=action_spec.space.low if bounded else None,
        high=action_spec.space.high if bounded else None,
        std=std,
        learn_std=learn_std,
        mean_output=mean_output,
    )
    network = nn.Sequential(
        MLP(
            in_features=observation_dim,
            out_features=action_dim,
            num_cells=list(hidden_sizes),
            activation_class=activation,
        ),
        head,
    )
    # a bounded action is clamped into the bounds
    actor_class = ClampedActor if bounded else ProbabilisticActor
    return actor_class(
        TensorDictModule(network, in_keys=list(in_keys), out_keys=[loc_key, scale_key]),
        in_keys={"loc": loc_key, "scale": scale_key},
        out_keys=[action_key],
        spec=action_spec,
        distribution_class=VmappableIndependentNormal,
        default_interaction_type=ExplorationType.RANDOM,
        return_log_prob=return_log_prob,
    )
