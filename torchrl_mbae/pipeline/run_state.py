"""A run's progress and random streams: what a checkpoint holds besides the agent and the replay buffer."""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch
from torchrl.collectors import BaseCollector
from torchrl.envs import EnvBase

from torchrl_mbae.pipeline.checkpoint import rng_state, set_rng_state
from torchrl_mbae.pipeline.collector import collector_env_state, load_collector_env_state

__all__ = ["RunState", "env_generator"]

_RUNTIME = ("rng", "env_rng", "eval_env_rng", "carrier")


def env_generator(env: EnvBase) -> torch.Generator | None:
    """The torch generator of a pure-torch env (the particle world), whose draws a resume continues."""
    # read from the instance dict, since batched envs forward unknown attributes to closed workers
    generator = vars(env.base_env).get("rng")
    return generator if isinstance(generator, torch.Generator) else None


@dataclass
class RunState:
    """How far a run is, and the random streams and env state that a resume continues from.

    Besides the counters, :meth:`state_dict` holds the global RNG states, the generators of the
    training and evaluation envs and, given a collector that steps the run's own envs, the envs'
    state between two steps (the collector's *carrier*), so that a resumed run continues the very
    episodes in progress. :meth:`load_state_dict` restores the counters and the RNG streams, and keeps
    the rest for :meth:`restore_runtime`, which the run calls again once its collector exists:
    building a collector resets the envs and may draw random numbers.

    Attributes:
        frames: frames collected.
        updates: replay updates run (every learner's world model; the off-policy learners' own steps).
        on_policy_steps: an on-policy learner's optimisation steps on its collected batches.
        update_credit: updates owed to the collected frames (``optim.utd_ratio``): a fraction, or more
            after a stop that cut an update loop short.
        last_eval: the last evaluation's mean return (shown, not saved).
        last_eval_frames: the frame of the last evaluation, ``None`` before the first.
        generators: the torch generators of the training env and the eval env (see :func:`env_generator`).

    Examples:
        >>> import torch
        >>> env_rng = torch.Generator().manual_seed(0)
        >>> state = RunState(frames=500, updates=62, update_credit=0.5, generators=(env_rng, None))
        >>> saved, first = state.state_dict(), torch.rand(1, generator=env_rng)
        >>> resumed = RunState(generators=(env_rng, None))
        >>> resumed.load_state_dict(saved)
        >>> (resumed.frames, resumed.updates, resumed.update_credit), bool(torch.rand(1, generator=env_rng) == first)
        ((500, 62, 0.5), True)
    """

    frames: int = 0
    updates: int = 0
    on_policy_steps: int = 0
    update_credit: float = 0.0
    last_eval: float | None = None
    last_eval_frames: int | None = None
    generators: tuple[torch.Generator | None, torch.Generator | None] = (None, None)
    # a loaded checkpoint's RNG states and carrier
    _loaded: dict[str, Any] | None = field(default=None, repr=False)

    def state_dict(self, collector: BaseCollector | None = None, *, keep_resumed_carrier: bool = False) -> dict[str, Any]:
        """The counters, the RNG states and a carrier: that of ``collector`` (a single-process collector at a
        batch boundary) for a pure-torch env, else with ``keep_resumed_carrier`` the one this run resumed with
        (a run that has not collected yet continues the same episodes), else none."""
        if collector is not None and self.generators[0] is not None:
            carrier = collector_env_state(collector)
        else:
            carrier = self.resumed_carrier if keep_resumed_carrier else None
        env_rng, eval_env_rng = (None if generator is None else generator.get_state() for generator in self.generators)
        return {
            "frames": self.frames,
            "updates": self.updates,
            "on_policy_steps": self.on_policy_steps,
            "update_credit": self.update_credit,
            "last_eval_frames": self.last_eval_frames,
            "rng": rng_state(),
            "env_rng": env_rng,
            "eval_env_rng": eval_env_rng,
            "carrier": carrier,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restores the counters and the RNG streams of a :meth:`state_dict` (a checkpoint)."""
        self.frames, self.updates, self.update_credit = state["frames"], state["updates"], state["update_credit"]
        self.on_policy_steps = state.get("on_policy_steps", 0)  # not in the first checkpoints
        self.last_eval_frames = state.get("last_eval_frames", self.frames)
        self._loaded = {key: state.get(key) for key in _RUNTIME}
        self.restore_runtime()

    @property
    def resumed_carrier(self) -> dict[str, Any] | None:
        """The carrier of the checkpoint loaded (``None`` for a fresh run)."""
        return None if self._loaded is None else self._loaded["carrier"]

    def restore_runtime(self, collector: BaseCollector | None = None) -> None:
        """Restores the loaded RNG states and generators, and the carrier into ``collector`` if one is given."""
        if self._loaded is None:
            return
        set_rng_state(self._loaded["rng"])
        for generator, saved in zip(self.generators, (self._loaded["env_rng"], self._loaded["eval_env_rng"])):
            if generator is not None and saved is not None:
                generator.set_state(saved)
        if collector is not None and self._loaded["carrier"] is not None:
            load_collector_env_state(collector, self._loaded["carrier"])
