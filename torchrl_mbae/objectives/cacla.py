"""CACLA: Continuous Actor Critic Learning Automaton (van Hasselt & Wiering, 2007)."""
from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch, TensorDictModule
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives.common import LossModule
from torchrl.objectives.utils import (
    _cache_values,
    dispatch_value_estimator,
    distance_loss,
    ValueEstimators,
)

from torchrl_mbae.choices import CACLA_WEIGHTINGS, LOSS_FUNCTIONS
from torchrl_mbae.objectives.world_model import check_reduction

__all__ = ["CACLALoss"]


class CACLALoss(LossModule):
    """The CACLA loss.

    The critic ``V`` is regressed on the TD(0) target ``r + γ·V_target(s')`` (masked at termination).
    The actor's mean is moved towards the action that was taken, but only where that action did
    better than expected, i.e. where ``δ = r + γ·V_target(s') − V(s) > 0``:

    - ``weighting="none"``: ``loss_actor`` is the mean, over the samples with ``δ > 0``, of the mean
      squared error between ``loc`` and ``action`` (classic CACLA);
    - ``weighting="td"``: the same, each sample weighted by ``δ`` (the paper's reference code), or by
      ``δ / std(δ)`` with ``normalize_advantage=True``;
    - ``weighting="var"``: CACLA+Var, each sample weighted by ``⌈δ / √var_δ⌉``, the number of updates
      CACLA+Var would make, with ``var_δ`` a running variance of ``δ`` (a buffer, updated in
      training mode with rate ``var_beta`` per sample).

    With ``exploratory_only=True`` the actor trains only on the rows whose action explored (the bool
    entry ``exploratory``, ``[*B, 1]``: a Gaussian sample or an MBAE action, not the greedy mean), as
    the reference's ``only_use_exp_actions_for_poli_updates`` says. (The reference's ``A_CACLA.py``
    applies this filter whatever that setting says, so its CACLA-alone run used it too.) When no
    sample trains the actor, ``loss_actor`` is exactly zero and gives zero gradient.

    With ``balance_row_groups=True`` the row types (MBAE's actions, the Gaussian samples, the greedy
    means; see the diagnostics below) train the actor in proportion to their shares of the batch, not
    to how many of their rows pass ``δ > 0`` or how large their weights are: each type's passing rows
    are rescaled to the batch's mean weight, and the types' means are combined by their row counts.
    A critic that rates MBAE's actions far better than the Gaussian ones (MBAE climbs the same critic)
    then cannot let them dominate the actor's update by its optimism alone. With one row type in the
    batch the loss is the unbalanced one.

    With ``decoupled_scoring=True`` a second critic, of the same architecture but initialised
    independently, with its own target network, is regressed on its own TD target beside the first, and
    its ``δ`` alone trains the actor. The first critic, ``value_network``, is the one the caller's
    exploration climbs (MBAE, DYNA): the actions chosen because the first critic over-rates them are
    then scored by one whose errors they were not chosen for, as double Q-learning decouples the choice
    of an action from its evaluation. ``loss_value`` is the sum of the two critics' losses.

    The critic's ``|δ|`` is written into the input tensordict under ``tensor_keys.priority``
    (``"td_error"``) for a prioritized replay buffer, and importance weights found under
    ``tensor_keys.priority_weight`` weight both losses, as in TorchRL's DDPG and TD3 losses.

    Args:
        actor_network (TensorDictModule): the policy; it must write the mean under the ``loc`` key.
        value_network (TensorDictModule): the state-value network, writing the ``value`` key.

    Keyword Args:
        weighting (str): ``"none"``, ``"td"`` or ``"var"``. Defaults to ``"none"``.
        loss_function (str): distance for the critic, ``"l2"``, ``"l1"`` or ``"smooth_l1"``. Defaults to ``"l2"``.
        delay_value (bool): use a target value network for ``V(s')``. Defaults to ``True``; update
            it with :class:`~torchrl.objectives.SoftUpdate` or :class:`~torchrl.objectives.HardUpdate`.
        var_beta (float): per-sample rate of the running variance for ``weighting="var"``. Defaults to 0.001.
        normalize_advantage (bool): with ``weighting="td"``, divide ``δ`` by its standard deviation over
            the batch (all rows; not centred, so the sign that filters the rows is kept; left as is when
            the standard deviation is zero). Defaults to ``False``. The reference's settings file sets
            a key of this name, but its CACLA code (``A_CACLA.py``) never reads it: there the weight
            is ``δ / (1 − γ)`` on rewards scaled by their bounds, i.e. ``weighting="td"``.
        exploratory_only (bool): train the actor only on exploratory rows. Defaults to ``False``.
        balance_row_groups (bool): weigh the row types by their shares of the batch (above). Defaults to
            ``False``.
        decoupled_scoring (bool): score the actions for the actor with a second critic (above). Defaults
            to ``False``.
        reduction (str): ``"mean"``, ``"sum"`` or ``"none"``. With ``"none"``, ``loss_value`` holds
            one value per row and ``loss_actor`` one per row that trains the actor (TorchRL's
            ``_reduce_loss`` drops masked rows), so that their means are the ``"mean"`` reduction.
            Defaults to ``"mean"``.

    The outputs, its ``out_keys`` (narrow them with :meth:`select_out_keys`), are ``loss_actor``,
    ``loss_value`` and detached scalar diagnostics: ``positive_td_fraction`` (the fraction of rows with
    ``δ > 0``), ``td_error_mean`` (the mean ``δ``), ``value_target_mean``, with ``weighting="var"``
    also ``td_error_var``, and the same two statistics per group of rows, to show which actions pass
    the CACLA filter: ``positive_td_fraction_<group>``, ``td_error_mean_<group>`` and
    ``batch_fraction_<group>`` (the group's share of the batch), for ``<group>`` in

    - ``mbae``: the rows where the ``mbae`` entry is True (MBAE set the action);
    - ``gaussian``: ``exploratory`` and not ``mbae``;
    - ``greedy``: neither (the policy mean).

    A group is empty when the entries that define it are missing (without ``exploratory`` only the
    ``mbae`` group is known); an empty group has ``batch_fraction_<group> = 0`` and, instead of NaN,
    zero statistics.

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
        >>> loss = CACLALoss(actor, value, weighting="td", exploratory_only=True)
        >>> loss.make_value_estimator(gamma=0.9)
        >>> data = TensorDict({
        ...     "observation": torch.randn(8, 3),
        ...     "action": spec.rand((8,)),
        ...     "exploratory": torch.rand(8, 1) < 0.5,
        ...     ("next", "observation"): torch.randn(8, 3),
        ...     ("next", "reward"): torch.randn(8, 1),
        ...     ("next", "done"): torch.zeros(8, 1, dtype=torch.bool),
        ...     ("next", "terminated"): torch.zeros(8, 1, dtype=torch.bool),
        ... }, batch_size=[8])
        >>> out = loss(data)
        >>> (out["loss_actor"] + out["loss_value"]).backward()
        >>> data["td_error"].shape  # |δ|, for a prioritized replay buffer
        torch.Size([8])
        >>> _ = loss.select_out_keys("loss_actor", "loss_value", "positive_td_fraction_gaussian")
        >>> sorted(loss(data).keys())
        ['loss_actor', 'loss_value', 'positive_td_fraction_gaussian']
    """

    @dataclass
    class _AcceptedKeys:
        """The tensordict keys this loss reads, configurable with :meth:`set_keys`.

        ``reward``, ``done`` and ``terminated`` are read under ``"next"``, as in TorchRL's losses.

        Attributes:
            loc (NestedKey): the policy mean written by the actor. Defaults to ``"loc"``.
            action (NestedKey): the action that was taken. Defaults to ``"action"``.
            value (NestedKey): the value written by the value network. Defaults to ``"state_value"``.
            advantage (NestedKey): where the value estimator writes ``δ`` (on a copy). Defaults to ``"advantage"``.
            value_target (NestedKey): where the value estimator writes the TD target (on a copy).
                Defaults to ``"value_target"``.
            reward (NestedKey): the reward, under ``"next"``. Defaults to ``"reward"``.
            done (NestedKey): the done flag, under ``"next"``. Defaults to ``"done"``.
            terminated (NestedKey): the termination flag, under ``"next"``. Defaults to ``"terminated"``.
            priority (NestedKey): where the critic's ``|δ|`` is written, for prioritized replay.
                Defaults to ``"td_error"``.
            priority_weight (NestedKey): the importance weights of a prioritized replay buffer, used
                when present. Defaults to ``"priority_weight"``.
            exploratory (NestedKey): bool, ``[*B, 1]``: True where the action explored (a Gaussian
                sample or an MBAE action). Read by ``exploratory_only`` and the group diagnostics.
                Defaults to ``"exploratory"``.
            mbae (NestedKey): bool, ``[*B, 1]``: True where MBAE set the action (what
                :class:`~torchrl_mbae.modules.MBAEExploration` writes). Read by the group
                diagnostics. Defaults to ``"mbae"``.
        """

        loc: NestedKey = "loc"
        action: NestedKey = "action"
        value: NestedKey = "state_value"
        advantage: NestedKey = "advantage"
        value_target: NestedKey = "value_target"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"
        priority: NestedKey = "td_error"
        priority_weight: NestedKey = "priority_weight"
        exploratory: NestedKey = "exploratory"
        mbae: NestedKey = "mbae"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    default_value_estimator = ValueEstimators.TD0
    SUPPORTED_VALUE_ESTIMATORS = (ValueEstimators.TD0, ValueEstimators.TD1, ValueEstimators.TDLambda)
    # the allowed ``weighting`` and ``loss_function`` (:mod:`torchrl_mbae.choices`)
    WEIGHTINGS = CACLA_WEIGHTINGS
    LOSS_FUNCTIONS = LOSS_FUNCTIONS
    out_keys = [
        "loss_actor",
        "loss_value",
        "positive_td_fraction",
        "td_error_mean",
        "value_target_mean",
        "positive_td_fraction_mbae",
        "positive_td_fraction_gaussian",
        "positive_td_fraction_greedy",
        "td_error_mean_mbae",
        "td_error_mean_gaussian",
        "td_error_mean_greedy",
        "batch_fraction_mbae",
        "batch_fraction_gaussian",
        "batch_fraction_greedy",
    ]

    actor_network: TensorDictModule
    value_network: TensorDictModule
    actor_network_params: TensorDictParams
    value_network_params: TensorDictParams
    target_actor_network_params: TensorDictParams
    target_value_network_params: TensorDictParams
    scoring_network: TensorDictModule
    scoring_network_params: TensorDictParams
    target_scoring_network_params: TensorDictParams

    def __init__(
        self,
        actor_network: TensorDictModule,
        value_network: TensorDictModule,
        *,
        weighting: str = "none",
        loss_function: str = "l2",
        delay_value: bool = True,
        var_beta: float = 0.001,
        normalize_advantage: bool = False,
        exploratory_only: bool = False,
        balance_row_groups: bool = False,
        decoupled_scoring: bool = False,
        reduction: str = "mean",
    ) -> None:
        if weighting not in CACLA_WEIGHTINGS:
            raise ValueError(f"weighting={weighting!r}: must be one of {CACLA_WEIGHTINGS}")
        if loss_function not in LOSS_FUNCTIONS:
            raise ValueError(f"loss_function={loss_function!r}: must be one of {LOSS_FUNCTIONS}")
        if not 0 < var_beta < 1:
            raise ValueError(f"var_beta={var_beta!r}: must be in (0, 1)")
        if normalize_advantage and weighting != "td":
            raise ValueError(
                f"normalize_advantage=True scales the δ weight of weighting='td'; got weighting={weighting!r}"
            )
        super().__init__()
        self.delay_value = delay_value
        self.convert_to_functional(actor_network, "actor_network")
        self.convert_to_functional(
            value_network,
            "value_network",
            create_target_params=delay_value,
            compare_against=list(actor_network.parameters()),
        )
        self.decoupled_scoring = decoupled_scoring
        if decoupled_scoring:
            scoring_network = copy.deepcopy(value_network)
            for module in scoring_network.modules():
                if hasattr(module, "reset_parameters"):
                    module.reset_parameters()
            self.convert_to_functional(
                scoring_network,
                "scoring_network",
                create_target_params=delay_value,
                compare_against=[*actor_network.parameters(), *value_network.parameters()],
            )
        self.weighting = weighting
        self.loss_function = loss_function
        self.reduction = check_reduction(reduction)
        self.var_beta = var_beta
        self.normalize_advantage = normalize_advantage
        self.exploratory_only = exploratory_only
        self.balance_row_groups = balance_row_groups
        if weighting == "var":
            self.out_keys = [*self.out_keys, "td_error_var"]
        # CACLA+Var starts from var_δ = 1, as in van Hasselt & Wiering
        self.register_buffer("td_error_var", torch.ones(()))

    @property
    def in_keys(self) -> list[NestedKey]:
        """What the loss reads, the optional entries (priority weights, the exploration masks) included."""
        keys = {
            self.tensor_keys.action,
            self.tensor_keys.priority_weight,
            self.tensor_keys.exploratory,
            self.tensor_keys.mbae,
            unravel_key(("next", self.tensor_keys.reward)),
            unravel_key(("next", self.tensor_keys.done)),
            unravel_key(("next", self.tensor_keys.terminated)),
            *self.actor_network.in_keys,
            *self.value_network.in_keys,
            *[unravel_key(("next", key)) for key in self.value_network.in_keys],
        }
        return sorted(keys, key=str)

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        if self._value_estimator is not None:
            self._value_estimator.set_keys(**self._value_estimator_keys())

    def _value_estimator_keys(self) -> dict[str, NestedKey]:
        keys = self.tensor_keys
        return {
            "advantage": keys.advantage,
            "value_target": keys.value_target,
            "value": keys.value,
            "reward": keys.reward,
            "done": keys.done,
            "terminated": keys.terminated,
        }

    def make_value_estimator(self, value_type: ValueEstimators | None = None, **hyperparams) -> None:
        value_type, hp = self._prepare_value_estimator_kwargs(value_type, **hyperparams)
        if value_type is None:
            return
        dispatch_value_estimator(
            self,
            value_type,
            supported=self.SUPPORTED_VALUE_ESTIMATORS,
            tensor_keys=self._value_estimator_keys(),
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

    @property
    def _scoring_target_params(self) -> TensorDictBase:
        if self.delay_value:
            return self.target_scoring_network_params
        return self.scoring_network_params.detach()

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """Computes the CACLA losses on a batch of transitions (for example a replay-buffer sample).

        ``δ`` is computed once and serves both losses; :meth:`value_loss` and :meth:`actor_loss`
        compute each loss on its own.
        """
        prediction = self._state_value(tensordict, self.value_network_params)
        td_error, value_target = self._td_error(tensordict, prediction)
        loss_value, metadata = self._value_loss(tensordict, prediction, td_error, value_target)
        if self.decoupled_scoring:
            loss_scoring, td_error = self._scoring_loss(tensordict)
            loss_value = loss_value + loss_scoring
        loss_actor, actor_metadata = self._actor_loss(tensordict, td_error)
        return TensorDict(
            {"loss_actor": loss_actor, "loss_value": loss_value, **metadata, **actor_metadata},
            batch_size=[],
        )

    def value_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The critic's loss (both critics' with ``decoupled_scoring``) and ``{"value_target_mean": ...}``;
        writes the first critic's ``|δ|`` under ``tensor_keys.priority``."""
        prediction = self._state_value(tensordict, self.value_network_params)
        td_error, value_target = self._td_error(tensordict, prediction)
        loss_value, metadata = self._value_loss(tensordict, prediction, td_error, value_target)
        if self.decoupled_scoring:
            loss_value = loss_value + self._scoring_loss(tensordict)[0]
        return loss_value, metadata

    def actor_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """The actor's loss and the ``δ`` diagnostics (every output but the losses and ``value_target_mean``)."""
        params = self.scoring_network_params if self.decoupled_scoring else self._cached_detached_value_params
        target = self._scoring_target_params if self.decoupled_scoring else self._value_target_params
        with torch.no_grad():
            prediction = self._state_value(tensordict, params)
        td_error, _ = self._td_error(tensordict, prediction, target_params=target)
        return self._actor_loss(tensordict, td_error)

    def _scoring_loss(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        """The scoring critic's loss and its ``δ``."""
        prediction = self._state_value(tensordict, self.scoring_network_params)
        td_error, value_target = self._td_error(tensordict, prediction, target_params=self._scoring_target_params)
        return self._critic_loss(tensordict, prediction, value_target), td_error

    def _state_value(self, tensordict: TensorDictBase, params: TensorDictBase) -> torch.Tensor:
        """``V(s)`` of the batch's states with ``params``."""
        td_value = tensordict.select(*self.value_network.in_keys, strict=False)
        with params.to_module(self.value_network):
            return self.value_network(td_value).get(self.tensor_keys.value)

    def _td_error(
        self, tensordict: TensorDictBase, prediction: torch.Tensor, *, target_params: TensorDictBase | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``δ`` (shaped like the batch) and the TD target, without gradient, from ``prediction = V(s)``.

        Only the target comes from the value estimator (its ``value_estimate``: ``V_target`` at the
        next states), as in TorchRL's ``DDPGLoss``, so ``V(s)`` is computed once, by the caller. The
        estimator writes on a shallow copy, so that the batch is left as it was.
        """
        with torch.no_grad():
            value_target = self.value_estimator.value_estimate(
                tensordict.copy(), target_params=self._value_target_params if target_params is None else target_params
            )
        td_error = (value_target - prediction.detach()).reshape(tensordict.batch_size)
        return td_error, value_target

    def _value_loss(
        self,
        tensordict: TensorDictBase,
        prediction: torch.Tensor,
        td_error: torch.Tensor,
        value_target: torch.Tensor,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        tensordict.set(self.tensor_keys.priority, td_error.abs(), inplace=True)
        return self._critic_loss(tensordict, prediction, value_target), {"value_target_mean": value_target.mean()}

    def _critic_loss(self, tensordict: TensorDictBase, prediction: torch.Tensor, value_target: torch.Tensor) -> torch.Tensor:
        loss = distance_loss(prediction, value_target, loss_function=self.loss_function)
        loss = loss.reshape(*tensordict.batch_size, -1).mean(-1)
        return self._reduce_loss(loss, tensordict, weights=self._maybe_get_priority_weight(tensordict))

    def _actor_loss(
        self, tensordict: TensorDictBase, td_error: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        loc = self._actor_mean(tensordict)
        action = tensordict.get(self.tensor_keys.action).detach()
        squared_error = (loc - action).pow(2).reshape(*tensordict.batch_size, -1).mean(-1)
        trains_actor = td_error > 0
        if self.exploratory_only:
            trains_actor = trains_actor & self._exploratory_rows(tensordict)
        weight = self._actor_weight(td_error)
        if self.balance_row_groups:
            weight = weight * self._row_group_balance(tensordict, weight, trains_actor)
        # a masked reduction over the rows that train the actor: exactly zero, with zero gradient,
        # when there are none
        loss_actor = self._reduce_loss(
            squared_error * weight,
            tensordict,
            mask=trains_actor,
            weights=self._maybe_get_priority_weight(tensordict),
        )
        metadata = self._td_error_diagnostics(tensordict, td_error)
        if self.weighting == "var":
            metadata["td_error_var"] = self.td_error_var.clone()
        return loss_actor, metadata

    def _actor_mean(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The actor's mean action (``tensor_keys.loc``) at the batch's states, with its gradient."""
        td_actor = tensordict.select(*self.actor_network.in_keys, strict=False)
        # a probabilistic actor runs up to its distribution's parameters: the loss reads the mean alone, so
        # building the distribution and taking its (deterministic) sample was a third of the actor's cost
        run = getattr(self.actor_network, "get_dist_params", self.actor_network)
        with self.actor_network_params.to_module(self.actor_network):
            return run(td_actor).get(self.tensor_keys.loc)

    def _actor_weight(self, td_error: torch.Tensor) -> torch.Tensor:
        """Each row's weight; the rows with ``δ ≤ 0`` are masked out afterwards."""
        if self.weighting == "none":
            return torch.ones_like(td_error)
        if self.weighting == "td":
            if not self.normalize_advantage:
                return td_error
            std = td_error.std(correction=0)
            return td_error / torch.where(std > 0, std, torch.ones_like(std))
        if self.training:
            self._update_td_error_var(td_error)
        return torch.ceil(td_error / self.td_error_var.sqrt())

    @torch.no_grad()
    def _update_td_error_var(self, td_error: torch.Tensor) -> None:
        # one batch counts as its samples, each moving the variance by var_beta
        keep = (1.0 - self.var_beta) ** td_error.numel()
        self.td_error_var.mul_(keep).add_((1.0 - keep) * td_error.pow(2).mean())

    def _row_group_balance(
        self, tensordict: TensorDictBase, weight: torch.Tensor, trains_actor: torch.Tensor
    ) -> torch.Tensor:
        """Per-row factors with which the masked mean of ``weight · error`` over ``trains_actor`` becomes
        ``Σ_g share_g · mean_{g, trains}(weight · m / m_g · error)``: ``m_g`` the mean weight of type ``g``'s
        training rows, ``m`` that of all training rows, and ``share_g`` type ``g``'s rows among the rows of
        the types that train at all."""
        groups = self._row_groups(tensordict)
        if self._row_mask(tensordict, self.tensor_keys.exploratory) is None:
            # without the exploration mask the types are MBAE's rows and the rest
            groups = {"mbae": groups["mbae"], "other": ~groups["mbae"]}
        # masked sums instead of boolean indexing and branches, so that the seed batch can vmap it
        trains = trains_actor.to(weight.dtype)
        num_training = trains.sum()
        mean_weight = (weight * trains).sum() / num_training.clamp_min(1)
        group_rows = [rows.to(weight.dtype) for rows in groups.values()]
        group_training = [rows * trains for rows in group_rows]
        active = [training.sum() > 0 for training in group_training]
        rows_of_training_groups = sum(torch.where(on, rows.sum(), 0.0) for rows, on in zip(group_rows, active))
        factor = torch.zeros_like(weight)
        for rows, training, on in zip(group_rows, group_training, active):
            num_group_training = training.sum().clamp_min(1)
            share = rows.sum() / rows_of_training_groups.clamp_min(1)
            group_mean_weight = (weight * training).sum() / num_group_training
            group_factor = share * num_training / num_group_training * mean_weight / torch.where(on, group_mean_weight, 1.0)
            factor = torch.where((rows > 0) & on, group_factor, factor)
        return factor.detach()

    def _exploratory_rows(self, tensordict: TensorDictBase) -> torch.Tensor:
        exploratory = self._row_mask(tensordict, self.tensor_keys.exploratory)
        if exploratory is None:
            raise KeyError(
                f"exploratory_only=True reads the bool entry {self.tensor_keys.exploratory!r} "
                "([*B, 1], True where the action explored), which the batch lacks."
            )
        return exploratory

    @staticmethod
    def _row_mask(tensordict: TensorDictBase, key: NestedKey) -> torch.Tensor | None:
        mask = tensordict.get(key, None)
        return None if mask is None else mask.reshape(tensordict.batch_size).bool()

    def _row_groups(self, tensordict: TensorDictBase) -> dict[str, torch.Tensor]:
        """The rows whose action MBAE, a Gaussian sample and the greedy mean chose (see the class docs)."""
        unknown = torch.zeros(tensordict.batch_size, dtype=torch.bool, device=tensordict.device)
        mbae = self._row_mask(tensordict, self.tensor_keys.mbae)
        mbae = unknown if mbae is None else mbae
        exploratory = self._row_mask(tensordict, self.tensor_keys.exploratory)
        if exploratory is None:
            return {"mbae": mbae, "gaussian": unknown, "greedy": unknown}
        return {"mbae": mbae, "gaussian": exploratory & ~mbae, "greedy": ~(exploratory | mbae)}

    def _td_error_diagnostics(self, tensordict: TensorDictBase, td_error: torch.Tensor) -> dict[str, torch.Tensor]:
        positive = td_error > 0
        diagnostics = {"positive_td_fraction": positive.float().mean(), "td_error_mean": td_error.mean()}
        for group, rows in self._row_groups(tensordict).items():
            count = rows.sum()
            # an empty group reports zeros, not 0/0
            per_row = count.clamp_min(1).float()
            diagnostics[f"positive_td_fraction_{group}"] = (positive & rows).sum() / per_row
            diagnostics[f"td_error_mean_{group}"] = torch.where(rows, td_error, 0.0).sum() / per_row
            diagnostics[f"batch_fraction_{group}"] = count.float() / rows.numel()
        return diagnostics
