"""The biped's reference motion against its generator (research/make_biped_reference.py)."""
import mujoco
import numpy as np
import pytest

import torchrl_mbae_envs.biped2d
from research.make_biped_reference import lowest_foot_points, make_reference
from torchrl_mbae_envs.biped2d import BipedReference

pytestmark = pytest.mark.research


@pytest.fixture(scope="module")
def reference() -> BipedReference:
    return BipedReference()


def test_reference_matches_its_generator(reference):
    regenerated = make_reference()
    np.testing.assert_allclose(regenerated["qpos"], reference.qpos, atol=1e-9)
    np.testing.assert_allclose(regenerated["qvel"], reference.qvel, atol=1e-9)
    assert float(regenerated["period"]) == reference.period


def test_reference_feet_alternate_on_the_ground(reference):
    model = mujoco.MjModel.from_xml_path(str(torchrl_mbae_envs.biped2d.MODEL_PATH))
    feet = lowest_foot_points(model, reference.qpos)
    # some foot touches the ground in every frame, and none sinks into it
    assert np.abs(feet.min(axis=1)).max() < 5e-3
    for foot in feet.T:
        on_ground = foot < 5e-3
        assert 0.5 < on_ground.mean() < 0.7  # the duty factor of a walk, not a run or a stand
        assert foot.max() > 0.05  # the swing foot clears the ground
    # the left leg repeats the right leg half a cycle later
    half = (len(reference.phase) - 1) // 2
    np.testing.assert_allclose(np.roll(reference.qpos[:-1, 3:6], -half, axis=0), reference.qpos[:-1, 6:9], atol=1e-9)
