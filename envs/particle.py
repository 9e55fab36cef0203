"""N-dimensional particle navigation, the paper's scalability benchmark (docs/design.md, "Environments").

A particle moves in the box ``[-bound, bound]^N`` towards a target. The whole batch is stepped in a
handful of tensor operations, so thousands of environments run as one.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

__all__ = ["ParticleEnv"]


class ParticleEnv(EnvBase):
    """Batched N-D particle navigation in pure torch.

    The agent and the target are drawn uniformly in ``[-bound, bound]^N`` at reset. The observation is
    ``target - position``. The action, in ``[-1, 1]^N``, is added to the position. Every step is
    rewarded ``-dist / 16``. A move that would leave the box or end inside an obstacle is refused (the
    particle stays where it is) and costs an extra ``-2``. Reaching within ``goal_radius`` of the
    target gives ``+2`` and terminates the episode; episodes are truncated after ``max_steps`` steps.

    The obstacles are points of collision radius ``obstacle_radius`` at every corner of the cubes of
    half-width 4 and 8 centred on the origin: ``±8·1``, ``±4·1`` and all mixed-sign corners
    (``2 · 2^N`` points). Collision is tested against the nearest corner, ``sign(p) · c``, so the test is
    O(N) however many corners there are.

    The observation does not show the walls: a refused move depends on the position, which it
    hides. ``observe_position=True`` appends the position to the observation (``2N`` dimensions),
    which makes the state Markov for the wall penalty.

    The env is stateless: the position, the target and the elapsed step count travel in the
    tensordict (``"position"``, ``"target"``, ``"elapsed"``). ``env.reset(td, set_state=True)`` starts
    from the positions and targets given in ``td``.

    Args:
        n_dims (int): dimension of the world. Defaults to 10, as in the paper.

    Keyword Args:
        batch_size (sequence of int): number of independent environments. Defaults to ``()``.
        obstacles (bool): whether the point obstacles exist. Defaults to ``True``.
        observe_position (bool): append the position to the observation. Defaults to ``False``
            (the paper's state, ``target - position``).
        max_steps (int): episode length before truncation. Defaults to 100.
        bound (float): half-width of the box. Defaults to 8.
        goal_radius (float): distance to the target that counts as reached. Defaults to 0.1.
        obstacle_radius (float): collision radius of each obstacle. Defaults to 0.1.
        device (torch.device, optional): where the tensors live.
        seed (int, optional): seed of the env's own generator.

    Examples:
        >>> import torch
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> env = ParticleEnv(n_dims=3, batch_size=[4], seed=0)
        >>> td = env.rollout(5)
        >>> td["next", "reward"].shape
        torch.Size([4, 5, 1])
        >>> bool((td["observation"] - (td["target"] - td["position"])).abs().max() < 1e-6)
        True
    """

    _supports_set_state = True
    # the reward's distance scale, from the paper's reference code
    _distance_scale = 16.0
    _refused_penalty = 2.0
    _goal_bonus = 2.0
    _obstacle_corners = (4.0, 8.0)

    def __init__(
        self,
        n_dims: int = 10,
        *,
        batch_size: Sequence[int] | torch.Size = (),
        obstacles: bool = True,
        observe_position: bool = False,
        max_steps: int = 100,
        bound: float = 8.0,
        goal_radius: float = 0.1,
        obstacle_radius: float = 0.1,
        device: torch.device | str | None = None,
        seed: int | None = None,
    ) -> None:
        if int(n_dims) < 1:
            raise ValueError(f"n_dims={n_dims!r}: must be a positive integer")
        if int(max_steps) < 1:
            raise ValueError(f"max_steps={max_steps!r}: must be a positive integer")
        for name, value in (("bound", bound), ("goal_radius", goal_radius), ("obstacle_radius", obstacle_radius)):
            if not value > 0:
                raise ValueError(f"{name}={value!r}: must be positive")
        super().__init__(device=device, batch_size=torch.Size(batch_size))
        self.n_dims = int(n_dims)
        self.obstacles = bool(obstacles)
        self.observe_position = bool(observe_position)
        self.max_steps = int(max_steps)
        self.bound = float(bound)
        self.goal_radius = float(goal_radius)
        self.obstacle_radius = float(obstacle_radius)
        self.rng = torch.Generator(device=self.device)
        self._make_specs()
        self.set_seed(seed if seed is not None else int(torch.empty((), dtype=torch.int64).random_()))

    def _make_specs(self) -> None:
        shape = (*self.batch_size, self.n_dims)
        observation_shape = (*self.batch_size, self.n_dims * (2 if self.observe_position else 1))
        bounded_position = Bounded(-self.bound, self.bound, shape=shape, device=self.device)
        self.observation_spec = Composite(
            observation=Unbounded(shape=observation_shape, device=self.device),
            position=bounded_position,
            target=bounded_position.clone(),
            elapsed=Unbounded(shape=(*self.batch_size, 1), dtype=torch.int64, device=self.device),
            shape=self.batch_size,
            device=self.device,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=shape, device=self.device)
        self.reward_spec = Unbounded(shape=(*self.batch_size, 1), device=self.device)
        flag = Categorical(2, shape=(*self.batch_size, 1), dtype=torch.bool, device=self.device)
        self.done_spec = Composite(
            done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=self.batch_size, device=self.device
        )

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self.rng.manual_seed(int(seed))

    def in_obstacle(self, position: torch.Tensor) -> torch.Tensor:
        """Whether each position lies inside an obstacle (a bool tensor of shape ``position.shape[:-1]``)."""
        if not self.obstacles:
            return torch.zeros(position.shape[:-1], dtype=torch.bool, device=position.device)
        magnitude = position.abs()
        hit = torch.zeros(position.shape[:-1], dtype=torch.bool, device=position.device)
        for corner in self._obstacle_corners:
            hit |= torch.linalg.vector_norm(magnitude - corner, dim=-1) < self.obstacle_radius
        return hit

    def _sample_free(self, shape: torch.Size) -> torch.Tensor:
        """Uniform positions in the box, redrawn where they fall inside an obstacle."""
        low = -self.bound
        width = 2 * self.bound
        sample = torch.rand((*shape, self.n_dims), generator=self.rng, device=self.device) * width + low
        bad = self.in_obstacle(sample)
        while bad.any():
            redraw = torch.rand((int(bad.sum()), self.n_dims), generator=self.rng, device=self.device)
            sample[bad] = redraw * width + low
            bad = self.in_obstacle(sample)
        return sample

    def _sample_episode_starts(self, shape: torch.Size) -> tuple[torch.Tensor, torch.Tensor]:
        position = self._sample_free(shape)
        target = self._sample_free(shape)
        # an episode that starts on its goal teaches nothing
        solved = torch.linalg.vector_norm(target - position, dim=-1) < self.goal_radius
        while solved.any():
            target[solved] = self._sample_free(torch.Size([int(solved.sum())]))
            solved = torch.linalg.vector_norm(target - position, dim=-1) < self.goal_radius
        return position, target

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        shape = self.batch_size
        if kwargs.get("set_state") and tensordict is not None:
            position = tensordict.get("position").to(self.device, torch.float32).expand(*shape, self.n_dims)
            target = tensordict.get("target").to(self.device, torch.float32).expand(*shape, self.n_dims)
            self._check_placed_state(position, target)
        else:
            position, target = self._sample_episode_starts(shape)
        reset_mask = tensordict.get("_reset", None) if tensordict is not None else None
        if reset_mask is not None and tensordict.get("position", None) is not None:
            # partial reset: the environments that are not reset keep their state
            keep = ~reset_mask.reshape(*shape, 1)
            position = torch.where(keep, tensordict.get("position"), position)
            target = torch.where(keep, tensordict.get("target"), target)
            elapsed = torch.where(keep, tensordict.get("elapsed"), torch.zeros_like(tensordict.get("elapsed")))
        else:
            elapsed = torch.zeros((*shape, 1), dtype=torch.int64, device=self.device)
        return TensorDict(
            {
                "observation": self._observe(position, target),
                "position": position,
                "target": target,
                "elapsed": elapsed,
            },
            batch_size=shape,
            device=self.device,
        )

    def _observe(self, position: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        offset = target - position
        return torch.cat([offset, position], -1) if self.observe_position else offset

    def _check_placed_state(self, position: torch.Tensor, target: torch.Tensor) -> None:
        for name, value in (("position", position), ("target", target)):
            if not torch.isfinite(value).all() or (value.abs() > self.bound).any():
                raise ValueError(
                    f"set_state {name}={value.tolist()}: every coordinate must be finite and within "
                    f"[-{self.bound}, {self.bound}]"
                )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        position = tensordict.get("position")
        target = tensordict.get("target")
        elapsed = tensordict.get("elapsed") + 1
        # a NaN action is refused like a move into a wall
        action = tensordict.get("action").clamp(-1.0, 1.0)
        proposal = position + action
        refused = (
            (proposal.abs() > self.bound).any(-1)
            | self.in_obstacle(proposal)
            | ~torch.isfinite(proposal).all(-1)
        ).unsqueeze(-1)
        position = torch.where(refused, position, proposal)
        distance = torch.linalg.vector_norm(target - position, dim=-1, keepdim=True)
        reached = distance < self.goal_radius
        reward = (
            -distance / self._distance_scale
            - self._refused_penalty * refused.float()
            + self._goal_bonus * reached.float()
        )
        truncated = (elapsed >= self.max_steps) & ~reached
        return TensorDict(
            {
                "observation": self._observe(position, target),
                "position": position,
                "target": target,
                "elapsed": elapsed,
                "reward": reward,
                "terminated": reached,
                "truncated": truncated,
                "done": reached | truncated,
            },
            batch_size=self.batch_size,
            device=self.device,
        )
