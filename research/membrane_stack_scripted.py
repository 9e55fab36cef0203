"""Is ``MembraneStack-v1`` possible? A planner on the true simulator stacks the boxes.

:class:`StackPlanner` is the cross-entropy method over short open-loop command sequences, each
candidate scored by running it on the environment's own simulation (saved and restored around
every plan) with the task's reward, :func:`~torchrl_mbae_envs.membrane.stack.stack_reward`. It
is a controller that knows the exact physics, not a learner: what it shows is that stacking is
reachable from the task's random starts within an episode, and how.

The script runs it on episodes of the gymnasium env, prints the stacking share, writes the
numbers to a JSON file and a strip of state-drawn frames of one stacked episode to a PNG::

    python -m research.membrane_stack_scripted --episodes 10 \\
        --out docs/img/membrane_stack_scripted.png --json docs/img/membrane_stack_scripted.json
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import gymnasium as gym
import mujoco
import numpy as np

import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)
from torchrl_mbae_envs.membrane.sim import NUM_PINS, MembraneSim
from torchrl_mbae_envs.membrane.stack import stack_reward


class StackPlanner:
    """Cross-entropy planning of pin commands for the stack task, on the simulation itself.

    A plan is ``knots`` commands, each held for ``hold`` control steps. Each call runs
    ``iterations`` rounds of: sample ``population`` plans around the current mean, score each by
    its summed stack reward on the simulation (a plan that stacks stops there and adds
    ``stacked_value``), refit mean and std to the best ``elites``. It returns the first command
    of the mean plan, to be held for ``hold`` steps; the next call starts from the rest of the
    plan. The simulation's state is the same after a call as before it.

    Keyword Args:
        knots: commands per plan. hold: control steps each command is held.
        population, elites, iterations: the cross-entropy method's sizes.
        init_std: the sampling std of a fresh knot (commands are in ``[-1, 1]``).
        stacked_value: added to the score of a plan that ends stacked at rest.
        seed: seed of the sampling.

    Examples:
        >>> import numpy as np
        >>> from torchrl_mbae_envs.membrane.sim import MembraneSim
        >>> sim = MembraneSim("stack", seed=0)
        >>> planner = StackPlanner(knots=2, hold=2, population=4, elites=2, iterations=1, seed=0)
        >>> before = sim.data.qpos.copy()
        >>> command = planner(sim)
        >>> command.shape, bool(np.all(np.abs(command) <= 1.0)), bool(np.all(sim.data.qpos == before))
        ((5,), True, True)
    """

    def __init__(self, *, knots: int = 6, hold: int = 5, population: int = 32, elites: int = 6,
                 iterations: int = 3, init_std: float = 0.8, stacked_value: float = 50.0,
                 seed: int | None = None) -> None:
        for name, value in (("knots", knots), ("hold", hold), ("population", population),
                            ("iterations", iterations)):
            if value < 1:
                raise ValueError(f"{name} must be at least 1, got {value!r}")
        if not 1 <= elites <= population:
            raise ValueError(f"elites must be in [1, population={population}], got {elites!r}")
        self.knots, self.hold, self.population, self.elites = knots, hold, population, elites
        self.iterations, self.init_std, self.stacked_value = iterations, init_std, stacked_value
        self._rng = np.random.default_rng(seed)
        self.reset()

    def reset(self) -> None:
        """Forget the current plan (call at the start of an episode)."""
        self._mean = np.zeros((self.knots, NUM_PINS))

    def __call__(self, sim: MembraneSim) -> np.ndarray:
        snapshot = mujoco.MjData(sim.model)
        mujoco.mj_copyData(snapshot, sim.model, sim.data)
        mean, std = self._mean, np.full_like(self._mean, self.init_std)
        for _ in range(self.iterations):
            plans = np.clip(mean + std * self._rng.standard_normal((self.population, *mean.shape)), -1.0, 1.0)
            plans[0] = mean  # the incumbent competes too
            scores = np.array([self._score(sim, snapshot, plan) for plan in plans])
            elite = plans[np.argsort(scores)[-self.elites:]]
            mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.05
        self._mean = np.vstack([mean[1:], mean[-1:]])  # receding horizon: keep the rest of the plan
        return mean[0]

    def _score(self, sim: MembraneSim, snapshot: mujoco.MjData, plan: np.ndarray) -> float:
        box_side = 2.0 * sim.geometry.box_half_size
        total = 0.0
        for command in plan:
            for _ in range(self.hold):
                sim.step(command)
                reward, _, stacked = stack_reward(sim.box_positions, sim.box_velocities, sim.box_angles, command,
                                                  box_side=box_side)
                total += reward
                if stacked:
                    mujoco.mj_copyData(sim.data, sim.model, snapshot)
                    return total + self.stacked_value
        mujoco.mj_copyData(sim.data, sim.model, snapshot)
        return total


def run_episode(env: gym.Env, planner: StackPlanner, *, seed: int, frame_every: int = 0,
                frame_size: tuple[int, int] = (240, 300)) -> dict:
    """One episode of ``MembraneStack-v1`` under ``planner``: return, length, whether it stacked, frames.

    ``frame_every > 0`` draws the state after every ``frame_every``-th step and the last one.
    """
    env.reset(seed=seed)
    planner.reset()
    sim = env.unwrapped.sim
    total, steps, stacked, frames, done = 0.0, 0, False, [], False
    while not done:
        command = planner(sim).astype(np.float32)
        for _ in range(planner.hold):
            _, reward, terminated, truncated, info = env.step(command)
            total, steps, stacked = total + reward, steps + 1, info["stacked"]
            done = terminated or truncated
            if frame_every and (steps % frame_every == 0 or done):
                frames.append(_labelled(sim.draw(*frame_size), f"t={steps / 50:.2f}s"))
            if done:
                break
    return {"seed": seed, "return": total, "length": steps, "stacked": bool(stacked),
            "final_box_positions": sim.box_positions.round(3).tolist(),
            "final_box_angles": sim.box_angles.round(3).tolist(), "frames": frames}


def _labelled(frame: np.ndarray, text: str) -> np.ndarray:
    cv2.putText(frame, text, (28, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (40, 40, 40), 1, cv2.LINE_AA)
    return frame


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0, help="episodes use env seeds first-seed, first-seed+1, ...")
    parser.add_argument("--out", type=Path, required=True, help="PNG strip of the first stacked episode")
    parser.add_argument("--json", type=Path, required=True, help="per-episode results")
    parser.add_argument("--every", type=int, default=15, help="a frame every this many steps")
    parser.add_argument("--population", type=int, default=32)
    args = parser.parse_args(argv)

    env = gym.make("MembraneStack-v1")
    planner = StackPlanner(population=args.population, seed=0)
    episodes, strip_seed = [], None
    for seed in range(args.first_seed, args.first_seed + args.episodes):
        start = time.perf_counter()
        episode = run_episode(env, planner, seed=seed, frame_every=args.every if strip_seed is None else 0)
        frames = episode.pop("frames")
        if episode["stacked"] and strip_seed is None:
            strip_seed = seed
            args.out.parent.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(args.out), np.hstack(frames))
        episode["seconds"] = round(time.perf_counter() - start, 1)
        episodes.append(episode)
        print(json.dumps(episode), flush=True)
    share = sum(e["stacked"] for e in episodes) / len(episodes)
    result = {"command": "python -m research.membrane_stack_scripted " + " ".join(argv or []),
              "planner": {"knots": planner.knots, "hold": planner.hold, "population": planner.population,
                          "elites": planner.elites, "iterations": planner.iterations},
              "stacked_share": share, "strip_seed": strip_seed, "picture": str(args.out), "episodes": episodes}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(f"stacked in {share:.0%} of {len(episodes)} episodes")
    return result


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
