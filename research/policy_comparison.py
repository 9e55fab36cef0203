"""A run's trained policy against uniformly random and zero actions over the same episodes, and a picture of one.

The shared part of :mod:`~research.membrane_episode` and
:mod:`~research.mujoco_episode`: each brings its own way of picturing an episode (a
``PictureWriter``) and this module does the rest. It loads a ``train.py`` run with
:func:`torchrl_mbae.pipeline.load.load_run`, evaluates the deterministic trained policy, uniformly
random actions and zero actions over the same episodes (the pipeline's
:func:`~torchrl_mbae.pipeline.evaluate.evaluate`, the env reseeded before each), prints them, has one
episode of the trained policy pictured, and writes the numbers to a JSON file beside the picture.
``terminated`` in them is the share of episodes that ended by termination (in the Membrane stack
task: stacked; for the biped: fallen). With ``by_start``, it also runs the three policies from the
same seeded starts, one episode each, and counts where each ended by termination: in the stack
task, "stacked where zero actions did not" is a stack the policy built rather than kept.
"""
from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType, RandomPolicy, set_exploration_type

from torchrl_mbae.pipeline.evaluate import evaluate
from torchrl_mbae.pipeline.load import load_run

__all__ = ["PictureWriter", "add_comparison_arguments", "compare_with_baselines", "terminations_by_start",
           "zero_actions"]

#: Pictures one episode of the policy in an unbatched env of the run, into the file ``path``; returns
#: extra entries for the JSON file (``{}`` for none). Called as ``write(env, policy, cfg, path)``.
PictureWriter = Callable[[TransformedEnv, TensorDictModuleBase, DictConfig, Path], dict]


def add_comparison_arguments(parser: argparse.ArgumentParser, *, episodes: int) -> None:
    """The command-line options every comparison script has: the run, ``--out``, ``--episodes`` and the seeds."""
    parser.add_argument("run", type=Path, help="a train.py run directory (or its checkpoint)")
    parser.add_argument("--out", type=Path, required=True, help="the PNG strip")
    parser.add_argument("--episodes", type=int, default=episodes)
    parser.add_argument("--seed", type=int, default=3, help="the pictured episode's seed")
    parser.add_argument("--eval-seed", type=int, default=10_000, help="the evaluation episodes' seed")
    parser.add_argument("--by-start", type=int, default=0,
                        help="also this many seeded starts (seeds from --eval-seed), one episode of each policy from each")


def zero_actions(env: TransformedEnv) -> Callable[[TensorDictBase], TensorDictBase]:
    """A policy that writes ``env``'s zero action (the Membrane's pins held still).

    Examples:
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> env = TransformedEnv(GymEnv("Pendulum-v1"))
        >>> zero_actions(env)(env.reset())["action"]
        tensor([0.])
    """
    return lambda tensordict: tensordict.set("action", env.action_spec.zero())


@torch.no_grad()
def terminations_by_start(env: TransformedEnv, policy, *, seeds: range, max_steps: int) -> torch.Tensor:
    """Whether one deterministic episode of ``policy`` from each seeded start ended by termination.

    ``env`` is unbatched; it is reseeded with each of ``seeds`` before its episode, so two policies
    given the same seeds start from the same states.

    Examples:
        >>> from torchrl.envs import GymEnv, TransformedEnv
        >>> env = TransformedEnv(GymEnv("Pendulum-v1"))
        >>> terminations_by_start(env, zero_actions(env), seeds=range(2), max_steps=5)
        tensor([False, False])
    """
    ended = []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for start in seeds:
            env.set_seed(start)
            episode = env.rollout(max_steps, policy, break_when_any_done=True)
            ended.append(bool(episode.get(("next", "terminated")).any()))
    return torch.tensor(ended)


def compare_with_baselines(
    run: Path,
    *,
    picture: Path,
    write_picture: PictureWriter,
    episodes: int,
    seed: int,
    eval_seed: int,
    num_envs: int = 10,
    by_start: int = 0,
) -> dict:
    """Evaluate a run's trained policy, random actions and zero actions; picture one episode; write and print.

    Args:
        run: a ``train.py`` run directory, or a checkpoint inside one.

    Keyword Args:
        picture: the picture's path; the JSON file goes beside it (``.json`` for its suffix).
        write_picture: draws the episode (see :data:`PictureWriter`).
        episodes: evaluation episodes per policy.
        seed: the pictured episode's seed.
        eval_seed: the evaluation env's seed, set again before each policy so all three see the same
            episodes (and the random actions' torch seed).
        num_envs: the evaluation env's batch size.
        by_start: starts (seeds ``eval_seed``, ``eval_seed + 1``, ...) from which the trained policy,
            random actions and zero actions run one episode each (:func:`terminations_by_start`); 0 for none.

    Returns:
        What the JSON file holds: ``run``, ``episodes``, the three evaluations ``trained``,
        ``random`` and ``zero`` (each :func:`~torchrl_mbae.pipeline.evaluate.evaluate`'s numbers),
        ``picture``, ``picture_seed``, the picture writer's extra entries, and with ``by_start``,
        ``by_start``: the number of starts from which each policy's episode ended by termination, from
        which the trained policy's and random actions' did where zero actions' did not, and from which
        zero actions' did where the trained policy's did not.
    """
    env, agent, cfg = load_run(run, num_envs=num_envs, seed=eval_seed)
    steps = cfg.env.max_episode_steps
    trained = evaluate(env, agent.actor, episodes=episodes, max_steps=steps)
    # the same episodes again, with random actions
    env.set_seed(eval_seed)
    torch.manual_seed(eval_seed)
    random = evaluate(env, RandomPolicy(env.action_spec), episodes=episodes, max_steps=steps)
    env.set_seed(eval_seed)
    zero = evaluate(env, zero_actions(env), episodes=episodes, max_steps=steps)
    env.close()

    single, _, _ = load_run(run, num_envs=1, seed=seed)
    by_start_counts = {}
    if by_start:
        starts = range(eval_seed, eval_seed + by_start)
        torch.manual_seed(eval_seed)
        ended = {name: terminations_by_start(single, policy, seeds=starts, max_steps=steps)
                 for name, policy in (("trained", agent.actor), ("random", RandomPolicy(single.action_spec)),
                                      ("zero", zero_actions(single)))}
        by_start_counts = {"by_start": {
            "starts": by_start, "first_seed": eval_seed,
            **{name: int(value.sum()) for name, value in ended.items()},
            "trained_where_zero_not": int((ended["trained"] & ~ended["zero"]).sum()),
            "random_where_zero_not": int((ended["random"] & ~ended["zero"]).sum()),
            "zero_where_trained_not": int((ended["zero"] & ~ended["trained"]).sum()),
        }}
    single.set_seed(seed)
    picture.parent.mkdir(parents=True, exist_ok=True)
    picture_entries = write_picture(single, agent.actor, cfg, picture)
    result = {"run": str(run), "episodes": episodes, "trained": trained, "random": random, "zero": zero,
              "picture": str(picture), "picture_seed": seed, **picture_entries, **by_start_counts}
    picture.with_suffix(".json").write_text(json.dumps(result, indent=2))
    for name, numbers in (("trained", trained), ("random", random), ("zero", zero)):
        print(f"{name}: {numbers['reward']:.1f} ± {numbers['reward_std']:.1f}, terminated in "
              f"{numbers['terminated']:.0%} of {episodes} episodes")
    if by_start:
        counts = result["by_start"]
        print(f"from {by_start} seeded starts, ended by termination: trained {counts['trained']} "
              f"({counts['trained_where_zero_not']} where zero actions did not), random {counts['random']} "
              f"({counts['random_where_zero_not']}), zero actions {counts['zero']} "
              f"({counts['zero_where_trained_not']} where the trained policy did not)")
    return result
