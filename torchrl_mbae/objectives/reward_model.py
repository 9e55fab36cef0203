"""The MSE loss of a reward model R(s, a)."""
from __future__ import annotations

from dataclasses import dataclass

from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch, TensorDictModuleBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives.common import LossModule

from torchrl_mbae.objectives.world_model import check_reduction, prediction_error

__all__ = ["RewardModelLoss"]


class RewardModelLoss(LossModule):
    """MSE between a reward model's prediction and the real reward.

    The model runs on a selection of its ``in_keys``, so its prediction is not
    written into the input tensordict. The reward is read under ``"next"``, as
    TorchRL stores it (``("next", tensor_keys.reward)``). The prediction and the
    reward must have the same shape (``[*batch, 1]``).

    Args:
        reward_model (TensorDictModuleBase): e.g. a
            :class:`~torchrl_mbae.modules.RewardModel`; its ``out_keys[0]`` is
            the prediction.

    Keyword Args:
        reduction (str): ``"mean"``, ``"sum"`` or ``"none"`` (one value per
            sample). Defaults to ``"mean"``.

    Returns (from :meth:`forward`):
        a TensorDict with ``"loss_reward_model"``. Called with keyword tensors
        instead (``observation=..., action=..., next_reward=...``), it returns
        the tensor itself.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import DenseNetMLP, RewardModel
        >>> from torchrl_mbae.objectives import RewardModelLoss
        >>> loss = RewardModelLoss(RewardModel(DenseNetMLP(4 + 2, 1)))
        >>> data = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2),
        ...                    ("next", "reward"): torch.randn(8, 1)}, [8])
        >>> loss(data)["loss_reward_model"].backward()
        >>> loss.in_keys
        ['observation', 'action', ('next', 'reward')]
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (set with :meth:`set_keys`).

        Attributes:
            reward (NestedKey): the real reward, the target, read under
                ``"next"``. Defaults to ``"reward"``.
        """

        reward: NestedKey = "reward"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_reward_model"]

    reward_model: TensorDictModuleBase
    reward_model_params: TensorDictParams
    target_reward_model_params: TensorDictParams

    def __init__(
        self, reward_model: TensorDictModuleBase, *, reduction: str = "mean"
    ) -> None:
        super().__init__()
        self.convert_to_functional(reward_model, "reward_model")
        self.reduction = check_reduction(reduction)

    @property
    def in_keys(self) -> list[NestedKey]:
        return [*self.reward_model.in_keys, unravel_key(("next", self.tensor_keys.reward))]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """The reward-model loss on a batch of transitions."""
        error = prediction_error(
            self.reward_model,
            self.reward_model_params,
            tensordict,
            unravel_key(("next", self.tensor_keys.reward)),
        )
        return TensorDict({"loss_reward_model": self._reduce_loss(error, tensordict)})
