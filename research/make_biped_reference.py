"""Generate the reference walking cycle of ``Biped2DImitation-v0`` and draw it for the docs.

Source of the motion: a hand-authored gait. What is authored are the pelvis and the feet; the leg
joint angles follow from planar two-link inverse kinematics, so the reference never slides a
stance foot and keeps it on the ground:

- the pelvis moves forward at a constant speed (``STRIDE_M / GAIT_PERIOD_S``), bobs up and down
  twice per cycle (highest at each leg's mid-stance) and keeps a slight forward lean;
- each foot is on the ground for ``DUTY_FACTOR`` of the cycle. Its pitch follows the keyframes in
  ``FOOT_PITCH_KEYFRAMES`` (shape-preserving PCHIP interpolation, repeated periodically): toes up
  at heel strike, rolling about the heel to flat, flat through mid-stance, then rolling about the
  toe (heel rise) up to toe-off;
- in swing the ankle moves to the next foothold along a minimum-jerk profile, lifted by
  ``SWING_CLEARANCE_M`` at mid-swing;
- the left leg is the right leg half a cycle later.

All angles are then low-pass filtered to ``harmonics`` Fourier harmonics (lift-off and touch-down
leave kinks), and every velocity is the exact derivative of the filtered curves. The output holds
``num_frames + 1`` frames at uniform phases in [0, 1]; the last frame is the first one advanced by
one stride, so the cycle closes exactly.

In a clone, ``python -m research.make_biped_reference --output
envs/data/biped2d_reference.npz --img-dir docs/img`` rewrites the data file and the pictures
``biped2d_reference_*.png``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import mujoco
import numpy as np
from scipy.interpolate import PchipInterpolator

from torchrl_mbae_envs.biped2d import MODEL_PATH, REFERENCE_PATH, Biped2DImitationEnv, BipedReference
from research.mujoco_episode import segment_ends

GAIT_PERIOD_S = 1.0  # a cadence of 120 steps per minute, normal for adults
STRIDE_M = 1.0  # two steps; 1 m/s, a slow adult walk
DUTY_FACTOR = 0.6  # the share of the cycle a foot is on the ground; 0.2 double support per step
STANCE_KNEE_FLEXION_DEG = 12.0  # the least knee flexion of either leg; sets the pelvis height
PELVIS_HARMONICS = 6  # smoothness of the pelvis height
TORSO_PITCH_DEG = -3.0  # a slight forward lean (the model's pitch is positive leaning back)
SWING_CLEARANCE_M = 0.07  # how far the swing ankle rises above the straight lift-off/touch-down line
# The swing ankle follows a minimum-jerk path in a frame that moves at this fraction of the walking
# speed: 0 brings the foot to rest before touch-down, which overshoots and needs a longer leg.
SWING_FRAME_SPEED = 0.5
# (phase of the leg, foot pitch in degrees, toes up positive); phase 0 is heel strike.
FOOT_PITCH_KEYFRAMES = ((0.0, 10.0), (0.08, 0.0), (0.38, 0.0), (0.6, -35.0), (0.75, -15.0),
                        (0.9, 8.0))

def periodic_pchip(keyframes: tuple[tuple[float, float], ...]) -> PchipInterpolator:
    """Shape-preserving interpolation through ``(phase, value)`` keyframes, periodic with period 1.

    PCHIP does not overshoot, so equal neighbouring keyframes give an exactly flat stretch.

    >>> f = periodic_pchip(((0.0, 1.0), (0.2, 0.0), (0.6, 0.0)))
    >>> float(f(0.4)), float(f(1.0))
    (0.0, 1.0)
    """
    phases = np.array([p for p, _ in keyframes])
    values = np.array([v for _, v in keyframes])
    return PchipInterpolator(np.concatenate([phases - 1, phases, phases + 1]), np.tile(values, 3))


def low_pass(samples: np.ndarray, *, harmonics: int, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Keep the first ``harmonics`` Fourier harmonics of periodic samples, and differentiate.

    ``samples`` holds one period, uniformly sampled, along axis 0 (without the endpoint).
    Returns the filtered samples and their time derivative. The harmonics are tapered with
    Lanczos sigma factors, which damps the ringing (Gibbs) that a hard cut leaves at kinks.

    >>> t = np.linspace(0.0, 1.0, 64, endpoint=False)
    >>> value, rate = low_pass(np.sin(2 * np.pi * t), harmonics=3, period=1.0)
    >>> gain = np.sinc(1 / 4)  # the taper of the first harmonic
    >>> bool(np.allclose(rate, gain * 2 * np.pi * np.cos(2 * np.pi * t)))
    True
    """
    spectrum = np.fft.rfft(samples, axis=0)
    kept = np.arange(harmonics + 1)
    spectrum[kept] *= np.sinc(kept / (harmonics + 1)).reshape(-1, *([1] * (samples.ndim - 1)))
    spectrum[harmonics + 1 :] = 0.0
    omega = 2j * np.pi * np.arange(spectrum.shape[0]) / period
    omega = omega.reshape(-1, *([1] * (samples.ndim - 1)))
    n = samples.shape[0]
    return np.fft.irfft(spectrum, n=n, axis=0), np.fft.irfft(spectrum * omega, n=n, axis=0)


def lowest_foot_points(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Height of the lowest surface point of each foot ``(frames, 2)`` for poses ``(frames, nq)``.

    >>> model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    >>> standing = np.zeros((1, model.nq)); standing[0, 1] = 1.05
    >>> lowest_foot_points(model, standing).round(6).tolist()
    [[0.0, 0.0]]
    """
    data = mujoco.MjData(model)
    feet = ("foot_right_geom", "foot_left_geom")
    heights = np.empty((len(qpos), len(feet)))
    for i, pose in enumerate(qpos):
        data.qpos[:] = pose
        mujoco.mj_kinematics(model, data)
        for j, foot in enumerate(feet):
            radius = model.geom_size[model.geom(foot).id, 0]
            heights[i, j] = segment_ends(model, data, model.geom(foot).id)[:, 2].min() - radius
    return heights


class _Leg:
    """Segment lengths and foot geometry of the model, read from the MJCF."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.thigh = -model.body("shin_right").pos[2]
        self.shin = -model.body("foot_right").pos[2]
        foot = model.geom("foot_right_geom")
        half, radius = model.geom_size[foot.id, 1], model.geom_size[foot.id, 0]
        centre = model.geom_pos[foot.id]
        # Sphere centres of the foot capsule in the foot (ankle) frame, x forward and z up.
        self.heel = np.array([centre[0] - half, centre[2]])
        self.toe = np.array([centre[0] + half, centre[2]])
        self.radius = radius

    def flat_ankle_height(self) -> float:
        return self.radius - self.heel[1]


def _rotate(angle: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Rotate x-z points ``(n, 2)`` counter-clockwise by ``angle`` (the model's sign for hinges)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * point[:, 0] - s * point[:, 1], s * point[:, 0] + c * point[:, 1]], axis=-1)


def _ankle_from_hip(leg: _Leg, phase: np.ndarray, foot_pitch: PchipInterpolator) -> tuple[np.ndarray, np.ndarray]:
    """Ankle x-z relative to the pelvis (x only; z in the world) and foot pitch over a leg's cycle.

    Phase 0 is this leg's heel strike; the pelvis moves forward ``STRIDE_M`` per cycle and
    stands above the flat stance foot at mid-stance.
    """
    pitch = np.deg2rad(foot_pitch(phase))
    foothold = np.array([STRIDE_M * DUTY_FACTOR / 2, leg.flat_ankle_height()])

    def stance_ankle(angle: np.ndarray) -> np.ndarray:
        # Toes up, the foot pivots on its heel; toes down, on its toe. Each pivot stays where it
        # is when the foot lies flat.
        pivot = np.where(angle[:, None] > 0, leg.heel, leg.toe)
        return foothold + pivot - _rotate(angle, pivot)

    ankle = stance_ankle(pitch)
    swing = phase >= DUTY_FACTOR
    lift_off = stance_ankle(np.deg2rad(foot_pitch(np.array([DUTY_FACTOR]))))[0]
    touch_down = stance_ankle(np.deg2rad(foot_pitch(np.array([0.0]))))[0] + np.array([STRIDE_M, 0.0])
    u = (phase[swing] - DUTY_FACTOR) / (1.0 - DUTY_FACTOR)
    progress = 10 * u**3 - 15 * u**4 + 6 * u**5  # minimum jerk
    carried = np.array([SWING_FRAME_SPEED * STRIDE_M * (1.0 - DUTY_FACTOR), 0.0])
    ankle[swing] = lift_off + u[:, None] * carried + progress[:, None] * (touch_down - lift_off - carried)
    ankle[swing, 1] += SWING_CLEARANCE_M * np.sin(np.pi * u) ** 2
    ankle[:, 0] -= STRIDE_M * phase
    return ankle, pitch


def _leg_angles(leg: _Leg, hip_to_ankle: np.ndarray, foot_pitch: np.ndarray,
                torso_pitch: float) -> np.ndarray:
    """Model hip, knee and ankle angles ``(n, 3)`` that place the ankle, the knee bent forward."""
    reach = np.linalg.norm(hip_to_ankle, axis=-1)
    if np.any(reach > leg.thigh + leg.shin):
        raise ValueError(f"the gait needs a leg of {reach.max():.3f} m, longer than the model's "
                         f"{leg.thigh + leg.shin:.3f} m: lower PELVIS_HEIGHT_M or shorten STRIDE_M")
    cos_knee = (reach**2 - leg.thigh**2 - leg.shin**2) / (2 * leg.thigh * leg.shin)
    knee_flexion = np.arccos(np.clip(cos_knee, -1.0, 1.0))
    # Angle of the hip-ankle line from straight down, positive forward.
    leg_line = np.arctan2(hip_to_ankle[:, 0], -hip_to_ankle[:, 1])
    thigh = leg_line + np.arctan2(leg.shin * np.sin(knee_flexion), leg.thigh + leg.shin * np.cos(knee_flexion))
    shin = thigh - knee_flexion
    return np.stack([thigh - torso_pitch, -knee_flexion, foot_pitch - shin], axis=1)


def _pelvis_height(leg: _Leg, ankles: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis height and its rate: as high as both legs allow with the knees still bent.

    Each leg, in stance or in swing, caps the height at what it reaches with
    ``STANCE_KNEE_FLEXION_DEG`` of knee flexion (an inverted pendulum over the stance foot; the
    leg stretched out to the next foothold at the end of swing). The cap is smoothed to
    ``PELVIS_HARMONICS`` harmonics, then lowered as much as needed for no leg to overstretch.
    """

    def highest(reach: float) -> np.ndarray:
        return np.minimum(*(ankle[:, 1] + np.sqrt(np.maximum(reach**2 - ankle[:, 0] ** 2, 0.0))
                            for ankle in ankles))

    flexion = np.deg2rad(STANCE_KNEE_FLEXION_DEG)
    bent = np.sqrt(leg.thigh**2 + leg.shin**2 + 2 * leg.thigh * leg.shin * np.cos(flexion))
    height, rate = low_pass(highest(bent), harmonics=PELVIS_HARMONICS, period=GAIT_PERIOD_S)
    # 1 mm short of full extension keeps the knee angle well defined.
    overstretch = np.max(height - highest(leg.thigh + leg.shin - 1e-3))
    return height - max(overstretch, 0.0), rate


def make_reference(*, num_frames: int = 200, harmonics: int = 16, grid: int = 2000) -> dict[str, np.ndarray]:
    """Build the reference cycle: uniform frames with ``qpos`` and ``qvel`` of the biped model.

    Args:
        num_frames: frames per cycle in the output (the file holds one more, closing the cycle).
        harmonics: Fourier harmonics kept in every angle.
        grid: samples per cycle the curves are built on; a multiple of ``num_frames``.

    >>> ref = make_reference(num_frames=20, grid=200)
    >>> ref["qpos"].shape, ref["qvel"].shape
    ((21, 9), (21, 9))
    """
    if grid % num_frames:
        raise ValueError(f"grid={grid} must be a multiple of num_frames={num_frames}")
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    leg = _Leg(model)
    foot_pitch = periodic_pchip(FOOT_PITCH_KEYFRAMES)
    phase = np.arange(grid) / grid
    speed = STRIDE_M / GAIT_PERIOD_S
    torso_pitch = np.deg2rad(TORSO_PITCH_DEG)
    # The right leg, then the left leg half a cycle later.
    leg_phases = [(phase + offset) % 1.0 for offset in (0.0, 0.5)]
    ankles, foot_pitches = zip(*(_ankle_from_hip(leg, p, foot_pitch) for p in leg_phases))
    pelvis_z, pelvis_rate = _pelvis_height(leg, ankles)
    angles = [
        _leg_angles(leg, ankle - np.stack([np.zeros(grid), pelvis_z], axis=1), pitch, torso_pitch)
        for ankle, pitch in zip(ankles, foot_pitches)
    ]
    angles = np.concatenate([np.full((grid, 1), torso_pitch), *angles], axis=1)
    angles, angle_rates = low_pass(angles, harmonics=harmonics, period=GAIT_PERIOD_S)
    pick = np.arange(0, grid + 1, grid // num_frames)
    wrap = pick % grid
    qpos = np.column_stack([STRIDE_M * pick / grid, pelvis_z[wrap], angles[wrap]])
    qvel = np.column_stack([np.full(len(pick), speed), pelvis_rate[wrap], angle_rates[wrap]])
    return {
        "phase": pick / grid,
        "qpos": qpos,
        "qvel": qvel,
        "period": np.array(GAIT_PERIOD_S),
        "joint_names": np.array([model.joint(j).name for j in range(model.njnt)]),
        "source": np.array("Hand-authored pelvis and foot trajectories with two-link inverse "
                           "kinematics; see research/make_biped_reference.py."),
    }


def _limb_colour(name: str) -> str:
    return "tab:purple" if "left" in name else "tab:orange"


def draw_strip(reference: BipedReference, path: Path, *, num_poses: int = 9, spacing: float = 0.45) -> None:
    """Draw the biped at ``num_poses`` phases of one cycle, from the MuJoCo body positions.

    Consecutive poses are drawn ``spacing`` metres further apart than they walked, so they do
    not overlap.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    data = mujoco.MjData(model)
    limbs = [model.geom(g).name for g in range(model.ngeom) if model.geom(g).name != "floor"]
    fig, ax = plt.subplots(figsize=(12, 3.2))
    for k, phase in enumerate(np.linspace(0.0, 1.0, num_poses)):
        data.qpos[:], _ = reference.at(phase)
        data.qpos[0] += k * spacing
        mujoco.mj_kinematics(model, data)
        for name in limbs:
            ends = segment_ends(model, data, model.geom(name).id)
            radius = model.geom_size[model.geom(name).id, 0]
            # Line widths are in points; 1 m is about 115 points at this figure size.
            ax.plot(ends[:, 0], ends[:, 2], color=_limb_colour(name), lw=2 * radius * 115,
                    solid_capstyle="round", alpha=0.55 if "left" in name else 0.95,
                    zorder=1 if "left" in name else 2)
        ax.text(data.qpos[0], -0.15, f"{phase:.2f}", ha="center", fontsize=8)
    ax.axhline(0.0, color="k", lw=1)
    ax.set_aspect("equal")
    ax.set_ylim(-0.25, 1.8)
    ax.set_yticks([])
    ax.set_xlabel(f"x (m), each pose shifted {spacing} m further than walked; labels: phase")
    ax.set_title("Biped2DImitation-v0 reference cycle (orange: right leg and torso, purple: left leg)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_angles(reference: BipedReference, path: Path) -> None:
    """Plot the reference joint angles, the pelvis height and the feet's heights over one cycle."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    phase, qpos = reference.phase, reference.qpos
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.2))
    for ax, (label, column) in zip(axes[:3], (("hip", 3), ("knee", 4), ("ankle", 5))):
        ax.plot(phase, np.rad2deg(qpos[:, column]), label="right", color="tab:orange")
        ax.plot(phase, np.rad2deg(qpos[:, column + 3]), label="left", color="tab:purple")
        ax.set_title(f"{label} angle (deg, model sign)")
        ax.set_xlabel("phase")
    axes[0].legend()
    feet = lowest_foot_points(model, qpos)
    axes[3].plot(phase, qpos[:, 1] - qpos[:, 1].mean(), label="pelvis height - mean", color="tab:green")
    axes[3].plot(phase, feet[:, 0], label="right foot, lowest point", color="tab:orange")
    axes[3].plot(phase, feet[:, 1], label="left foot, lowest point", color="tab:purple")
    axes[3].set_title("heights (m)")
    axes[3].set_xlabel("phase")
    axes[3].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def open_loop_tracking(*, noise_std: float, seeds: range = range(10), max_steps: int = 1000) -> tuple[float, float]:
    """Mean episode length and return when the PD servos track the reference open-loop.

    Each step the action targets the reference pose one step ahead, plus Gaussian noise of
    ``noise_std`` (action units); episodes start from random phases (``seeds``).

    >>> steps, _ = open_loop_tracking(noise_std=0.0, seeds=range(1), max_steps=5)
    >>> steps
    5.0
    """
    env = Biped2DImitationEnv()
    rng = np.random.default_rng(0)
    lengths, returns = [], []
    for seed in seeds:
        env.reset(seed=seed)
        total, steps = 0.0, 0
        while steps < max_steps:
            action = env.reference_action() + noise_std * rng.standard_normal(6)
            _, reward, terminated, _, _ = env.step(np.clip(action, -1.0, 1.0).astype(np.float32))
            total, steps = total + reward, steps + 1
            if terminated:
                break
        lengths.append(steps)
        returns.append(total)
    return float(np.mean(lengths)), float(np.mean(returns))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, required=True, help=f"the .npz to write (the env reads {REFERENCE_PATH.name})")
    parser.add_argument("--img-dir", type=Path, required=True, help="where the two pictures go")
    args = parser.parse_args()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    np.savez(args.output, **make_reference())
    reference = BipedReference(args.output)
    args.img_dir.mkdir(parents=True, exist_ok=True)
    draw_strip(reference, args.img_dir / "biped2d_reference_strip.png")
    draw_angles(reference, args.img_dir / "biped2d_reference_angles.png")
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    ground = lowest_foot_points(model, reference.qpos).min(axis=1)
    print(f"wrote {args.output}: period {reference.period:.2f} s, stride {reference.stride:.3f} m, "
          f"lowest foot point {ground.min() * 100:+.2f} to {ground.max() * 100:+.2f} cm")
    for noise_std in (0.0, 0.05, 0.1, 0.2, 0.3):
        steps, episode_return = open_loop_tracking(noise_std=noise_std)
        print(f"open-loop PD tracking, action noise std {noise_std}: {steps:.1f} steps before the fall, "
              f"return {episode_return:.1f} (mean of 10 seeds)")


if __name__ == "__main__":
    main()
