"""The Gymnasium, dm_control and biped configs: built through the pipeline, batched, trained briefly."""
from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
from torchrl.envs import ParallelEnv, SerialEnv
from torchrl.envs.utils import check_env_specs

from torchrl_mbae.pipeline.config import CONFIG_DIR, compose_config
from torchrl_mbae.pipeline.env import make_env, observation_norm_stats
from torchrl_mbae.pipeline.sync_gym import SyncGymEnv
from torchrl_mbae.pipeline.trainer import Trainer

# name -> (backend, observation size, action size, episode limit)
ENVS = {
    "halfcheetah": ("gym", 17, 6, 1000),
    "reacher": ("gym", 10, 2, 50),
    "dmc": ("dmc", 17, 6, 1000),
    "biped2d": ("gym", 19, 6, 1000),
}
FEW_NORM_STEPS = "env.obs_norm_init_steps=100"


def _env(name: str, *overrides: str, num_envs: int = 1, seed: int = 0):
    cfg = compose_config([f"env={name}", FEW_NORM_STEPS, *overrides])
    return make_env(cfg.env, num_envs=num_envs, seed=seed)


@pytest.mark.parametrize("name", ENVS)
def test_config_composes_with_its_own_defaults(name):
    backend, _, _, limit = ENVS[name]
    assert (CONFIG_DIR / "env" / f"{name}.yaml").is_file()
    cfg = compose_config([f"env={name}"])
    assert cfg.env.name == name and cfg.env.backend == backend
    assert cfg.env.max_episode_steps == limit
    assert cfg.env.obs_norm
    # the env file wins over the algo defaults, the command line over the env file
    assert compose_config([f"env={name}", "algo.gamma=0.5"]).algo.gamma == 0.5
    assert cfg.eval.num_envs <= cfg.eval.episodes


def test_per_env_defaults_differ_where_the_tasks_do():
    gammas = {name: compose_config([f"env={name}"]).algo.gamma for name in ENVS}
    assert gammas == {"halfcheetah": 0.99, "reacher": 0.95, "dmc": 0.99, "biped2d": 0.95}
    assert compose_config(["env=halfcheetah"]).network.actor_hidden == [256, 256]
    assert compose_config(["env=reacher"]).network.actor_hidden == [128, 64]


@pytest.mark.parametrize("name", ENVS)
def test_env_builds_passes_specs_and_rolls_out(name):
    _, obs_dim, action_dim, _ = ENVS[name]
    torch.manual_seed(0)
    env = _env(name)
    try:
        check_env_specs(env)
        assert env.observation_spec["observation"].shape == (obs_dim,)
        assert env.observation_spec["observation"].dtype == torch.float32
        assert env.action_spec.shape == (action_dim,)
        assert (env.action_spec.space.low == -1).all() and (env.action_spec.space.high == 1).all()
        rollout = env.rollout(30, break_when_any_done=False)
        assert rollout["next", "observation"].shape == (30, obs_dim)
        assert torch.isfinite(rollout["next", "observation"]).all()
        assert torch.isfinite(rollout["next", "reward"]).all()
        # the observation is normalised with statistics from random steps
        loc, scale = observation_norm_stats(env)
        assert loc.shape == scale.shape == (obs_dim,) and (scale > 0).all()
    finally:
        env.close()


@pytest.mark.parametrize("name", ENVS)
def test_num_envs_gives_a_batch_of_independent_envs_in_this_process(name):
    backend, obs_dim, _, _ = ENVS[name]
    torch.manual_seed(0)
    env = _env(name, num_envs=3)
    try:
        assert isinstance(env.base_env, SyncGymEnv if backend == "gym" else SerialEnv)
        check_env_specs(env)
        observation = env.reset()["observation"]
        assert observation.shape == (3, obs_dim)
        # each sub-env has its own seed, so the starts differ
        assert not torch.allclose(observation[0], observation[1])
        assert env.rollout(10, break_when_any_done=False)["next", "reward"].shape == (3, 10, 1)
    finally:
        env.close()


def _fixed_rollout(env, steps: int = 15):
    actions = torch.linspace(-0.8, 0.8, steps * env.action_spec.shape[-1]).reshape(steps, -1)
    actions = actions.unsqueeze(1).expand(steps, *env.action_spec.shape)
    data = env.reset()
    observations = [data["observation"].clone()]
    for action in actions:
        data = env.step(data.set("action", action.clone()))
        # ParallelEnv hands back views of its shared buffers: copy before the next step
        observations.append(data["next", "observation"].clone())
        data = data["next"]
    return torch.stack(observations)


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=() if n == "biped2d" else pytest.mark.slow) for n in ENVS]
)
def test_parallel_env_matches_serial_env(name):
    """env.parallel=true runs the same envs in worker processes: same seeds, same trajectories."""
    serial = _env(name, "env.obs_norm=false", num_envs=2, seed=3)
    parallel = _env(name, "env.obs_norm=false", "env.parallel=true", num_envs=2, seed=3)
    try:
        assert isinstance(parallel.base_env, ParallelEnv)
        # the same history on both: check_env_specs rolls out and resets
        for env in (parallel, serial):
            check_env_specs(env)
        torch.testing.assert_close(_fixed_rollout(parallel), _fixed_rollout(serial))
    finally:
        serial.close()
        parallel.close()


def test_dmc_concatenates_the_observation_keys():
    env = _env("dmc", "env.obs_norm=false")
    try:
        keys = set(env.observation_spec.keys())
        assert "observation" in keys and not {"position", "velocity"} & keys
        raw = env.base_env.reset()  # the DMControlEnv, before any transform
        torch.testing.assert_close(
            env.transform[0](raw.clone())["observation"].float(),
            torch.cat([raw["position"], raw["velocity"]]).float(),
        )
    finally:
        env.close()


def test_dmc_domain_and_task_come_from_the_config():
    env = _env("dmc", "env.domain=cartpole", "env.task=balance")
    try:
        check_env_specs(env)
        # cartpole: position (3) and velocity (2), one actuator
        assert env.observation_spec["observation"].shape == (5,)
        assert env.action_spec.shape == (1,)
    finally:
        env.close()


def _read_scalar(run_dir: Path, name: str) -> list[tuple[int, float]]:
    with open(run_dir / "logs" / "scalars" / f"{name}.csv") as file:
        return [(int(step), float(value)) for step, value in csv.reader(file)]


@pytest.mark.parametrize(
    ("name", "num_envs"),
    # one batched run: a SerialEnv collector, checkpointed at the end
    [(name, 1) for name in ENVS] + [("reacher", 2)],
)
def test_short_training_writes_eval_reward(name, num_envs, tmp_path):
    cfg = compose_config([
        f"env={name}",
        FEW_NORM_STEPS,
        "collector.total_frames=200",
        "collector.frames_per_batch=100",
        f"collector.num_envs={num_envs}",
        "collector.init_random_frames=100",
        "optim.utd_ratio=0.02",
        "replay_buffer.batch_size=32",
        "eval.every_frames=100",
        "eval.episodes=1",
        "eval.num_envs=1",
        "checkpoint.every_frames=0",
        "progress_bar=false",
    ])
    summary = Trainer(cfg, tmp_path).train()
    assert summary["frames"] == 200
    assert Path(summary["checkpoint"]).is_file()
    rewards = _read_scalar(tmp_path, "eval/reward")
    assert [step for step, _ in rewards] == [0, 100, 200]
    assert all(torch.isfinite(torch.tensor(value)) for _, value in rewards)
    if name == "biped2d":  # the imitation reward is in [0, 1] per step
        assert all(0 < value <= cfg.env.max_episode_steps for _, value in rewards)
