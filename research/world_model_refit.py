"""A particle-world run's world model refitted on the run's own replay, with and without its refused moves.

On TD3 the learned model's slope in the action, ``∂f/∂a``, is close to the world's own at the zero
action and far from it at the large actions the policy takes (docs/results.md, "MBAE's direction along
training"). A refused move leaves the observation unchanged, and the default observation hides the walls
that refuse it, so a model fitted to a replay whose large actions were mostly refused can learn that large
actions do little, at accepted moves too. This refits the world model from scratch, as the run built it
(``world_model.*``, its batch size and its optimiser), on the run's last replay buffer: once on every row
and once on the rows whose move was accepted. Each refit model then stands in for the run's own in
:func:`~research.particle_diagnostics.diagnose`, whose ``cos_world_model_*`` and
``cos_mbae_delta`` measures it reports, beside the run's own model's.

It also reports the replay's refused share by the action's mean ``|a|``.

Usage::

    python -m research.world_model_refit <runs>/td3_particle_seed0_again/td3_mbae_gan/seed_0 \\
        --updates 20000 --seeds 0 1 2 --out docs/results/td3_particle/world_model_refit.json
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from research.particle_diagnostics import diagnose, refused_moves
from torchrl_mbae.pipeline.builders.common import make_replay_buffer
from torchrl_mbae.pipeline.builders.model_based import make_world_model
from torchrl_mbae.pipeline.checkpoint import load_checkpoint
from torchrl_mbae.pipeline.replay_state import load_replay_state
from torchrl_mbae.pipeline.config import checkpoint_path
from torchrl_mbae.pipeline.load import run_config

# the bins of the action's mean |a| for the replay's refused shares
ACTION_BINS = (0.0, 0.25, 0.5, 0.75, 1.0)


def replay_rows(run_dir: Path) -> TensorDictBase:
    """Every row of the run's last replay buffer, as its learners see them (rewards scaled)."""
    state = load_checkpoint(checkpoint_path(run_dir))
    if state["transition_log"] is not None:
        raise ValueError(
            f"{run_dir}: its checkpoint holds no replay rows (the run kept a transition log at "
            f"{state['transition_log']}); refit needs a run with replay_buffer.transition_log=false"
        )
    cfg = run_config(run_dir)
    buffer = make_replay_buffer(cfg)
    load_replay_state(buffer, state["replay_buffer"], capacity=cfg.replay_buffer.size)
    return buffer[: len(buffer)]


def refused_share_by_action(rows: TensorDictBase, bins: tuple[float, ...] = ACTION_BINS) -> list[dict]:
    """The share of refused moves among the rows whose mean ``|a|`` falls in each bin (empty bins left out)."""
    size = rows["action"].abs().mean(-1)
    refused = refused_moves(rows)
    shares = []
    for low, high in zip(bins[:-1], bins[1:]):
        inside = (size >= low) & ((size < high) if high < bins[-1] else (size <= high))
        if inside.any():
            shares.append({"mean_abs_action": [low, high], "rows": int(inside.sum()),
                           "refused": refused[inside].float().mean().item()})
    return shares


def refit_world_model(cfg: DictConfig, rows: TensorDictBase, *, updates: int, seed: int) -> TensorDictModuleBase:
    """A world model built as ``cfg`` builds it, trained for ``updates`` steps on uniform samples of ``rows``."""
    if updates < 1:
        raise ValueError(f"updates={updates!r}: must be a positive integer")
    torch.manual_seed(seed)
    world_model, step, _ = make_world_model(cfg, rows["observation"].shape[-1], rows["action"].shape[-1])
    batch_size = step.batch_size or cfg.replay_buffer.batch_size
    for _ in range(updates):
        step(rows[torch.randint(rows.numel(), (batch_size,))])
    return world_model


# the measures of diagnose that depend on the world model
WORLD_MODEL_MEASURES = (
    "cos_mbae_delta",
    "cos_world_model_step",
    "cos_world_model_jacobian",
    "cos_world_model_jacobian_at_zero",
    "cos_world_model_jacobian_accepted",
    "cos_world_model_jacobian_refused",
)


def refit(run_dir: Path, *, updates: int, seeds: list[int], episodes: int, eval_seed: int) -> dict:
    """The run's own model's measures, and each subset's and seed's refit model's."""
    cfg = run_config(run_dir)
    if not cfg.mbae.enabled:
        raise ValueError(f"{run_dir}: mbae.enabled is false; refit needs a run with a world model (mbae=on)")
    rows = replay_rows(run_dir)
    subsets = {"all": rows, "accepted": rows[~refused_moves(rows)]}

    def measures(world_model: TensorDictModuleBase | None) -> dict:
        result = diagnose(run_dir, episodes=episodes, seed=eval_seed, world_model=world_model)
        return {key: result[key] for key in WORLD_MODEL_MEASURES if key in result}

    def refit_measures(name: str, subset: TensorDictBase, seed: int) -> dict:
        started = time.perf_counter()
        world_model = refit_world_model(cfg, subset, updates=updates, seed=seed)
        seconds = time.perf_counter() - started
        print(f"refit on the {name} rows, seed {seed}: {updates} updates in {seconds:.0f} s", flush=True)
        return {"seed": seed, "rows": subset.numel(), "fit_seconds": seconds, **measures(world_model)}

    return {
        "run": str(run_dir),
        "updates": updates,
        "replay_rows": rows.numel(),
        "replay_refused": refused_moves(rows).float().mean().item(),
        "replay_refused_by_action": refused_share_by_action(rows),
        "run_model": measures(None),
        "refit": {
            name: [refit_measures(name, subset, seed) for seed in seeds] for name, subset in subsets.items()
        },
    }


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--updates", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--eval-seed", type=int, default=10_000)
    parser.add_argument("--out", type=Path, default=Path("outputs/world_model_refit.json"))
    # beside two training runs on this 2-core machine, two threads made a small model's step 126 ms, one 1.9 ms
    parser.add_argument("--num-threads", type=int, default=1)
    args = parser.parse_args(argv)
    torch.set_num_threads(args.num_threads)
    result = refit(args.run, updates=args.updates, seeds=args.seeds, episodes=args.episodes, eval_seed=args.eval_seed)
    print(f"{result['run']}: {result['replay_rows']} replay rows, {result['replay_refused']:.2f} refused")
    for share in result["replay_refused_by_action"]:
        print(f"  mean |a| in {share['mean_abs_action']}: {share['rows']} rows, {share['refused']:.2f} refused")
    for name, fits in [("the run's own", [result["run_model"]]), *result["refit"].items()]:
        for fit in fits:
            print(f"  {name} model{'' if 'seed' not in fit else ', seed ' + str(fit['seed'])}: " + ", ".join(
                f"{key.removeprefix('cos_')} {fit[key]:.2f}" for key in WORLD_MODEL_MEASURES if key in fit))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
