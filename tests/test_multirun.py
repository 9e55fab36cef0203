"""Sweeps with Hydra's multirun: one directory per job, finished jobs skipped, unfinished ones resumed."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from torchrl_mbae.pipeline.config import ConfigError, compose_config
from torchrl_mbae.pipeline.multirun import continue_run
from torchrl_mbae.pipeline.trainer import Trainer

REPO = Path(__file__).resolve().parents[1]
# two arms by two seeds, 400 frames each
SWEEP = ["-m", "+experiment=smoke", "seed=0,1", "mbae.enabled=true,false"]
JOBS = [f"experiment-smoke__mbae.enabled-{arm}__seed-{seed}" for arm in ("False", "True") for seed in (0, 1)]


def run_train(*arguments: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(REPO / "train.py"), *arguments], cwd=cwd, env={**os.environ, "RL_WARNINGS": "0"},
        capture_output=True, text=True, timeout=600,
    )


def eval_steps(job_dir: Path) -> list[int]:
    rows = (job_dir / "logs" / "scalars" / "eval" / "reward.csv").read_text().split()
    return [int(row.split(",")[0]) for row in rows]


def test_a_sweep_writes_every_curve_then_skips_finished_jobs_and_resumes_extended_ones(tmp_path):
    sweep_dir = tmp_path / "sweep"
    first = run_train(*SWEEP, f"hydra.sweep.dir={sweep_dir}", cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    assert sorted(path.name for path in sweep_dir.iterdir() if path.is_dir()) == JOBS
    # the sweep's summary: every job's overrides and the summary it wrote, and a table on stdout
    summary = json.loads((sweep_dir / "sweep_summary.json").read_text())
    assert sorted(job["job"] for job in summary) == JOBS and all(job["summary"]["frames"] == 400 for job in summary)
    assert "4 jobs; " in first.stdout
    for job in JOBS:
        assert eval_steps(sweep_dir / job) == [0, 200, 400]
        assert (sweep_dir / job / ".hydra" / "overrides.yaml").is_file()
    curves = {job: (sweep_dir / job / "logs" / "scalars" / "eval" / "reward.csv").read_text() for job in JOBS}

    again = run_train(*SWEEP, f"hydra.sweep.dir={sweep_dir}", cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    skipped = [json.loads(line) for line in again.stdout.splitlines() if '"skipped"' in line]
    assert sorted(Path(entry["run_dir"]).name for entry in skipped) == JOBS
    assert curves == {job: (sweep_dir / job / "logs" / "scalars" / "eval" / "reward.csv").read_text() for job in JOBS}

    # a larger budget (left out of the job names) continues a job from its checkpoint
    longer = run_train("-m", "+experiment=smoke", "seed=0", "mbae.enabled=false", "collector.total_frames=600",
                       f"hydra.sweep.dir={sweep_dir}", cwd=tmp_path)
    assert longer.returncode == 0, longer.stderr[-3000:]
    # the job's summary, then the sweep's table
    summary, _ = json.JSONDecoder().raw_decode(longer.stdout[longer.stdout.index("{"):])
    assert summary["frames"] == 600 and summary["run_dir"] == str(sweep_dir / JOBS[0])
    assert eval_steps(sweep_dir / JOBS[0]) == [0, 200, 400, 600]


def test_an_unfinished_job_resumes_without_duplicate_log_rows(tmp_path):
    # a first leg of one batch, which updates after it
    smoke = ["+experiment=smoke", "mbae.enabled=false", "collector.init_random_frames=100"]
    Trainer(compose_config([*smoke, "collector.total_frames=200"]), tmp_path).train()
    # as if the job had logged past its last checkpoint before it died
    reward_csv = tmp_path / "logs" / "scalars" / "eval" / "reward.csv"
    reward_csv.write_text(reward_csv.read_text() + "400,-1.0\n")

    cfg = continue_run(compose_config(smoke), tmp_path)
    assert cfg.resume == str(tmp_path)
    trainer = Trainer(cfg, tmp_path)
    assert trainer.run.frames == 200
    # the trainer, resumed in its own directory, drops what was logged after the checkpoint
    assert [int(row.split(",")[0]) for row in reward_csv.read_text().split()] == [0, 200]
    trainer.train()
    assert eval_steps(tmp_path) == [0, 200, 400]
    assert continue_run(compose_config(smoke), tmp_path) is None


def test_a_job_that_stopped_before_its_first_checkpoint_starts_again_without_its_rows_twice(tmp_path, capsys):
    smoke = ["+experiment=smoke", "mbae.enabled=false", "collector.init_random_frames=100", "num_seeds=2"]
    Trainer(compose_config([*smoke, "collector.total_frames=200"]), tmp_path).train()
    # as if the job had died before it wrote a checkpoint
    for path in (tmp_path / "checkpoints").iterdir():
        path.unlink()
    cfg = continue_run(compose_config(smoke), tmp_path)
    assert cfg.resume is None
    assert "an earlier attempt stopped before its first checkpoint" in capsys.readouterr().err
    Trainer(cfg, tmp_path).train()
    for seed in range(2):
        assert eval_steps(tmp_path / f"seed_{seed}") == [0, 200, 400]


def test_a_job_with_a_transition_log_resumes_in_place_without_doubling_it(tmp_path):
    smoke = ["+experiment=smoke", "mbae.enabled=false", "replay_buffer.transition_log=true",
             "collector.init_random_frames=100"]
    Trainer(compose_config([*smoke, "collector.total_frames=200"]), tmp_path).train()
    cfg = continue_run(compose_config(smoke), tmp_path)
    assert cfg.resume == str(tmp_path)
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    assert trainer.transition_log.load(max_frames=10_000).numel() == 400


# each launcher starts fresh processes that import torch: about a minute each on 2 shared cores,
# so the SLURM launcher's local stand-in runs with -m slow
@pytest.mark.parametrize("launcher", ["joblib", pytest.param("submitit_local", marks=pytest.mark.slow)])
def test_the_local_launchers_run_a_sweep(tmp_path, launcher):
    pytest.importorskip({"joblib": "hydra_plugins.hydra_joblib_launcher",
                         "submitit_local": "hydra_plugins.hydra_submitit_launcher"}[launcher])
    sweep_dir = tmp_path / "sweep"
    launcher_options = ["hydra.launcher.n_jobs=2"] if launcher == "joblib" else ["hydra.launcher.timeout_min=10"]
    result = run_train("-m", "+experiment=smoke", "mbae.enabled=true,false", f"hydra/launcher={launcher}",
                       *launcher_options, f"hydra.sweep.dir={sweep_dir}", cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    for arm in ("False", "True"):
        assert eval_steps(sweep_dir / f"experiment-smoke__mbae.enabled-{arm}") == [0, 200, 400]


@pytest.mark.slow
def test_sweep_py_runs_one_multirun_per_arm_and_collects_the_curves(tmp_path, monkeypatch):
    from torchrl_mbae.experiments.sweep import main

    monkeypatch.chdir(tmp_path)
    arguments = ["--out", "out", "--arm", "cacla=mbae=off", "--arm", "smbae=mbae=on,world_model=mse",
                 "--seeds", "0", "1", "--override", "+experiment=smoke"]
    main(arguments)
    runs = tmp_path / "outputs" / "sweeps" / "out"
    for arm in ("cacla", "smbae"):
        for seed in (0, 1):
            assert eval_steps(runs / arm / f"seed_{seed}") == [0, 200, 400]
            curve = (tmp_path / "out" / "curves" / f"{arm}_seed{seed}.csv").read_text()
            assert curve == (runs / arm / f"seed_{seed}" / "logs" / "scalars" / "eval" / "reward.csv").read_text()
    assert (runs / "smbae" / "seed_0" / ".hydra" / "overrides.yaml").read_text().count("world_model=mse") == 1
    assert (tmp_path / "out" / "command.txt").read_text().startswith("python -m torchrl_mbae.experiments.sweep --out out")
