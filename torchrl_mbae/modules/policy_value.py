"""V(s) = min_i Q_i(s, π(s)): a state value from a policy and its Q-networks, for MBAE to climb."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.envs.utils import ExplorationType, set_exploration_type

__all__ = ["PolicyStateValue"]


class PolicyStateValue(TensorDictModuleBase):
    """The state value of a policy under its Q-networks: ``V(s) = min_i Q_i(s, π(s))``.

    Off-policy actor-critics (TD3, SAC, DDPG) learn ``Q(s, a)`` and a policy ``π``, not a
    state value. MBAE climbs a state value of the predicted next state; this module makes one with a
    single output key, so that ``MBAEExploration(world_model, PolicyStateValue(...))`` climbs
    ``V(f(s, a))`` and its action gradient flows through the world model, the actor and the
    Q-network alike.

    * TD3 / DDPG: ``π`` is the deterministic actor (without its exploration noise), ``V(s) =
      min_i Q_i(s, π(s))`` over the loss's twin Q-networks (TD3's own actor target uses the min too).
    * SAC: ``π(s)`` is the policy's mode (``exploration_type``), so ``V(s) = min_i Q_i(s, mode π(s))``;
      the soft value's ``-α log π`` term is left out: it is the entropy of the policy at ``s``, not
      something the action taken now changes much, and a sampled action would make the gradient noisy.

    TorchRL losses train *copies* of the Q-network's parameters, stacked along a first dimension
    (``loss.qvalue_network_params``, shape ``[num_qvalue_nets]``); the module passed to the loss keeps
    its initial weights. Pass those stacked parameters as ``qvalue_params`` (or
    ``loss.target_qvalue_network_params`` for the target networks): each is swapped into
    ``qvalue_network`` in turn, and the value is the minimum. Without ``qvalue_params`` the
    network's own parameters are used. The actor's parameters are shared with the loss, so the actor
    is used as it is.

    The actor must read only ``observation_key`` (MBAE hands the value network nothing else) and write
    ``action_key``; the Q-network reads those two and writes ``qvalue_key``. They run on a shallow copy
    of the input, so only ``out_key`` is added to it.

    Args:
        actor (TensorDictModuleBase): the policy, e.g. TD3's ``TensorDictSequential(MLP, TanhModule)``
            or SAC's ``ProbabilisticActor``.
        qvalue_network (TensorDictModuleBase): the Q-network module (``loss.qvalue_network``).

    Keyword Args:
        qvalue_params (TensorDictBase, optional): parameters stacked along the first dimension, one
            entry per Q-network. Defaults to ``None`` (the network's own).
        observation_key (NestedKey): Defaults to ``"observation"``.
        action_key (NestedKey): Defaults to ``"action"``.
        qvalue_key (NestedKey): what the Q-network writes. Defaults to ``"state_action_value"``.
        out_key (NestedKey): where the value is written. Defaults to ``"state_value"``.
        exploration_type (ExplorationType): how the actor picks ``π(s)``. Defaults to
            ``DETERMINISTIC`` (TD3's actor output, SAC's mode).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> actor = TensorDictModule(lambda s: -s, in_keys=["observation"], out_keys=["action"])
        >>> qvalue = TensorDictModule(
        ...     lambda s, a: (s * a).sum(-1, keepdim=True), in_keys=["observation", "action"],
        ...     out_keys=["state_action_value"])
        >>> value = PolicyStateValue(actor, qvalue)
        >>> value(TensorDict(observation=torch.tensor([[1.0, 2.0]]), batch_size=[1]))["state_value"]
        tensor([[-5.]])
    """

    def __init__(
        self,
        actor: TensorDictModuleBase,
        qvalue_network: TensorDictModuleBase,
        *,
        qvalue_params: TensorDictBase | None = None,
        observation_key: NestedKey = "observation",
        action_key: NestedKey = "action",
        qvalue_key: NestedKey = "state_action_value",
        out_key: NestedKey = "state_value",
        exploration_type: ExplorationType = ExplorationType.DETERMINISTIC,
    ) -> None:
        if qvalue_params is not None and qvalue_params.batch_dims < 1:
            raise ValueError(
                "qvalue_params must be stacked along a first dimension (one entry per Q-network), "
                f"got batch_size={list(qvalue_params.batch_size)}"
            )
        self.in_keys = [observation_key]
        self.out_keys = [out_key]
        super().__init__()
        self.actor = actor
        self.qvalue_network = qvalue_network
        self.qvalue_params = qvalue_params
        self.observation_key = observation_key
        self.action_key = action_key
        self.qvalue_key = qvalue_key
        self.exploration_type = exploration_type

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        scratch = tensordict.select(self.observation_key).copy()
        with set_exploration_type(self.exploration_type):
            scratch = self.actor(scratch)
        tensordict.set(self.out_keys[0], self.action_value(scratch))
        return tensordict

    def action_value(self, tensordict: TensorDictBase) -> torch.Tensor:
        """``min_i Q_i(s, a)`` at the observation and action of ``tensordict``, which is left unchanged.

        Examples:
            >>> import torch
            >>> from tensordict import TensorDict
            >>> from tensordict.nn import TensorDictModule
            >>> qvalue = TensorDictModule(
            ...     lambda s, a: (s * a).sum(-1, keepdim=True), in_keys=["observation", "action"],
            ...     out_keys=["state_action_value"])
            >>> value = PolicyStateValue(TensorDictModule(lambda s: -s, ["observation"], ["action"]), qvalue)
            >>> value.action_value(TensorDict(observation=torch.ones(1, 2), action=torch.ones(1, 2), batch_size=[1]))
            tensor([[2.]])
        """
        scratch = tensordict.select(self.observation_key, self.action_key)
        if self.qvalue_params is None:
            return self.qvalue_network(scratch.copy()).get(self.qvalue_key)
        values = []
        for index in range(self.qvalue_params.shape[0]):
            with self.qvalue_params[index].to_module(self.qvalue_network):
                values.append(self.qvalue_network(scratch.copy()).get(self.qvalue_key))
        return torch.stack(values).amin(0)
