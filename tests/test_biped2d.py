"""Biped2DImitation-v0: the reference motion, the imitation reward, falls, seeding and specs."""
from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids)
from torchrl_mbae_envs.biped2d import REWARD_SCALES, REWARD_WEIGHTS, Biped2DImitationEnv, BipedReference


@pytest.fixture(scope="module")
def reference() -> BipedReference:
    return BipedReference()


@pytest.fixture
def env() -> Biped2DImitationEnv:
    env = gym.make("Biped2DImitation-v0")
    yield env.unwrapped
    env.close()


# ------------------------------------------------------------------ reference data
def test_reference_is_periodic_and_walks_forward(reference):
    assert reference.phase[0] == 0.0 and reference.phase[-1] == 1.0
    np.testing.assert_allclose(reference.qpos[-1, 1:], reference.qpos[0, 1:], atol=1e-9)
    np.testing.assert_allclose(reference.qvel[-1], reference.qvel[0], atol=1e-9)
    assert reference.stride > 0.5
    # the root speed integrates to the stride
    mean_speed = np.mean(reference.qvel[:-1, 0])
    assert mean_speed * reference.period == pytest.approx(reference.stride, rel=1e-3)


def test_stance_foot_does_not_slide(reference):
    model = mujoco.MjModel.from_xml_path(str(torchrl_mbae_envs.biped2d.MODEL_PATH))
    data = mujoco.MjData(model)
    foot = model.body("foot_right").id
    positions = []
    for phase in np.linspace(0.12, 0.36, 7):  # right foot flat on the ground
        data.qpos[:] = reference.at(phase)[0]
        mujoco.mj_kinematics(model, data)
        positions.append(data.xpos[foot, [0, 2]].copy())
    assert np.ptp(np.array(positions), axis=0).max() < 5e-3


def test_reference_interpolates_between_frames(reference):
    qpos_a, _ = reference.at(reference.phase[10])
    qpos_b, _ = reference.at(reference.phase[11])
    midpoint, _ = reference.at((reference.phase[10] + reference.phase[11]) / 2)
    np.testing.assert_allclose(midpoint, (qpos_a + qpos_b) / 2)
    with pytest.raises(ValueError, match="phase must lie in"):
        reference.at(1.5)


# ------------------------------------------------------------------ reward
def test_reward_is_one_at_the_reference_and_each_term_has_its_weight(env, reference):
    qpos, qvel = reference.at(0.3)
    reward, terms = env.imitation_reward(qpos, qvel, np.zeros(6), 0.3)
    assert reward == pytest.approx(1.0)
    assert terms == pytest.approx({f"reward_{k}": w for k, w in REWARD_WEIGHTS.items()})


def test_reward_terms_follow_exp_of_the_squared_error(env, reference):
    qpos, qvel = reference.at(0.6)
    bent = qpos.copy()
    bent[3] += 0.2  # right hip
    lowered = qpos.copy()
    lowered[1] -= 0.1
    torque = env.model.actuator_forcerange[:, 1].copy()  # every actuator at its limit
    _, pose = env.imitation_reward(bent, qvel, np.zeros(6), 0.6)
    _, height = env.imitation_reward(lowered, qvel, np.zeros(6), 0.6)
    _, effort = env.imitation_reward(qpos, qvel, torque, 0.6)
    _, fast = env.imitation_reward(qpos, qvel + 1.0, np.zeros(6), 0.6)
    assert pose["reward_pose"] == pytest.approx(0.7 * math.exp(-REWARD_SCALES["pose"] * 0.04))
    assert pose["reward_height"] == pytest.approx(0.05)
    assert height["reward_height"] == pytest.approx(0.05 * math.exp(-REWARD_SCALES["height"] * 0.01))
    assert height["reward_pose"] == pytest.approx(0.7)
    assert effort["reward_torque"] == pytest.approx(0.05 * math.exp(-REWARD_SCALES["torque"] * 6))
    assert fast["reward_velocity"] == pytest.approx(0.2 * math.exp(-REWARD_SCALES["velocity"] * 9))


def test_tracking_the_reference_from_its_state_earns_nearly_full_reward(env):
    rewards = []
    for phase in np.arange(0.0, 1.0, 0.1):
        env.reset(seed=0, options={"phase": phase})
        _, reward, terminated, _, info = env.step(env.reference_action())
        assert not terminated
        assert info["reward_pose"] > 0.67  # of 0.7: the PD servos follow the reference pose
        rewards.append(reward)
    # the velocity term (0.2) is what PD servos lag on; the rest is nearly full
    assert min(rewards) > 0.75
    assert np.mean(rewards) > 0.85


def test_tracking_beats_zero_action(env):
    def episode_return(policy) -> float:
        env.reset(seed=3)
        total = 0.0
        for _ in range(40):
            _, reward, terminated, _, _ = env.step(policy())
            total += reward
            if terminated:
                break
        return total

    assert episode_return(lambda: env.reference_action()) > 1.5 * episode_return(lambda: np.zeros(6, np.float32))


# ------------------------------------------------------------------ dynamics and episodes
@pytest.mark.parametrize("seed", [0, 1])
def test_zero_action_falls_and_terminates(env, seed):
    env.reset(seed=seed)
    for step in range(200):
        _, _, terminated, truncated, _ = env.step(np.zeros(6, np.float32))
        if terminated:
            break
    assert terminated and not truncated
    assert env.has_fallen
    height, pitch = env.data.qpos[1:3]
    assert height < env.min_root_height or abs(pitch) > env.max_root_pitch
    assert step < 150


def test_pd_servo_holds_its_target(env):
    target = np.array([0.3, -0.5, 0.1, -0.2, -1.0, -0.3])
    env.data.qpos[3:] = target
    env.data.qvel[:] = 0.0
    env.data.ctrl[:] = env.target_to_action(target)
    mujoco.mj_forward(env.model, env.data)
    np.testing.assert_allclose(env.data.actuator_force, 0.0, atol=1e-3)  # float32 actions
    env.data.qpos[3] += 0.1  # right hip past its target: pushed back by kp * 0.1
    mujoco.mj_forward(env.model, env.data)
    assert env.data.actuator_force[0] == pytest.approx(-600.0 * 0.1)


def test_reset_starts_on_the_reference_and_the_phase_is_observed(env, reference):
    obs, _ = env.reset(seed=0, options={"phase": 0.4})
    qpos, qvel = reference.at(0.4)
    np.testing.assert_allclose(obs[:8], qpos[1:])
    np.testing.assert_allclose(obs[8:17], qvel)
    np.testing.assert_allclose(obs[17:], [math.sin(0.8 * math.pi), math.cos(0.8 * math.pi)])
    assert env.data.qpos[0] == 0.0
    obs, *_ = env.step(np.zeros(6, np.float32))
    expected = 0.4 + env.dt / reference.period
    assert env.phase == pytest.approx(expected)
    np.testing.assert_allclose(obs[17:], [math.sin(2 * math.pi * expected), math.cos(2 * math.pi * expected)])


def test_phase_wraps_around(env):
    env.reset(seed=0, options={"phase": 0.99})
    env.step(np.zeros(6, np.float32))
    assert 0.0 <= env.phase < 0.05


def test_seeded_resets_are_deterministic_and_draw_the_phase():
    first, second = gym.make("Biped2DImitation-v0"), gym.make("Biped2DImitation-v0")
    obs_a, _ = first.reset(seed=7)
    obs_b, _ = second.reset(seed=7)
    np.testing.assert_array_equal(obs_a, obs_b)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(20, 6)).astype(np.float32)
    for action in actions:
        step_a, step_b = first.step(action), second.step(action)
        np.testing.assert_array_equal(step_a[0], step_b[0])
        assert step_a[1] == step_b[1]
    phases = {round(first.reset(seed=s)[0][17], 6) for s in range(8)}
    assert len(phases) == 8


@pytest.mark.filterwarnings("ignore:.*Box observation space m:UserWarning")
def test_passes_gymnasium_env_checker():
    # No OpenGL on these machines: the render modes cannot be exercised.
    check_env(gym.make("Biped2DImitation-v0").unwrapped, skip_render_check=True)


def test_time_limit_is_registered():
    assert gym.spec("Biped2DImitation-v0").max_episode_steps == 1000


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reward_weights": {"pose": 1.0}}, "reward_weights must have exactly the keys"),
        ({"reward_scales": {"pose": 1, "velocity": 1, "torque": 1, "speed": 1}}, "reward_scales must have"),
        ({"kp": (100.0, 100.0)}, "kp must be three non-negative gains"),
        ({"kd": (1.0, -1.0, 1.0)}, "kd must be three non-negative gains"),
        ({"frame_skip": 0}, "frame_skip must be a positive integer, got 0"),
    ],
)
def test_bad_arguments_name_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Biped2DImitationEnv(**kwargs)


def test_bad_start_phase_is_rejected(env):
    with pytest.raises(ValueError, match=r"options\['phase'\] must lie in \[0, 1\), got 1.0"):
        env.reset(options={"phase": 1.0})
