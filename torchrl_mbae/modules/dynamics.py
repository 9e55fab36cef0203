"""The deterministic dynamics (world) model f(s, a)."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torch import nn

__all__ = ["DeterministicDynamicsModel"]


class DeterministicDynamicsModel(TensorDictModuleBase):
    """A deterministic transition model that predicts ``s' = s + delta_scale * network(s, a)``.

    The network predicts the change of the observation, as the MBAE paper does;
    observations are expected to be normalised already (the pipeline normalises
    them), so the change is in normalised units.

    The prediction is written under its own key, ``"predicted_next_observation"``
    by default, rather than ``("next", "observation")``: running the model on a
    batch of real transitions must not overwrite the real next observations it
    is trained on and compared with. Every loss and :class:`MBAEExploration`
    reads the prediction from ``out_keys[0]``, so any key works.

    Args:
        network (nn.Module): maps ``(observation, action)`` to the observation
            change, e.g. a :class:`~torchrl_mbae.modules.DenseNetMLP` or a
            :class:`torchrl.modules.MLP`, which both concatenate their inputs.

    Keyword Args:
        observation_key (NestedKey): where the observation is read. Defaults to
            ``"observation"``.
        action_key (NestedKey): where the action is read. Defaults to ``"action"``.
        out_key (NestedKey): where the predicted next observation is written.
            Defaults to ``"predicted_next_observation"``.
        delta_scale (float): multiplies the network output before it is added to
            the observation. Defaults to ``1.0``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import DeterministicDynamicsModel, DenseNetMLP
        >>> model = DeterministicDynamicsModel(DenseNetMLP(4 + 2, 4, num_cells=(16, 16)))
        >>> td = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2)}, [8])
        >>> model(td)["predicted_next_observation"].shape
        torch.Size([8, 4])
    """

    def __init__(
        self,
        network: nn.Module,
        *,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        out_key: NestedKey = "predicted_next_observation",
        delta_scale: float = 1.0,
    ) -> None:
        self.observation_key = observation_key
        self.action_key = action_key
        self.in_keys = [observation_key, action_key]
        self.out_keys = [out_key]
        super().__init__()
        self.network = network
        self.delta_scale = delta_scale

    def _network_inputs(
        self, observation: torch.Tensor, action: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        return observation, action

    def predict(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The predicted next observation, from tensors (what :meth:`forward` writes)."""
        change = self.network(*self._network_inputs(observation, action))
        return observation + self.delta_scale * change

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        observation = tensordict.get(self.observation_key)
        action = tensordict.get(self.action_key)
        tensordict.set(self.out_keys[0], self.predict(observation, action))
        return tensordict
