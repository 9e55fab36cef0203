"""``MembraneStack-v0``: stack one box on the other."""
from __future__ import annotations

from typing import Any

import numpy as np

from torchrl_mbae_envs.membrane.base_env import REWARD_LENGTH_SCALE, MembraneEnv

ACTION_COST = 0.05
STACKED_BONUS = 10.0
#: Both boxes slower than this (u/s) count as at rest.
REST_SPEED = 0.5


def stack_reward(box_positions: np.ndarray, box_velocities: np.ndarray, action: np.ndarray, *,
                 box_side: float) -> tuple[float, bool, bool]:
    """The stacking reward and its rules, for either box on top of the other.

    With the higher box as the top one, ``dx`` is its horizontal offset from the lower box and
    ``dy`` its height above the lower box minus one box side, both in units of
    :data:`~torchrl_mbae_envs.membrane.base_env.REWARD_LENGTH_SCALE`. The reward is
    ``-|dx| - |dy| - 0.05 sum|a|``; *nearly stacked* (offsets within half a side horizontally and
    a quarter side vertically) adds ``2 - |dx|``; *stacked at rest* (nearly stacked with both
    boxes slower than :data:`REST_SPEED`) adds 10 and ends the episode.

    Args:
        box_positions: ``(2, 2)`` box centres. box_velocities: ``(2, 2)``. action: ``(5,)``.

    Keyword Args:
        box_side: side length of the boxes (u).

    Returns:
        ``(reward, nearly_stacked, stacked)``; ``stacked`` is the termination.

    Examples:
        >>> import numpy as np
        >>> reward, nearly, stacked = stack_reward(np.array([[10.0, 2.5], [10.0, 6.5]]), np.zeros((2, 2)),
        ...                                        np.zeros(5), box_side=4.0)
        >>> reward, nearly, stacked
        (12.0, True, True)
    """
    positions = np.asarray(box_positions, np.float64)
    bottom, top = positions[np.argsort(positions[:, 1])]
    offset_x, offset_y = float(top[0] - bottom[0]), float(top[1] - bottom[1] - box_side)
    dx, dy = abs(offset_x) / REWARD_LENGTH_SCALE, abs(offset_y) / REWARD_LENGTH_SCALE
    reward = -dx - dy - ACTION_COST * float(np.sum(np.abs(action)))
    nearly_stacked = bool(abs(offset_x) < box_side / 2 and abs(offset_y) < box_side / 4)
    stacked = nearly_stacked and float(np.max(np.linalg.norm(box_velocities, axis=1))) < REST_SPEED
    if nearly_stacked:
        reward += 2.0 - dx
    if stacked:
        reward += STACKED_BONUS
    return reward, nearly_stacked, stacked


class MembraneStackEnv(MembraneEnv):
    """Stack one box on the other with the five-pin Membrane (MuJoCo).

    Observation (18, float64): box 0 xy, box 1 xy, box 0 velocity xy, box 1 velocity xy, 5 pin
    positions, 5 pin velocities, in model units (u, u/s), each entry with Gaussian noise of std
    ``obs_noise_std``. Action (5, float32): pin-velocity commands in ``[-1, 1]``. Reward and
    termination: :func:`stack_reward`; ``gymnasium.make`` truncates at 256 steps. Each reset
    drops the two boxes at random, non-overlapping places onto a random membrane shape.

    Keyword arguments are those of :class:`~torchrl_mbae_envs.membrane.base_env.MembraneEnv`.

    Examples:
        >>> import gymnasium as gym
        >>> import envs
        >>> env = gym.make("MembraneStack-v0")
        >>> observation, _ = env.reset(seed=0)
        >>> observation.shape
        (18,)
    """

    task = "stack"
    observation_size = 18

    def _observe(self) -> np.ndarray:
        sim = self.sim
        return self._measured(sim.box_positions, sim.box_velocities, sim.pin_positions, sim.pin_velocities)

    def _reward(self, command: np.ndarray) -> tuple[float, bool, dict[str, Any]]:
        reward, nearly_stacked, stacked = stack_reward(
            self.sim.box_positions, self.sim.box_velocities, command, box_side=2.0 * self.sim.geometry.box_half_size)
        return reward, stacked, {"nearly_stacked": nearly_stacked, "stacked": stacked}
