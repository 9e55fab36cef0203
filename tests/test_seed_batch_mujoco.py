"""``num_seeds=S`` on a MuJoCo task: S · num_envs env copies, each seed normalised with its own observation statistics."""
import pytest
import torch
from torchrl.envs import ObservationNorm

from torchrl_mbae.pipeline.checkpoint import load_checkpoint
from torchrl_mbae.pipeline.config import ConfigError, compose_config, validate_config
from torchrl_mbae.pipeline.env import observation_stats
from torchrl_mbae.pipeline.trainer import Trainer
from torchrl_mbae_envs.particle import ParticleEnv

from conftest import short_run

# two seeds of the Membrane target, one env each: a random 256-frame batch, one trained batch, one final evaluation
MEMBRANE_BATCH = short_run({
    "env": "membrane_target", "num_seeds": 2, "collector.num_envs": 1, "collector.total_frames": 512,
    "collector.frames_per_batch": 256, "collector.init_random_frames": 256, "replay_buffer.batch_size": 32,
    "eval.every_frames": 0, "eval.episodes": 1, "eval.num_envs": 1, "checkpoint.every_frames": 0,
    "env.obs_norm_init_steps": 256,
})


def _norm(env) -> ObservationNorm:
    return next(transform for transform in env.transform if isinstance(transform, ObservationNorm))


def test_each_seed_measures_its_own_observation_statistics():
    torch.manual_seed(0)
    loc, scale = observation_stats(ParticleEnv(n_dims=3, batch_size=[6], seed=0), steps=40, num_seeds=3)
    torch.manual_seed(0)
    # the same random rollout, each seed's two rows taken apart: 20 steps of 2 rows, 40 frames a seed
    observation = ParticleEnv(n_dims=3, batch_size=[6], seed=0).rollout(20, break_when_any_done=False)["observation"]
    assert loc.shape == scale.shape == (3, 3)
    for seed in range(3):
        rows = observation[2 * seed: 2 * seed + 2].reshape(-1, 3)
        torch.testing.assert_close(loc[seed], rows.mean(0))
        torch.testing.assert_close(scale[seed], rows.std(0))
    assert not torch.equal(loc[0], loc[1])


def test_one_seeds_statistics_are_the_single_run_ones():
    torch.manual_seed(0)
    single = observation_stats(ParticleEnv(n_dims=3, batch_size=[4], seed=0), steps=40)
    torch.manual_seed(0)
    batched = observation_stats(ParticleEnv(n_dims=3, batch_size=[4], seed=0), steps=40, num_seeds=1)
    assert single[0].shape == (3,)
    assert all(torch.equal(a, b) for a, b in zip(single, batched))


@pytest.fixture(scope="module")
def membrane_batch(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("membrane_batch")
    trainer = Trainer(compose_config(MEMBRANE_BATCH), run_dir)
    summary = trainer.train()
    return run_dir, trainer, summary


def test_a_membrane_seed_batch_trains_and_logs_each_seed(membrane_batch):
    run_dir, _, summary = membrane_batch
    assert summary["frames"] == 512
    for seed in range(2):
        assert (run_dir / f"seed_{seed}" / "logs" / "scalars" / "eval" / "reward.csv").is_file()
        assert (run_dir / f"seed_{seed}" / "logs" / "scalars" / "cacla" / "loss_actor.csv").is_file()


def test_each_seeds_env_rows_and_evaluation_use_that_seeds_statistics(membrane_batch):
    run_dir, trainer, _ = membrane_batch
    train_loc, eval_loc = _norm(trainer.env).loc, _norm(trainer.eval_env).loc
    assert train_loc.shape == eval_loc.shape == (2, 16)
    assert not torch.equal(train_loc[0], train_loc[1])
    torch.testing.assert_close(eval_loc, train_loc, rtol=0, atol=0)
    saved_loc, saved_scale = load_checkpoint(run_dir / "checkpoints" / "last.pt")["obs_stats"]
    assert torch.equal(saved_loc, train_loc) and torch.equal(saved_scale, _norm(trainer.env).scale)


def test_a_resumed_membrane_batch_keeps_each_seeds_statistics(membrane_batch, tmp_path):
    run_dir, trainer, _ = membrane_batch
    resumed = Trainer(compose_config([*MEMBRANE_BATCH, "collector.total_frames=768", f"resume={run_dir}"]), tmp_path)
    assert torch.equal(_norm(resumed.env).loc, _norm(trainer.env).loc)
    assert torch.equal(_norm(resumed.env).scale, _norm(trainer.env).scale)


def test_the_robot_cannot_be_a_seed_batch():
    with pytest.raises(ConfigError, match=r"env.port='emulator' is invalid: num_seeds=2 trains its seeds as one "
                                          r"batch, which needs a simulated task"):
        validate_config(compose_config(["env=membrane_hw_target", "num_seeds=2"]))


def test_one_seed_of_a_membrane_batch_records_its_episodes(membrane_batch, tmp_path):
    from torchrl_mbae.record import record_episodes

    run_dir, _, _ = membrane_batch
    [episode] = record_episodes(run_dir / "seed_1", episodes=1, render="state_drawn", out_dir=tmp_path)
    assert episode["file"].is_file() and episode["length"] == 256
