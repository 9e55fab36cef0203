"""python train.py --explain: every value of the composed config with the file it comes from."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.config.sources import explain_config

REPO = Path(__file__).resolve().parents[1]


def _leaves(node, prefix=""):
    if not isinstance(node, dict) or not node:
        return [prefix.rstrip(".")]
    return [leaf for key, value in node.items() for leaf in _leaves(value, f"{prefix}{key}.")]


def test_train_py_explain_names_the_file_of_each_value(tmp_path):
    result = subprocess.run([sys.executable, str(REPO / "train.py"), "--explain", "mbae.p=0.5"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=120, env={**os.environ, "RL_WARNINGS": "0"})
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == "# algo=cacla env=particle logger=csv mbae=on preset=particle_default world_model=gan"
    for line in (
        "mbae.p: 0.5  # command line",
        "algo.gamma: 0.8  # conf/preset/particle10d_reference.yaml",
        "algo.weighting: td  # conf/preset/reference_mbae_scheme.yaml",
        "algo.var_beta: 0.001  # torchrl_mbae/pipeline/config/learners.py (CACLAConfig)",
        "env.n_dims: 10  # conf/env/particle.yaml",
        "eval.episodes: 50  # conf/env/particle.yaml",
        "mbae.enabled: true  # conf/mbae/on.yaml",
        "collector.total_frames: 300000  # torchrl_mbae/pipeline/config/schema.py (CollectorConfig)",
        "mbae.annealing_num_steps: 500000  # conf/preset/reference_mbae_scheme.yaml, ${exploration.annealing_num_steps}",
    ):
        assert line in lines
    # nothing was written: it only composes
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("overrides, expected", [
    (["algo=td3", "env=membrane_stack"], {
        "algo.std": "0.1  # torchrl_mbae/pipeline/config/learners.py (TD3Config)",
        "network.actor_hidden": "[256, 256]  # conf/algo/td3.yaml",
        "collector.total_frames": "1000000  # conf/env/membrane_stack.yaml",
        "env.kwargs.obs_noise_std": "0.01  # conf/env/membrane_stack.yaml",
        "preset.name": "none  # torchrl_mbae/pipeline/config/schema.py (PresetConfig)",
    }),
    (["env=biped2d", "+experiment=smoke"], {
        "algo.gamma": "0.95  # conf/preset/biped2d_default.yaml",
        "collector.total_frames": "400  # conf/experiment/smoke.yaml",
        "preset.name": "biped2d_default  # conf/preset/biped2d_default.yaml",
    }),
])
def test_each_key_has_one_line_and_its_source(overrides, expected):
    lines = dict(line.split(": ", 1) for line in explain_config(overrides)[1:])
    assert set(lines) == set(_leaves(OmegaConf.to_container(compose_config(overrides))))
    assert {key: lines[key] for key in expected} == expected
    assert not [line for line in lines.values() if line.endswith("# ?")]
