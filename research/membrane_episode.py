"""A trained Membrane policy against random and zero actions, and a picture strip of one episode.

Loads a ``train.py`` run with :func:`torchrl_mbae.pipeline.load.load_run`, evaluates the
deterministic policy, uniformly random actions and zero actions over the same episodes (the
pipeline's evaluation, same seeds; :func:`~research.policy_comparison.compare_with_baselines`),
prints them, and writes a PNG strip of state-drawn frames (every ``--every``-th step of one
deterministic episode). Writes the numbers to a JSON file beside the PNG. ``terminated`` in them
is the share of episodes that ended by termination: in the stack task, stacked.

Usage::

    python -m research.membrane_episode <run dir> --out docs/img/membrane_target_trained.png
"""
from __future__ import annotations

import argparse
import functools
from pathlib import Path

import cv2
import numpy as np
import torch
from omegaconf import DictConfig
from torchrl.envs.utils import ExplorationType, set_exploration_type

from research.policy_comparison import add_comparison_arguments, compare_with_baselines


def episode_strip(env, policy, *, every: int, steps: int, width: int = 240, height: int = 300) -> np.ndarray:
    """Frames of one deterministic episode of ``policy`` (an unbatched membrane ``GymEnv``), side by side."""
    sim = env.base_env._env.unwrapped.sim
    frames = []

    def record(_, td) -> None:
        step = int(td.get(("next", "step_count")))
        if step % every == 1:
            frame = sim.draw(width, height)
            cv2.putText(frame, f"t={step / 50:.2f}s", (28, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (40, 40, 40), 1,
                        cv2.LINE_AA)
            frames.append(frame)

    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        env.rollout(steps, policy, callback=record, break_when_any_done=False)
    return np.hstack(frames)


def write_strip(env, policy, cfg: DictConfig, path: Path, *, every: int) -> dict:
    """Write :func:`episode_strip` of a whole episode to ``path``, and no entries for the JSON file."""
    cv2.imwrite(str(path), episode_strip(env, policy, every=every, steps=cfg.env.max_episode_steps))
    return {}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_comparison_arguments(parser, episodes=50)
    parser.add_argument("--every", type=int, default=32, help="a frame every this many steps")
    args = parser.parse_args(argv)
    return compare_with_baselines(
        args.run, picture=args.out, write_picture=functools.partial(write_strip, every=args.every),
        episodes=args.episodes, seed=args.seed, eval_seed=args.eval_seed, by_start=args.by_start,
    )


if __name__ == "__main__":
    main()
