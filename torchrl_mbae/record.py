"""Videos of a trained policy: ``python -m torchrl_mbae.record <run dir> [--episodes N] [--render MODE]``.

Loads the run's checkpoint (its config, networks and observation statistics), plays episodes of the
actor's mean action, and writes ``<run dir>/videos/episode_<k>.mp4`` through TorchRL's
:class:`~torchrl.record.PixelRenderTransform` and :class:`~torchrl.record.VideoRecorder`.

``--render`` picks the pictures: ``state_drawn`` draws them from the state with OpenCV (the Membrane
tasks; no OpenGL needed), ``rgb_array`` is MuJoCo's offscreen renderer (every MuJoCo env; it needs an
OpenGL backend, EGL by default: ``MUJOCO_GL`` chooses another). ``auto`` takes ``state_drawn`` where the
env offers it. The particle world has no picture; the training runs' own picture strips
(docs/membrane.md) need none of this.
"""
from __future__ import annotations

import argparse
import ctypes.util
import os
import sys
from pathlib import Path
from typing import Any

__all__ = ["RENDER_MODES", "record_episodes", "main"]

RENDER_MODES = ("auto", "state_drawn", "rgb_array")


def _render_mode(env_id: str, render: str) -> str:
    from torchrl_mbae.pipeline.config.preflight import gym_entry_point

    found = gym_entry_point(env_id)
    if found is None:
        raise ValueError(f"env {env_id} is not a registered gymnasium id here")
    _, entry_point = found
    # the class's metadata: no env is made to read it
    offered = getattr(entry_point, "metadata", {}).get("render_modes", [])
    mode = ("state_drawn" if "state_drawn" in offered else "rgb_array") if render == "auto" else render
    if mode not in offered:
        raise ValueError(f"--render {render}: env {env_id} draws {', '.join(offered) or 'no pictures'}")
    return mode


def record_episodes(
    run_dir: str | Path,
    *,
    episodes: int = 1,
    render: str = "auto",
    out_dir: str | Path | None = None,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Plays ``episodes`` episodes of the run's actor (its mean action) and writes one MP4 file each.

    Returns, per episode, the file, its return and its length.

    Examples:
        >>> import tempfile
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> from torchrl_mbae.pipeline.trainer import Trainer
        >>> run = tempfile.mkdtemp()
        >>> _ = Trainer(compose_config(["env=membrane_target", "collector.num_envs=2", "collector.total_frames=128",
        ...     "collector.frames_per_batch=64", "collector.init_random_frames=64", "env.obs_norm_init_steps=64",
        ...     "env.max_episode_steps=16", "eval.episodes=1", "progress_bar=false"]), run).train()
        >>> [(episode["file"].name, episode["length"]) for episode in record_episodes(run, episodes=2)]
        [('episode_0.mp4', 16), ('episode_1.mp4', 16)]
    """
    if render != "state_drawn" and "mujoco" not in sys.modules and ctypes.util.find_library("EGL"):
        # MuJoCo picks its OpenGL backend at its first import (TorchRL's recorders import it), and a machine
        # without a display has EGL
        os.environ.setdefault("MUJOCO_GL", "egl")
    from omegaconf import OmegaConf
    from torchrl.envs.utils import ExplorationType, set_exploration_type
    from torchrl.record import PixelRenderTransform, VideoRecorder

    from torchrl_mbae.pipeline.builders import make_agent
    from torchrl_mbae.pipeline.checkpoint import load_modules
    from torchrl_mbae.pipeline.env import make_env
    from torchrl_mbae.pipeline.load import run_checkpoint
    from torchrl_mbae.pipeline.video_logger import MP4Logger

    if render not in RENDER_MODES:
        raise ValueError(f"--render {render}: must be one of {', '.join(RENDER_MODES)}")
    if episodes < 1:
        raise ValueError(f"--episodes {episodes}: must be a positive integer")
    checkpoint = run_checkpoint(run_dir)
    cfg = OmegaConf.create(checkpoint["config"])
    if cfg.env.backend != "gym":
        raise ValueError(f"env {cfg.env.name!r} (env.backend={cfg.env.backend}) has no pictures: videos need a gym "
                         "env (the Membrane tasks, biped2d, halfcheetah, reacher)")
    cfg.env.kwargs.render_mode = _render_mode(cfg.env.id, render)
    env = make_env(cfg.env, num_envs=1, seed=seed, obs_stats=checkpoint["obs_stats"])
    agent = make_agent(cfg, env)
    load_modules(agent.modules, checkpoint, agent.modules)
    logger = MP4Logger(Path(out_dir) if out_dir is not None else Path(run_dir) / "videos",
                       fps=env.base_env.metadata.get("render_fps", 50) if hasattr(env.base_env, "metadata") else 50)
    recorder = VideoRecorder(logger, tag="episode", in_keys=["pixels"], skip=1)
    env.append_transform(PixelRenderTransform(out_keys=["pixels"]))
    env.append_transform(recorder)
    results = []
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for episode in range(episodes):
            rollout = env.rollout(cfg.env.max_episode_steps, agent.actor, break_when_any_done=True)
            recorder.dump(suffix=str(episode))
            results.append({
                "file": logger.written[-1],
                "return": rollout.get(("next", "reward")).sum().item(),
                "length": rollout.numel(),
            })
    env.close()
    return results


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m torchrl_mbae.record", description=__doc__.split("\n\n")[0])
    parser.add_argument("run_dir", type=Path, help="a training run's directory (or its checkpoint file)")
    parser.add_argument("--episodes", type=int, default=1, help="episodes to record (default 1)")
    parser.add_argument("--render", choices=RENDER_MODES, default="auto", help="how the pictures are made")
    parser.add_argument("--out", type=Path, default=None, help="where the files go (default: <run dir>/videos)")
    parser.add_argument("--seed", type=int, default=0, help="the env's seed (default 0)")
    args = parser.parse_args(argv)
    from torchrl_mbae.pipeline.checkpoint import CheckpointError

    try:
        results = record_episodes(args.run_dir, episodes=args.episodes, render=args.render, out_dir=args.out,
                                  seed=args.seed)
    except (ValueError, CheckpointError) as error:
        sys.exit(f"record: {error}")
    for result in results:
        print(f"{result['file']}: return {result['return']:.2f}, {result['length']} steps")


if __name__ == "__main__":
    main()
