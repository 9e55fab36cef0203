"""A trained Membrane policy against random and zero actions, and a picture strip of one episode.

Loads a ``train.py`` run with :func:`torchrl_mbae.pipeline.load.load_run`, evaluates the
deterministic policy, uniformly random actions and zero actions over the same episodes (the
pipeline's evaluation, same seeds), prints them, and writes a PNG strip of state-drawn frames
(every ``--every``-th step of one deterministic episode). Writes the numbers to a JSON file
beside the PNG. ``terminated`` in them is the share of episodes that ended by termination: in the
stack task, stacked.

Usage::

    python -m torchrl_mbae.experiments.membrane_episode <run dir> --out docs/img/membrane_target_trained.png
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import cv2
import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, RandomPolicy, set_exploration_type

from torchrl_mbae.pipeline.evaluate import evaluate
from torchrl_mbae.pipeline.load import load_run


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


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a train.py run directory (or its checkpoint)")
    parser.add_argument("--out", type=Path, required=True, help="the PNG strip")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--every", type=int, default=32, help="a frame every this many steps")
    parser.add_argument("--seed", type=int, default=3, help="the pictured episode's seed")
    parser.add_argument("--eval-seed", type=int, default=10_000, help="the evaluation episodes' seed")
    args = parser.parse_args(argv)

    env, agent, cfg = load_run(args.run, num_envs=10, seed=args.eval_seed)
    steps = cfg.env.max_episode_steps
    trained = evaluate(env, agent.actor, episodes=args.episodes, max_steps=steps)
    # the same episodes again, with random actions
    env.set_seed(args.eval_seed)
    torch.manual_seed(args.eval_seed)
    random = evaluate(env, RandomPolicy(env.action_spec), episodes=args.episodes, max_steps=steps)
    env.set_seed(args.eval_seed)
    zero = evaluate(env, lambda td: td.set("action", env.action_spec.zero()), episodes=args.episodes, max_steps=steps)
    env.close()

    single, _, _ = load_run(args.run, num_envs=1, seed=args.seed)
    single.set_seed(args.seed)
    strip = episode_strip(single, agent.actor, every=args.every, steps=steps)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), strip)
    result = {"run": str(args.run), "episodes": args.episodes, "trained": trained, "random": random, "zero": zero,
              "picture": str(args.out), "picture_seed": args.seed}
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=2))
    for name, numbers in (("trained", trained), ("random", random), ("zero", zero)):
        print(f"{name}: {numbers['reward']:.1f} ± {numbers['reward_std']:.1f}, terminated in "
              f"{numbers['terminated']:.0%} of {args.episodes} episodes")
    return result


if __name__ == "__main__":
    main()
