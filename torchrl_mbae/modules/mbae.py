"""Model-Based Action Exploration (MBAE) as a TorchRL exploration module."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data.tensor_specs import Bounded, TensorSpec, Unbounded
from torchrl.envs.utils import exploration_type, ExplorationType

from torchrl_mbae.choices import MBAE_SCHEDULES, NORMALIZATIONS, START_FROM
from torchrl_mbae.modules._checks import (
    check_choice,
    check_interval,
    check_non_negative_finite,
    check_positive,
    check_positive_int,
)
from torchrl_mbae.modules.action_delta import action_delta, compiled_action_delta
from torchrl_mbae.modules.action_spec import ActionSpecMixin
from torchrl_mbae.modules.schedules import TemperatureSchedule

__all__ = ["MBAEExploration"]


class MBAEExploration(ActionSpecMixin, TensorDictModuleBase):
    r"""Model-Based Action Exploration (Berseth & van de Panne, IROS 2018).

    With probability ``p`` per sample, the policy's action ``a`` is replaced by
    ``a + Δ``, a step up the gradient of the predicted value:

    1. ``s' = world_model(s, a)``;
    2. ``g = ∂V(s')/∂a``, backpropagated through the world model, averaged over
       ``num_samples`` model draws. With a ``reward_model``,
       ``g = (1 - γ)·∂R(s, a)/∂a + γ·∂V(s')/∂a``;
    3. ``g`` is normalised (``normalize``), multiplied by the annealed step size
       ``action_lr``, by ``|N(0, 1)|`` (one draw per sample) if ``random_length``,
       and, for a bounded spec, by ``(high - low) / 2`` (or, with
       ``policy_scale_key``, by the policy's std instead);
    4. ``a + Δ`` is projected into the spec (``spec.project``).

    With ``normalize="l2"``, ``random_length=False``, ``num_samples=1`` and an
    :class:`~torchrl.data.Unbounded` spec, a chosen action becomes exactly
    ``a + action_lr * g / ||g||``.

    Exploration happens under ``interaction_type()`` ``RANDOM`` or ``None``.
    Under ``DETERMINISTIC``, ``MODE`` and ``MEAN`` the action passes through
    unchanged. In every case ``tensordict[mbae_key]`` is written as a bool of
    shape ``[*batch, 1]``, True where MBAE set the action.

    ``Δ`` is :func:`~torchrl_mbae.modules.action_delta.action_delta`: the gradient is
    taken with respect to a detached copy of the action only, so the module works in
    a collector (which calls the policy under :func:`torch.no_grad`), leaves no
    ``.grad`` on any parameter and keeps no graph. Only the chosen samples are
    evaluated, in one vectorised pass; the batch may have any shape (the action's
    last dimension is its only event dimension). Replaced actions are constants:
    they carry no gradient back to the policy. docs/mbae.md gives the edge cases
    (a zero gradient, a 1-D action, non-finite values) and the reference scheme.

    The world model, value network and reward model are evaluated in whatever
    mode they are in; nothing is switched to eval. In train mode the world
    model's dropout is part of the sampling noise, as in the paper; call
    ``.eval()`` on it for a deterministic gradient. (A model whose train-mode
    layers mix samples, such as batch norm, would mix the chosen samples'
    gradients.) The three networks are registered as submodules, so
    ``policy.parameters()`` of a policy holding this module includes theirs;
    build optimizers from the networks themselves.

    A non-finite value anywhere leaves the sample's action unchanged and its mask
    False, and increments ``num_nonfinite``: MBAE never writes a non-finite action.

    It is built as TorchRL's exploration modules are, the spec first:
    ``MBAEExploration(spec, world_model, value_network, **options)``; the networks
    alone, ``MBAEExploration(world_model, value_network, spec=spec)``, and every
    argument by keyword work as well.

    Args:
        spec (TensorSpec): the action spec, needed to explore. A
            :class:`~torchrl.data.Bounded` spec scales ``Δ`` by
            ``(high - low) / 2`` and bounds the result; an
            :class:`~torchrl.data.Unbounded` one does neither. It can be set
            later through the :attr:`spec` property (TorchRL's collectors fill
            in the spec only for their own exploration modules), but an
            exploring call without one raises. Defaults to ``None``.
        world_model (TensorDictModuleBase): reads ``observation_key`` and
            ``action_key``; its ``out_keys[0]`` is the predicted next observation.
        value_network (TensorDictModuleBase): evaluated on a scratch tensordict
            holding the prediction under its ``in_keys[0]``; its ``out_keys[0]``
            is the value. (Pass a target value network here for the reference
            code's variant.)

    Keyword Args:
        p (float): probability, per sample, of replacing the action. Defaults to
            ``0.25``.
        action_lr_init (float): initial step size. Defaults to ``1.0``.
        action_lr_end (float): final step size of the linear schedule. Defaults
            to ``0.1``.
        annealing_num_steps (int): frames over which the step size is annealed
            (``K`` of the temperature schedule). Defaults to ``100_000``.
        normalize (str): ``"std"``, ``"l2"`` or ``"none"``. Defaults to ``"std"``.
        random_length (bool): multiply ``Δ`` by ``|N(0, 1)|``, one draw per
            sample. Defaults to ``True``.
        num_samples (int): world-model draws ``g`` is averaged over; the draws
            are one call on ``num_samples`` stacked copies of the chosen samples,
            so the model must draw its noise per row (as
            :class:`~torchrl_mbae.modules.ConditionalGANGenerator` and dropout
            do). Defaults to ``1``.
        max_step (float, optional): a trust region for the step: each component of ``Δ`` is clipped to
            ``±max_step`` units of its scale (the policy's std with ``policy_scale_key``, else the action
            half-range), so that an optimistic value gradient cannot throw the action far from the policy.
            ``None`` (default) leaves ``Δ`` unbounded, as the reference code did.
        start_from (str): ``"sample"`` computes ``Δ`` at the action and returns
            ``a + Δ``; ``"mean"`` computes it at ``tensordict[loc_key]`` and
            returns ``loc + Δ``. Defaults to ``"sample"``.
        reward_model (TensorDictModuleBase, optional): reads observation and
            action and writes the predicted reward under ``out_keys[0]``.
            Defaults to ``None``.
        gamma (float): the mixing weight of the value gradient when a reward
            model is given. Defaults to ``0.99``.
        action_key (NestedKey): Defaults to ``"action"``.
        observation_key (NestedKey): Defaults to ``"observation"``.
        mbae_key (NestedKey): where the mask is written. Defaults to ``"mbae"``.
        loc_key (NestedKey): the policy mean, read when ``start_from="mean"``.
            Defaults to ``"loc"``.
        policy_scale_key (NestedKey, optional): when given, ``Δ`` is measured in
            units of the policy's standard deviation read there, instead of the
            action range: ``tensordict[policy_scale_key]`` replaces the
            ``(high - low) / 2`` factor (bounds still apply). The reference
            code multiplied the step by the policy std relative to the action
            range, which comes to this. Defaults to ``None``.
        schedule (str): ``"linear"`` anneals the step size from
            ``action_lr_init`` to ``action_lr_end`` over ``annealing_num_steps``
            frames, like :class:`~torchrl.modules.AdditiveGaussianModule`.
            ``"temperature"`` is the reference code's schedule:
            ``action_lr = action_lr_init * τ``, ``τ`` the ``temperature_schedule``
            at the frames seen (the reference's
            ``τ(k) = clamp((1 - log(1 + k / K))^c, τ_min, 1)``); ``action_lr_end`` and
            ``annealing_num_steps`` are then unused. Defaults to ``"linear"``.
        temperature_schedule (TemperatureSchedule, optional): ``τ`` of
            ``schedule="temperature"``; give it the exploration gate's
            (:class:`~torchrl_mbae.modules.TemperatureGateModule`), and MBAE's step
            and the gate follow one ``τ``. Defaults to ``TemperatureSchedule()``
            (``"log"``, ``K = 100_000``, ``c = 3``, ``τ_min = 0.25``).
        mask_key (NestedKey, optional): a bool ``[*batch, 1]`` entry; when given,
            only samples where it is True can be chosen, each with probability
            ``p``. After :class:`~torchrl_mbae.modules.TemperatureGateModule`
            (``mask_key="exploratory"``) this makes ``p`` the share of the
            *exploring* actions that MBAE sets, as in the reference code.
            Defaults to ``None`` (every sample can be chosen).
        use_compile (bool): compute ``Δ`` as one graph compiled by :func:`torch.compile`
            (:func:`~torchrl_mbae.modules.action_delta.compiled_action_delta`): each
            padded row count compiles once per process at its first call (tens of
            seconds on a CPU; ``TORCHINDUCTOR_CACHE_DIR`` keeps the result). Compiled
            random draws differ from eager ones, so results agree in distribution.
            Defaults to ``False``.

    Attributes:
        frames (Tensor): buffer, frames passed to :meth:`step` so far.
        action_lr (Tensor): buffer, the current step size.
        temperature (Tensor): the current ``τ`` (the schedule's buffer; 1 under the
            linear schedule).
        num_nonfinite (Tensor): buffer, samples left unchanged because something
            was non-finite, summed over all calls.
        num_zero_delta (Tensor): buffer, chosen samples whose ``Δ`` was exactly 0,
            summed over all calls.
        last_changed_fraction (Tensor): buffer, fraction of the batch set by MBAE
            in the last exploring call.
        last_mean_delta_norm (Tensor): buffer, mean Euclidean norm of ``Δ``
            (before projection) over the samples set by MBAE in the last
            exploring call; 0 if none was.

        All of them are in the ``state_dict``. Calls under ``DETERMINISTIC`` /
        ``MODE`` / ``MEAN`` leave the ``last_*`` statistics as they were.

    .. note:: Call :meth:`step` in the training loop, as for
        :class:`~torchrl.modules.AdditiveGaussianModule`.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.data import Unbounded
        >>> from torchrl_mbae.modules import MBAEExploration
        >>> world_model = TensorDictModule(
        ...     lambda s, a: s + a, in_keys=["observation", "action"], out_keys=["next_observation"])
        >>> value = TensorDictModule(
        ...     lambda s: -s.pow(2).sum(-1, keepdim=True), in_keys=["observation"], out_keys=["state_value"])
        >>> mbae = MBAEExploration(Unbounded(shape=(2,)), world_model, value, p=1.0,
        ...                        normalize="l2", random_length=False, action_lr_init=0.5)
        >>> td = TensorDict({"observation": torch.tensor([[3.0, 4.0]]), "action": torch.zeros(1, 2)}, [1])
        >>> with torch.no_grad():
        ...     td = mbae(td)
        >>> td["action"], td["mbae"]
        (tensor([[-0.3000, -0.4000]]), tensor([[True]]))
    """

    # the allowed ``normalize``, ``start_from`` and ``schedule`` (:mod:`torchrl_mbae.choices`)
    NORMALIZATIONS = NORMALIZATIONS
    START_FROM = START_FROM
    SCHEDULES = MBAE_SCHEDULES

    def __init__(
        self,
        *modules: TensorSpec | TensorDictModuleBase | None,
        spec: TensorSpec | None = None,
        world_model: TensorDictModuleBase | None = None,
        value_network: TensorDictModuleBase | None = None,
        p: float = 0.25,
        action_lr_init: float = 1.0,
        action_lr_end: float = 0.1,
        annealing_num_steps: int = 100_000,
        normalize: str = "std",
        random_length: bool = True,
        num_samples: int = 1,
        max_step: float | None = None,
        start_from: str = "sample",
        reward_model: TensorDictModuleBase | None = None,
        gamma: float = 0.99,
        action_key: NestedKey = "action",
        observation_key: NestedKey = "observation",
        mbae_key: NestedKey = "mbae",
        loc_key: NestedKey = "loc",
        policy_scale_key: NestedKey | None = None,
        schedule: str = "linear",
        temperature_schedule: TemperatureSchedule | None = None,
        mask_key: NestedKey | None = None,
        use_compile: bool = False,
    ) -> None:
        spec, world_model, value_network = _spec_and_networks(modules, spec, world_model, value_network)
        check_choice("normalize", normalize, NORMALIZATIONS)
        check_choice("start_from", start_from, START_FROM)
        check_choice("schedule", schedule, MBAE_SCHEDULES)
        check_interval("p", p, 0.0, 1.0)
        check_interval("gamma", gamma, 0.0, 1.0)
        check_non_negative_finite("action_lr_init", action_lr_init)
        check_non_negative_finite("action_lr_end", action_lr_end)
        annealing_num_steps = check_positive_int("annealing_num_steps", annealing_num_steps)
        num_samples = check_positive_int("num_samples", num_samples)
        if max_step is not None:
            check_positive("max_step", max_step)
        if temperature_schedule is not None and schedule != "temperature":
            raise ValueError(f"temperature_schedule is read by schedule='temperature' only, not schedule={schedule!r}")

        self.action_key = action_key
        self.observation_key = observation_key
        self.mbae_key = mbae_key
        self.loc_key = loc_key
        self.policy_scale_key = policy_scale_key
        self.mask_key = mask_key
        in_keys = [observation_key, action_key]
        if start_from == "mean":
            in_keys.append(loc_key)
        if policy_scale_key is not None:
            in_keys.append(policy_scale_key)
        if mask_key is not None:
            in_keys.append(mask_key)
        self.in_keys = in_keys
        self.out_keys = [action_key, mbae_key]
        super().__init__()

        self.world_model = world_model
        self.value_network = value_network
        self.reward_model = reward_model
        self.p = p
        self.action_lr_init = action_lr_init
        self.action_lr_end = action_lr_end
        self.annealing_num_steps = annealing_num_steps
        self.normalize = normalize
        self.random_length = random_length
        self.num_samples = num_samples
        self.max_step = max_step
        self.start_from = start_from
        self.gamma = gamma
        self.schedule = schedule
        if schedule == "temperature":
            self.temperature_schedule = TemperatureSchedule() if temperature_schedule is None else temperature_schedule
        else:
            self.temperature_schedule = None
        self.use_compile = use_compile

        self.register_buffer("frames", torch.zeros((), dtype=torch.long))
        self.register_buffer("action_lr", torch.tensor(float(action_lr_init)))
        self.register_buffer("num_nonfinite", torch.zeros((), dtype=torch.long))
        self.register_buffer("num_zero_delta", torch.zeros((), dtype=torch.long))
        self.register_buffer("last_changed_fraction", torch.zeros(()))
        self.register_buffer("last_mean_delta_norm", torch.zeros(()))
        self._set_step_size()
        self.spec = spec

    def _check_action_spec(self, action_spec: TensorSpec) -> None:
        if not (isinstance(action_spec, (Bounded, Unbounded)) and action_spec.dtype.is_floating_point):
            raise TypeError(
                "MBAEExploration needs a continuous action spec (Bounded or "
                f"Unbounded with a floating dtype), got {action_spec}."
            )
        if isinstance(action_spec, Bounded) and not (
            action_spec.space.low.isfinite().all() and action_spec.space.high.isfinite().all()
        ):
            raise ValueError(
                "A Bounded action spec needs finite bounds to scale the MBAE step, "
                f"got low={action_spec.space.low}, high={action_spec.space.high}; "
                "use an Unbounded spec for an unbounded action."
            )

    def step(self, frames: int = 1) -> None:
        """Advances the step-size schedule by ``frames`` frames.

        Args:
            frames (int, optional): frames since the last call. Defaults to ``1``.
        """
        self.frames.add_(frames)
        self._set_step_size()

    def _set_step_size(self) -> None:
        progress = int(self.frames) / self.annealing_num_steps
        if self.schedule == "linear":
            fraction = min(progress, 1.0)
            lr = self.action_lr_init + (self.action_lr_end - self.action_lr_init) * fraction
        else:
            lr = self.action_lr_init * self.temperature_schedule.at(int(self.frames))
        self.action_lr.fill_(lr)

    @property
    def temperature(self) -> torch.Tensor:
        """The current ``τ`` of ``schedule="temperature"`` (1 under the linear schedule)."""
        if self.temperature_schedule is None:
            return torch.ones(())
        return self.temperature_schedule.temperature

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(self.action_key)
        if exploration_type() in (ExplorationType.RANDOM, None):
            action, changed = self._explore(tensordict, action)
            tensordict.set(self.action_key, action)
        else:
            changed = torch.zeros(
                action.shape[:-1], dtype=torch.bool, device=action.device
            )
        tensordict.set(self.mbae_key, changed.unsqueeze(-1))
        return tensordict

    def _explore(
        self, tensordict: TensorDictBase, action: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        self._check_spec()
        batch_shape = action.shape[:-1]
        flat_action = action.reshape(-1, action.shape[-1])
        num_total = flat_action.shape[0]
        chosen = torch.rand(num_total, device=action.device) < self.p
        if self.mask_key is not None:
            mask = tensordict.get(self.mask_key, None)
            if mask is None:
                raise KeyError(
                    f"MBAEExploration(mask_key={self.mask_key!r}) found no {self.mask_key!r} "
                    "entry; put the module that writes it (e.g. TemperatureGateModule) first."
                )
            chosen = chosen & mask.reshape(num_total)
        # under vmap (a seed batch), where a row count cannot depend on the data, Δ is computed at every row
        # and kept at the chosen ones; otherwise at the chosen rows alone, in batch order
        every_row = torch._C._functorch.is_batchedtensor(flat_action)
        rows = None if every_row else chosen.nonzero().squeeze(-1)
        # nothing chosen: with p = 0 (the models-only arm) known without looking at the rows, as vmap must
        if (rows is None and self.p == 0) or (rows is not None and rows.numel() == 0):
            self.last_changed_fraction.zero_()
            self.last_mean_delta_norm.zero_()
            return action, chosen.reshape(batch_shape)

        def of_rows(flat: torch.Tensor) -> torch.Tensor:
            return (flat if rows is None else flat[rows]).detach()

        def chosen_rows(key: NestedKey) -> torch.Tensor:
            value = tensordict.get(key)
            return of_rows(value.reshape(num_total, *value.shape[len(batch_shape) :]))

        observation = chosen_rows(self.observation_key)
        start = chosen_rows(self.loc_key) if self.start_from == "mean" else of_rows(flat_action)
        bounds = self._action_bounds(flat_action)
        if self.policy_scale_key is not None:
            step_scale = chosen_rows(self.policy_scale_key)
        else:
            step_scale = None if bounds is None else of_rows((bounds[1] - bounds[0]) / 2)
        delta = self._delta(observation, start, step_scale)
        new_action = start + delta
        # a non-finite delta makes the sum non-finite too: one test covers both
        kept = new_action.isfinite().all(-1)
        if rows is None:
            kept = kept & chosen
        num_kept = kept.sum()
        self.num_nonfinite.add_((chosen.sum() if rows is None else rows.numel()) - num_kept)
        self.num_zero_delta.add_((kept & (delta == 0).all(-1)).sum())
        self.last_changed_fraction.copy_(num_kept / num_total)
        # the mean norm over the kept rows, 0 if none was kept
        kept_norm = torch.where(kept, delta.norm(dim=-1), 0.0)
        self.last_mean_delta_norm.copy_(kept_norm.sum() / num_kept.clamp(min=1))
        unchanged = flat_action.detach()
        if rows is None:
            changed = kept
            proposal = torch.where(kept.unsqueeze(-1), new_action.to(action.dtype), unchanged)
        else:
            changed = torch.zeros_like(chosen).index_put((rows,), kept)
            set_rows = torch.where(kept.unsqueeze(-1), new_action.to(action.dtype), unchanged[rows])
            proposal = unchanged.index_put((rows,), set_rows)
        # Bounded.project's own clamp, without its bounds test, which costs more at these sizes
        if bounds is not None:
            proposal = proposal.clamp(*bounds)
        # only the rows MBAE set are taken from the proposal, so the others keep the actor's graph
        flat_action = torch.where(changed.unsqueeze(-1), proposal, flat_action)
        return flat_action.reshape(action.shape), changed.reshape(batch_shape)

    def action_delta(
        self,
        observation: torch.Tensor,
        action: torch.Tensor,
        *,
        policy_scale: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Computes ``Δ`` (GetActionDelta) for a flat batch, before projection.

        It works without a tensordict (e.g. to draw the MBAE direction over a
        grid of states) and changes no statistics. It draws the same random
        numbers (``|N(0, 1)|``, model noise) as :meth:`forward`.

        Args:
            observation (Tensor): shape ``[N, *observation_shape]``.
            action (Tensor): shape ``[N, action_dim]``, where ``Δ`` is computed.

        Keyword Args:
            policy_scale (Tensor, optional): the policy's std, shape
                ``[N, action_dim]``; when given, it replaces the spec's
                ``(high - low) / 2`` factor, as ``policy_scale_key`` does in
                :meth:`forward`.

        Returns:
            ``Δ`` of shape ``[N, action_dim]``; rows where the value, the reward
            or the gradient is non-finite are NaN.
        """
        self._check_spec()
        if policy_scale is None:
            bounds = self._action_bounds(action)
            step_scale = None if bounds is None else (bounds[1] - bounds[0]) / 2
        else:
            step_scale = policy_scale
        return self._delta(observation, action, step_scale)

    def _delta(
        self, observation: torch.Tensor, action: torch.Tensor, step_scale: torch.Tensor | None
    ) -> torch.Tensor:
        delta = compiled_action_delta if self.use_compile else action_delta
        return delta(
            self.world_model, self.value_network, observation, action, action_lr=self.action_lr,
            step_scale=step_scale, reward_model=self.reward_model, gamma=self.gamma, normalize=self.normalize,
            random_length=self.random_length, num_samples=self.num_samples, max_step=self.max_step,
            observation_key=self.observation_key,
            action_key=self.action_key,
        )

    def _check_spec(self) -> None:
        if self._spec is None:
            # a silent default would skip the step scaling and the bounds
            raise RuntimeError(
                "MBAEExploration has no action spec: pass spec=env.action_spec_unbatched (or set "
                "its spec property), or spec=Unbounded(shape=...) for an unbounded action; "
                "TorchRL's Collector fills in the spec only for its own exploration modules."
            )


def _spec_and_networks(modules, spec, world_model, value_network):
    """``(spec, world_model, value_network)`` from MBAEExploration's positional and keyword arguments."""
    if modules and (modules[0] is None or isinstance(modules[0], TensorSpec)):
        if spec is not None:
            raise TypeError("MBAEExploration got the spec twice: positionally and as spec=")
        spec, modules = modules[0], modules[1:]
    if len(modules) > 2:
        raise TypeError(f"MBAEExploration takes (spec, world_model, value_network) positionally, got {len(modules) + 1} "
                        "arguments")
    given = dict(zip(("world_model", "value_network"), modules))
    for name, value in (("world_model", world_model), ("value_network", value_network)):
        if value is not None:
            if name in given:
                raise TypeError(f"MBAEExploration got {name} twice: positionally and as {name}=")
            given[name] = value
    missing = [name for name in ("world_model", "value_network") if given.get(name) is None]
    if missing:
        raise TypeError(f"MBAEExploration needs {' and '.join(missing)}: MBAEExploration(spec, world_model, value_network)")
    for name, value in given.items():
        if not isinstance(value, TensorDictModuleBase):
            raise TypeError(f"MBAEExploration's {name} must be a TensorDictModuleBase, got {type(value).__name__}")
    return spec, given["world_model"], given["value_network"]
