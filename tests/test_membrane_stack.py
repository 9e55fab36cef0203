"""Tests of the Membrane stack task: its starts, observation, reward rules, termination and physics."""
import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)
from torchrl_mbae_envs.membrane.base_env import REWARD_LENGTH_SCALE
from torchrl_mbae_envs.membrane.sim import OBJECT_X_RANGE, MembraneSim
from torchrl_mbae_envs.membrane.stack import (REST_SPEED, STACKED_BONUS, STACKED_DX, STACKED_DY, STACKED_TILT,
                                              face_angle, stack_reward)

SIDE = 4.0
CENTRE_X = 13.35  # the middle pin's x
RESTING_Y = 2.5  # a box's centre on the lowered membrane: link radius 0.5 plus half a side
ON_TOP = np.array([[10.0, RESTING_Y], [10.0, RESTING_Y + SIDE]])


def _place_angle(sim: MembraneSim, box: int, angle: float) -> None:
    sim.data.qpos[sim.model.joint(f"box{box}_rot").qposadr[0]] = angle
    mujoco.mj_forward(sim.model, sim.data)


# ---------------------------------------------------------------------- starts and observation


def test_random_starts_are_the_original_tasks():
    sim = MembraneSim("stack")
    rng = np.random.default_rng(0)
    overlapping = 0
    for _ in range(200):
        sim.reset(rng=rng)
        np.testing.assert_array_equal(sim.pin_positions, 0.0)  # a flat, lowered membrane
        boxes = sim.box_positions
        np.testing.assert_allclose(boxes[:, 1], [RESTING_Y, 0.5 + 1.6 * SIDE])  # box 1 dropped from 1.6 sides
        assert np.all((OBJECT_X_RANGE[0] <= boxes[:, 0]) & (boxes[:, 0] <= OBJECT_X_RANGE[1]))
        overlapping += abs(boxes[0, 0] - boxes[1, 0]) < SIDE
    # independent uniform x over 18.7 u overlap with probability 1 - (1 - 4/18.7)^2 = 0.38
    assert 0.28 < overlapping / 200 < 0.48


def test_a_start_offset_starts_box_1_within_it_of_box_0_and_changes_nothing_else():
    near = gym.make("MembraneStack-v1", start_offset=1.0).unwrapped
    offsets = []
    for seed in range(100):
        near.reset(seed=seed)
        boxes = near.sim.box_positions
        np.testing.assert_allclose(boxes[:, 1], [RESTING_Y, 0.5 + 1.6 * SIDE])
        assert np.all((OBJECT_X_RANGE[0] <= boxes[:, 0]) & (boxes[:, 0] <= OBJECT_X_RANGE[1]))
        offsets.append(boxes[1, 0] - boxes[0, 0])
    # within the offset, both ways, and spread over it
    assert max(np.abs(offsets)) <= 1.0 and min(offsets) < -0.5 and max(offsets) > 0.5
    # a given start still wins; the task's own starts are those of an env without the option
    near.reset(seed=0, options={"box_positions": ON_TOP})
    np.testing.assert_allclose(near.sim.box_positions[:, 0], ON_TOP[:, 0], atol=1e-9)
    own = gym.make("MembraneStack-v1").unwrapped
    own.reset(seed=3)
    np.testing.assert_allclose(own.sim.box_positions[:, 0], np.random.default_rng(3).uniform(*OBJECT_X_RANGE, size=2),
                               atol=1e-9)


@pytest.mark.parametrize("offset", [0.0, -1.0, float("nan"), "2"])
def test_a_start_offset_that_is_not_a_positive_distance_is_refused(offset):
    with pytest.raises(ValueError, match=rf"^start_offset={offset!r}: must be a positive distance in u$"):
        gym.make("MembraneStack-v1", start_offset=offset)


def test_a_start_offset_share_mixes_curriculum_starts_with_the_tasks_own():
    mixed = gym.make("MembraneStack-v1", start_offset=1.0, start_offset_share=0.25).unwrapped
    gaps = []
    for seed in range(400):
        mixed.reset(seed=seed)
        boxes = mixed.sim.box_positions
        gaps.append(abs(boxes[1, 0] - boxes[0, 0]))
    gaps = np.array(gaps)
    # a task start lands within 1 u with probability about 0.1 (uniform x over 18.7 u), so about
    # 0.25 + 0.75 * 0.1 = 0.33 of the starts are within it, and the rest spread over the range
    assert 0.26 < np.mean(gaps <= 1.0) < 0.40
    assert gaps.max() > 10.0
    # the same seed, the same start
    mixed.reset(seed=7)
    first = mixed.sim.box_positions.copy()
    mixed.reset(seed=7)
    np.testing.assert_array_equal(mixed.sim.box_positions, first)
    # the whole share keeps the curriculum's own random numbers: the starts of an env without the share
    near, whole = (gym.make("MembraneStack-v1", start_offset=1.0, **kwargs).unwrapped
                   for kwargs in ({}, {"start_offset_share": 1.0}))
    near.reset(seed=3)
    whole.reset(seed=3)
    np.testing.assert_array_equal(near.sim.box_positions, whole.sim.box_positions)
    # without an offset, as an evaluation on the task's own starts sets it, the share changes nothing
    own, shared = (gym.make("MembraneStack-v1", **kwargs).unwrapped for kwargs in ({}, {"start_offset_share": 0.25}))
    own.reset(seed=5)
    shared.reset(seed=5)
    np.testing.assert_array_equal(own.sim.box_positions, shared.sim.box_positions)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"start_offset": 2.0, "start_offset_share": 0.0}, r"^start_offset_share=0\.0: must be in \(0, 1\]$"),
    ({"start_offset": 2.0, "start_offset_share": 1.5}, r"^start_offset_share=1\.5: must be in \(0, 1\]$"),
    ({"start_offset": 2.0, "start_offset_share": "0.5"}, r"^start_offset_share='0\.5': must be in \(0, 1\]$"),
])
def test_a_start_offset_share_outside_its_range_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make("MembraneStack-v1", **kwargs)


def test_stack_observation_layout():
    env = gym.make("MembraneStack-v1", obs_noise_std=0.0)
    env.reset(seed=1)
    for _ in range(5):
        observation, *_ = env.step(np.full(5, 0.5, np.float32))
    sim = env.unwrapped.sim
    expected = np.concatenate([sim.box_positions.ravel(), sim.box_velocities.ravel(), sim.pin_positions,
                               sim.pin_velocities, face_angle(sim.box_angles)])
    np.testing.assert_array_equal(observation, expected)


def test_face_angle_wraps_quarter_turns():
    angles = np.array([0.0, np.pi / 2, -np.pi, 0.3 + np.pi / 2, np.pi / 4 - 1e-3, np.pi / 4 + 1e-3])
    np.testing.assert_allclose(face_angle(angles), [0.0, 0.0, 0.0, 0.3, np.pi / 4 - 1e-3, -np.pi / 4 + 1e-3],
                               atol=1e-12)


# ---------------------------------------------------------------------- reward rules


def test_stack_reward_far_apart():
    apart = np.array([[8.0, RESTING_Y], [18.0, RESTING_Y]])
    reward, nearly, stacked = stack_reward(apart, np.zeros((2, 2)), np.zeros(2), np.ones(5), box_side=SIDE)
    assert not nearly and not stacked
    # the distance from on top (10 u across, a side down) and the cost of a step (a side)
    assert reward == pytest.approx(-10.0 / REWARD_LENGTH_SCALE - 2 * SIDE / REWARD_LENGTH_SCALE - 0.25)


def test_stack_reward_on_top_moving_and_at_rest():
    on_top = ON_TOP[::-1] + [[0.5, 0.0], [0.0, 0.0]]  # order does not matter: the higher box is on top
    moving = np.full((2, 2), REST_SPEED)
    reward, nearly, stacked = stack_reward(on_top, moving, np.zeros(2), np.zeros(5), box_side=SIDE)
    assert nearly and not stacked
    assert reward == pytest.approx((-0.5 - SIDE + 2.0 - 0.5) / REWARD_LENGTH_SCALE)
    reward, nearly, stacked = stack_reward(on_top, np.zeros((2, 2)), np.zeros(2), np.zeros(5), box_side=SIDE)
    assert nearly and stacked
    assert reward == pytest.approx(STACKED_BONUS + (-0.5 - SIDE + 2.0 - 0.5) / REWARD_LENGTH_SCALE)


def test_every_step_before_the_stack_costs():
    """No state pays per step, so a stack at rest (+10, the end) beats any nearly stacked hovering."""
    rng = np.random.default_rng(0)
    rewards = {True: [], False: []}
    for _ in range(2000):
        offset = rng.uniform([-2.5, -0.5], [2.5, 0.5])  # around on top, nearly stacked or not
        boxes = ON_TOP + [[0.0, 0.0], list(offset)]
        speeds = rng.uniform(0.0, REST_SPEED / 2 if rng.random() < 0.5 else 2 * REST_SPEED, (2, 2))
        reward, _, stacked = stack_reward(boxes, speeds, rng.uniform(-0.2, 0.2, 2), np.zeros(5), box_side=SIDE)
        rewards[stacked].append(reward)
    assert len(rewards[True]) > 50 and len(rewards[False]) > 500
    assert max(rewards[False]) < -(SIDE - 2.0) / REWARD_LENGTH_SCALE + 1e-9  # at best -0.15 per step
    assert min(rewards[True]) > STACKED_BONUS - (SIDE + 2.0) / REWARD_LENGTH_SCALE


@pytest.mark.parametrize("offset, nearly_expected", [
    ((STACKED_DX + 0.1, 0.0), True),     # overhanging: still nearly stacked, not stacked
    ((0.0, STACKED_DY + 0.05), False),   # hovering above the bottom box
    ((2.1, 0.0), False),                 # more than half a side off
])
def test_stack_reward_tolerances(offset, nearly_expected):
    boxes = ON_TOP + [[0.0, 0.0], list(offset)]
    _, nearly, stacked = stack_reward(boxes, np.zeros((2, 2)), np.zeros(2), np.zeros(5), box_side=SIDE)
    assert nearly == nearly_expected and not stacked


def test_a_tipped_top_box_is_not_stacked():
    def stacked(angles):
        return stack_reward(ON_TOP, np.zeros((2, 2)), np.asarray(angles), np.zeros(5), box_side=SIDE)[2]

    assert not stacked([0.0, STACKED_TILT + 0.02])
    assert stacked([0.0, STACKED_TILT - 0.02])
    assert stacked([0.0, np.pi / 2])  # a quarter turn shows the same faces
    assert stacked([0.2, 0.2])  # both tilted alike: faces parallel


# ---------------------------------------------------------------------- the env's termination


def test_stacked_at_rest_gives_the_bonus_and_ends_the_episode():
    env = gym.make("MembraneStack-v1")
    env.reset(seed=0, options={"box_positions": ON_TOP})
    _, reward, terminated, _, info = env.step(np.zeros(5, np.float32))
    assert terminated and info["stacked"] and reward > STACKED_BONUS - SIDE / REWARD_LENGTH_SCALE


def test_a_tipped_box_on_top_gets_no_bonus():
    env = gym.make("MembraneStack-v1")
    sim = env.unwrapped.sim
    # box 1 on box 0, turned 45 degrees onto a corner
    env.reset(seed=0, options={"box_positions": ON_TOP + [[0.0, 0.0], [0.0, 2.0 * np.sqrt(2.0) - 2.0 + 0.01]]})
    _place_angle(sim, 1, np.pi / 4)
    _, reward, terminated, _, info = env.step(np.zeros(5, np.float32))
    assert not terminated and not info["stacked"] and not info["nearly_stacked"] and reward < 0.0


def test_a_box_dropped_onto_the_other_stacks_under_zero_actions():
    env = gym.make("MembraneStack-v1")
    env.reset(seed=0, options={"box_positions": [[CENTRE_X, RESTING_Y], [CENTRE_X + 0.8, 6.9]]})
    for step in range(1, 101):
        _, reward, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        if terminated:
            break
    assert terminated and info["stacked"] and reward > STACKED_BONUS - SIDE / REWARD_LENGTH_SCALE and step < 100


def test_side_by_side_boxes_do_not_end_the_episode():
    env = gym.make("MembraneStack-v1")
    env.reset(seed=0, options={"box_positions": [[8.0, RESTING_Y], [18.0, RESTING_Y]]})
    for _ in range(50):
        _, reward, terminated, _, info = env.step(np.zeros(5, np.float32))
        assert not terminated and not info["nearly_stacked"] and reward < 0.0


# ---------------------------------------------------------------------- physics


@pytest.mark.parametrize("slope_degrees, slides", [(28.0, False), (34.0, True)])
def test_a_box_slides_on_slopes_steeper_than_its_friction_angle(slope_degrees, slides):
    # friction 0.6, as the original boxes: the friction angle is atan(0.6) = 31 degrees
    sim = MembraneSim("stack")
    slope = np.radians(slope_degrees)
    rise = 6.025 * np.tan(slope)
    x = 10.3375  # midway between pins 1 and 2
    normal = np.array([-np.sin(slope), np.cos(slope)])
    on_slope = np.array([x, rise / 2 + 0.5 / np.cos(slope)]) + 2.01 * normal
    sim.reset(pin_positions=[0.0, 0.0, rise, rise, rise], box_positions=[on_slope, [22.0, rise + RESTING_Y + 0.01]])
    _place_angle(sim, 0, slope)
    start = sim.box_positions[0]
    for _ in range(25):
        sim.step(np.zeros(5))
    moved = np.linalg.norm(sim.box_positions[0] - start)
    assert (moved > 0.3) if slides else (moved < 0.05)


# ---------------------------------------------------------------------- the layout


def test_drawing_does_not_import_the_simulation():
    code = ("import sys, torchrl_mbae_envs.membrane.drawing; "
            "sys.exit('torchrl_mbae_envs.membrane.sim' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
