"""Tests of the simulated Membrane robot: the MuJoCo core, the two gymnasium tasks, the pictures."""
import warnings

import cv2
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker

import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)
from torchrl_mbae_envs.membrane import drawing
from torchrl_mbae_envs.membrane.sim import MembraneSim
from torchrl_mbae_envs.membrane.target import GOAL_RADIUS, MembraneTargetEnv, target_reward

ENV_IDS = {"target": "MembraneTarget-v0", "stack": "MembraneStack-v1"}
OBS_SIZES = {"target": 16, "stack": 20}
CENTRE_X = 13.35  # the middle pin's x


def _resting_ball_y(sim, pin_height):
    return pin_height + sim.geometry.link_radius + sim.geometry.ball_radius


def _chain_gap(sim):
    """Largest distance between a link pair's far end and the pin head it is constrained to."""
    return max(np.linalg.norm(sim.data.xpos[sim.model.body(f"link{i}_b").id]
                              - sim.data.xpos[sim.model.body(f"pin{i + 1}").id]) for i in range(4))


def _run(sim, command, steps):
    for _ in range(steps):
        sim.step(np.asarray(command, np.float64))


# ---------------------------------------------------------------------- spaces and API


@pytest.mark.parametrize("task", ["target", "stack"])
def test_spaces_and_dtypes(task):
    env = gym.make(ENV_IDS[task])
    assert env.observation_space.shape == (OBS_SIZES[task],)
    assert env.observation_space.dtype == np.float64
    assert env.action_space.shape == (5,) and env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    assert env.spec.max_episode_steps == 256
    observation, _ = env.reset(seed=0)
    assert observation.dtype == np.float64 and observation in env.observation_space
    observation, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert observation.shape == (OBS_SIZES[task],) and isinstance(reward, float)
    assert isinstance(terminated, bool) and truncated is False


def test_observation_layout_and_noise():
    env = gym.make("MembraneTarget-v0", obs_noise_std=0.0)
    observation, _ = env.reset(seed=3)
    sim = env.unwrapped.sim
    expected = np.concatenate([sim.target, sim.ball_position, sim.ball_velocity, sim.pin_positions,
                               sim.pin_velocities])
    np.testing.assert_array_equal(observation, expected)

    noisy = gym.make("MembraneTarget-v0", obs_noise_std=0.5)
    noisy.reset(seed=3)
    sim = noisy.unwrapped.sim
    errors = []
    for _ in range(50):
        observation, *_ = noisy.step(np.zeros(5, np.float32))
        clean = np.concatenate([sim.target, sim.ball_position, sim.ball_velocity, sim.pin_positions,
                                sim.pin_velocities])
        errors.append(observation - clean)
    errors = np.array(errors)
    np.testing.assert_array_equal(errors[:, :2], 0.0)  # the target is known, not measured
    assert 0.4 < errors[:, 2:].std() < 0.6


def test_sim_properties():
    sim = MembraneSim("target", seed=0)
    assert sim.control_dt == pytest.approx(0.02) and sim.travel == (0.0, 6.5)
    np.testing.assert_allclose(np.diff(sim.membrane_x), 6.025)
    # the proportions of the original: ball radius a third of the pin spacing, boxes 0.15 of the width
    assert sim.geometry.ball_radius / np.diff(sim.membrane_x)[0] == pytest.approx(1 / 3, abs=0.01)
    width = sim.geometry.frame_x[1] - sim.geometry.frame_x[0]
    assert 2 * MembraneSim("stack").geometry.box_half_size / width == pytest.approx(0.15, abs=0.001)
    sim.reset(pin_positions=[0.0, 1.0, 2.0, 3.0, 4.0], ball_xy=(10.0, 12.0), target_xy=(5.0, 6.0))
    np.testing.assert_allclose(sim.pin_positions, [0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(sim.ball_position, [10.0, 12.0])
    np.testing.assert_allclose(sim.target, [5.0, 6.0])
    assert _chain_gap(sim) < 1e-9  # reset solves the closed chain exactly
    sim.pin_positions[0] = 99.0  # properties are copies
    assert sim.pin_positions[0] == 0.0


def test_sim_rejects_bad_input():
    with pytest.raises(ValueError, match="task must be one of"):
        MembraneSim("juggle")
    with pytest.raises(ValueError, match="substeps"):
        MembraneSim("target", substeps=0)
    sim = MembraneSim("target")
    with pytest.raises(ValueError, match=r"shape \(5,\), got shape \(4,\)"):
        sim.step(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        sim.step(np.array([0.0, np.nan, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"travel \[0.0, 6.5\].*7"):
        sim.reset(pin_positions=[0.0, 0.0, 7.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="offscreen buffer of 640x720 pixels, got 2000x100"):
        sim.render(2000, 100)
    with pytest.raises(ValueError, match="inside the frame"):
        sim.reset(ball_xy=(0.5, 10.0))
    with pytest.raises(ValueError, match="stack task"):
        sim.reset(box_positions=np.zeros((2, 2)))
    with pytest.raises(AttributeError, match="stack task"):
        sim.box_positions
    stack = MembraneSim("stack")
    with pytest.raises(ValueError, match="target task"):
        stack.reset(ball_xy=(10.0, 10.0))
    with pytest.raises(AttributeError, match="target task"):
        stack.target
    with pytest.raises(ValueError, match="render_mode must be None or one of.*'ascii'"):
        MembraneTargetEnv(render_mode="ascii")
    with pytest.raises(ValueError, match="obs_noise_std must be non-negative, got -1.0"):
        MembraneTargetEnv(obs_noise_std=-1.0)


def test_commands_are_clipped_to_the_speed_range():
    fast, clipped = MembraneSim("target"), MembraneSim("target")
    for sim, command in ((fast, 1.0), (clipped, 5.0)):
        sim.reset(pin_positions=np.zeros(5), ball_xy=(CENTRE_X, 2.5), target_xy=(5.0, 5.0))
        _run(sim, np.full(5, command), 5)
    np.testing.assert_array_equal(fast.pin_positions, clipped.pin_positions)
    assert fast.pin_velocities.max() == pytest.approx(fast.max_pin_speed, rel=0.02)


# ---------------------------------------------------------------------- physical sanity


def test_zero_action_ball_settles_in_the_valley():
    sim = MembraneSim("target")
    sim.reset(pin_positions=[6.0, 3.0, 0.0, 3.0, 6.0], ball_xy=(9.0, 12.0), target_xy=(5.0, 5.0))
    _run(sim, np.zeros(5), 200)
    assert np.linalg.norm(sim.ball_velocity) < 0.05
    assert sim.ball_position[0] == pytest.approx(CENTRE_X, abs=0.2)
    # resting on the two links that meet at the lowest pin
    slope = np.arctan2(3.0, 6.025)
    expected_y = (sim.geometry.link_radius + sim.geometry.ball_radius) / np.cos(slope)
    assert sim.ball_position[1] == pytest.approx(expected_y, abs=0.05)


@pytest.mark.parametrize("seed", range(4))
def test_zero_action_ball_stays_on_the_membrane(seed):
    sim = MembraneSim("target", seed=seed)
    radius = sim.geometry.ball_radius
    for _ in range(256):
        sim.step(np.zeros(5))
        x, y = sim.ball_position
        assert sim.membrane_x[0] <= x <= sim.membrane_x[-1]
        assert y >= sim.membrane_height(x) + radius - 0.05  # never sinks into the membrane
    assert y <= sim.membrane_height(x) + radius + 1.0  # ends on it, not above
    assert abs(sim.ball_velocity[1]) < 1.0


def test_driving_all_pins_up_throws_the_ball():
    sim = MembraneSim("target")
    sim.reset(pin_positions=np.zeros(5), ball_xy=(10.0, _resting_ball_y(sim, 0.0)), target_xy=(5.0, 5.0))
    heights = []
    for _ in range(60):
        sim.step(np.ones(5))
        heights.append(sim.ball_position[1])
    resting_on_raised_membrane = _resting_ball_y(sim, sim.travel[1])
    assert max(heights) > resting_on_raised_membrane + 2.0
    assert heights[-1] < max(heights)  # and it comes down again


@pytest.mark.parametrize("raised_side", ["left", "right"])
def test_raising_one_side_rolls_the_ball_to_the_other(raised_side):
    sim = MembraneSim("target")
    sim.reset(pin_positions=np.full(5, 3.0), ball_xy=(CENTRE_X, _resting_ball_y(sim, 3.0)), target_xy=(5.0, 5.0))
    command = np.array([1.0, 0.5, 0.0, -0.5, -1.0])
    _run(sim, command if raised_side == "left" else -command, 75)
    shift = sim.ball_position[0] - CENTRE_X
    assert (shift > 6.0) if raised_side == "left" else (shift < -6.0)


@pytest.mark.parametrize("task", ["target", "stack"])
def test_random_actions_keep_the_physics_sane(task):
    sim = MembraneSim(task, seed=7)
    rng = np.random.default_rng(7)
    low, high = sim.travel
    # the boxes (as heavy as a pin) landing on a pin at its limit press it a little further
    slack = 0.02 if task == "target" else 0.05
    for step in range(2000):
        if step % 250 == 0:
            sim.reset(rng=rng)
        # alternate smooth random commands with bang-bang ones, the harshest input there is
        command = rng.uniform(-1, 1, 5) if step % 500 < 250 else np.sign(rng.uniform(-1, 1, 5))
        sim.step(command)
        assert np.all(np.isfinite(sim.data.qpos)) and np.all(np.isfinite(sim.data.qvel))
        pins = sim.pin_positions
        assert low - slack <= pins.min() and pins.max() <= high + slack
        assert _chain_gap(sim) < 0.05  # the closed chain stays closed


# ---------------------------------------------------------------------- rewards and termination


def test_target_reward_rules():
    target = np.array([10.0, 5.0])
    assert target_reward(target, target, np.zeros(5)) == 5.0
    assert target_reward(target + [GOAL_RADIUS * 0.99, 0.0], target, np.zeros(5)) > 4.9
    outside = target + [GOAL_RADIUS * 1.01, 0.0]
    assert -0.1 < target_reward(outside, target, np.zeros(5)) < 0.0
    # -2 mean|a|, and farther is worse
    assert target_reward(target, target, np.full(5, 0.5)) == pytest.approx(4.0)
    assert target_reward(target + [10.0, 0.0], target, np.zeros(5)) < target_reward(target + [5.0, 0.0], target, np.zeros(5))


def test_the_distance_weight_scales_the_distance_term_alone():
    target, action = np.array([10.0, 5.0]), np.full(5, 0.5)
    far = target + [6.0, -3.0]
    distance_term = target_reward(far, target, np.zeros(5))
    assert target_reward(far, target, action, distance_weight=178.0) == pytest.approx(178.0 * distance_term - 1.0)
    # the bonus and the action cost do not scale
    assert target_reward(target, target, action, distance_weight=178.0) == pytest.approx(4.0)
    env = gym.make("MembraneTarget-v0", distance_weight=178.0, obs_noise_std=0.0)
    env.reset(seed=0, options={"ball_xy": (5.0, 8.0), "target_xy": (20.0, 5.0)})
    _, reward, *_ = env.step(np.zeros(5, np.float32))
    sim = env.unwrapped.sim
    assert reward == pytest.approx(target_reward(sim.ball_position, sim.target, np.zeros(5), distance_weight=178.0))
    assert reward < -100.0


@pytest.mark.parametrize("weight", [0.0, -2.0, float("inf"), "1"])
def test_a_distance_weight_that_is_not_positive_is_refused(weight):
    with pytest.raises(ValueError, match=rf"^distance_weight={weight!r}: must be a positive number$"):
        gym.make("MembraneTarget-v0", distance_weight=weight)


def test_target_env_goal_bonus_and_no_termination():
    env = gym.make("MembraneTarget-v0")
    sim = env.unwrapped.sim
    resting = (CENTRE_X, _resting_ball_y(sim, 0.0))
    env.reset(seed=0, options={"pin_positions": np.zeros(5), "ball_xy": resting, "target_xy": resting})
    _, reward, terminated, _, info = env.step(np.zeros(5, np.float32))
    assert info["at_goal"] and reward == pytest.approx(5.0, abs=0.01) and not terminated
    env.reset(seed=0, options={"pin_positions": np.zeros(5), "ball_xy": resting, "target_xy": (CENTRE_X, 10.0)})
    _, reward, _, _, info = env.step(np.zeros(5, np.float32))
    assert not info["at_goal"] and reward < 0.0
    env.reset(seed=0)
    for step in range(256):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        assert truncated == (step == 255)


# ---------------------------------------------------------------------- determinism and checker


@pytest.mark.parametrize("task", ["target", "stack"])
def test_seeded_resets_are_deterministic(task):
    def rollout(seed):
        env = gym.make(ENV_IDS[task])
        env.action_space.seed(seed)
        observations = [env.reset(seed=seed)[0]]
        for _ in range(30):
            observations.append(env.step(env.action_space.sample())[0])
        return np.array(observations)

    np.testing.assert_array_equal(rollout(5), rollout(5))
    assert not np.allclose(rollout(5), rollout(6))


@pytest.mark.parametrize("task", ["target", "stack"])
def test_gymnasium_env_checker(task):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker warns on problems; only the unbounded Box is expected
        warnings.filterwarnings("ignore", message=".*infinity.*")
        # The render check makes one env per declared render mode; rgb_array needs OpenGL, which
        # is tested on its own below.
        check_env(gym.make(ENV_IDS[task]).unwrapped, skip_render_check=True)
        drawn = gym.make(ENV_IDS[task], render_mode="state_drawn").unwrapped
        drawn.reset(seed=0)
        env_render_passive_checker(drawn)


# ---------------------------------------------------------------------- pictures


@pytest.mark.parametrize("task", ["target", "stack"])
def test_state_drawn_render(task):
    env = gym.make(ENV_IDS[task], render_mode="state_drawn", render_width=200, render_height=250)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (250, 200, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5  # something is drawn


@pytest.mark.filterwarnings("ignore::UserWarning")  # glfw's complaints about the missing display
def test_mujoco_render_works_or_explains_itself():
    env = gym.make("MembraneTarget-v0", render_mode="rgb_array", render_width=64, render_height=80)
    env.reset(seed=0)
    try:
        frame = env.render()
    except RuntimeError as error:
        assert "OpenGL" in str(error) and "state_drawn" in str(error)
    else:
        assert frame.shape == (80, 64, 3) and frame.dtype == np.uint8
    env.close()


def test_drawn_ball_has_its_documented_colour():
    hsv = cv2.cvtColor(np.uint8([[drawing.BALL_COLOR_BGR]]), cv2.COLOR_BGR2HSV)[0, 0]
    assert tuple(int(v) for v in hsv) == drawing.BALL_COLOR_HSV


@pytest.mark.parametrize("view", ["camera", "schematic"])
def test_ball_is_found_where_the_homography_puts_it(view):
    sim = MembraneSim("target")
    sim.reset(pin_positions=[1.0, 2.0, 3.0, 4.0, 5.0], ball_xy=(8.0, 14.0), target_xy=(20.0, 4.0))
    image = sim.draw(640, 480, view=view)
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    mask = cv2.inRange(hsv, np.array(drawing.BALL_HSV_LOWER), np.array(drawing.BALL_HSV_UPPER))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    ball = max(contours, key=cv2.contourArea)  # as the tracker does
    # nothing else is in the ball's colour range (bar anti-aliased specks at its outline)
    (cx, cy), radius = cv2.minEnclosingCircle(ball)
    ys, xs = np.nonzero(mask)
    assert np.all(np.hypot(xs - cx, ys - cy) <= radius + 2)
    moments = cv2.moments(ball)
    found = np.array([moments["m10"], moments["m01"]]) / moments["m00"]
    homography = (drawing.camera_homography if view == "camera" else drawing.schematic_homography)(
        sim.geometry, 640, 480)
    projected = homography @ np.array([8.0, 14.0, 1.0])
    np.testing.assert_allclose(found, projected[:2] / projected[2], atol=1.5)
    if view == "camera":  # inverting the homography recovers world units
        back = np.linalg.inv(homography) @ np.array([*found, 1.0])
        np.testing.assert_allclose(back[:2] / back[2], [8.0, 14.0], atol=0.1)


def test_draw_rejects_unknown_view():
    with pytest.raises(ValueError, match="view must be one of"):
        MembraneSim("target").draw(view="top")


# ---------------------------------------------------------------------- the Hydra pipeline


def test_train_py_runs_membrane_target(tmp_path):
    """A short run of the headline command, ``train.py env=membrane_target mbae.p=0.25``, writes its logs."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    command = [
        sys.executable, "train.py", "env=membrane_target", "mbae.p=0.25",
        "collector.total_frames=1000", "collector.frames_per_batch=500", "collector.init_random_frames=500",
        "collector.num_envs=2", "env.obs_norm_init_steps=256", "optim.utd_ratio=0.02",
        "eval.every_frames=500", "eval.episodes=2", "eval.num_envs=2", "progress_bar=false",
        f"hydra.run.dir={tmp_path}",
    ]
    result = subprocess.run(command, cwd=root, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = [line.split(",") for line in (tmp_path / "logs/scalars/eval/reward.csv").read_text().split()]
    assert [int(frames) for frames, _ in rows] == [0, 500, 1000]
    # two 256-step episodes: per step, the reward is at most 5 and at least -(27/13.35)^2*2 - 2
    assert all(-256 * 11 < float(value) < 256 * 5 for _, value in rows)
    # MBAE explored (after the random warm-up batch) and the world model trained
    fractions = (tmp_path / "logs/scalars/mbae/fraction.csv").read_text().split()
    assert float(fractions[-1].split(",")[1]) > 0
    assert (tmp_path / "logs/scalars/world_model/loss_generator.csv").is_file()
