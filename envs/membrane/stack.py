"""``MembraneStack-v1``: stack one box on the other."""
from __future__ import annotations

from typing import Any

import numpy as np

from torchrl_mbae_envs.membrane.base_env import REWARD_LENGTH_SCALE, MembraneEnv
from torchrl_mbae_envs.membrane.sim import checked_positive

ACTION_COST = 0.05
STACKED_BONUS = 10.0
#: Both boxes slower than this (u/s) count as at rest.
REST_SPEED = 0.5
#: Horizontal offsets (u) within which the top box counts as nearly stacked, and as stacked:
#: the original task's 2 and 1.5 (for 4 u boxes).
NEARLY_STACKED_DX = 2.0
STACKED_DX = 1.5
#: The top box's bottom face at most this far (u) from the bottom box's top face: the original's 0.2.
STACKED_DY = 0.2
#: Stacked boxes' faces are parallel within this angle (rad), modulo a quarter turn.
STACKED_TILT = 0.1


def face_angle(angle: np.ndarray | float) -> np.ndarray:
    """A box's angle modulo a quarter turn, in ``[-pi/4, pi/4)``: a square looks the same every 90 degrees.

    Examples:
        >>> float(face_angle(np.pi / 2 + 0.1).round(6))
        0.1
    """
    return (np.asarray(angle, np.float64) + np.pi / 4) % (np.pi / 2) - np.pi / 4


def stack_reward(box_positions: np.ndarray, box_velocities: np.ndarray, box_angles: np.ndarray,
                 action: np.ndarray, *, box_side: float) -> tuple[float, bool, bool]:
    """The stacking reward and its rules, for either box on top of the other.

    With the higher box as the top one, ``dx`` is its horizontal offset from the lower box and
    ``dy`` its height above the lower box minus one box side, both in units of
    :data:`~torchrl_mbae_envs.membrane.base_env.REWARD_LENGTH_SCALE`. The reward is
    ``-|dx| - |dy| - side - 0.05 sum|a|`` (``side``, the box side in the same units, is a cost per
    step); *nearly stacked* (within :data:`NEARLY_STACKED_DX` horizontally and :data:`STACKED_DY`
    vertically) adds ``NEARLY_STACKED_DX - |dx|`` in the same units; *stacked at rest* (within
    :data:`STACKED_DX` and :data:`STACKED_DY`, faces parallel within :data:`STACKED_TILT`, both
    boxes slower than :data:`REST_SPEED`) adds 10 and ends the episode.

    Every step before the stack costs, as in the original task, whose distance term ``-|Δx| - |Δy|``
    counts the full height difference: so ending the episode stacked is worth more than keeping the
    boxes nearly stacked and moving. ``MembraneStack-v0`` paid up to +2 per nearly stacked step
    against a one-off +10, and there the best policy never let a stack come to rest (docs/membrane.md).

    Args:
        box_positions: ``(2, 2)`` box centres. box_velocities: ``(2, 2)``. box_angles: ``(2,)``.
        action: ``(5,)``.

    Keyword Args:
        box_side: side length of the boxes (u).

    Returns:
        ``(reward, nearly_stacked, stacked)``; ``stacked`` is the termination.

    Examples:
        >>> import numpy as np
        >>> reward, nearly, stacked = stack_reward(np.array([[10.0, 2.5], [10.0, 6.5]]), np.zeros((2, 2)),
        ...                                        np.zeros(2), np.zeros(5), box_side=4.0)
        >>> round(reward, 4), nearly, stacked
        (9.8502, True, True)
    """
    positions = np.asarray(box_positions, np.float64)
    order = np.argsort(positions[:, 1])
    bottom, top = positions[order]
    offset_x, offset_y = float(top[0] - bottom[0]), float(top[1] - bottom[1] - box_side)
    dx, dy = abs(offset_x) / REWARD_LENGTH_SCALE, abs(offset_y) / REWARD_LENGTH_SCALE
    reward = -dx - dy - box_side / REWARD_LENGTH_SCALE - ACTION_COST * float(np.sum(np.abs(action)))
    nearly_stacked = bool(abs(offset_x) < NEARLY_STACKED_DX and abs(offset_y) < STACKED_DY)
    angles = np.asarray(box_angles, np.float64)
    parallel = abs(float(face_angle(angles[order[1]] - angles[order[0]]))) < STACKED_TILT
    at_rest = float(np.max(np.linalg.norm(box_velocities, axis=1))) < REST_SPEED
    stacked = nearly_stacked and abs(offset_x) < STACKED_DX and parallel and at_rest
    if nearly_stacked:
        reward += NEARLY_STACKED_DX / REWARD_LENGTH_SCALE - dx
    if stacked:
        reward += STACKED_BONUS
    return reward, nearly_stacked, stacked


class MembraneStackEnv(MembraneEnv):
    """Stack one box on the other with the five-pin Membrane (MuJoCo).

    Observation (20, float64): box 0 xy, box 1 xy, box 0 velocity xy, box 1 velocity xy, 5 pin
    positions, 5 pin velocities (model units: u, u/s), and the two boxes' :func:`face_angle`
    (rad), each entry with Gaussian noise of std ``obs_noise_std``. Action (5, float32):
    pin-velocity commands in ``[-1, 1]``. Reward and termination: :func:`stack_reward`;
    ``gymnasium.make`` truncates at 256 steps; ``info["stacked"]`` says whether the episode
    ended stacked. Each reset starts as the original task did: a flat membrane, box 0 on it and
    box 1 dropped from just above box 0's height, at random x positions.

    Keyword Args:
        start_offset (float, optional): a start-state curriculum: box 1 starts within this
            horizontal distance (u) of box 0, so that small values start on or beside a stack.
            Defaults to ``None``, the task's own starts (independent x positions).
        start_offset_share (float): the share of starts, drawn episode by episode, that take
            ``start_offset``; the others are the task's own, so that one run trains on both.
            In ``(0, 1]``; without a ``start_offset`` every start is the task's own (so that an
            evaluation's ``start_offset=None`` alone evaluates on them). Defaults to 1.
        **kwargs: those of :class:`~torchrl_mbae_envs.membrane.base_env.MembraneEnv`.

    Examples:
        >>> import gymnasium as gym
        >>> import torchrl_mbae_envs
        >>> env = gym.make("MembraneStack-v1")
        >>> observation, _ = env.reset(seed=0)
        >>> observation.shape
        (20,)
        >>> near = gym.make("MembraneStack-v1", start_offset=1.0).unwrapped
        >>> _ = near.reset(seed=0)
        >>> bool(abs(near.sim.box_positions[1, 0] - near.sim.box_positions[0, 0]) <= 1.0)
        True
        >>> mixed = gym.make("MembraneStack-v1", start_offset=1.0, start_offset_share=0.5).unwrapped
        >>> gaps = [abs(o[2] - o[0]) for o in (mixed.reset(seed=seed)[0] for seed in range(40))]
        >>> 5 < sum(bool(gap > 1.1) for gap in gaps) < 35  # some starts near, the others the task's own
        True
    """

    task = "stack"
    observation_size = 20

    def __init__(self, *, start_offset: float | None = None, start_offset_share: float = 1.0, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # None: the task's own starts
        if start_offset is not None:
            start_offset = checked_positive("start_offset", start_offset, what="a positive distance in u")
        if not (isinstance(start_offset_share, (int, float)) and 0.0 < start_offset_share <= 1.0):
            raise ValueError(f"start_offset_share={start_offset_share!r}: must be in (0, 1]")
        self.start_offset = start_offset
        self.start_offset_share = float(start_offset_share)

    def _start_options(self, options: dict[str, Any]) -> dict[str, Any]:
        if self.start_offset is None or "box_positions" in options:
            return options
        # the coin is drawn only for a share below 1, so that the curriculum alone keeps its random numbers
        if self.start_offset_share == 1.0 or self.np_random.random() < self.start_offset_share:
            options.setdefault("box1_offset", self.start_offset)
        return options

    def _observe(self) -> np.ndarray:
        sim = self.sim
        return self._measured(sim.box_positions, sim.box_velocities, sim.pin_positions, sim.pin_velocities,
                              face_angle(sim.box_angles))

    def _reward(self, command: np.ndarray) -> tuple[float, bool, dict[str, Any]]:
        sim = self.sim
        reward, nearly_stacked, stacked = stack_reward(
            sim.box_positions, sim.box_velocities, sim.box_angles, command, box_side=2.0 * sim.geometry.box_half_size)
        return reward, stacked, {"nearly_stacked": nearly_stacked, "stacked": stacked}
