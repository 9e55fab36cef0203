"""The DYNA value update on world-model samples."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch, TensorDictModuleBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives.common import LossModule

from torchrl_mbae.modules.held import Held
from torchrl_mbae.objectives.world_model import check_reduction, run_with_params, squared_error

__all__ = ["DynaValueLoss"]


class DynaValueLoss(LossModule):
    r"""Conditions the value function on the world model's next-state distribution.

    For each transition ``(s, a, s')`` the world model draws ``ŝ' = G(s, a, η)``
    and the loss is

    .. math::

        L = \big(V_{target}(s') - V(ŝ')\big)^2,

    averaged over the value's dimensions and reduced over the batch. Transitions
    whose ``s'`` is terminal are left out (when the batch has the
    ``("next", "terminated")`` entry): the value of a terminal state is never
    trained by TD(0), so it is no target for anything. The model samples are
    drawn without gradient and the target comes from target parameters, so only
    the value network's parameters get gradient.

    Which target: one critic has one target. Beside a critic trained by
    :class:`~torchrl_mbae.objectives.CACLALoss`, pass that loss's
    ``target_value_network_params``: ``V_target`` is then the critic's own
    target net, updated on CACLA's schedule by CACLA's updater, as in the
    reference code, and this loss has no target of its own (no updater is
    attached to it). Without them, for a critic trained by DYNA alone, the loss
    creates its own target copy; update it with
    :class:`~torchrl.objectives.SoftUpdate` or
    :class:`~torchrl.objectives.HardUpdate` on this loss.

    The loss holds the value network's own parameters (the same tensors as the
    critic's), so an optimiser over ``value_network_params`` has its own state
    and learning rate, as the reference's DYNA Adam did.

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
        target_value_network_params (TensorDictBase, optional): the target
            parameters of ``value_network`` held by the loss that trains the
            critic, e.g. ``CACLALoss.target_value_network_params``. Defaults to
            ``None``: a target copy of this loss's own.
        reduction (str): ``"mean"``, ``"sum"`` or ``"none"``. With ``"none"``
            the terminal transitions are dropped, as TorchRL's
            ``_reduce_loss`` does for a mask, so that the mean of the values is
            the ``"mean"`` reduction. Defaults to ``"mean"``.

    Returns (from :meth:`forward`):
        a TensorDict with ``"loss_dyna"``. Called with keyword tensors instead
        (``observation=..., action=..., next_observation=...``), it returns the
        tensor itself.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl.objectives import SoftUpdate
        >>> from torchrl_mbae.modules import ConditionalGANGenerator, DenseNetMLP
        >>> from torchrl_mbae.modules.actor import make_gaussian_actor
        >>> from torchrl_mbae.modules.value import make_value_network
        >>> from torchrl_mbae.objectives import CACLALoss, DynaValueLoss
        >>> value = make_value_network(4, hidden_sizes=(16,))
        >>> cacla = CACLALoss(make_gaussian_actor(4, Bounded(-1.0, 1.0, shape=(2,))), value)
        >>> updater = SoftUpdate(cacla, eps=0.99)  # steps the critic's one target
        >>> generator = ConditionalGANGenerator(DenseNetMLP(4 + 2 + 3, 4), noise_dim=3)
        >>> dyna = DynaValueLoss(value, generator,
        ...                      target_value_network_params=cacla.target_value_network_params)
        >>> dyna_optimizer = torch.optim.Adam(dyna.value_network_params.values(True, True), lr=1e-4)
        >>> data = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2),
        ...                    ("next", "observation"): torch.randn(8, 4)}, [8])
        >>> dyna(data)["loss_dyna"].backward()
        >>> dyna_optimizer.step()
        >>> dyna.target_value_network_params is cacla.target_value_network_params
        True
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (set with :meth:`set_keys`).

        Attributes:
            observation (NestedKey): the observation, read under ``"next"``:
                the real next observation ``s'``. Defaults to ``"observation"``.
            terminated (NestedKey): whether ``s'`` is terminal, read under
                ``"next"``; rows where it is True are left out. Defaults to
                ``"terminated"``.
        """

        observation: NestedKey = "observation"
        terminated: NestedKey = "terminated"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = ["loss_dyna"]

    value_network: TensorDictModuleBase
    value_network_params: TensorDictParams
    # LossModule reads the annotations of the parameters it makes (the property below returns them)
    target_value_network_params: TensorDictBase

    def __init__(
        self,
        value_network: TensorDictModuleBase,
        world_model: TensorDictModuleBase,
        *,
        target_value_network_params: TensorDictBase | None = None,
        reduction: str = "mean",
    ) -> None:
        super().__init__()
        shares_target = target_value_network_params is not None
        self.convert_to_functional(
            value_network, "value_network", create_target_params=not shares_target
        )
        if shares_target:
            own = set(self.value_network_params.keys(True, True))
            given = set(target_value_network_params.keys(True, True))
            if own != given:
                raise ValueError(
                    "target_value_network_params must hold the value network's parameters: "
                    f"{sorted(given ^ own, key=str)} are in one and not the other."
                )
        # held, not registered: a shared target belongs to the critic's loss, which checkpoints it and whose
        # updater steps it; the world model is trained elsewhere, so its parameters stay out of this loss's
        # parameters() and state_dict()
        self._shared_target = Held(target_value_network_params) if shares_target else None
        self._world_model = Held(world_model)
        self.reduction = check_reduction(reduction)

    @property
    def world_model(self) -> TensorDictModuleBase:
        return self._world_model.value

    @property
    def target_value_network_params(self) -> TensorDictBase:
        if self._shared_target is not None:
            return self._shared_target.value
        # this loss's own target, which LossModule keeps
        return LossModule.__getattr__(self, "target_value_network_params")

    @property
    def in_keys(self) -> list[NestedKey]:
        return [
            *self.world_model.in_keys,
            unravel_key(("next", self.tensor_keys.observation)),
            unravel_key(("next", self.tensor_keys.terminated)),
        ]

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """The DYNA value loss on a batch of real transitions."""
        with torch.no_grad():
            model_next = self.world_model(tensordict.select(*self.world_model.in_keys))
            model_next = model_next.get(self.world_model.out_keys[0])
        value_key = self.value_network.in_keys[0]
        batch_size = tensordict.batch_size
        next_observation = tensordict.get(unravel_key(("next", self.tensor_keys.observation)))
        target = run_with_params(
            self.value_network,
            self.target_value_network_params,
            TensorDict({value_key: next_observation}, batch_size),
        )
        prediction = run_with_params(
            self.value_network,
            self.value_network_params,
            TensorDict({value_key: model_next}, batch_size),
        )
        error = squared_error(prediction, target.detach(), tensordict.batch_dims)
        terminated = tensordict.get(unravel_key(("next", self.tensor_keys.terminated)), None)
        mask = None if terminated is None else ~terminated.reshape(error.shape)
        return TensorDict({"loss_dyna": self._reduce_loss(error, tensordict, mask=mask)})
