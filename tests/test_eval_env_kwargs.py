"""eval.env_kwargs: the evaluation envs take their own env kwargs, the training envs keep env.kwargs."""
import csv
import os
import subprocess
import sys

from torchrl_mbae.pipeline.load import load_run

from conftest import REPO

# training on the original task's distance term, 178 times the default one, evaluated on the default reward
OVERRIDES = [
    "env=membrane_target", "mbae.enabled=false", "+env.kwargs.distance_weight=178.2",
    "+eval.env_kwargs.distance_weight=1.0", "collector.total_frames=1024", "collector.init_random_frames=512",
    "collector.frames_per_batch=512", "collector.num_envs=2", "env.obs_norm_init_steps=256", "eval.every_frames=0", "eval.episodes=2",
    "checkpoint.every_frames=0", "progress_bar=false",
]


def _returns(run_dir, scalar):
    with open(run_dir / "logs" / "scalars" / scalar) as file:
        return [float(value) for _, value in csv.reader(file)]


def test_evaluations_use_eval_env_kwargs_and_training_keeps_env_kwargs(tmp_path):
    result = subprocess.run([sys.executable, str(REPO / "train.py"), *OVERRIDES, f"hydra.run.dir={tmp_path}"],
                            cwd=REPO, env={**os.environ, "RL_WARNINGS": "0"}, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    training, evaluation = _returns(tmp_path, "train/reward.csv"), _returns(tmp_path, "eval/reward.csv")
    # 256 steps of about -90 a step (random actions at the heavy weight), against at most about -4 a step
    assert max(training) < -5_000
    assert min(evaluation) > -1_500
    # a trained agent loads with the env it was evaluated on
    env, _, cfg = load_run(tmp_path)
    assert cfg.env.kwargs.distance_weight == 178.2
    assert env.base_env._env.unwrapped.distance_weight == 1.0
