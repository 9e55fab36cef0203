"""``MembraneTarget-v0``: juggle the ball to a random target point."""
from __future__ import annotations

from typing import Any

import numpy as np

from torchrl_mbae_envs.membrane.base_env import REWARD_LENGTH_SCALE, MembraneEnv
from torchrl_mbae_envs.membrane.sim import checked_positive

#: The goal is reached when the ball's centre is within this distance (u) of the target: the
#: ball's radius, i.e. when the ball covers the target point.
GOAL_RADIUS = 2.0
GOAL_BONUS = 5.0
ACTION_COST = 2.0


def target_reward(ball_xy: np.ndarray, target_xy: np.ndarray, action: np.ndarray, *,
                  goal_radius: float = GOAL_RADIUS, distance_weight: float = 1.0) -> float:
    """The move-to-target reward: ``-w (dx^2 + dy^2) + 5 [within goal_radius] - 2 mean|a|``.

    ``dx, dy`` are the ball's offsets from the target in units of
    :data:`~torchrl_mbae_envs.membrane.base_env.REWARD_LENGTH_SCALE`; ``goal_radius`` is in model units;
    ``w`` is ``distance_weight`` (``REWARD_LENGTH_SCALE ** 2``, about 178, gives the original task's distance
    term, squared offsets in u, against the same bonus and action cost).

    Examples:
        >>> import numpy as np
        >>> target_reward(np.array([10.0, 5.0]), np.array([10.0, 5.0]), np.zeros(5))
        5.0
        >>> round(target_reward(np.array([10.0, 5.0]), np.array([23.35, 5.0]), np.ones(5)), 6)
        -3.0
    """
    offset = np.asarray(ball_xy, np.float64) - np.asarray(target_xy, np.float64)
    reward = -distance_weight * float(np.sum((offset / REWARD_LENGTH_SCALE) ** 2))
    if np.linalg.norm(offset) <= goal_radius:
        reward += GOAL_BONUS
    return reward - ACTION_COST * float(np.mean(np.abs(action)))


class MembraneTargetEnv(MembraneEnv):
    """Move the ball to a target point with the five-pin Membrane (MuJoCo).

    Observation (16, float64): target xy, ball xy, ball velocity xy, 5 pin positions, 5 pin
    velocities, in model units (u, u/s); every entry but the target carries Gaussian noise of
    std ``obs_noise_std``. Action (5, float32): pin-velocity commands in ``[-1, 1]``. Reward:
    :func:`target_reward`. The episode never terminates; ``gymnasium.make`` truncates it at 256
    steps (5.12 s). Each reset draws a new ball start, target and membrane shape.

    Keyword Args:
        distance_weight (float): the weight of the reward's distance term (:func:`target_reward`).
            Defaults to 1.0.
        **kwargs: those of :class:`~torchrl_mbae_envs.membrane.base_env.MembraneEnv`.

    Examples:
        >>> import gymnasium as gym
        >>> import envs
        >>> env = gym.make("MembraneTarget-v0", obs_noise_std=0.0)
        >>> observation, _ = env.reset(seed=0, options={"ball_xy": (13.35, 2.5), "target_xy": (13.35, 2.5),
        ...                                            "pin_positions": [0.0] * 5})
        >>> observation.shape
        (16,)
        >>> _, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0)
        >>> bool(info["at_goal"]), bool(reward > 4.9), terminated
        (True, True, False)
    """

    task = "target"
    observation_size = 16

    def __init__(self, *, distance_weight: float = 1.0, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.distance_weight = checked_positive("distance_weight", distance_weight, what="a positive number")

    def _observe(self) -> np.ndarray:
        sim = self.sim
        measured = self._measured(sim.ball_position, sim.ball_velocity, sim.pin_positions, sim.pin_velocities)
        return np.concatenate([sim.target, measured])

    def _reward(self, command: np.ndarray) -> tuple[float, bool, dict[str, Any]]:
        ball, target = self.sim.ball_position, self.sim.target
        distance = float(np.linalg.norm(ball - target))
        info = {"distance": distance, "at_goal": distance <= GOAL_RADIUS}
        return target_reward(ball, target, command, distance_weight=self.distance_weight), False, info
