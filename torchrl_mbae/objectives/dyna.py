"""The DYNA value update on world-model samples."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.objectives.common import LossModule

from torchrl_mbae.objectives.dynamics import check_reduction, run_with_params, squared_error

__all__ = ["DynaValueLoss"]


class DynaValueLoss(LossModule):
    r"""Conditions the value function on the world model's next-state distribution.

    For each transition ``(s, a, s')`` the world model draws ``ŝ' = G(s, a, η)``
    and the loss is

    .. math::

        L = \big(V_{target}(s') - V(ŝ')\big)^2,

    averaged over the value's dimensions and reduced over the batch. Transitions
    whose ``s'`` is terminal are left out (when the batch has the ``terminated``
    key): the value of a terminal state is never trained by TD(0), so it is no
    target for anything. The model
    samples are drawn without gradient and the target comes from the target
    parameters, so only the value network's parameters get gradient. The
    target parameters are created with ``create_target_params=True``; update
    them with :class:`~torchrl.objectives.SoftUpdate` or
    :class:`~torchrl.objectives.HardUpdate` on this loss.

    The value network reads its ``in_keys[0]`` (both ``s'`` and ``ŝ'`` are put
    there, on scratch tensordicts) and writes its ``out_keys[0]``, as in
    :class:`~torchrl_mbae.modules.MBAEExploration`.

    Args:
        value_network (TensorDictModuleBase): the state-value network ``V``.
        world_model (TensorDictModuleBase): reads the transition's observation
            and action (its ``in_keys``) and writes ``ŝ'`` under ``out_keys[0]``,
            e.g. a :class:`~torchrl_mbae.modules.ConditionalGANGenerator`. It is
            used as given (train or eval mode), never trained by this loss.

    Keyword Args:
        reduction (str): ``"mean"``, ``"sum"`` or ``"none"``. Defaults to ``"mean"``.

    Returns (from :meth:`forward`):
        a TensorDict with ``"loss_dyna"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.modules import MLP, ValueOperator
        >>> from torchrl.objectives import SoftUpdate
        >>> from torchrl_mbae.modules import ConditionalGANGenerator, DenseNetMLP
        >>> from torchrl_mbae.objectives import DynaValueLoss
        >>> value = ValueOperator(MLP(in_features=4, out_features=1, num_cells=[16]),
        ...                       in_keys=["observation"])
        >>> generator = ConditionalGANGenerator(DenseNetMLP(4 + 2 + 3, 4), noise_dim=3)
        >>> loss = DynaValueLoss(value, generator)
        >>> updater = SoftUpdate(loss, eps=0.99)
        >>> data = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2),
        ...                    ("next", "observation"): torch.randn(8, 4)}, [8])
        >>> loss(data)["loss_dyna"].backward()
        >>> updater.step()
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (set with :meth:`set_keys`).

        Attributes:
            next_observation (NestedKey): the real next observation ``s'``.
                Defaults to ``("next", "observation")``.
            terminated (NestedKey): whether ``s'`` is terminal; rows where it
                is True are left out. Defaults to ``("next", "terminated")``.
        """

        next_observation: NestedKey = ("next", "observation")
        terminated: NestedKey = ("next", "terminated")

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_dyna"]

    value_network: TensorDictModuleBase
    value_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(
        self,
        value_network: TensorDictModuleBase,
        world_model: TensorDictModuleBase,
        *,
        reduction: str = "mean",
    ) -> None:
        super().__init__()
        self.convert_to_functional(
            value_network, "value_network", create_target_params=True
        )
        # Held, not registered: the world model is trained elsewhere, so its
        # parameters stay out of this loss's parameters() and state_dict().
        self.__dict__["world_model"] = world_model
        self.reduction = check_reduction(reduction)

    @property
    def in_keys(self) -> list[NestedKey]:
        return [*self.world_model.in_keys, self.tensor_keys.next_observation]

    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        with torch.no_grad():
            model_next = self.world_model(tensordict.select(*self.world_model.in_keys))
            model_next = model_next.get(self.world_model.out_keys[0])
        value_key = self.value_network.in_keys[0]
        batch_size = tensordict.batch_size
        target = run_with_params(
            self.value_network,
            self.target_value_network_params,
            TensorDict({value_key: tensordict.get(self.tensor_keys.next_observation)}, batch_size),
        )
        prediction = run_with_params(
            self.value_network,
            self.value_network_params,
            TensorDict({value_key: model_next}, batch_size),
        )
        error = squared_error(prediction, target.detach(), tensordict.batch_dims)
        terminated = tensordict.get(self.tensor_keys.terminated, None)
        mask = None if terminated is None else ~terminated.reshape(error.shape)
        return TensorDict({"loss_dyna": self._reduce_loss(error, tensordict, mask=mask)})
