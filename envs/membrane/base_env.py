"""What the Membrane gymnasium tasks share: the simulation, seeding, noise, actions and pictures."""
from __future__ import annotations

from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from torchrl_mbae_envs.membrane.sim import NUM_PINS, MembraneSim

#: Distances in the task rewards are measured in units of half the frame's width (13.35 u), the
#: normalisation of the original Box2D model's observations; this keeps the distance terms of
#: the same order as the action costs and bonuses.
REWARD_LENGTH_SCALE = 13.35


class MembraneEnv(gym.Env):
    """Base of the Membrane tasks: a :class:`~torchrl_mbae_envs.membrane.sim.MembraneSim` behind the gym API.

    Subclasses set :attr:`task` and :attr:`observation_size`, and implement :meth:`_observe` and
    :meth:`_reward`. Actions are the five pin-velocity commands in ``[-1, 1]``.

    Keyword Args:
        obs_noise_std: standard deviation of the Gaussian noise added to every measured
            observation entry (positions in u, velocities in u/s). Defaults to 0.01.
        substeps: physics steps per 1/50 s control period. Defaults to 10.
        render_mode: ``None``, ``"rgb_array"`` (MuJoCo's OpenGL renderer; raises a
            ``RuntimeError`` where no OpenGL context can be made) or ``"state_drawn"`` (an RGB
            picture drawn from the state with OpenCV; always works).
        render_width, render_height: picture size in pixels.

    Examples:
        >>> import gymnasium as gym
        >>> import envs
        >>> env = gym.make("MembraneTarget-v0", render_mode="state_drawn")
        >>> observation, info = env.reset(seed=0)
        >>> env.render().shape
        (600, 480, 3)
    """

    metadata = {"render_modes": ["rgb_array", "state_drawn"], "render_fps": 50}
    task: str
    observation_size: int

    def __init__(self, *, obs_noise_std: float = 0.01, substeps: int = 10, render_mode: str | None = None,
                 render_width: int = 480, render_height: int = 600) -> None:
        if not obs_noise_std >= 0.0:
            raise ValueError(f"obs_noise_std must be non-negative, got {obs_noise_std!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.obs_noise_std = float(obs_noise_std)
        self.render_mode = render_mode
        self.render_width, self.render_height = int(render_width), int(render_height)
        self.sim = MembraneSim(self.task, substeps=substeps)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(NUM_PINS,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(self.observation_size,), dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: a random state, or the one ``options`` gives.

        ``options`` takes the keyword arguments of :meth:`MembraneSim.reset` (for example
        ``pin_positions``, ``ball_xy``, ``target_xy``, ``box_positions``) to construct a state;
        what they leave out is drawn at random from the env's seeded generator.
        """
        super().reset(seed=seed)
        self.sim.reset(rng=self.np_random, **self._start_options(dict(options or {})))
        return self._observe(), {}

    def _start_options(self, options: dict[str, Any]) -> dict[str, Any]:
        """The :meth:`MembraneSim.reset` options of an episode's start, drawn after seeding; ``options`` as given."""
        return options

    def step(self, action: np.ndarray):
        command = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.sim.step(command)
        reward, terminated, info = self._reward(command)
        return self._observe(), reward, terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.sim.render(self.render_width, self.render_height)
        if self.render_mode == "state_drawn":
            return cv2.cvtColor(self.sim.draw(self.render_width, self.render_height), cv2.COLOR_BGR2RGB)
        return None

    def close(self) -> None:
        self.sim.close()

    def _measured(self, *values: np.ndarray) -> np.ndarray:
        """Concatenate measured quantities and add the observation noise."""
        clean = np.concatenate([np.ravel(v) for v in values])
        return clean + self.np_random.normal(0.0, self.obs_noise_std, size=clean.shape)

    def _observe(self) -> np.ndarray:
        raise NotImplementedError

    def _reward(self, command: np.ndarray) -> tuple[float, bool, dict[str, Any]]:
        """Reward, termination and info of the step that ``command`` (clipped) just drove."""
        raise NotImplementedError
