"""The MSE loss of a deterministic dynamics (world) model, and the helpers the model losses share."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch, TensorDictModuleBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives.common import LossModule

__all__ = [
    "WorldModelLoss",
    "check_reduction",
    "prediction_error",
    "run_with_params",
    "squared_error",
]

_REDUCTIONS = ("mean", "sum", "none")


def check_reduction(reduction: str) -> str:
    """Returns ``reduction`` if it is one of ``"mean"``, ``"sum"``, ``"none"``; raises otherwise.

    Examples:
        >>> from torchrl_mbae.objectives import check_reduction
        >>> check_reduction("sum")
        'sum'
    """
    if reduction not in _REDUCTIONS:
        raise ValueError(f"reduction must be one of {_REDUCTIONS}, got {reduction!r}.")
    return reduction


def run_with_params(
    network: TensorDictModuleBase,
    params: TensorDictParams | TensorDict,
    tensordict: TensorDictBase,
) -> torch.Tensor:
    """Runs ``network`` with ``params`` on its inputs selected from ``tensordict``.

    Only ``network.in_keys`` are read and ``tensordict`` is left unchanged: the
    network writes into a selected copy. Returns the network's ``out_keys[0]``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl_mbae.objectives import run_with_params
        >>> net = TensorDictModule(torch.nn.Linear(2, 1), in_keys=["x"], out_keys=["y"])
        >>> params = TensorDict.from_module(net).detach().zero_()
        >>> data = TensorDict({"x": torch.ones(3, 2)}, [3])
        >>> run_with_params(net, params, data).squeeze(-1), "y" in data.keys()
        (tensor([0., 0., 0.]), False)
    """
    inputs = tensordict.select(*network.in_keys)
    with params.to_module(network, preserve_module_state=False):
        return network(inputs).get(network.out_keys[0])


def squared_error(
    prediction: torch.Tensor, target: torch.Tensor, batch_dims: int
) -> torch.Tensor:
    """The squared error averaged over the event dimensions: one value per sample.

    Args:
        prediction (Tensor): shape ``[*batch, *event]``.
        target (Tensor): the same shape as ``prediction``; no broadcasting, so
            a ``[B]`` reward against a ``[B, 1]`` prediction is an error.
        batch_dims (int): how many leading dimensions are batch dimensions.

    Examples:
        >>> import torch
        >>> from torchrl_mbae.objectives import squared_error
        >>> squared_error(torch.tensor([[1.0, 3.0]]), torch.zeros(1, 2), batch_dims=1)
        tensor([5.])
    """
    if prediction.shape != target.shape:
        raise ValueError(
            f"The prediction has shape {tuple(prediction.shape)} but its target has "
            f"shape {tuple(target.shape)}; they must match."
        )
    return (prediction - target).pow(2).reshape(*prediction.shape[:batch_dims], -1).mean(-1)


def prediction_error(
    network: TensorDictModuleBase,
    params: TensorDictParams | TensorDict,
    tensordict: TensorDictBase,
    target_key: NestedKey,
) -> torch.Tensor:
    """The per-sample :func:`squared_error` of ``network``'s prediction against ``tensordict[target_key]``.

    The prediction comes from :func:`run_with_params`, so ``tensordict`` is left unchanged.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl_mbae.objectives import prediction_error
        >>> net = TensorDictModule(torch.nn.Linear(2, 1), in_keys=["x"], out_keys=["y"])
        >>> params = TensorDict.from_module(net).detach().zero_()
        >>> data = TensorDict({"x": torch.ones(3, 2), "target": torch.full((3, 1), 2.0)}, [3])
        >>> prediction_error(net, params, data, "target")
        tensor([4., 4., 4.])
    """
    prediction = run_with_params(network, params, tensordict)
    return squared_error(prediction, tensordict.get(target_key), tensordict.batch_dims)


class WorldModelLoss(LossModule):
    """MSE between a dynamics model's prediction and the real next observation.

    The model runs on a selection of its ``in_keys``, so its prediction is not
    written into the input tensordict. The target is the next observation,
    read under ``"next"`` as in every loss of this package (``("next",
    tensor_keys.observation)``). The loss per sample is the squared error
    averaged over the observation's dimensions; ``reduction`` then reduces over
    the batch (masked entries, see :attr:`loss_mask_key`, are left out).

    Args:
        world_model (TensorDictModuleBase): e.g. a
            :class:`~torchrl_mbae.modules.DeterministicDynamicsModel`; its
            ``out_keys[0]`` is the prediction.

    Keyword Args:
        reduction (str): ``"mean"``, ``"sum"`` or ``"none"`` (one value per
            sample). Defaults to ``"mean"``.

    Returns (from :meth:`forward`):
        a TensorDict with ``"loss_world_model"``. Called with keyword tensors
        instead (``observation=..., action=..., next_observation=...``), it
        returns the tensor itself.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import DeterministicDynamicsModel, DenseNetMLP
        >>> from torchrl_mbae.objectives import WorldModelLoss
        >>> loss = WorldModelLoss(DeterministicDynamicsModel(DenseNetMLP(4 + 2, 4)))
        >>> data = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2),
        ...                    ("next", "observation"): torch.randn(8, 4)}, [8])
        >>> loss(data)["loss_world_model"].backward()
        >>> sorted(loss.in_keys, key=str)
        [('next', 'observation'), 'action', 'observation']
        >>> loss(observation=torch.zeros(2, 4), action=torch.zeros(2, 2),
        ...      next_observation=torch.zeros(2, 4)).shape
        torch.Size([])
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (set with :meth:`set_keys`).

        Attributes:
            observation (NestedKey): the observation, read under ``"next"``:
                the real next observation is the target. Defaults to
                ``"observation"``.
        """

        observation: NestedKey = "observation"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_world_model"]

    world_model: TensorDictModuleBase
    world_model_params: TensorDictParams

    def __init__(
        self, world_model: TensorDictModuleBase, *, reduction: str = "mean"
    ) -> None:
        super().__init__()
        self.convert_to_functional(world_model, "world_model")
        self.reduction = check_reduction(reduction)

    @property
    def in_keys(self) -> list[NestedKey]:
        return [*self.world_model.in_keys, unravel_key(("next", self.tensor_keys.observation))]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """The world-model loss on a batch of transitions."""
        error = prediction_error(
            self.world_model,
            self.world_model_params,
            tensordict,
            unravel_key(("next", self.tensor_keys.observation)),
        )
        return TensorDict({"loss_world_model": self._reduce_loss(error, tensordict)})
