"""A planar MuJoCo biped rewarded for imitating a reference walking cycle.

This is the "2D PD biped" of the MBAE paper (Berseth & van de Panne, IROS 2018), an imitation
task in the style of DeepMimic (Peng et al., 2018): the actions are PD targets, the reward tracks
a reference motion shipped as data, and every episode starts from the reference at a random
phase (reference state initialisation).
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from gymnasium import utils
from gymnasium.envs.mujoco import MujocoEnv
from gymnasium.spaces import Box

MODEL_PATH = Path(__file__).with_name("biped2d.xml")
REFERENCE_PATH = Path(__file__).parent / "data" / "biped2d_reference.npz"

#: Weights of the reward terms (the paper's pose / velocity / torque / root height split).
REWARD_WEIGHTS = {"pose": 0.7, "velocity": 0.2, "torque": 0.05, "height": 0.05}
#: The k of each term exp(-k * error^2). Pose and velocity use DeepMimic's joint-rotation (2) and
#: joint-velocity (0.1) scales; height uses DeepMimic's centre-of-mass scale (10, error in metres);
#: the torque error is the sum of squared torques relative to each actuator's limit.
REWARD_SCALES = {"pose": 2.0, "velocity": 0.1, "torque": 1.0, "height": 10.0}


class BipedReference:
    """One cycle of a periodic reference motion, as frames at uniform phases.

    The file (written by ``research.make_biped_reference``) holds ``phase``
    (``N + 1`` values from 0 to 1), ``qpos`` and ``qvel`` (one row per phase, in the biped model's
    coordinates) and ``period`` (seconds). Row ``N`` repeats row 0, except that the root has moved
    forward by one stride.

    Args:
        path: the ``.npz`` file.

    >>> ref = BipedReference()
    >>> qpos, qvel = ref.at(0.25)
    >>> qpos.shape, qvel.shape
    ((9,), (9,))
    """

    def __init__(self, path: str | Path = REFERENCE_PATH) -> None:
        with np.load(path) as data:
            self.phase = data["phase"]
            self.qpos = data["qpos"]
            self.qvel = data["qvel"]
            self.period = float(data["period"])
        if not np.allclose(np.diff(self.phase), 1.0 / (len(self.phase) - 1)):
            raise ValueError(f"{path}: the reference phases must be uniform from 0 to 1")

    @property
    def stride(self) -> float:
        """Distance the root travels forward in one cycle, in metres."""
        return float(self.qpos[-1, 0] - self.qpos[0, 0])

    def at(self, phase: float) -> tuple[np.ndarray, np.ndarray]:
        """``(qpos, qvel)`` at a phase in [0, 1], linearly interpolated between frames.

        The root x position is measured from the start of the cycle.
        """
        if not 0.0 <= phase <= 1.0:
            raise ValueError(f"phase must lie in [0, 1], got {phase}")
        position = phase * (len(self.phase) - 1)
        i = min(int(position), len(self.phase) - 2)
        w = position - i
        return (
            (1 - w) * self.qpos[i] + w * self.qpos[i + 1],
            (1 - w) * self.qvel[i] + w * self.qvel[i + 1],
        )


class Biped2DImitationEnv(MujocoEnv, utils.EzPickle):
    """Planar biped that imitates a reference walking cycle (``Biped2DImitation-v0``).

    The body is modelled on Gymnasium's Walker2d (``envs/biped2d.xml``): a torso and two legs
    with hip, knee and ankle hinges, moving in the x-z plane.

    - **Action** (6, in [-1, 1]): PD targets for the right then left hip, knee and ankle,
      mapped linearly onto each joint's range. MuJoCo runs the PD servos at 500 Hz; the policy
      acts every ``frame_skip`` simulation steps (50 Hz by default).
    - **Observation** (19): pelvis height, root pitch and the six joint angles (``qpos[1:]``), all
      nine generalised velocities (``qvel``), and ``sin`` / ``cos`` of 2π·phase.
    - **Reward**: ``Σ w_i · exp(−k_i · e_i²)`` over the terms pose (root pitch and joint angles),
      velocity (all generalised velocities, so also the forward speed), torque (actuator torques
      relative to their limits, against zero) and height (pelvis height), each compared with the
      reference at the current phase. With the default weights it is at most 1.
    - **Termination**: a fall, when the pelvis drops below ``min_root_height`` or the torso pitches
      beyond ``max_root_pitch``. The registered time limit is 1000 steps (20 s, DeepMimic's
      episode horizon).
    - **Reset**: the phase is drawn uniformly and the state is set to the reference at that phase;
      ``reset(options={"phase": p})`` chooses it.

    Keyword Args:
        frame_skip: simulation steps per action (the simulation runs at 500 Hz).
        kp: proportional gains (N·m/rad) of the hip, knee and ankle servos, the same for both legs.
        kd: derivative gains (N·m·s/rad) of the hip, knee and ankle servos.
        reward_weights: weights of the terms ``pose``, ``velocity``, ``torque``, ``height``;
            defaults to :data:`REWARD_WEIGHTS`.
        reward_scales: the k of each term; defaults to :data:`REWARD_SCALES`.
        min_root_height: pelvis height (m) below which the biped has fallen.
        max_root_pitch: torso pitch (rad, either way) beyond which the biped has fallen.
        reference_path: the reference motion file (see :class:`BipedReference`).
        **kwargs: passed to :class:`gymnasium.envs.mujoco.MujocoEnv` (``render_mode``, ...).

    >>> import gymnasium as gym
    >>> import envs
    >>> env = gym.make("Biped2DImitation-v0")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (19,)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> 0.0 <= reward <= 1.0
    True
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"]}

    def __init__(
        self,
        *,
        frame_skip: int = 10,
        kp: Sequence[float] = (600.0, 500.0, 300.0),
        kd: Sequence[float] = (60.0, 50.0, 30.0),
        reward_weights: Mapping[str, float] | None = None,
        reward_scales: Mapping[str, float] | None = None,
        min_root_height: float = 0.7,
        max_root_pitch: float = 1.0,
        reference_path: str | Path = REFERENCE_PATH,
        **kwargs,
    ) -> None:
        utils.EzPickle.__init__(
            self,
            frame_skip=frame_skip,
            kp=kp,
            kd=kd,
            reward_weights=reward_weights,
            reward_scales=reward_scales,
            min_root_height=min_root_height,
            max_root_pitch=max_root_pitch,
            reference_path=reference_path,
            **kwargs,
        )
        if not isinstance(frame_skip, int) or frame_skip < 1:
            raise ValueError(f"frame_skip must be a positive integer, got {frame_skip!r}")
        self.reward_weights = _reward_table(reward_weights, REWARD_WEIGHTS, "reward_weights")
        self.reward_scales = _reward_table(reward_scales, REWARD_SCALES, "reward_scales")
        self.min_root_height = min_root_height
        self.max_root_pitch = max_root_pitch
        self.reference = BipedReference(reference_path)
        MujocoEnv.__init__(
            self,
            str(MODEL_PATH),
            frame_skip,
            observation_space=Box(low=-np.inf, high=np.inf, shape=(19,), dtype=np.float64),
            default_camera_config={"trackbodyid": 1, "distance": 4.0, "elevation": -10.0},
            **kwargs,
        )
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self._configure_servos(kp, kd)
        self._torque_limit = self.model.actuator_forcerange[:, 1].copy()
        self._phase = 0.0
        self._start_phase: float | None = None

    def _configure_servos(self, kp: Sequence[float], kd: Sequence[float]) -> None:
        # force = kp * (target - q) - kd * qdot with target = mid + half * ctrl, written as
        # MuJoCo's affine actuator: gain * ctrl + bias0 + bias1 * q + bias2 * qdot.
        for name, gains in (("kp", kp), ("kd", kd)):
            if len(gains) != 3 or min(gains) < 0:
                raise ValueError(f"{name} must be three non-negative gains (hip, knee, ankle), got {gains}")
        kp_joint = np.tile(np.asarray(kp, dtype=float), 2)
        kd_joint = np.tile(np.asarray(kd, dtype=float), 2)
        low, high = self.model.jnt_range[self.model.actuator_trnid[:, 0]].T
        self._target_mid = (low + high) / 2
        self._target_half = (high - low) / 2
        self.model.actuator_gainprm[:, 0] = kp_joint * self._target_half
        self.model.actuator_biasprm[:, :3] = np.stack(
            [kp_joint * self._target_mid, -kp_joint, -kd_joint], axis=1
        )

    def target_to_action(self, joint_targets: np.ndarray) -> np.ndarray:
        """The action whose PD targets are ``joint_targets`` (six angles in radians, clipped).

        >>> env = Biped2DImitationEnv()
        >>> env.target_to_action(np.zeros(6)).round(3)
        array([-0.333,  1.   ,  0.   , -0.333,  1.   ,  0.   ], dtype=float32)
        """
        action = (np.asarray(joint_targets, dtype=float) - self._target_mid) / self._target_half
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def reference_action(self) -> np.ndarray:
        """The action that targets the reference pose one control step ahead (open-loop tracking).

        >>> env = Biped2DImitationEnv()
        >>> _ = env.reset(seed=0)
        >>> env.reference_action().shape
        (6,)
        """
        next_phase = (self._phase + self.dt / self.reference.period) % 1.0
        return self.target_to_action(self.reference.at(next_phase)[0][3:])

    @property
    def phase(self) -> float:
        """Current phase of the reference cycle, in [0, 1)."""
        return self._phase

    def imitation_reward(
        self, qpos: np.ndarray, qvel: np.ndarray, torque: np.ndarray, phase: float
    ) -> tuple[float, dict[str, float]]:
        """Reward of a state and actuator torques against the reference at ``phase``.

        Returns the reward and each weighted term (keys ``reward_pose``, ``reward_velocity``,
        ``reward_torque``, ``reward_height``).

        >>> env = Biped2DImitationEnv()
        >>> qpos, qvel = env.reference.at(0.3)
        >>> reward, terms = env.imitation_reward(qpos, qvel, np.zeros(6), 0.3)
        >>> round(reward, 6)
        1.0
        """
        ref_qpos, ref_qvel = self.reference.at(phase)
        squared_errors = {
            "pose": np.sum((qpos[2:] - ref_qpos[2:]) ** 2),
            "velocity": np.sum((qvel - ref_qvel) ** 2),
            "torque": np.sum((np.asarray(torque) / self._torque_limit) ** 2),
            "height": (qpos[1] - ref_qpos[1]) ** 2,
        }
        terms = {
            f"reward_{name}": float(
                self.reward_weights[name] * math.exp(-self.reward_scales[name] * error)
            )
            for name, error in squared_errors.items()
        }
        return sum(terms.values()), terms

    @property
    def has_fallen(self) -> bool:
        """Whether the pelvis is too low or the torso pitched too far."""
        height, pitch = self.data.qpos[1:3]
        return bool(height < self.min_root_height or abs(pitch) > self.max_root_pitch)

    def _get_obs(self) -> np.ndarray:
        angle = 2.0 * math.pi * self._phase
        return np.concatenate(
            [self.data.qpos[1:], self.data.qvel, [math.sin(angle), math.cos(angle)]]
        )

    def step(self, action: np.ndarray):
        self.do_simulation(action, self.frame_skip)
        self._phase = (self._phase + self.dt / self.reference.period) % 1.0
        reward, terms = self.imitation_reward(
            self.data.qpos, self.data.qvel, self.data.actuator_force, self._phase
        )
        info = {"phase": self._phase, "x_position": float(self.data.qpos[0]), **terms}
        if self.render_mode == "human":
            self.render()
        # Truncation comes from the TimeLimit wrapper that gymnasium.make adds.
        return self._get_obs(), reward, self.has_fallen, False, info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        phase = None if options is None else options.get("phase")
        if phase is not None and not 0.0 <= phase < 1.0:
            raise ValueError(f"options['phase'] must lie in [0, 1), got {phase}")
        self._start_phase = phase
        return super().reset(seed=seed, options=options)

    def reset_model(self) -> np.ndarray:
        if self._start_phase is None:
            self._phase = float(self.np_random.uniform(0.0, 1.0))
        else:
            self._phase = float(self._start_phase)
        qpos, qvel = self.reference.at(self._phase)
        qpos = qpos.copy()
        qpos[0] = 0.0
        self.set_state(qpos, qvel)
        return self._get_obs()


def _reward_table(values: Mapping[str, float] | None, default: Mapping[str, float], name: str) -> dict:
    if values is None:
        return dict(default)
    if set(values) != set(default):
        raise ValueError(f"{name} must have exactly the keys {sorted(default)}, got {sorted(values)}")
    return {key: float(value) for key, value in values.items()}
