"""CACLA: Continuous Actor Critic Learning Automaton (van Hasselt & Wiering, 2007)."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import TensorDictModule
from tensordict.utils import NestedKey
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import (
    _cache_values,
    _reduce,
    dispatch_value_estimator,
    distance_loss,
    ValueEstimators,
)

__all__ = ["CACLALoss"]

_WEIGHTINGS = ("none", "td", "var")


class CACLALoss(LossModule):
    """The CACLA loss.

    The critic ``V`` is regressed on the TD(0) target ``r + γ·V_target(s')`` (masked at termination).
    The actor's mean is moved towards the action that was taken, but only where that action did
    better than expected, i.e. where ``δ = r + γ·V_target(s') − V(s) > 0``:

    - ``weighting="none"``: ``loss_actor`` is the mean, over the samples with ``δ > 0``, of the mean
      squared error between ``loc`` and ``action`` (classic CACLA);
    - ``weighting="td"``: the same, each sample weighted by ``δ`` (the paper's reference code);
    - ``weighting="var"``: CACLA+Var, each sample weighted by ``⌈δ / √var_δ⌉``, the number of updates
      CACLA+Var would make, with ``var_δ`` a running variance of ``δ`` (a buffer, updated in
      training mode with rate ``var_beta`` per sample).

    When no sample has ``δ > 0``, ``loss_actor`` is exactly zero and gives zero gradient.

    Args:
        actor_network (TensorDictModule): the policy; it must write the mean under the ``loc`` key.
        value_network (TensorDictModule): the state-value network, writing the ``value`` key.

    Keyword Args:
        weighting (str): ``"none"``, ``"td"`` or ``"var"``. Defaults to ``"none"``.
        loss_function (str): distance for the critic, ``"l2"``, ``"l1"`` or ``"smooth_l1"``. Defaults to ``"l2"``.
        delay_value (bool): use a target value network for ``V(s')``. Defaults to ``True``; update
            it with :class:`~torchrl.objectives.SoftUpdate` or :class:`~torchrl.objectives.HardUpdate`.
        var_beta (float): per-sample rate of the running variance for ``weighting="var"``. Defaults to 0.001.
        reduction (str): reduction of ``loss_value``, ``"mean"`` or ``"sum"``. Defaults to ``"mean"``.

    The outputs are ``loss_actor``, ``loss_value`` and detached diagnostics: ``positive_td_fraction``
    (the fraction of samples with ``δ > 0``), ``td_error_mean`` (the mean ``δ``) and
    ``value_target_mean``; with ``weighting="var"`` also ``td_error_var``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_mbae.modules.actor import make_gaussian_actor
        >>> from torchrl_mbae.modules.value import make_value_network
        >>> _ = torch.manual_seed(0)
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> actor = make_gaussian_actor(3, spec, hidden_sizes=(16,))
        >>> value = make_value_network(3, hidden_sizes=(16,))
        >>> loss = CACLALoss(actor, value)
        >>> loss.make_value_estimator(gamma=0.9)
        >>> data = TensorDict({
        ...     "observation": torch.randn(8, 3),
        ...     "action": spec.rand((8,)),
        ...     ("next", "observation"): torch.randn(8, 3),
        ...     ("next", "reward"): torch.randn(8, 1),
        ...     ("next", "done"): torch.zeros(8, 1, dtype=torch.bool),
        ...     ("next", "terminated"): torch.zeros(8, 1, dtype=torch.bool),
        ... }, batch_size=[8])
        >>> out = loss(data)
        >>> (out["loss_actor"] + out["loss_value"]).backward()
        >>> sorted(out.keys())
        ['loss_actor', 'loss_value', 'positive_td_fraction', 'td_error_mean', 'value_target_mean']
    """

    @dataclass
    class _AcceptedKeys:
        """The tensordict keys this loss reads, configurable with :meth:`set_keys`.

        Attributes:
            loc (NestedKey): the policy mean written by the actor. Defaults to ``"loc"``.
            action (NestedKey): the action that was taken. Defaults to ``"action"``.
            value (NestedKey): the value written by the value network. Defaults to ``"state_value"``.
            advantage (NestedKey): where the TD error ``δ`` is written. Defaults to ``"advantage"``.
            value_target (NestedKey): where the TD target is written. Defaults to ``"value_target"``.
            reward (NestedKey): the reward, under ``"next"``. Defaults to ``"reward"``.
            done (NestedKey): the done flag, under ``"next"``. Defaults to ``"done"``.
            terminated (NestedKey): the termination flag, under ``"next"``. Defaults to ``"terminated"``.
        """

        loc: NestedKey = "loc"
        action: NestedKey = "action"
        value: NestedKey = "state_value"
        advantage: NestedKey = "advantage"
        value_target: NestedKey = "value_target"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0, ValueEstimators.TD1, ValueEstimators.TDLambda)
    # the allowed ``weighting`` and ``loss_function``; the pipeline's config schema reads them
    WEIGHTINGS = _WEIGHTINGS
    LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")

    actor_network: TensorDictModule
    value_network: TensorDictModule
    actor_network_params: TensorDictParams
    value_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_value_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: TensorDictModule,
        value_network: TensorDictModule,
        *,
        weighting: str = "none",
        loss_function: str = "l2",
        delay_value: bool = True,
        var_beta: float = 0.001,
        reduction: str = "mean",
    ) -> None:
        if weighting not in _WEIGHTINGS:
            raise ValueError(f"weighting={weighting!r}: must be one of {_WEIGHTINGS}")
        if loss_function not in self.LOSS_FUNCTIONS:
            raise ValueError(f"loss_function={loss_function!r}: must be one of {self.LOSS_FUNCTIONS}")
        if reduction not in ("mean", "sum"):
            raise ValueError(f"reduction={reduction!r}: must be one of ('mean', 'sum')")
        if not 0 < var_beta < 1:
            raise ValueError(f"var_beta={var_beta!r}: must be in (0, 1)")
        super().__init__()
        self.delay_value = delay_value
        self.convert_to_functional(actor_network, "actor_network")
        self.convert_to_functional(
            value_network,
            "value_network",
            create_target_params=delay_value,
            compare_against=list(actor_network.parameters()),
        )
        self.weighting = weighting
        self.loss_function = loss_function
        self.reduction = reduction
        self.var_beta = var_beta
        # CACLA+Var starts from var_δ = 1, as in van Hasselt & Wiering
        self.register_buffer("td_error_var", torch.ones(()))

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = {
            self.tensor_keys.action,
            ("next", self.tensor_keys.reward),
            ("next", self.tensor_keys.done),
            ("next", self.tensor_keys.terminated),
            *self.actor_network.in_keys,
            *self.value_network.in_keys,
            *[("next", key) if isinstance(key, str) else ("next", *key) for key in self.value_network.in_keys],
        }
        return sorted(keys, key=str)

    @property
    def out_keys(self) -> list[str]:
        keys = ["loss_actor", "loss_value", "positive_td_fraction", "td_error_mean", "value_target_mean"]
        return keys + ["td_error_var"] if self.weighting == "var" else keys

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if self._value_estimator is not None:
            self._value_estimator.set_keys(
                advantage=self.tensor_keys.advantage,
                value_target=self.tensor_keys.value_target,
                value=self.tensor_keys.value,
                reward=self.tensor_keys.reward,
                done=self.tensor_keys.done,
                terminated=self.tensor_keys.terminated,
            )

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams) -> None:
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is None:
            return
        dispatch_value_estimator(
            self,
            value_type,
            supported=self.SUPPORTED_VALUE_ESTIMATORS,
            tensor_keys={
                "advantage": self.tensor_keys.advantage,
                "value_target": self.tensor_keys.value_target,
                "value": self.tensor_keys.value,
                "reward": self.tensor_keys.reward,
                "done": self.tensor_keys.done,
                "terminated": self.tensor_keys.terminated,
            },
            **hp,
        )

    @property
    @_cache_values
    def _cached_detached_value_params(self) -> TensorDictBase:
        return self.value_network_params.detach()

    @property
    def _value_target_params(self) -> TensorDictBase:
        if self.delay_value:
            return self.target_value_network_params
        return self._cached_detached_value_params

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Computes the CACLA losses on a batch of transitions (for example a replay-buffer sample)."""
        td_error, value_target = self._td_error(tensordict)
        loss_value = self._loss_value(tensordict, value_target)
        loss_actor = self._loss_actor(tensordict, td_error)
        out = {
            "loss_actor": loss_actor,
            "loss_value": loss_value,
            "positive_td_fraction": (td_error > 0).float().mean(),
            "td_error_mean": td_error.mean(),
            "value_target_mean": value_target.mean(),
        }
        if self.weighting == "var":
            out["td_error_var"] = self.td_error_var.clone()
        return TensorDict(out, batch_size=[])

    def _td_error(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """``δ`` and the TD target, without gradient (written by the value estimator on a shallow copy)."""
        td_copy = tensordict.copy()
        with torch.no_grad():
            self.value_estimator(
                td_copy,
                params=self._cached_detached_value_params,
                target_params=self._value_target_params,
            )
        return td_copy.get(self.tensor_keys.advantage), td_copy.get(self.tensor_keys.value_target)

    def _loss_value(self, tensordict: TensorDictBase, value_target: torch.Tensor) -> torch.Tensor:
        td_value = tensordict.select(*self.value_network.in_keys, strict=False)
        with self.value_network_params.to_module(self.value_network):
            prediction = self.value_network(td_value).get(self.tensor_keys.value)
        loss = distance_loss(prediction, value_target, loss_function=self.loss_function)
        return _reduce(loss, self.reduction)

    def _loss_actor(self, tensordict: TensorDictBase, td_error: torch.Tensor) -> torch.Tensor:
        td_actor = tensordict.select(*self.actor_network.in_keys, strict=False)
        with self.actor_network_params.to_module(self.actor_network):
            loc = self.actor_network(td_actor).get(self.tensor_keys.loc)
        action = tensordict.get(self.tensor_keys.action).detach()
        squared_error = (loc - action).pow(2).mean(-1, keepdim=True)
        positive = td_error > 0
        weight = self._actor_weight(td_error, positive)
        # a masked sum over the positive samples: exactly zero, with zero gradient, when there are none
        return (squared_error * weight).sum() / positive.sum().clamp_min(1)

    def _actor_weight(self, td_error: torch.Tensor, positive: torch.Tensor) -> torch.Tensor:
        if self.weighting == "none":
            return positive.float()
        if self.weighting == "td":
            return td_error * positive
        if self.training:
            self._update_td_error_var(td_error)
        return torch.ceil(td_error / self.td_error_var.sqrt()) * positive

    @torch.no_grad()
    def _update_td_error_var(self, td_error: torch.Tensor) -> None:
        # one batch counts as its samples, each moving the variance by var_beta
        keep = (1.0 - self.var_beta) ** td_error.numel()
        self.td_error_var.mul_(keep).add_((1.0 - keep) * td_error.pow(2).mean())
