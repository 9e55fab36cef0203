"""The MuJoCo episode pictures (geoms projected from the simulator state) and the trained-against-baselines numbers."""
import json
from pathlib import Path

import matplotlib.image
import mujoco
import numpy as np
import pytest
import torchrl_mbae_envs  # noqa: F401  (registers MembraneStack-v1)
import yaml
from matplotlib.figure import Figure
from torchrl.envs import GymEnv, TransformedEnv
from torchrl.envs.utils import RandomPolicy

from research import mujoco_episode
from research.mujoco_episode import (
    draw_geoms,
    geom_outline,
    record_episode,
    segment_ends,
    simulator_of,
)
from research.policy_comparison import terminations_by_start, zero_actions
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.evaluate import evaluate
from torchrl_mbae.pipeline.load import load_run
from torchrl_mbae.pipeline.trainer import Trainer
from torchrl_mbae_envs.particle import ParticleEnv

pytestmark = pytest.mark.research

# A capsule in a body turned 90 degrees about y, which maps a local (a, b, c) to (c, b, -a): its
# ends (0, 0, 0) and (0.3, 0.2, 0.4) lie at the body's position plus (0, 0, 0) and (0.4, 0.2, -0.3).
TURNED_CAPSULE = """
<mujoco><worldbody>
  <body pos="1 0.5 0.2" euler="0 90 0">
    <geom name="rod" type="capsule" fromto="0 0 0 0.3 0.2 0.4" size="0.05"/>
  </body>
</worldbody></mujoco>
"""
ROD_ENDS = np.array([[1.0, 0.5, 0.2], [1.4, 0.7, -0.1]])
ROD_RADIUS = 0.05
# the picture's axes of each plane, as world-axis indices
PLANE_AXES = {"xz": [0, 2], "xy": [0, 1]}


def _posed(xml: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    return model, data


def _distance_to_segment(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    along = np.clip((points - start) @ (end - start) / np.sum((end - start) ** 2), 0.0, 1.0)
    return np.linalg.norm(points - (start + along[:, None] * (end - start)), axis=1)


def _same_points(actual: np.ndarray, expected: np.ndarray) -> bool:
    """Whether two point sets agree, in any order."""
    return actual.shape == expected.shape and np.allclose(np.sort(actual, axis=0), np.sort(expected, axis=0), atol=1e-9)


def _drawing_order(ax, drawn: dict) -> list[int]:
    """The geom ids of the patches on ``ax``, in the order they are drawn."""
    by_patch = {id(patch): geom_id for geom_id, patch in drawn.items()}
    return [by_patch[id(patch)] for patch in ax.patches]


# ---------------------------------------------------------------------- projection of one frame


def test_the_capsule_ends_are_where_the_model_puts_them():
    model, data = _posed(TURNED_CAPSULE)
    ends = segment_ends(model, data, model.geom("rod").id)
    np.testing.assert_allclose(ends[np.argsort(ends[:, 0])], ROD_ENDS, atol=1e-12)


@pytest.mark.parametrize("plane", ["xz", "xy"])
def test_a_capsule_is_drawn_as_a_round_capped_band_between_its_projected_ends(plane):
    model, data = _posed(TURNED_CAPSULE)
    ax = Figure().subplots()
    outline = draw_geoms(ax, model, data, plane=plane)[model.geom("rod").id].get_xy()
    start, end = ROD_ENDS[:, PLANE_AXES[plane]]
    # every vertex on the band's edge, one radius from the segment between the projected ends
    np.testing.assert_allclose(_distance_to_segment(outline, start, end), ROD_RADIUS, atol=1e-9)
    # and it reaches one radius beyond each end along the segment
    direction = (end - start) / np.linalg.norm(end - start)
    along = (outline - start) @ direction
    assert along.min() == pytest.approx(-ROD_RADIUS, abs=1e-12)
    assert along.max() == pytest.approx(np.linalg.norm(end - start) + ROD_RADIUS, abs=1e-12)


def test_spheres_boxes_cylinders_ellipsoids_and_meshes_in_both_planes():
    model, data = _posed("""
    <mujoco>
      <asset><mesh name="cube" vertex="-.1 -.1 -.1  .1 -.1 -.1  -.1 .1 -.1  .1 .1 -.1
                                        -.1 -.1 .1  .1 -.1 .1  -.1 .1 .1  .1 .1 .1"/></asset>
      <worldbody>
        <geom name="ball" type="sphere" pos="0.2 -0.3 0.4" size="0.1"/>
        <body pos="1 2 3" euler="0 30 0"><geom name="box" type="box" size="0.2 0.1 0.05"/></body>
        <geom name="can" type="cylinder" pos="0 0 1" size="0.1 0.3"/>
        <geom name="egg" type="ellipsoid" pos="0 0 0" size="0.3 0.1 0.2"/>
        <geom name="cube" type="mesh" mesh="cube" pos="0.5 0.5 0.5"/>
      </worldbody>
    </mujoco>""")

    def outline(name: str, plane: str) -> np.ndarray:
        return geom_outline(model, data, model.geom(name).id, plane=plane)

    for plane, centre in (("xz", [0.2, 0.4]), ("xy", [0.2, -0.3])):
        np.testing.assert_allclose(np.linalg.norm(outline("ball", plane) - centre, axis=1), 0.1)
    # turned 30 degrees about y, the box's x axis points along (cos 30, -sin 30) and its z axis along
    # (sin 30, cos 30) in the side view: a rotated rectangle
    c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
    length, height = 0.2 * np.array([c, -s]), 0.05 * np.array([s, c])
    corners = np.array([[1.0, 3.0] + i * length + j * height for i in (-1, 1) for j in (-1, 1)])
    assert _same_points(outline("box", "xz"), corners)
    half_x = 0.2 * c + 0.05 * s
    assert _same_points(outline("box", "xy"), np.array([[1 + i * half_x, 2 + j * 0.1] for i in (-1, 1) for j in (-1, 1)]))
    # a cylinder standing up: a rectangle from the side, a circle from above; no round caps
    assert _same_points(outline("can", "xz"), np.array([[i * 0.1, 1 + j * 0.3] for i in (-1, 1) for j in (-1, 1)]))
    np.testing.assert_allclose(np.linalg.norm(outline("can", "xy"), axis=1), 0.1)
    for plane, (a, b) in (("xz", (0.3, 0.2)), ("xy", (0.3, 0.1))):
        x, y = outline("egg", plane).T
        np.testing.assert_allclose((x / a) ** 2 + (y / b) ** 2, 1.0)
    cube = np.array([[0.5 + i * 0.1, 0.5 + j * 0.1] for i in (-1, 1) for j in (-1, 1)])
    assert _same_points(outline("cube", "xz"), cube) and _same_points(outline("cube", "xy"), cube)


def test_planes_and_invisible_geoms_are_not_drawn_and_the_floor_is_a_ground_line_from_the_side():
    model, data = _posed("""
    <mujoco><worldbody>
      <geom name="floor" type="plane" pos="0 0 -0.2" size="5 5 0.1"/>
      <geom name="seen" type="sphere" pos="0 0 1" size="0.1"/>
      <geom name="clear" type="sphere" pos="0 0 1" size="0.1" rgba="1 0 0 0"/>
      <geom name="hidden_group" type="sphere" pos="0 0 1" size="0.1" group="3"/>
      <geom name="also_seen" type="capsule" fromto="0 0 0 1 0 0" size="0.05" group="2"/>
    </worldbody></mujoco>""")
    side, above = Figure().subplots(1, 2)
    drawn = draw_geoms(side, model, data, plane="xz")
    assert sorted(drawn) == [model.geom("seen").id, model.geom("also_seen").id]
    assert len(side.patches) == 2
    assert [line.get_ydata()[0] for line in side.lines] == [pytest.approx(-0.2)]
    assert sorted(draw_geoms(above, model, data, plane="xy")) == sorted(drawn)
    assert len(above.lines) == 0  # from above, the floor is the background


def test_a_geom_is_drawn_in_its_rgba_or_else_its_material_colour_and_the_nearest_last():
    model, data = _posed("""
    <mujoco>
      <asset><material name="blue" rgba="0 0 1 1"/></asset>
      <worldbody>
        <geom name="far" type="sphere" pos="0 0.3 0" size="0.1" material="blue"/>
        <geom name="near" type="sphere" pos="0 -0.3 0.5" size="0.1" material="blue" rgba="1 0 0 1"/>
        <geom name="plain" type="sphere" pos="0 0 0" size="0.1"/>
      </worldbody>
    </mujoco>""")
    ax = Figure().subplots()
    drawn = draw_geoms(ax, model, data, plane="xz")
    colours = {model.geom(geom_id).name: tuple(patch.get_facecolor()) for geom_id, patch in drawn.items()}
    assert colours == {"far": (0.0, 0.0, 1.0, 1.0), "near": (1.0, 0.0, 0.0, 1.0), "plain": (0.5, 0.5, 0.5, 1.0)}
    # seen from -y: the farthest (largest y) first; seen from above: the highest last
    names = [model.geom(drawn_id).name for drawn_id in _drawing_order(ax, drawn)]
    assert names == ["far", "plain", "near"]
    ax = Figure().subplots()
    drawn = draw_geoms(ax, model, data, plane="xy")
    assert [model.geom(drawn_id).name for drawn_id in _drawing_order(ax, drawn)][-1] == "near"


# ---------------------------------------------------------------------- envs and episodes


def test_the_simulator_of_a_gymnasium_env_is_its_unwrapped_mujoco_env():
    env = make_env(compose_config(["env=reacher", "env.obs_norm=false"]).env, seed=0)
    simulator = simulator_of(env)
    unwrapped = env.base_env._env.unwrapped
    assert simulator.model is unwrapped.model and simulator.data is unwrapped.data
    assert simulator.dt == pytest.approx(0.02)  # Reacher-v5: two 0.01 s physics steps per env step
    with pytest.raises(TypeError, match="ParticleEnv has no MuJoCo model"):
        simulator_of(ParticleEnv(n_dims=2, batch_size=[1]))


def test_the_simulator_of_a_dm_control_env_is_its_physics():
    pytest.importorskip("dm_control")
    env = make_env(compose_config(["env=dmc", "env.obs_norm=false"]).env, seed=0)
    simulator = simulator_of(env)
    assert isinstance(simulator.model, mujoco.MjModel) and simulator.dt == pytest.approx(0.01)
    assert len(draw_geoms(Figure().subplots(), simulator.model, simulator.data, plane="xz")) > 5


def test_an_episode_is_recorded_every_few_steps_until_it_ends():
    env = make_env(compose_config(["env=reacher", "env.obs_norm=false"]).env, seed=1)
    snapshots = record_episode(env, RandomPolicy(env.action_spec), every=4, frames=3)
    assert [step for step, _ in snapshots] == [0, 4, 8]
    model = simulator_of(env).model
    for _, data in snapshots:
        # the poses belong to the recorded joint angles, not to the physics step before them
        posed = mujoco.MjData(model)
        posed.qpos[:] = data.qpos
        mujoco.mj_kinematics(model, posed)
        np.testing.assert_allclose(data.geom_xpos, posed.geom_xpos, atol=1e-12)
    assert not np.allclose(snapshots[0][1].qpos, snapshots[-1][1].qpos)
    # a 50-step Reacher episode has only these steps to show
    snapshots = record_episode(env, RandomPolicy(env.action_spec), every=10, frames=8)
    assert [step for step, _ in snapshots] == [0, 10, 20, 30, 40]


# ---------------------------------------------------------------------- a trained run, end to end

TINY_REACHER = ["+experiment=smoke", "env=reacher", "mbae.enabled=false", "seed=0", "collector.total_frames=400",
                "eval.every_frames=0", "checkpoint.every_frames=0"]


@pytest.fixture(scope="module")
def reacher_run(tmp_path_factory) -> Path:
    """A 400-frame Reacher run, laid out as train.py leaves one (the checkpoint and Hydra's overrides)."""
    run_dir = tmp_path_factory.mktemp("reacher_run")
    Trainer(compose_config(TINY_REACHER), run_dir).train()
    (run_dir / ".hydra").mkdir()
    (run_dir / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(TINY_REACHER))
    return run_dir


def test_a_trained_run_gets_its_numbers_against_the_baselines_and_a_strip(reacher_run, tmp_path, capsys):
    out = tmp_path / "img" / "reacher_trained.png"
    result = mujoco_episode.main([str(reacher_run), "--out", str(out), "--episodes", "3", "--every", "5",
                                  "--frames", "3", "--seed", "3", "--eval-seed", "7"])

    assert json.loads(out.with_suffix(".json").read_text()) == result
    assert {"trained", "random", "zero", "picture", "picture_seed", "episodes"} <= set(result)
    assert result["view"] == "xy" and result["picture_steps"] == [0, 5, 10] and result["dt"] == pytest.approx(0.02)
    printed = capsys.readouterr().out
    for name in ("trained", "random", "zero"):
        assert result[name]["episodes"] == 3 and result[name]["episode_length"] == 50.0
        assert f"{name}: {result[name]['reward']:.1f} ± " in printed
    # all three on the same episodes: those of the evaluation seed
    env, agent, _ = load_run(reacher_run, num_envs=10, seed=7)
    assert evaluate(env, agent.actor, episodes=3, max_steps=50) == result["trained"]
    env.set_seed(7)
    zero = evaluate(env, lambda td: td.set("action", env.action_spec.zero()), episodes=3, max_steps=50)
    assert zero == result["zero"] and result["random"] != result["zero"]

    image = matplotlib.image.imread(out)
    assert image.shape[1] > 2 * image.shape[0]  # three square panels side by side
    # the arm, the target and the arena's sides are drawn in colour on white
    saturation = image[..., :3].max(axis=-1) - image[..., :3].min(axis=-1)
    assert (saturation > 0.3).mean() > 0.03


def test_a_trained_run_compared_start_by_start(reacher_run, tmp_path, capsys):
    result = mujoco_episode.main([str(reacher_run), "--out", str(tmp_path / "strip.png"), "--episodes", "2",
                                  "--frames", "2", "--by-start", "3", "--eval-seed", "7"])
    # Reacher never terminates: no start ends early under either policy
    assert result["by_start"] == {"starts": 3, "first_seed": 7, "trained": 0, "random": 0, "zero": 0,
                                  "trained_where_zero_not": 0, "random_where_zero_not": 0, "zero_where_trained_not": 0}
    assert "from 3 seeded starts, ended by termination: trained 0 (0 where zero actions did not)" in capsys.readouterr().out


def test_each_start_is_its_seed_s_whatever_ran_before():
    env = TransformedEnv(GymEnv("MembraneStack-v1"))
    zero = zero_actions(env)
    stacked = terminations_by_start(env, zero, seeds=range(10), max_steps=256)
    # zero actions end stacked from some starts (those that begin on a stack), not from all; in any order
    assert 0 < int(stacked.sum()) < 10
    assert terminations_by_start(env, zero, seeds=range(9, -1, -1), max_steps=256).flip(0).equal(stacked)
