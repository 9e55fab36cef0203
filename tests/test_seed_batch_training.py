"""``num_seeds=S``: S seeds trained as one batch log as S runs, resume bit for bit, and stop on one seed's divergence."""
import csv
import json
import os
import re
import subprocess
import sys

import pytest
import torch

from torchrl_mbae.compare import find_runs, group_runs
from torchrl_mbae.pipeline.checkpoint import CheckpointError, load_checkpoint
from torchrl_mbae.pipeline.config import ConfigError, compose_config, validate_config
from torchrl_mbae.pipeline.guard import DivergenceError
from torchrl_mbae.pipeline.load import load_run, run_checkpoint
from torchrl_mbae.pipeline.multirun import SWEEP_SUMMARY_NAME, write_seed_overrides
from torchrl_mbae.pipeline.provenance import read_provenance
from torchrl_mbae.pipeline.trainer import Trainer

from conftest import REPO, short_run
from test_reliability import all_tensors, stop_at_update

NUM_SEEDS = 3
# the reference preset (gate, MBAE, GAN world model, reward model, DYNA) at SHORT_RUN's sizes; 4 batches of 500
# frames a seed, 10 updates a batch, a hard target copy every 7 updates
RUN = short_run({"collector.total_frames": 2000, "algo.target_update_interval": 7, "num_seeds": NUM_SEEDS,
                 "preset": "particle10d_reference", "replay_buffer.batch_size": 32})


def _column(path, column: int = 1) -> list[float]:
    with open(path) as file:
        return [float(row[column]) for row in csv.reader(file)]


@pytest.fixture(scope="module")
def finished_batch(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("seed_batch")
    summary = Trainer(compose_config(RUN), run_dir).train()
    return run_dir, summary


def test_each_seed_logs_as_a_run_of_its_own(finished_batch):
    run_dir, summary = finished_batch
    assert (summary["frames"], summary["updates"]) == (2000, 40)
    finals = []
    for seed in range(NUM_SEEDS):
        logs = run_dir / f"seed_{seed}" / "logs" / "scalars"
        steps = _column(logs / "eval" / "reward.csv", 0)
        assert steps == [0, 500, 1000, 1500, 2000]
        finals.append(_column(logs / "eval" / "reward.csv")[-1])
        for name in ("train/reward", "cacla/loss_actor", "world_model/loss_generator", "dyna/loss_dyna",
                     "mbae/fraction", "explore/temperature"):
            assert (logs / f"{name}.csv").is_file(), f"seed {seed} logged no {name}"
        assert read_provenance(run_dir / f"seed_{seed}")[0]["start_frame"] == 0
    # the seeds learn apart: their evaluations differ
    assert len(set(finals)) == NUM_SEEDS
    assert summary["eval_reward"] == pytest.approx(sorted(finals)[1])


def test_the_checkpoint_holds_every_seed_stacked(finished_batch):
    run_dir, _ = finished_batch
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    assert state["config"]["num_seeds"] == NUM_SEEDS
    for name, tensor in state["modules"]["actor"].items():
        assert tensor.shape[0] == NUM_SEEDS, name
    weight = next(iter(state["modules"]["actor"].values()))
    assert not torch.equal(weight[0], weight[1])
    # a row per env step of a seed, holding every seed's transition
    assert state["replay_buffer"]["_storage"]["_len"] == 2000
    assert next(iter(state["replay_buffer"]["_storage"]["_storage"].values())).shape[:2] == (2000, NUM_SEEDS)


def test_one_seed_of_a_batch_loads_as_a_run_of_its_own(finished_batch, tmp_path):
    run_dir, _ = finished_batch
    stacked = load_checkpoint(run_dir / "checkpoints" / "last.pt")["modules"]
    # what train.py writes into each seed's folder (the fixture's batch ran without it)
    write_seed_overrides(run_dir, RUN, seed=0, num_seeds=NUM_SEEDS)
    env, agent, cfg = load_run(run_dir / "seed_2")
    assert (cfg.seed, cfg.num_seeds) == (2, 1)
    for name, tensor in agent.modules["actor"].state_dict().items():
        assert torch.equal(tensor, stacked["actor"][name][2]), name
    # init_from a seed's folder starts a single run from that seed's agent
    single = Trainer(compose_config([*RUN, "num_seeds=1", f"init_from={run_dir / 'seed_1'}"]), tmp_path)
    for name, tensor in single.agent.modules["value"].state_dict().items():
        assert torch.equal(tensor, stacked["value"][name][1]), name


def test_a_batch_starts_from_a_batch_seed_by_seed_or_from_one_agent_in_every_seed(finished_batch, tmp_path):
    run_dir, _ = finished_batch
    source = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    batch = Trainer(compose_config([*RUN, f"init_from={run_dir}"]), tmp_path / "from_batch")
    for name, tensor in batch.agent.modules["actor"].state_dict().items():
        assert torch.equal(tensor, source["modules"]["actor"][name]), name
    # each seed's observation statistics come along with its networks
    for saved, used in zip(source["obs_stats"], batch._obs_stats()):
        assert torch.equal(saved, used)
    one = Trainer(compose_config([*RUN, f"init_from={run_dir / 'seed_1'}"]), tmp_path / "from_one")
    for name, tensor in one.agent.modules["value"].state_dict().items():
        for seed in range(NUM_SEEDS):
            assert torch.equal(tensor[seed], source["modules"]["value"][name][1]), (name, seed)
    # the seeds then learn apart: the first batch of updates moves them differently
    one.train()
    weights = next(iter(one.agent.modules["actor"].state_dict().values()))
    assert not torch.equal(weights[0], weights[1])


def test_a_batch_of_another_size_is_refused_in_one_line(finished_batch, tmp_path):
    run_dir, _ = finished_batch
    message = (f"{run_dir} holds a batch of 3 seeds' agents, and this run trains 2: name a batch of 2, or one agent "
               f"for every seed (a run, or a seed's folder: {run_dir / 'seed_0'} … {run_dir / 'seed_2'})")
    with pytest.raises(CheckpointError, match=f"^{re.escape(message)}$"):
        Trainer(compose_config([*RUN, "num_seeds=2", f"init_from={run_dir}"]), tmp_path)


@pytest.mark.parametrize("target, message", [
    ("", "holds a batch of 3 seeds' agents: name one seed's folder"),
    ("seed_3", "the batch's checkpoint holds seeds seed_0 … seed_2"),
])
def test_a_batch_or_a_seed_it_lacks_is_refused_in_one_line(finished_batch, target, message):
    run_dir, _ = finished_batch
    if target:
        (run_dir / target).mkdir(exist_ok=True)
    with pytest.raises(CheckpointError, match=re.escape(message)):
        run_checkpoint(run_dir / target)


def test_one_seed_of_a_batch_cannot_be_resumed_alone(finished_batch):
    run_dir, _ = finished_batch
    with pytest.raises(ConfigError, match=re.escape(f"is one seed of a seed batch, which resumes as a whole: "
                                                    f"resume={run_dir}")):
        validate_config(compose_config([*RUN, "num_seeds=1", f"resume={run_dir / 'seed_0'}"]))


def test_a_batch_stopped_mid_update_and_resumed_equals_the_uninterrupted_one_bit_for_bit(finished_batch, tmp_path):
    run_dir, _ = finished_batch
    stopped = Trainer(compose_config(RUN), tmp_path / "stopped")
    # the 13th update is the 3rd of the third batch
    stop_at_update(stopped, 13)
    assert stopped.train()["stopped_by"] == "SIGINT"
    Trainer(compose_config([*RUN, f"resume={tmp_path / 'stopped'}"]), tmp_path / "resumed").train()
    expected = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    got = load_checkpoint(tmp_path / "resumed" / "checkpoints" / "last.pt")
    for part in ("modules", "optimizers", "replay_buffer", "rng", "env_rng", "eval_env_rng"):
        want, have = all_tensors(expected[part]), all_tensors(got[part])
        assert want.keys() == have.keys(), part
        for key in want:
            assert torch.equal(want[key], have[key]), f"{part}{key}"
    for seed in range(NUM_SEEDS):
        def evals(directory):
            return (directory / f"seed_{seed}" / "logs" / "scalars" / "eval" / "reward.csv").read_text().splitlines()

        resumed = evals(tmp_path / "resumed")
        assert resumed == evals(run_dir)[-len(resumed):]


def test_one_seeds_divergence_stops_the_batch_and_names_the_seed(tmp_path):
    trainer = Trainer(compose_config(RUN), tmp_path)
    with torch.no_grad():
        trainer.agent.value.module[0].weight[1].fill_(float("nan"))
    with pytest.raises(DivergenceError, match=r"seed_1: cacla/loss_\w+ is nan .*the batch of 3 seeds stops"):
        trainer.train()


@pytest.mark.parametrize("override, named", [
    ("algo=ppo", "algo.name='ppo' is invalid: num_seeds=2 trains its seeds as one batch, which needs an off-policy "
                 "learner, CACLA, TD3 or SAC"),
    ("collector.kind=multi_sync", "collector.kind='multi_sync' is invalid: num_seeds=2"),
])
def test_what_a_seed_batch_cannot_run_is_refused_in_one_line(override, named):
    overrides = ["num_seeds=2", override] + (["preset=none"] if override.startswith("algo=") else [])
    with pytest.raises(ConfigError, match=re.escape(named)):
        validate_config(compose_config(overrides))


def test_a_resume_keeps_the_number_of_seeds(finished_batch, tmp_path):
    run_dir, _ = finished_batch
    overrides = [*RUN, "num_seeds=2", f"resume={run_dir}", "resume_force=true"]
    with pytest.raises(ConfigError, match="num_seeds=2 is invalid: resume=.* holds a batch of 3 seeds"):
        Trainer(compose_config(overrides), tmp_path)


def test_a_sweep_of_seed_batches_reads_as_runs_of_their_arms(tmp_path):
    """train.py -m with num_seeds: each seed folder names its own seed, compare finds 2 arms of 2 seeds, and the
    sweep's summary lists the 2 jobs alone."""
    sweep = tmp_path / "sweep"
    tiny = ["collector.total_frames=1000", "collector.init_random_frames=500", "collector.frames_per_batch=500",
            "collector.num_envs=10", "eval.every_frames=500", "eval.episodes=2", "eval.num_envs=2",
            "env.obs_norm_init_steps=200", "progress_bar=false"]
    result = subprocess.run(
        [sys.executable, str(REPO / "train.py"), "-m", "num_seeds=2", "seed=7", "mbae.enabled=true,false", *tiny,
         f"hydra.sweep.dir={sweep}"],
        cwd=REPO, env={**os.environ, "RL_WARNINGS": "0"}, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stderr
    curves = group_runs(find_runs([sweep]))
    assert {arm: sorted(seeds) for arm, seeds in curves.items()} == {
        "mbae.enabled=False": [7, 8], "mbae.enabled=True": [7, 8]}
    assert len(json.loads((sweep / SWEEP_SUMMARY_NAME).read_text())) == 2


def test_the_warm_up_rows_of_every_seed_are_stored_as_exploring(tmp_path):
    """The collector's random warm-up actions explore (the gate did not run): the replay rows say so, as a single
    run's do, or the exploring-only actor loss would skip them."""
    overrides = [*RUN, "collector.total_frames=1500", "collector.init_random_frames=1000", "eval.every_frames=0",
                 "checkpoint.every_frames=0"]
    trainer = Trainer(compose_config(overrides), tmp_path)
    trainer.train()
    stored = trainer.replay_buffer._storage._storage[: len(trainer.replay_buffer)]
    assert stored.shape == (1500, NUM_SEEDS)
    assert stored["exploratory"][:1000].all()
    # after the warm-up the gate decides: some rows take the policy's mean, so the check above can fail
    assert not stored["exploratory"][1000:].all()


@pytest.mark.parametrize("algo, logged", [("td3", ["td3_critic/loss_qvalue", "td3_actor/loss_actor"]),
                                           ("sac", ["sac/loss_qvalue", "sac/loss_actor", "sac/loss_alpha"])])
def test_an_off_policy_batch_trains_and_logs_each_seed(tmp_path, algo, logged):
    overrides = short_run({"algo": algo, "preset": "none", "num_seeds": 2, "collector.total_frames": 1000,
                           "network.actor_hidden": "[32]", "network.value_hidden": "[32]", "optim.utd_ratio": 0.05,
                           "replay_buffer.size": 5000})
    summary = Trainer(compose_config(overrides), tmp_path).train()
    assert summary["frames"] == 1000
    finals = []
    for seed in range(2):
        logs = tmp_path / f"seed_{seed}" / "logs" / "scalars"
        for name in logged:
            assert (logs / f"{name}.csv").is_file(), f"seed {seed} logged no {name}"
        finals.append(_column(logs / "eval" / "reward.csv")[-1])
    assert finals[0] != finals[1]
