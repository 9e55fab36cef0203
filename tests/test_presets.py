"""Presets by name (conf/preset/): the default config, what an env file may set, and the one-line refusals."""
import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from torchrl_mbae.pipeline.config import CONFIG_DIR, ConfigError, compose_config, validate_config

REPO = Path(__file__).resolve().parents[1]

# `python train.py`: the reference code's CACLA + MBAE settings on the 10-D particle world, the best
# setting measured there (docs/reference/particle10d_settings.md, the MBAE file's column)
DEFAULT = {
    "preset.name": "particle10d_reference", "env.name": "particle", "env.n_dims": 10, "env.state_bounds": [-8.0, 8.0],
    "algo.name": "cacla", "algo.gamma": 0.8, "algo.std": 0.1, "algo.weighting": "td", "algo.actor_exploratory_only": True,
    "algo.target_update": "hard", "algo.target_update_interval": 500,
    "exploration.gate": "temperature", "exploration.schedule": "log", "exploration.temperature_exponent": 3.0,
    "exploration.temperature_min": 0.35, "exploration.annealing_num_steps": 500_000,
    "mbae.enabled": True, "mbae.p": 0.25, "mbae.schedule": "temperature", "mbae.action_lr_init": 1.0,
    "mbae.start_from": "mean", "mbae.step_scale": "policy_std", "mbae.gated": True,
    "mbae.value_use_target": True, "mbae.use_reward_model": True, "mbae.random_length": True,
    "mbae.annealing_num_steps": 500_000,
    "world_model.type": "gan", "world_model.lr": 1.0e-3, "dyna.every": 5, "dyna.lr": 1.0e-4,
    "replay_buffer.size": 10_000, "replay_buffer.batch_size": 32, "replay_buffer.reward_bounds": [-5.0, 5.0],
    "replay_buffer.reward_discount_scale": True, "optim.actor_lr": 1.0e-4, "optim.value_lr": 1.0e-3,
    "optim.utd_ratio": 0.125, "network.actor_hidden": [128, 64, 32], "network.value_hidden": [128, 64, 32, 16],
    "network.activation": "leaky_relu", "network.actor_mean_output": "linear",
    "collector.total_frames": 300_000, "eval.episodes": 50,
}
# `python train.py env=membrane_target mbae.p=0.25`: CACLA's own defaults, which learn that task (docs/membrane.md),
# and decoupled scoring, the remedy screen's best
MEMBRANE_TARGET = {
    "preset.name": "membrane_target_default", "algo.decoupled_scoring": True,
    "env.id": "MembraneTarget-v0", "env.max_episode_steps": 256, "algo.gamma": 0.99,
    "algo.std": 0.2, "algo.weighting": "none", "exploration.gate": "always", "mbae.p": 0.25,
    "mbae.step_scale": "policy_std", "replay_buffer.batch_size": 256, "replay_buffer.size": 100_000,
    "network.actor_hidden": [128, 64], "network.value_hidden": [128, 64], "collector.total_frames": 1_000_000,
}


def _values(cfg, keys):
    return {key: OmegaConf.to_container(value) if OmegaConf.is_config(value := OmegaConf.select(cfg, key)) else value
            for key in keys}


@pytest.mark.parametrize("overrides, expected", [([], DEFAULT), (["env=membrane_target", "mbae.p=0.25"], MEMBRANE_TARGET)])
def test_the_commands_users_type_compose_what_they_ran(overrides, expected):
    cfg = compose_config(overrides)
    validate_config(cfg)
    assert _values(cfg, expected) == expected


def test_the_default_preset_is_the_particle_worlds_own_and_named():
    resolved = OmegaConf.to_container(compose_config(), resolve=True)
    assert resolved == OmegaConf.to_container(compose_config(["preset=particle10d_reference"]), resolve=True)
    assert resolved == OmegaConf.to_container(compose_config(["preset=particle_default"]), resolve=True)
    assert resolved["preset"] == {"name": "particle10d_reference", "env": "particle", "algos": ["cacla"]}


def test_another_learner_gets_its_own_defaults_on_an_env_without_a_preset():
    td3 = compose_config(["algo=td3", "env=membrane_stack"])
    assert (td3.algo.std, list(td3.network.actor_hidden), td3.collector.total_frames) == (0.1, [256, 256], 1_000_000)


@pytest.mark.parametrize("env", ["membrane_target", "membrane_hw_target"])
def test_the_membrane_target_scores_mbae_with_a_second_critic_and_leaves_cacla_plain(env):
    port = ["env.port=emulator"] if env == "membrane_hw_target" else []
    resolved = functools.partial(OmegaConf.to_container, resolve=True)
    mbae = resolved(compose_config([f"env={env}", *port, "mbae.p=0.25"]))
    cacla = resolved(compose_config([f"env={env}", *port, "mbae=off"]))
    assert mbae["algo"]["decoupled_scoring"] is True and cacla["algo"]["decoupled_scoring"] is False
    # the two arms differ in MBAE and what follows from it alone
    cacla["mbae"]["enabled"], cacla["algo"]["decoupled_scoring"] = True, True
    assert cacla == mbae
    # the robot's preset is the sim's, so that a policy trained in the sim loads on the robot
    assert mbae["preset"]["name"] == f"{env}_default"
    # another learner there: the preset refuses it and names the way out
    with pytest.raises(ConfigError, match=f"preset={env}_default is for algo=cacla, not algo=td3: add preset=none"):
        compose_config([f"env={env}", *port, "algo=td3"])


@pytest.mark.parametrize("overrides, message", [
    # a learner the preset is not for: the env's own preset, or one chosen by name
    (["algo=cacla_on_policy"], "preset=particle10d_reference is for algo=cacla, not algo=cacla_on_policy: add "
     "preset=none for cacla_on_policy's own defaults, or choose algo=cacla"),
    (["env=halfcheetah", "algo=sac"], "preset=halfcheetah_default is for algo=cacla, not algo=sac: add preset=none "
     "for sac's own defaults, or choose algo=cacla"),
    (["preset=membrane_target_reference", "algo=ppo"], "preset=membrane_target_reference is for algo=cacla, not "
     "algo=ppo: add preset=none for ppo's own defaults, or choose algo=cacla"),
    # an env the preset is not for
    (["env=biped2d", "preset=membrane_target_reference"], "preset=membrane_target_reference is for "
     "env=membrane_target, not env=biped2d: leave out env=biped2d, or the preset (env=biped2d's own is "
     "preset=biped2d_default)"),
    (["env=membrane_target", "preset=particle10d_reference_cacla"], "preset=particle10d_reference_cacla is for "
     "env=particle, not env=membrane_target: leave out env=membrane_target, or the preset (env=membrane_target's "
     "own is preset=membrane_target_default)"),
    # the spellings presets replaced
    (["~env_algo"], "~env_algo is gone: an env's own learner settings are its preset, preset=<env>_default; "
     "preset=none drops them"),
    (["+experiment=particle10d_reference"], "+experiment=particle10d_reference is now preset=particle10d_reference"),
])
def test_a_preset_with_another_env_or_learner_is_one_line(overrides, message):
    with pytest.raises(ConfigError) as error:
        compose_config(overrides)
    assert str(error.value) == message


def test_train_py_names_the_preset_in_one_line(tmp_path):
    result = subprocess.run([sys.executable, str(REPO / "train.py"), "algo=td3"], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120, env={**os.environ, "RL_WARNINGS": "0"})
    assert result.returncode == 1 and list(tmp_path.iterdir()) == []
    assert result.stderr.splitlines() == ["config error: preset=particle10d_reference is for algo=cacla, not algo=td3: "
                                          "add preset=none for td3's own defaults, or choose algo=cacla"]


def _sections(path: Path) -> dict:
    return {key: value for key, value in OmegaConf.to_container(OmegaConf.load(path)).items() if key != "defaults"}


def test_an_env_file_sets_the_env_and_what_the_env_decides_only():
    # the env, its budget, its evaluation and checkpoints; the robot also how it is stepped and logged
    for path in sorted((CONFIG_DIR / "env").glob("*.yaml")):
        sections = _sections(path)
        assert set(sections) <= {"env", "collector", "eval", "checkpoint", "replay_buffer"}, path.name
        assert set(sections.get("replay_buffer", {})) <= {"transition_log"}, path.name
        assert set(sections.get("collector", {})) <= {"total_frames", "num_envs", "frames_per_batch",
                                                       "init_random_frames"}, path.name


def test_every_env_has_its_own_preset_and_every_preset_says_what_it_is_for():
    presets = {path.stem for path in (CONFIG_DIR / "preset").glob("*.yaml")}
    envs = {path.stem for path in (CONFIG_DIR / "env").glob("*.yaml")}
    for env in envs:
        preset = compose_config([f"env={env}"]).preset
        # the env's own preset (<env>_default) is for that env, or is none
        assert (preset.env, preset.name == "none") in ((env, False), (None, True)), env
    for name in presets - {f"{env}_default" for env in envs} - {"reference_mbae_scheme"}:
        preset = compose_config([f"preset={name}"]).preset
        assert preset.name == name and (name == "none" or preset.algos), name


def test_no_env_or_preset_file_sets_mbae_enabled():
    # mbae=off is a group choice composed before them: a later file setting the key would beat it
    for path in [*(CONFIG_DIR / "env").glob("*.yaml"), *(CONFIG_DIR / "preset").glob("*.yaml")]:
        assert "enabled" not in _sections(path).get("mbae", {}), path.name
