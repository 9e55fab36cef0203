"""The Membrane hardware env and its safety layer, against the device emulator (no hardware needed)."""
from __future__ import annotations

import logging
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import numpy as np
import pytest
import torch

import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)
from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.emulated_firmware import FIRMWARE_CONTROL_PERIOD
from torchrl_mbae_envs.membrane.emulator_device import MembraneEmulator
from torchrl_mbae_envs.membrane.hardware import FRAME_WORKSPACE, MembraneDeviceError, MembraneHardwareEnv
from torchrl_mbae_envs.membrane.serial_link import SerialLink
from torchrl_mbae_envs.membrane.safety import CommandLimiter, SafetyLimits
from torchrl_mbae_envs.membrane.sim import MembraneSim
from torchrl_mbae_envs.membrane.target import target_reward

REPO = Path(__file__).resolve().parents[1]
SMALL_CAMERA = (320, 240)
FAST_EMULATOR = {"seed": 0, "camera_size": SMALL_CAMERA, "reset_speed": 25.0}
# the timing limits, loosened so that a stall of this shared machine does not end a test's episode;
# the tests of those limits set them back
PATIENT = {"max_step_gap_s": 0.5, "max_reply_latency_s": 0.2, "max_missed_replies": 5}


# ---------------------------------------------------------------------- the safety layer alone

def test_limiter_replaces_non_finite_actions_and_clips_to_the_speed_limit():
    limiter = CommandLimiter(SafetyLimits(max_pin_speed=10.0))
    command = limiter(np.array([np.nan, np.inf, -np.inf, 1e9, -1e9]), setpoints=np.full(5, 3.0), dt=0.02)
    np.testing.assert_array_equal(command, [0.0, 10.0, -10.0, 10.0, -10.0])
    assert limiter.nonfinite == 1


def test_limiter_limits_the_rate_of_change():
    limiter = CommandLimiter(SafetyLimits(max_pin_acceleration=100.0))  # 2 u/s per 20 ms
    commands = [limiter(np.array([1, -1, 1, 0, 0.04]), setpoints=np.full(5, 3.0), dt=0.02) for _ in range(3)]
    np.testing.assert_allclose(commands[0], [2, -2, 2, 0, 1])
    np.testing.assert_allclose(commands[2], [6, -6, 6, 0, 1])
    reversed_ = limiter(np.array([-1, 1, -1, 0, 0]), setpoints=np.full(5, 3.0), dt=0.02)
    np.testing.assert_allclose(reversed_, [4, -4, 4, 0, 0])


def test_limiter_keeps_the_pins_within_the_travel_over_the_period():
    limiter = CommandLimiter(SafetyLimits(travel=(1.0, 5.0)))
    command = limiter(np.array([1, 1, -1, -1, 1]), setpoints=np.array([4.9, 5.0, 1.2, 0.5, 5.5]), dt=0.02)
    np.testing.assert_allclose(command, [5.0, 0.0, -10.0, 0.0, 0.0], atol=1e-9)


def test_limiter_brakes_in_time_so_travel_and_rate_limits_hold_together():
    limiter = CommandLimiter(SafetyLimits(travel=(0.0, 5.0), max_pin_acceleration=200.0))  # 4 u/s per period
    position, commands = np.full(5, 1.0), []
    for _ in range(80):
        commands.append(limiter(np.ones(5), setpoints=position, dt=0.02))
        position = position + commands[-1] * 0.02
    changes = np.abs(np.diff(np.vstack([np.zeros(5), commands]), axis=0))
    assert np.all(changes <= 4.0 + 1e-9) and np.max(commands) > 20.0
    np.testing.assert_allclose(position, 5.0, atol=1e-9)
    assert np.all(np.asarray(commands)[-5:] == 0.0)


@pytest.mark.parametrize(("options", "message"), [
    ({"travel": (-1.0, 6.5)}, r"travel=\(-1.0, 6.5\) must be \(low, high\)"),
    ({"max_pin_speed": 0}, "max_pin_speed=0 must be in"),
    ({"max_lost_frames": 0}, "max_lost_frames=0 must be an integer >= 1"),
    ({"max_step_gap_s": -1}, "max_step_gap_s=-1 must be positive or None"),
])
def test_bad_safety_limits_are_rejected(options, message):
    with pytest.raises(ValueError, match=message):
        SafetyLimits(**options)


def test_limiter_rejects_a_wrong_shape():
    with pytest.raises(ValueError, match=r"action must have shape \(5,\), got shape \(4,\)"):
        CommandLimiter(SafetyLimits())(np.zeros(4), setpoints=np.zeros(5), dt=0.02)


def test_frame_workspace_is_the_simulated_frame():
    geometry = MembraneSim("target").geometry
    np.testing.assert_allclose(FRAME_WORKSPACE, [[geometry.frame_x[0], geometry.frame_y[0]],
                                                 [geometry.frame_x[1], geometry.frame_y[1]]], atol=1e-6)


# ---------------------------------------------------------------------- against the emulator

@pytest.fixture(scope="module")
def emulator():
    with MembraneEmulator(**FAST_EMULATOR) as running:
        yield running


@pytest.fixture
def make_env(emulator):
    made = []

    def make(**kwargs) -> MembraneHardwareEnv:
        options = {"port": emulator.port, "camera": emulator.camera, "calibration": emulator.calibration,
                   "toss": False, "retry_delay_s": 0.1, **kwargs, "safety": {**PATIENT, **kwargs.get("safety", {})}}
        made.append(MembraneHardwareEnv(**options))
        return made[-1]

    emulator.clear_faults()
    yield make
    for env in made:
        env.close()
    emulator.clear_faults()


def wire(emulator, since: float, kind=None) -> list[protocol.Message]:
    """What the host wrote since ``since``, as the emulator read it off the wire."""
    messages = [message for at, message in emulator.received_messages() if at >= since]
    return messages if kind is None else [message for message in messages if isinstance(message, kind)]


def test_the_spaces_are_those_of_the_simulated_task(make_env):
    env, simulated = make_env(), gym.make("MembraneTarget-v0")
    assert env.observation_space == simulated.observation_space
    assert env.action_space == simulated.action_space


def test_a_full_episode_runs_and_each_step_sends_its_command(emulator):
    # a distance weight, as in the simulation, so that the reward's rule is checked with it
    env = gym.make("MembraneHardware-v0", max_episode_steps=25, port=emulator.port, camera=emulator.camera,
                   calibration=emulator.calibration, safety=PATIENT, distance_weight=3.0)
    try:
        before = time.monotonic()
        observation, _ = env.reset(seed=3)
        reset_wire = wire(emulator, before)
        started = time.monotonic()
        rng = np.random.default_rng(0)
        steps, commands = [], []
        truncated = False
        while not truncated:
            action = rng.uniform(-1, 1, 5).astype(np.float32)
            observation, reward, terminated, truncated, info = env.step(action)
            steps.append((observation, reward, info))
            commands.append(info["command"])
            assert not terminated and np.all(np.isfinite(observation)) and observation in env.observation_space
            assert reward == pytest.approx(target_reward(observation[2:4], observation[:2], info["command"] / 25.0,
                                                         distance_weight=3.0))
        sent = wire(emulator, started, protocol.VelocityCommand)
    finally:
        env.close()
    assert len(steps) == 25 and all(info["reason"] == "" for _, _, info in steps)
    np.testing.assert_allclose([message.velocities for message in sent], commands, atol=1e-3)
    # the reset tosses: all pins to the bottom, a full-speed stroke up, then the random shape
    kinds = [type(message).__name__ for message in reset_wire]
    first_velocity = kinds.index("VelocityCommand")
    assert kinds[0] == "StopCommand" or "ResetCommand" in kinds[:first_velocity]
    assert reset_wire[kinds.index("ResetCommand")].positions == (0.0,) * 5
    stroke = [m.velocities for m in reset_wire if isinstance(m, protocol.VelocityCommand)]
    assert np.all(np.asarray(stroke) >= 0) and max(map(max, stroke)) == 25.0
    assert kinds[-1] in ("Heartbeat", "ResetCommand") and "ResetCommand" in kinds[first_velocity:]


def test_the_observation_is_the_robot_s_state(emulator, make_env):
    env = make_env()
    pins, target = [1.0, 2.0, 3.0, 4.0, 5.0], [12.0, 6.0]
    observation, _ = env.reset(options={"pin_positions": pins, "target_xy": target})
    state = emulator.state()
    np.testing.assert_array_equal(observation[:2], target)
    np.testing.assert_allclose(observation[6:11], pins, atol=2e-3)
    np.testing.assert_allclose(state.setpoints, pins, atol=1e-9)
    # the snapshot may be a control period later than the camera's frame, and after the reset the ball
    # falls at up to 30 u/s (0.6 u a period): the observed ball, or where its observed velocity takes
    # it a period on, is within the camera's error of the simulated one
    ball, ball_velocity = observation[2:4], observation[4:6]
    error = min(np.abs(ball + ball_velocity * env.period * periods - state.ball_position).max() for periods in (0, 1))
    assert error <= 0.4, (observation[2:6], state.ball_position, state.ball_velocity)
    np.testing.assert_array_equal(observation[11:], np.zeros(5))
    observation, *_ = env.step(np.full(5, 0.2, np.float32))
    # 5 u/s up for one period; the setpoints are extrapolated to the observation
    np.testing.assert_allclose(observation[11:], np.full(5, 5.0))
    np.testing.assert_allclose(observation[6:11], emulator.state().setpoints, atol=0.06)


def test_reset_rejects_bad_options(make_env):
    env = make_env()
    with pytest.raises(ValueError, match=r"unknown reset options \['ball'\]"):
        env.reset(options={"ball": 1})
    with pytest.raises(ValueError, match="pin_positions must be 5 values within the travel"):
        env.reset(options={"pin_positions": [9.0] * 5})


def test_adversarial_actions_reach_the_wire_clipped_and_rate_limited(emulator, make_env):
    limits = {"travel": (1.0, 5.0), "max_pin_speed": 10.0, "max_pin_acceleration": 200.0}
    env = make_env(safety=limits)
    env.reset(options={"pin_positions": [3.0] * 5})
    extreme = [np.nan, np.inf, -np.inf, 1e9, -1e9]
    actions = [np.array(extreme, np.float32), np.array(extreme[::-1], np.float32),
               np.full(5, 1e9, np.float32), np.full(5, np.inf, np.float32), np.full(5, -1e9, np.float32)]
    started = time.monotonic()
    setpoints = []
    for step in range(40):
        _, _, _, truncated, info = env.step(actions[(step // 8) % len(actions)])
        assert not truncated, info["reason"]
        setpoints.append(emulator.state().setpoints)
    time.sleep(0.05)
    velocities = np.array([m.velocities for m in wire(emulator, started, protocol.VelocityCommand)])
    assert velocities.shape == (40, 5)
    assert np.all(np.isfinite(velocities)) and np.all(np.abs(velocities) <= 10.0)
    changes = np.abs(np.diff(np.vstack([np.zeros(5), velocities]), axis=0))
    assert np.all(changes <= 200.0 * env.period + 1e-3)
    # the pins stay within the safe travel, up to what the speed limit covers while a command is held
    # longer than planned: until the firmware's next tick (it applies commands every 10 ms), and
    # for as long as the next command came late (on a loaded machine)
    arrivals = [at for at, message in emulator.received_messages()
                if at >= started and isinstance(message, protocol.VelocityCommand)]
    lateness = max(float(np.max(np.diff(arrivals))) - env.period, 0.0)
    margin = 10.0 * (FIRMWARE_CONTROL_PERIOD + lateness)
    assert np.min(setpoints) >= 1.0 - margin and np.max(setpoints) <= 5.0 + margin


@pytest.mark.parametrize(("fault", "category"), [
    ("drop_bytes", "serial"), ("corrupt_frames", "serial"), ("latency", "serial"), ("disconnect", "serial"),
    ("frozen_camera", "camera"), ("lost_ball", "tracking"),
])
def test_each_fault_truncates_the_episode_with_a_reason_and_a_stop(emulator, make_env, fault, category):
    env = make_env()
    env.reset()
    for _ in range(5):
        assert not env.step(np.zeros(5, np.float32))[3]
    injected = time.monotonic()
    emulator.inject(fault, duration_s=0.4, latency_s=0.08)
    for steps in range(1, 51):
        observation, reward, terminated, truncated, info = env.step(np.full(5, 0.1, np.float32))
        assert np.all(np.isfinite(observation)) and np.isfinite(reward) and not terminated
        if truncated:
            break
    assert truncated and info["reason"].startswith(category + ":"), info["reason"]
    assert steps <= 10 and env.truncations[category] == 1
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(5, np.float32))
    time.sleep(0.45)
    env.reset()  # recovers: reconnects after a disconnect
    assert wire(emulator, injected, protocol.StopCommand), "no STOP after the fault"
    assert not env.step(np.zeros(5, np.float32))[3]


def test_a_pause_of_the_loop_truncates_and_counts_an_overrun(make_env):
    env = make_env(safety={"max_step_gap_s": 0.1})
    env.reset()
    env.step(np.zeros(5, np.float32))
    overruns = env.overruns
    time.sleep(0.15)
    *_, truncated, info = env.step(np.zeros(5, np.float32))
    assert truncated and info["overruns"] == overruns + 1
    assert re.match(r"timing: step came 0\.\d+ s after the last observation \(max_step_gap_s=0.1\)", info["reason"])


def test_a_stop_is_sent_on_close(emulator, make_env):
    env = make_env()
    env.reset()
    env.step(np.full(5, 0.3, np.float32))
    closing = time.monotonic()
    env.close()
    time.sleep(0.05)
    assert wire(emulator, closing, protocol.StopCommand)


def test_a_stop_is_sent_on_an_exception_inside_step(emulator, make_env):
    bad_frame = {"now": False}

    def camera():
        for frame in emulator.camera:
            yield frame[:100] if bad_frame["now"] else frame

    env = make_env(camera=camera())
    env.reset()
    env.step(np.full(5, 0.3, np.float32))
    bad_frame["now"] = True
    raised = time.monotonic()
    with pytest.raises(ValueError, match=r"frame must be a \(240, 320, 3\) uint8 BGR image"):
        env.step(np.full(5, 0.3, np.float32))
    time.sleep(0.05)
    assert wire(emulator, raised, protocol.StopCommand)
    bad_frame["now"] = False
    env.reset()
    raised = time.monotonic()
    with pytest.raises(ValueError, match=r"action must have shape \(5,\)"):
        env.step(np.zeros(3, np.float32))
    time.sleep(0.05)
    assert wire(emulator, raised, protocol.StopCommand)


def test_a_stop_is_sent_at_interpreter_exit(tmp_path):
    script = textwrap.dedent("""
        import sys
        import numpy as np
        from torchrl_mbae_envs.membrane.hardware import MembraneHardwareEnv
        env = MembraneHardwareEnv(port=sys.argv[1], camera=sys.argv[2], calibration=sys.argv[3], toss=False)
        env.reset()
        for _ in range(5):
            env.step(np.full(5, 0.2, np.float32))
        # no close(): the exit handler must stop the robot
    """)
    with MembraneEmulator(seed=1, camera_size=SMALL_CAMERA, reset_speed=25.0, directory=tmp_path,
                          write_frames=True) as emulator:
        emulator.calibration.save(tmp_path / "calibration.json")
        result = subprocess.run([sys.executable, "-c", script, emulator.port, str(emulator.frames_path),
                                 str(tmp_path / "calibration.json")], cwd=REPO, capture_output=True, text=True,
                                timeout=60)
        time.sleep(0.05)
        received = [message for _, message in emulator.received_messages()]
    assert result.returncode == 0, result.stderr
    kinds = [type(message).__name__ for message in received]
    assert kinds.count("VelocityCommand") == 5 and kinds[-1] == "StopCommand"


def test_envs_on_one_port_share_the_robot_and_an_interrupted_episode_truncates(emulator, make_env):
    first, second = make_env(), make_env()
    assert first.link is second.link
    first.reset()
    second.reset()
    *_, truncated, info = first.step(np.zeros(5, np.float32))
    assert truncated and info["reason"].startswith("shared: another env drove the robot")
    first.close()
    assert second.link.connected  # the last user closes the link
    with pytest.raises(ValueError, match="one robot has one camera"):
        make_env(camera=iter(()))


def test_reconnection_is_bounded_and_logged(tmp_path, caplog):
    calibration = MembraneEmulator(camera_size=SMALL_CAMERA).calibration
    with caplog.at_level(logging.WARNING, logger="torchrl_mbae_envs.membrane.serial_link"):
        with pytest.raises(MembraneDeviceError, match="cannot reach the robot on .*: 3 attempts over"):
            MembraneHardwareEnv(port=str(tmp_path / "nothing"), camera=iter(()), calibration=calibration,
                                connect_attempts=3, retry_delay_s=0.01)
    attempts = [record for record in caplog.records if "connection attempt" in record.getMessage()]
    assert [record.getMessage().split(": ")[1] for record in attempts] == [
        f"connection attempt {n} of 3 failed" for n in (1, 2, 3)]
    # loop:// echoes the host's own frames: a port that opens, but no device behind it
    link = SerialLink("loop://", connect_attempts=1, reply_timeout_s=0.05)
    with pytest.raises(MembraneDeviceError, match="no STATUS reply within 0.05 s"):
        link.connect()
    assert link.failed_attempts == 1 and not link.connected


def test_a_second_link_cannot_drive_a_robot_that_has_one(emulator):
    first = SerialLink(emulator.port)
    first.connect()
    second = SerialLink(emulator.port, connect_attempts=1)
    with pytest.raises(MembraneDeviceError, match="1 attempts over .* failed; the last: .*[Cc]ould not exclusively lock"):
        second.connect()
    first.close()
    second.connect()  # the robot is free again
    assert second.connected
    second.close()


def test_a_reset_that_keeps_failing_raises_after_the_bounded_attempts(emulator, make_env):
    env = make_env(reset_timeout_s=0.4, reset_attempts=2)
    emulator.inject("lost_ball", duration_s=5.0)
    with pytest.raises(MembraneDeviceError, match="could not be reset in 2 attempts: tracking: no moving camera"):
        env.reset()
    emulator.clear_faults()
    env.reset()


def test_configuration_errors_name_the_problem(tmp_path):
    with pytest.raises(ValueError, match="calibration is needed with port='/dev/ttyACM9'"):
        MembraneHardwareEnv(port="/dev/ttyACM9", camera=iter(()))
    with pytest.raises(ValueError, match="camera='emulator' needs port='emulator'"):
        MembraneHardwareEnv(port="/dev/ttyACM9")
    with pytest.raises(ValueError, match="control_rate_hz=0 must be in"):
        MembraneHardwareEnv(control_rate_hz=0)


def test_gymnasium_check_env_passes(emulator):
    env = gym.make("MembraneHardware-v0", port=emulator.port, camera=emulator.camera,
                   calibration=emulator.calibration, toss=False, safety=PATIENT)
    # a robot is not deterministic, and its registration says so, which check_env respects
    assert env.unwrapped.spec.nondeterministic
    try:
        check_env(env.unwrapped, skip_render_check=True, skip_close_check=True)
    finally:
        env.close()


def test_torchrl_gym_env_specs_with_the_emulator_started_by_the_env():
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("MembraneHardware-v0", port="emulator", emulator=FAST_EMULATOR, toss=False, safety=PATIENT)
    try:
        assert env.observation_spec["observation"].shape == (16,) and env.action_spec.shape == (5,)
        check_env_specs(env, seed=0)
        rollout = env.rollout(5)
        assert torch.isfinite(rollout["next", "observation"]).all()
        emulator = env._env.unwrapped.emulator
        assert emulator is not None and Path(emulator.port).exists()
    finally:
        env.close()
    assert not emulator.directory.exists()  # closing the env stopped the emulator it started


# ---------------------------------------------------------------------- the Hydra pipeline

# a tiny simulation run to transfer from, and short hardware episodes against a fast emulator
SIM_RUN = ["env=membrane_target", "collector.total_frames=200", "collector.frames_per_batch=100",
           "collector.num_envs=1", "collector.init_random_frames=100", "replay_buffer.batch_size=32",
           "optim.utd_ratio=0.05", "eval.every_frames=0", "eval.episodes=1", "eval.num_envs=1",
           "env.obs_norm_init_steps=100", "env.max_episode_steps=20", "progress_bar=false"]
HARDWARE_RUN = ["env=membrane_hw_target", "env.port=emulator", "collector.total_frames=100", "collector.frames_per_batch=50",
                "env.max_episode_steps=20", "eval.every_frames=0", "eval.episodes=1", "replay_buffer.batch_size=32",
                "env.kwargs.emulator.reset_speed=25.0", "env.kwargs.emulator.camera_size=[320,240]",
                "progress_bar=false"]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    from torchrl_mbae.pipeline.config import compose_config
    from torchrl_mbae.pipeline.trainer import Trainer

    run_dir = tmp_path_factory.mktemp("sim_run")
    Trainer(compose_config(SIM_RUN), run_dir).train()
    return run_dir


def test_training_on_the_emulator_starts_from_the_simulation_run(sim_run, tmp_path):
    from torchrl_mbae.pipeline.config import compose_config
    from torchrl_mbae.pipeline.env import observation_norm_stats
    from torchrl_mbae.pipeline.trainer import Trainer

    saved = torch.load(sim_run / "checkpoints" / "last.pt", weights_only=False)
    trainer = Trainer(compose_config([*HARDWARE_RUN, f"init_from={sim_run}"]), tmp_path)
    hardware = trainer.env.base_env._env.unwrapped
    assert isinstance(hardware, MembraneHardwareEnv) and hardware.emulator is not None
    for name, parameter in trainer.agent.modules["actor"].state_dict().items():
        assert torch.equal(parameter, saved["modules"]["actor"][name]), name
    loc, scale = observation_norm_stats(trainer.env)
    assert torch.equal(loc, saved["obs_stats"][0]) and torch.equal(scale, saved["obs_stats"][1])
    summary = trainer.train()
    assert summary["frames"] == 100 and not summary["interrupted"]
    # every transition is on disk, batch by batch; the checkpoint points at the log
    from torchrl_mbae.pipeline.checkpoint import load_plain_file, tensordict_from_state

    batches = [tensordict_from_state(load_plain_file(path)) for path in sorted((tmp_path / "transitions").glob("batch_*.pt"))]
    assert [batch.numel() for batch in batches] == [50, 50]
    assert torch.isfinite(torch.cat(batches)["next", "observation"]).all()
    checkpoint = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    # by its place in the run directory, so that a copied run directory finds its log
    assert checkpoint["frames"] == 100 and checkpoint["transition_log"] == {"path": "transitions", "batches": 2}
    trainer.eval_env.close()


@pytest.mark.slow
def test_train_py_resumes_a_simulation_run_on_the_emulator(sim_run, tmp_path):
    overrides = [*HARDWARE_RUN, "collector.total_frames=300", f"resume={sim_run}", f"hydra.run.dir={tmp_path}"]
    result = subprocess.run([sys.executable, str(REPO / "train.py"), *overrides], cwd=REPO, capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    summary = result.stdout[result.stdout.index("{"):]
    assert '"frames": 300' in summary and '"interrupted": false' in summary
    assert len(list((tmp_path / "transitions").glob("batch_*.pt"))) == 2
