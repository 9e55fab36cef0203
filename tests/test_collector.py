"""make_collector: each TorchRL collector kind, what its workers receive, and its determinism."""
from __future__ import annotations

import csv
import functools
import math
import re
import time
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase, TensorDictSequential
from torch import nn
from torchrl.data import Unbounded
from torchrl.envs import Compose, DoubleToFloat, GymEnv, StepCounter, TransformedEnv
from torchrl.envs.gym_like import default_info_dict_reader

from torchrl_mbae.modules import MBAEExploration
from torchrl_mbae.pipeline import collector as collector_module
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.collector import make_collector
from torchrl_mbae.pipeline.config.preflight import ray_available
from torchrl_mbae.pipeline.config import ConfigError, compose_config, validate_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.trainer import Trainer

PARTICLE = ["env=particle", "env.obs_norm=false", "collector.num_envs=2"]
PROBE_KEYS = ["probe_world_model", "probe_value", "probe_action_lr"]


class WorldModelProbe(TensorDictModuleBase):
    """Writes, for every frame, the sum of the world model's parameters, of the values of the network
    MBAE climbs, and MBAE's step size as the policy that collected the frame saw them: what a worker
    process holds, made visible."""

    in_keys = ["observation"]
    out_keys = PROBE_KEYS

    def __init__(self, mbae: MBAEExploration) -> None:
        super().__init__()
        self.mbae = mbae

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        for key, value in zip(PROBE_KEYS, _probed_state(self.mbae)):
            tensordict.set(key, value.expand(tensordict.batch_size).clone())
        return tensordict


@pytest.fixture
def local_ray():
    """A local Ray instance for this test; its workers import this file's probe too."""
    if not ray_available():
        pytest.skip("Ray is not installed (pip install -e '.[ray]')")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(Path(__file__).parent)}})
    yield
    ray.shutdown()


def _state_sum(module: torch.nn.Module) -> torch.Tensor:
    # what a weight sync carries: the registered parameters and buffers (for MBAE's value network
    # with mbae.value_use_target, the target parameters it runs with)
    state = TensorDict.from_module(module)
    return torch.stack([tensor.detach().double().sum() for tensor in state.values(True, True)]).sum()


def _probed_state(mbae: MBAEExploration) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    return _state_sum(mbae.world_model), _state_sum(mbae.value_network), mbae.action_lr.double()


def _particle_agent(*overrides: str):
    torch.manual_seed(0)
    cfg = compose_config([*PARTICLE, *overrides])
    env = make_env(cfg.env, num_envs=2, seed=0)
    return cfg, env, make_agent(cfg, env)


# two worker processes take half a minute to start on a small machine: one kind runs by default
@pytest.mark.parametrize("kind", ["multi_sync", pytest.param("multi_async", marks=pytest.mark.slow),
                                  pytest.param("ray", marks=pytest.mark.slow)])
def test_workers_run_the_world_model_target_value_and_annealing_of_the_latest_update(kind, request):
    if kind == "ray":
        request.getfixturevalue("local_ray")
    # MBAE climbing the critic's target network: parameters the loss owns, which must be synced too
    cfg, env, agent = _particle_agent("mbae.value_use_target=true")
    mbae = agent.mbae
    policy = TensorDictSequential(agent.policy, WorldModelProbe(mbae))
    collector = make_collector(functools.partial(make_env, cfg.env, num_envs=2), policy, kind=kind, num_workers=2,
                               frames_per_batch=40, total_frames=200, seed=1)
    world_model_step = agent.loss_steps["world_model"]
    target_value_params = mbae.value_network.params
    sent = [tuple(state.item() for state in _probed_state(mbae))]
    seen = []
    try:
        for batch in collector:
            batch = batch.reshape(-1)
            versions = set(zip(*(batch[key].tolist() for key in PROBE_KEYS)))
            # every frame ran one complete version the trainer sent: none torn, none made up
            assert versions <= set(sent), (versions, sent)
            seen.extend(versions)
            if kind == "multi_sync":  # collected in step: exactly the latest version
                assert versions == {sent[-1]}
            world_model_step(batch)  # a real update of the world model, in the trainer's process
            with torch.no_grad():  # a target update writes into the target tensors in place, as this does
                for tensor in target_value_params.values(True, True):
                    tensor.add_(1e-3)
            mbae.step(batch.numel())
            collector.update_policy_weights_()
            sent.append(tuple(state.item() for state in _probed_state(mbae)))
    finally:
        collector.shutdown()
    # each update changed the world model, the target value network and the step size
    assert all(len(set(part)) == 6 for part in zip(*sent)), sent
    assert {version[0] for version in seen} - {sent[0][0]}, "no worker ever ran an updated world model"
    assert {version[1] for version in seen} - {sent[0][1]}, "no worker ever ran an updated target value network"


def test_single_collector_runs_are_bit_for_bit_reproducible():
    def collect() -> TensorDictBase:
        cfg, env, agent = _particle_agent()
        collector = make_collector(env, agent.policy, frames_per_batch=40, total_frames=80)
        batches = [batch.clone() for batch in collector]
        collector.shutdown()
        return torch.cat(batches)

    first, second = collect(), collect()
    assert first["mbae"].any()  # MBAE changed some actions, with its own random draws
    for key in ("action", "observation", ("next", "observation"), ("next", "reward")):
        assert torch.equal(first[key], second[key]), key


@pytest.mark.parametrize(
    "options, error, message",
    [
        ({"kind": "multi"}, ValueError, "collector kind 'multi' is not one of single, multi_sync, multi_async, ray"),
        ({"num_workers": 0}, ValueError, "num_workers=0 must be an integer >= 1"),
        ({"num_workers": 2}, ValueError, "num_workers=2 needs a multi-worker kind; kind='single' steps one env"),
        ({"kind": "multi_sync", "num_workers": 3}, ValueError,
         "frames_per_batch=40 must be a multiple of num_workers=3 with kind='multi_sync'"),
    ],
)
def test_bad_collector_options_are_named(options, error, message):
    _, env, agent = _particle_agent()
    with pytest.raises(error, match=message.replace("(", r"\(").replace(")", r"\)")):
        make_collector(lambda: env, agent.policy, frames_per_batch=40, **options)


def test_a_multi_worker_kind_needs_an_env_maker_and_ray_needs_ray(monkeypatch):
    _, env, agent = _particle_agent()
    with pytest.raises(TypeError, match="kind='multi_async' makes an env in each worker: give a function"):
        make_collector(env, agent.policy, kind="multi_async", num_workers=2, frames_per_batch=40)
    monkeypatch.setattr(collector_module, "ray_available", lambda: False)
    with pytest.raises(ImportError, match=r"kind='ray' needs Ray: pip install -e '\.\[ray\]'"):
        make_collector(lambda: env, agent.policy, kind="ray", frames_per_batch=40)


# ---------------------------------------------------------------------- the robot, on the emulator

# a pause this long ends the episode (the default, 0.1 s, is tighter than this shared machine's own
# stalls); an update pause below is longer, a worker's batch boundary much shorter
HARDWARE_SAFETY = {"max_step_gap_s": 0.25, "max_reply_latency_s": 0.2, "max_missed_replies": 5}
UPDATE_PAUSE_S = 0.4  # the learner's time per batch: more than max_step_gap_s, less than a batch (0.5 s)


def hardware_env() -> TransformedEnv:
    """The emulated robot as a TorchRL env whose steps carry their control period."""
    import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)

    env = GymEnv("MembraneHardware-v0", port="emulator", toss=False, safety=HARDWARE_SAFETY,
                 emulator={"seed": 0, "camera_size": (320, 240), "reset_speed": 25.0})
    env.set_info_dict_reader(default_info_dict_reader(["period"], spec=[Unbounded(shape=(), dtype=torch.float64)]))
    return TransformedEnv(env, Compose(DoubleToFloat(), StepCounter()))


def _collect_while_learning(kind: str) -> TensorDictBase:
    torch.manual_seed(0)
    policy = TensorDictModule(nn.Sequential(nn.Linear(16, 5), nn.Tanh()), in_keys=["observation"], out_keys=["action"])
    collector = make_collector(hardware_env if kind != "single" else hardware_env(), policy, kind=kind,
                               frames_per_batch=25, total_frames=100)
    batches = []
    try:
        for batch in collector:
            batches.append(batch.clone())
            time.sleep(UPDATE_PAUSE_S)  # the updates
            with torch.no_grad():
                policy.module[0].weight.add_(0.01)
            collector.update_policy_weights_()
    finally:
        collector.shutdown()
    return torch.cat(batches)


def test_the_robot_collects_on_through_the_updates_with_multi_async():
    # today's single process: each batch's updates pause the robot, and the next step ends the episode
    single = _collect_while_learning("single")
    assert single["next", "truncated"].squeeze(-1).nonzero().squeeze(-1).tolist() == [25, 50, 75]
    # a worker process steps the robot while the trainer learns: one episode, every step in order
    data = _collect_while_learning("multi_async")
    assert data.numel() == 100
    assert not data["next", "truncated"].any() and not data["next", "done"].any()
    assert data["next", "step_count"].squeeze(-1).tolist() == list(range(1, 101))
    assert data["next", "period"].max() < HARDWARE_SAFETY["max_step_gap_s"]


def test_the_trainer_lets_a_worker_have_the_robot_on_a_real_port(tmp_path, monkeypatch):
    from torchrl_mbae_envs.membrane.emulator_device import MembraneEmulator
    from torchrl_mbae_envs.membrane.robot_registry import is_open
    from torchrl_mbae_envs.membrane.serial_link import MembraneDeviceError, SerialLink

    def second_link_is_refused(port: str) -> bool:
        try:
            SerialLink(port, connect_attempts=1).connect()
        except MembraneDeviceError as error:
            return "exclusively lock" in str(error)
        return False

    # the emulator behind a pty, as the robot's port would be: opened for exclusive use, by one process
    with MembraneEmulator(seed=0, camera_size=(320, 240), reset_speed=25.0, directory=tmp_path / "robot",
                          write_frames=True) as emulator:
        emulator.calibration.save(tmp_path / "calibration.json")
        safety = [f"env.kwargs.safety.{key}={value}" for key, value in HARDWARE_SAFETY.items()]
        cfg = compose_config([
            "env=membrane_hw_target", f"env.port={emulator.port}", f"env.camera={emulator.frames_path}",
            f"env.calibration={tmp_path / 'calibration.json'}", *safety, "env.kwargs.toss=false",
            # a port another process holds fails at once: the worker would not get the robot; the
            # emulator's reply may be late on a loaded machine, which this test does not measure
            "env.kwargs.connect_attempts=2", "env.kwargs.retry_delay_s=0.2", "env.kwargs.reply_timeout_s=2.0",
            "collector.kind=multi_async", "collector.num_workers=1", "collector.total_frames=200",
            "collector.frames_per_batch=50", "env.max_episode_steps=100", "env.obs_norm_init_steps=20",
            "eval.every_frames=0", "eval.episodes=1", "replay_buffer.batch_size=32", "checkpoint.every_frames=0",
            "progress_bar=false",
        ])
        trainer = Trainer(cfg, tmp_path / "run")
        assert is_open(emulator.port)  # the trainer's envs measured the observation statistics on the robot
        held_during_batches = []
        process_batch = trainer._process_batch
        monkeypatch.setattr(trainer, "_process_batch", lambda batch, seconds: held_during_batches.append(
            (is_open(emulator.port), second_link_is_refused(emulator.port))) or process_batch(batch, seconds))
        threads_at_eval, evaluate = [], trainer.evaluate
        monkeypatch.setattr(trainer, "evaluate", lambda: threads_at_eval.append(torch.get_num_threads()) or evaluate())
        summary = trainer.train()
        # the eval env took the robot back once the worker had stopped
        assert is_open(emulator.port)
        trainer.eval_env.close()
    assert summary["frames"] == 200 and summary["updates"] > 0
    # during every batch the trainer's process held no robot, and the worker did: a second link was refused
    assert held_during_batches == [(False, True)] * 4
    # evaluated before the worker started and after it stopped
    assert [step for step, _ in _read_scalar(tmp_path / "run", "eval/reward")] == [0, 200]
    # with the configured thread count: TorchRL's shutdown of the worker raises it
    assert threads_at_eval == [cfg.num_threads] * 2


# ---------------------------------------------------------------------- in the training pipeline

def _read_scalar(run_dir: Path, name: str) -> list[tuple[int, float]]:
    with open(run_dir / "logs" / "scalars" / f"{name}.csv") as file:
        return [(int(step), float(value)) for step, value in csv.reader(file)]


# 400 particle frames in batches of 100, with MBAE, updates from the second batch on
TRAIN_SHORT = [
    "collector.total_frames=400",
    "collector.frames_per_batch=100",
    "collector.num_envs=5",
    "collector.init_random_frames=100",
    "replay_buffer.size=1000",
    "replay_buffer.batch_size=32",
    "optim.utd_ratio=0.05",
    "eval.every_frames=200",
    "eval.episodes=4",
    "checkpoint.every_frames=0",
    "env.obs_norm_init_steps=100",
    "progress_bar=false",
]


@pytest.mark.parametrize(
    "kind, num_workers",
    [("single", 1), ("multi_sync", 2),
     pytest.param("multi_async", 2, marks=pytest.mark.slow), pytest.param("ray", 2, marks=pytest.mark.slow)],
)
def test_each_collector_kind_trains_and_writes_its_eval_curve(kind, num_workers, tmp_path, request):
    if kind == "ray":
        request.getfixturevalue("local_ray")
    cfg = compose_config([*TRAIN_SHORT, f"collector.kind={kind}", f"collector.num_workers={num_workers}"])
    trainer = Trainer(cfg, tmp_path)
    summary = trainer.train()
    assert summary["frames"] == 400 and summary["updates"] > 0
    rewards = _read_scalar(tmp_path, "eval/reward")
    assert [step for step, _ in rewards] == [0, 200, 400]
    assert all(math.isfinite(value) for _, value in rewards)
    # the annealing counted every frame, from whichever worker it came
    assert trainer.agent.mbae.frames.item() == 400


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["collector.num_workers=2"], "collector.num_workers=2 is invalid: must be 1 with collector.kind=single"),
        (["collector.kind=multi_sync", "collector.num_workers=3"],
         "collector.frames_per_batch=100 is invalid: must be a multiple of collector.num_workers × collector.num_envs = 15"),
        (["collector.kind=threads"],
         "collector.kind='threads' is invalid: must be one of single, multi_sync, multi_async, ray"),
    ],
)
def test_bad_collector_config_is_named(overrides, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate_config(compose_config([*TRAIN_SHORT, *overrides]))
