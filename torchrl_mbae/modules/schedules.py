"""The reference code's annealing schedules, shared by the exploration modules."""
from __future__ import annotations

import math

import torch
from torch import nn

from torchrl_mbae.choices import TEMPERATURE_SCHEDULES
from torchrl_mbae.modules._checks import check_interval, check_positive, check_positive_int

__all__ = ["TemperatureSchedule", "log_temperature", "inverse_log_temperature"]


def log_temperature(
    frames: int, annealing_num_steps: int, *, exponent: float, minimum: float
) -> float:
    r"""The reference code's temperature ``τ(k) = clamp((1 - log(1 + k / K))^c, τ_min, 1)``.

    ``k`` is the number of frames seen, ``K = annealing_num_steps``, ``c = exponent`` and
    ``τ_min = minimum``. ``τ`` starts at 1, falls as ``k`` grows and stays at ``τ_min`` once
    it reaches it. (The reference code computed it per training round, ``k / K`` being the
    fraction of the rounds done, with ``c`` its ``initial_temperature`` and ``τ_min`` its
    ``min_epsilon``.)

    Edge case: past ``k / K = e - 1`` the base ``1 - log(1 + k / K)`` is negative, where a
    fractional power is undefined; ``τ`` is ``τ_min`` there, as the clamp gives just before.

    Args:
        frames (int): ``k``, frames seen so far (``>= 0``).
        annealing_num_steps (int): ``K`` (``> 0``).

    Keyword Args:
        exponent (float): ``c`` (``> 0``).
        minimum (float): ``τ_min``, in ``[0, 1]``.

    Examples:
        >>> from torchrl_mbae.modules.schedules import log_temperature
        >>> log_temperature(0, 100, exponent=3.0, minimum=0.35)
        1.0
        >>> round(log_temperature(10, 100, exponent=3.0, minimum=0.35), 4)
        0.7405
        >>> log_temperature(10_000, 100, exponent=3.0, minimum=0.35)
        0.35
    """
    base = max(1.0 - math.log1p(frames / annealing_num_steps), 0.0)
    return min(max(base**exponent, minimum), 1.0)


def inverse_log_temperature(
    frames: int, round_frames: int, *, initial: float, minimum: float
) -> float:
    r"""The reference code's temperature without an annealing schedule: ``τ = clamp(c / ln(r + 2), τ_min, 1)``.

    ``r = ⌊k / round_frames⌋`` is the number of whole training rounds done after ``k`` frames,
    ``c = initial`` (the reference code's ``initial_temperature``) and ``τ_min = minimum`` (its
    ``min_epsilon``). This is what a settings file without ``annealing_schedule`` ran, for example
    the paper's CACLA baseline on the particle world (``initial_temperature: 1.25``, rounds of
    10 episodes of 100 steps): ``τ`` is 1 for two rounds and reaches its floor of 0.35 after 34.

    Args:
        frames (int): ``k``, frames seen so far (``>= 0``).
        round_frames (int): frames per round (``> 0``).

    Keyword Args:
        initial (float): ``c`` (``> 0``).
        minimum (float): ``τ_min``, in ``[0, 1]``.

    Examples:
        >>> from torchrl_mbae.modules.schedules import inverse_log_temperature
        >>> inverse_log_temperature(1_999, 1_000, initial=1.25, minimum=0.35)  # round 1: 1.25 / ln 3 > 1
        1.0
        >>> round(inverse_log_temperature(2_000, 1_000, initial=1.25, minimum=0.35), 4)  # 1.25 / ln 4
        0.9017
        >>> inverse_log_temperature(34_000, 1_000, initial=1.25, minimum=0.35)
        0.35
    """
    rounds = frames // round_frames
    return min(max(initial / math.log(rounds + 2), minimum), 1.0)


class TemperatureSchedule(nn.Module):
    r"""The exploration temperature ``τ`` as a function of the frames collected: one object that the
    exploration gate and MBAE both read, so that one config section sets the one schedule they follow.

    ``kind="log"`` is :func:`log_temperature` (``annealing_num_steps``, ``exponent``, ``minimum``);
    ``kind="inverse_log"`` is :func:`inverse_log_temperature` (``round_frames``, ``initial``,
    ``minimum``). The modules that use it count their own frames and call :meth:`at`, which writes
    ``τ`` into the ``temperature`` buffer; two modules stepped with the same frames (as the trainer
    steps the gate and MBAE) read the same ``τ``, however many of them call it.

    Args:
        kind (str): ``"log"`` or ``"inverse_log"``. Defaults to ``"log"``.

    Keyword Args:
        annealing_num_steps (int): ``K``, in frames (``"log"``). Defaults to ``100_000``.
        exponent (float): ``c`` (``"log"``; the reference code's ``initial_temperature``). Defaults to ``3.0``.
        initial (float): the numerator (``"inverse_log"``; the reference code's ``initial_temperature``).
            Defaults to ``1.25``.
        round_frames (int): frames per round (``"inverse_log"``). Defaults to ``1000``.
        minimum (float): ``τ_min`` (the reference code's ``min_epsilon``). Defaults to ``0.25``.

    Attributes:
        temperature (Tensor): buffer, ``τ`` at the frames of the last :meth:`at` (1 before it).

    Examples:
        >>> schedule = TemperatureSchedule(annealing_num_steps=100, minimum=0.35)
        >>> round(schedule.at(10), 4), schedule.temperature  # log_temperature(10, 100, exponent=3.0, minimum=0.35)
        (0.7405, tensor(0.7405))
        >>> schedule.at(10_000), round(TemperatureSchedule("inverse_log", round_frames=1000, minimum=0.35).at(2_000), 4)
        (0.35, 0.9017)
    """

    def __init__(
        self,
        kind: str = "log",
        *,
        annealing_num_steps: int = 100_000,
        exponent: float = 3.0,
        initial: float = 1.25,
        round_frames: int = 1000,
        minimum: float = 0.25,
    ) -> None:
        if kind not in TEMPERATURE_SCHEDULES:
            raise ValueError(f"kind={kind!r}: expected one of {', '.join(TEMPERATURE_SCHEDULES)}")
        super().__init__()
        self.kind = kind
        self.annealing_num_steps = check_positive_int("annealing_num_steps", annealing_num_steps)
        self.round_frames = check_positive_int("round_frames", round_frames)
        check_positive("exponent", exponent)
        check_positive("initial", initial)
        check_interval("minimum", minimum, 0.0, 1.0)
        self.exponent, self.initial, self.minimum = exponent, initial, minimum
        self.register_buffer("temperature", torch.ones(()))

    def at(self, frames: int) -> float:
        """Sets the buffer to ``τ`` after ``frames`` frames, and returns ``τ`` at full precision."""
        if self.kind == "log":
            tau = log_temperature(frames, self.annealing_num_steps, exponent=self.exponent, minimum=self.minimum)
        else:
            tau = inverse_log_temperature(frames, self.round_frames, initial=self.initial, minimum=self.minimum)
        self.temperature.fill_(tau)
        return tau

    def extra_repr(self) -> str:
        if self.kind == "log":
            return f"log, annealing_num_steps={self.annealing_num_steps}, exponent={self.exponent}, minimum={self.minimum}"
        return f"inverse_log, round_frames={self.round_frames}, initial={self.initial}, minimum={self.minimum}"
