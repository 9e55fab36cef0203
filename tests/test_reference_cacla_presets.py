"""The reference code's CACLA files as presets (conf/preset/<task>_reference_cacla.yaml) and the protocols
that search over them (docs/results/<task>_protocol/protocol.yaml): each preset composes, validates and sets
its own file's values where they differ from the task's MBAE preset, and every protocol's runs compose."""
from functools import lru_cache
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from torchrl_mbae.experiments.protocol import load_protocol
from torchrl_mbae.pipeline.config import compose_config, validate_config

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "docs" / "results"
PROTOCOLS = sorted(RESULTS.glob("*_protocol/protocol.yaml"))
# a protocol whose report section names a commit runs in that commit's checkout, and keeps its syntax
_RAN = {RESULTS / section["protocol"] for section in yaml.safe_load((RESULTS / "report.yaml").read_text())["sections"].values()
        if section["commit"] is not None}

# each CACLA preset's values (docs/reference/<task>_settings.md, the CACLA file's column); the keys in
# DIFFERS are those where its MBAE preset (<task>_reference) has another value
EXPECTED = {
    "particle10d": {
        "env.name": "particle", "algo.gamma": 0.8, "algo.target_update_interval": 100,
        "exploration.schedule": "inverse_log", "exploration.initial_temperature": 1.25,
        "exploration.round_frames": 1000, "exploration.temperature_min": 0.35, "mbae.p": 0.2,
        "mbae.schedule": "linear", "mbae.action_lr_init": 0.2, "mbae.action_lr_end": 0.2, "mbae.step_scale": "range",
        "world_model.lr": 1.0e-4, "world_model.reward_lr": 1.0e-4, "algo.actor_exploratory_only": True,
    },
    "biped2d": {
        "env.name": "biped2d", "algo.gamma": 0.95, "algo.target_update_interval": 500, "algo.weighting": "none",
        "exploration.schedule": "inverse_log", "exploration.initial_temperature": 2.857,
        "exploration.round_frames": 2560, "exploration.temperature_min": 0.25, "mbae.p": 0.3,
        "mbae.schedule": "linear", "mbae.action_lr_init": 1.5, "mbae.action_lr_end": 1.5, "mbae.step_scale": "range",
        "world_model.type": "mse", "world_model.lr": 1.0e-3, "collector.total_frames": 2_560_000,
    },
    "halfcheetah": {
        "env.name": "halfcheetah", "algo.gamma": 0.95, "algo.target_update_interval": 200,
        "exploration.schedule": "log", "exploration.temperature_exponent": 3.25, "exploration.temperature_min": 0.25,
        "exploration.annealing_num_steps": 2_560_000, "mbae.p": 0.25, "mbae.schedule": "linear",
        "mbae.action_lr_init": 1.0, "mbae.action_lr_end": 1.0, "mbae.step_scale": "policy_std",
        "world_model.lr": 1.0e-3, "collector.total_frames": 2_560_000, "replay_buffer.running_reward_bounds": True,
    },
    "membrane_target": {
        "env.name": "membrane_target", "algo.gamma": 0.95, "algo.std": 0.5, "algo.target_update_interval": 200,
        "exploration.schedule": "log", "exploration.temperature_exponent": 3.25, "exploration.temperature_min": 0.35,
        "exploration.annealing_num_steps": 640_000, "mbae.p": 0.25, "mbae.schedule": "temperature",
        "mbae.action_lr_init": 1.0, "mbae.step_scale": "policy_std",
        "mbae.value_use_target": False, "optim.value_lr": 2.0e-4,
        "world_model.lr": 1.0e-3, "collector.total_frames": 640_000, "replay_buffer.running_reward_bounds": True,
    },
    "membrane_stack": {
        "env.name": "membrane_stack", "algo.gamma": 0.975, "algo.target_update_interval": 200,
        "exploration.schedule": "log", "exploration.temperature_exponent": 1.25, "exploration.temperature_min": 0.2,
        "exploration.annealing_num_steps": 1_280_000, "mbae.p": 0.5, "mbae.schedule": "linear",
        "mbae.action_lr_init": 1.0, "mbae.action_lr_end": 1.0, "mbae.step_scale": "policy_std",
        "mbae.use_reward_model": True, "network.actor_hidden": [128, 64, 32], "network.value_hidden": [128, 64, 32],
        "network.activation": "leaky_relu", "network.actor_mean_output": "linear",
        "replay_buffer.reward_bounds": [-20.5, 10.5], "world_model.lr": 1.0e-3, "collector.total_frames": 1_280_000,
        "replay_buffer.running_reward_bounds": False,
    },
    "reacher": {
        "env.name": "reacher", "algo.gamma": 0.975, "algo.target_update_interval": 500,
        "exploration.schedule": "log", "exploration.temperature_exponent": 2.25, "exploration.temperature_min": 0.25,
        "exploration.annealing_num_steps": 1_280_000, "mbae.p": 0.5, "mbae.schedule": "linear",
        "mbae.action_lr_init": 0.5, "mbae.action_lr_end": 0.5, "mbae.step_scale": "range",
        "world_model.lr": 1.0e-3, "collector.total_frames": 1_280_000, "replay_buffer.running_reward_bounds": True,
    },
}
DIFFERS = {
    "particle10d": ["algo.target_update_interval", "exploration.schedule", "mbae.p", "mbae.schedule",
                    "mbae.action_lr_init", "mbae.step_scale", "world_model.lr"],
    "biped2d": ["exploration.schedule", "exploration.initial_temperature",
                "exploration.round_frames", "world_model.type"],
    # the two HalfCheetah files differ only in keys this schema maps alike (docs/results/halfcheetah_protocol)
    "halfcheetah": [],
    "membrane_target": ["algo.std", "exploration.temperature_exponent", "exploration.temperature_min",
                        "mbae.value_use_target", "optim.value_lr"],
    "membrane_stack": ["exploration.temperature_exponent", "mbae.p", "mbae.schedule", "mbae.use_reward_model",
                       "network.actor_hidden", "network.value_hidden", "network.activation",
                       "network.actor_mean_output", "replay_buffer.reward_bounds", "replay_buffer.running_reward_bounds"],
    "reacher": ["algo.gamma", "algo.target_update_interval", "exploration.temperature_exponent", "mbae.p",
                "mbae.schedule", "mbae.action_lr_init", "mbae.step_scale", "replay_buffer.running_reward_bounds"],
}


@lru_cache(maxsize=None)
def _composed(*overrides: str):
    cfg = compose_config(list(overrides))
    validate_config(cfg)
    return cfg


def _value(cfg, key: str):
    value = OmegaConf.select(cfg, key)
    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


@pytest.mark.parametrize("task", sorted(EXPECTED))
def test_preset_sets_its_files_values(task):
    cfg = _composed(f"preset={task}_reference_cacla")
    for key, expected in EXPECTED[task].items():
        assert _value(cfg, key) == pytest.approx(expected), key
    # the reference code's MBAE: a branch of the exploring actions, behind its temperature gate
    assert cfg.exploration.gate == "temperature" and cfg.mbae.gated
    for arm in (["mbae.enabled=false"], ["mbae.enabled=true", "mbae.p=0"]):
        _composed(f"preset={task}_reference_cacla", *arm)


@pytest.mark.parametrize("task", sorted(EXPECTED))
def test_preset_differs_from_the_mbae_preset_where_its_file_does(task):
    cacla = _composed(f"preset={task}_reference_cacla")
    mbae = _composed(f"preset={task}_reference")
    assert (cacla.env.name, cacla.env.id) == (mbae.env.name, mbae.env.id)
    for key in DIFFERS[task]:
        assert _value(cacla, key) != _value(mbae, key), key
    if not DIFFERS[task]:
        # the same config under two names
        cacla, mbae = (OmegaConf.to_container(cfg, resolve=True) for cfg in (cacla, mbae))
        assert cacla.pop("preset")["name"] == f"{task}_reference_cacla" and mbae.pop("preset")["name"] == f"{task}_reference"
        assert cacla == mbae


def test_every_protocol_is_found():
    names = {path.parent.name for path in PROTOCOLS}
    assert {f"{task}_protocol" for task in EXPECTED} <= names


@pytest.mark.parametrize("path", [path for path in PROTOCOLS if path not in _RAN], ids=lambda path: path.parent.name)
def test_protocol_runs_compose(path):
    protocol = load_protocol(path)
    assert set(protocol.arms) == {"cacla", "cacla_models", "cacla_mbae"}
    assert protocol.early_up_to is not None
    total = next(int(o.split("=")[1]) for o in protocol.common if o.startswith("collector.total_frames="))
    assert 0 < protocol.early_up_to < total
    for setting, setting_overrides in protocol.settings.items():
        for arm, arm_overrides in protocol.arms.items():
            cfg = _composed(*protocol.common, *setting_overrides, *arm_overrides)
            # the protocol's budget wins over a preset's own
            assert cfg.collector.total_frames == total, (setting, arm)
            assert cfg.mbae.enabled == (arm != "cacla"), (setting, arm)
            if arm == "cacla_models":
                assert cfg.mbae.p == 0, setting
