"""Reference returns on the particle world: uniformly random actions and hand-written controllers.

They bound what a learner should reach: random actions from below, the proportional controller
``a = clip(k · (target − position), −1, 1)`` (which never overshoots, so never walks into a wall) from
above. Evaluated like the pipeline evaluates (``torchrl_mbae.pipeline.evaluate``), over 200 episodes.

Usage::

    python -m research.particle_reference_returns --out docs/results/particle_reference.json
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule
from torchrl.envs.utils import RandomPolicy

from torchrl_mbae_envs.particle import ParticleEnv
from torchrl_mbae.pipeline.evaluate import evaluate


def proportional_controller(gain: float) -> TensorDictModule:
    """``a = clip(gain · observation, −1, 1)``, the observation being ``target − position``."""
    return TensorDictModule(
        lambda observation: (gain * observation).clamp(-1.0, 1.0), in_keys=["observation"], out_keys=["action"]
    )


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-dims", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("outputs/particle_reference.json"))
    args = parser.parse_args(argv)
    # the random policy samples from the global generator
    torch.manual_seed(args.seed)
    env = ParticleEnv(n_dims=args.n_dims, batch_size=[args.episodes], seed=args.seed)
    policies = {"random": RandomPolicy(env.action_spec)}
    policies.update({f"proportional_gain_{gain}": proportional_controller(gain) for gain in (1.0, 0.5, 0.2)})
    results = {
        name: evaluate(env, policy, episodes=args.episodes, max_steps=env.max_steps) for name, policy in policies.items()
    }
    for name, result in results.items():
        print(f"{name}: return {result['reward']:.1f} ± {result['reward_std']:.1f}, "
              f"episode length {result['episode_length']:.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"n_dims": args.n_dims, "seed": args.seed, "results": results}, indent=2))
    return results


if __name__ == "__main__":
    main()
