"""The config keys of the reference scheme and the particle10d_reference preset."""
import functools

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import ObservationNorm

from torchrl_mbae.modules import TemperatureGateModule
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import ConfigError, compose_config, validate_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.trainer import Trainer

PRESET = "preset=particle10d_reference"
# the preset's settings, in a run of four 500-frame batches, the first of random actions
TINY = [
    "collector.total_frames=2000",
    "collector.frames_per_batch=500",
    "collector.init_random_frames=500",
    "optim.utd_ratio=0.05",
    "eval.every_frames=0",
    "eval.episodes=2",
    "checkpoint.every_frames=0",
    "progress_bar=false",
]


def agent_for(*overrides: str):
    # from the schema's defaults, without the particle world's preset
    cfg = compose_config(["preset=none", "env.obs_norm=false", *overrides])
    validate_config(cfg)
    return make_agent(cfg, make_env(cfg.env))


def test_exploration_gate_and_mbae_on_the_exploring_rows():
    agent = agent_for("exploration.gate=temperature", "mbae.gated=true", "collector.total_frames=1000",
                      "collector.init_random_frames=500")
    assert isinstance(agent.gate, TemperatureGateModule) and agent.gate.schedule.annealing_num_steps == 1000
    assert agent.modules["gate"] is agent.gate
    assert agent.mbae.mask_key == "exploratory"
    # the collector runs actor -> gate -> MBAE
    modules = list(agent.policy.modules())
    assert modules.index(agent.actor) < modules.index(agent.gate) < modules.index(agent.mbae)


def test_by_the_schemas_defaults_every_action_explores_and_mbae_chooses_among_all():
    agent = agent_for()
    assert agent.gate is None and "gate" not in agent.modules
    assert agent.mbae.mask_key is None


@pytest.mark.parametrize("key", ["algo.actor_exploratory_only", "mbae.gated"])
def test_the_exploratory_options_need_the_gate(key):
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config(["preset=none", f"{key}=true"]))
    assert str(error.value) == f"{key}=True is invalid: needs exploration.gate='temperature', not 'always'"


def test_actor_mean_output():
    heads = {
        output: agent_for(f"network.actor_mean_output={output}", "mbae.enabled=false").actor.module[0].module[1]
        for output in ("tanh", "linear")
    }
    assert heads["tanh"].squash and not heads["linear"].squash


def test_state_bounds_set_the_observation_norm():
    env = make_env(compose_config(["env.state_bounds=[-8,8]"]).env, num_envs=2, seed=0)
    norm = env.transform[-1]
    assert isinstance(norm, ObservationNorm)
    assert norm.loc.item() == 0.0 and norm.scale.item() == 8.0
    td = env.reset()
    torch.testing.assert_close(td["observation"], (td["target"] - td["position"]) / 8.0)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["env.state_bounds=[8,-8]"], "env.state_bounds=[8.0, -8.0] is invalid: must be [low, high] with finite low < high"),
        (["env.state_bounds=[-8,8]", "env.obs_norm=false"],
         "env.state_bounds=[-8.0, 8.0] is invalid: needs env.obs_norm=true (it sets the ObservationNorm)"),
        (["replay_buffer.reward_bounds=[5]"],
         "replay_buffer.reward_bounds=[5.0] is invalid: must be [low, high] with finite low < high"),
    ],
)
def test_bad_bounds_are_one_line(overrides, message):
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config(overrides))
    assert str(error.value) == message


def test_reward_bounds_scale_the_sampled_rewards_only(tmp_path):
    cfg = compose_config([
        "mbae.enabled=false", "replay_buffer.reward_bounds=[-5,5]", "replay_buffer.reward_discount_scale=true",
        "algo.gamma=0.8", "replay_buffer.batch_size=4", "env.obs_norm_init_steps=100", *TINY,
    ])
    trainer = Trainer(cfg, tmp_path)
    reward = torch.tensor([[-5.0], [-2.5], [0.0], [1.0]])
    trainer.replay_buffer.extend(TensorDict({"observation": torch.zeros(4, 10), ("next", "reward"): reward}, [4]))
    sampled = trainer.replay_buffer.sample(4)["next", "reward"]
    # each sampled row is one of the stored ones, times 0.2 / 5
    assert all(any(torch.isclose(value, stored * 0.04) for stored in reward) for value in sampled)
    assert torch.equal(trainer.replay_buffer.storage.get(torch.arange(4))["next", "reward"], reward)


def test_preset_values_and_arms():
    cfg = compose_config([PRESET])
    validate_config(cfg)
    assert (cfg.algo.gamma, cfg.algo.std, cfg.algo.weighting, cfg.algo.actor_exploratory_only) == (0.8, 0.1, "td", True)
    assert (cfg.exploration.gate, cfg.exploration.temperature_exponent, cfg.exploration.temperature_min) == (
        "temperature", 3.0, 0.35)
    assert (cfg.mbae.p, cfg.mbae.start_from, cfg.mbae.schedule, cfg.mbae.gated) == (0.25, "mean", "temperature", True)
    # MBAE's step anneals with the gate's temperature: one schedule object
    agent = make_agent(cfg, make_env(cfg.env))
    assert agent.mbae.temperature_schedule is agent.gate.schedule
    assert (agent.gate.schedule.kind, agent.gate.schedule.annealing_num_steps) == ("log", 500_000)
    assert (cfg.replay_buffer.size, cfg.replay_buffer.batch_size, cfg.algo.target_update_interval) == (10_000, 32, 500)
    assert (cfg.dyna.lr, list(cfg.env.state_bounds), list(cfg.replay_buffer.reward_bounds)) == (1e-4, [-8, 8], [-5, 5])
    assert list(cfg.network.actor_hidden) == [128, 64, 32] and list(cfg.network.value_hidden) == [128, 64, 32, 16]
    assert (cfg.network.activation, cfg.network.actor_mean_output) == ("leaky_relu", "linear")
    mbae_arm = OmegaConf.to_container(cfg, resolve=True)
    cacla_arm = OmegaConf.to_container(compose_config([PRESET, "mbae.enabled=false"]), resolve=True)
    mbae_arm["mbae"].pop("enabled"), cacla_arm["mbae"].pop("enabled")
    assert mbae_arm == cacla_arm


def test_the_particle_worlds_cacla_default_is_the_preset_and_its_arms_are_one_override_apart():
    resolved = functools.partial(OmegaConf.to_container, resolve=True)
    assert resolved(compose_config([])) == resolved(compose_config([PRESET]))
    # a group choice on the command line still wins over the preset: the preset leaves mbae.enabled alone
    assert compose_config(["mbae=off"]).mbae.enabled is False
    assert compose_config([PRESET, "mbae=off"]).mbae.enabled is False
    cacla_arm = resolved(compose_config(["mbae=off"]))
    cacla_arm["mbae"]["enabled"] = True
    assert cacla_arm == resolved(compose_config([]))
    # another env, or no preset: the schema's and the env's own defaults
    for overrides in (["env=membrane_target"], ["preset=none"], ["algo=td3", "preset=none"]):
        cfg = compose_config(overrides)
        assert (cfg.algo.gamma, cfg.exploration.gate, cfg.replay_buffer.batch_size) == (0.99, "always", 256), overrides


@pytest.mark.parametrize("env", ["biped2d", "halfcheetah", "reacher", "membrane_target", "membrane_stack"])
def test_every_env_preset_runs_the_shared_scheme_and_its_cacla_arm_differs_in_mbae_alone(env):
    resolved = functools.partial(OmegaConf.to_container, resolve=True)
    mbae_arm = resolved(compose_config([f"preset={env}_reference"]))
    assert mbae_arm["env"]["name"] == env
    assert (mbae_arm["exploration"]["gate"], mbae_arm["mbae"]["gated"], mbae_arm["algo"]["actor_exploratory_only"],
            mbae_arm["mbae"]["start_from"], mbae_arm["replay_buffer"]["batch_size"]) == ("temperature", True, True, "mean", 32)
    # the group choice, not only a value override, turns MBAE off: no preset may set mbae.enabled
    cacla_arm = resolved(compose_config([f"preset={env}_reference", "mbae=off"]))
    assert cacla_arm["mbae"]["enabled"] is False
    cacla_arm["mbae"]["enabled"] = True
    assert cacla_arm == mbae_arm


def test_preset_run_stores_the_masks_and_logs_the_filter_per_row_type(tmp_path):
    trainer = Trainer(compose_config([PRESET, *TINY]), tmp_path)
    trainer.train()
    stored = trainer.replay_buffer.storage.get(torch.arange(len(trainer.replay_buffer)))
    exploratory, mbae = stored["exploratory"].squeeze(-1), stored["mbae"].squeeze(-1)
    assert exploratory[:500].all() and not mbae[:500].any()  # the random warm-up batch
    assert not (mbae & ~exploratory).any()
    # τ stays near 1 this early: nearly every row explores, about a quarter of them by MBAE
    assert 0.9 < exploratory[500:].float().mean() and 0.15 < mbae[500:].float().mean() < 0.35
    scalars = tmp_path / "logs" / "scalars"
    for name in ("explore/temperature", "explore/exploratory_fraction", "cacla/positive_td_fraction_mbae",
                 "cacla/positive_td_fraction_gaussian", "cacla/batch_fraction_greedy", "reward_model/loss_reward_model"):
        assert (scalars / f"{name}.csv").is_file(), name
    saved = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    assert saved["modules"]["gate"]["frames"].item() == 2000


def test_mbae_on_the_target_critic_leaves_its_parameters_to_the_loss_in_checkpoints():
    agent = agent_for("mbae.value_use_target=true")
    mbae = agent.mbae
    state = mbae.state_dict()
    # the target parameters are registered in MBAE (so workers receive them) but saved by the loss only
    assert not any(key.startswith("value_network.params.") for key in state)
    mbae.load_state_dict(state)  # strict: a checkpoint without them (all written before 2026-12-18) loads
    target = mbae.value_network.params
    moved = {f"value_network.params.{key}": value + 1.0 for key, value in target.state_dict().items()}
    before = {key: value.clone() for key, value in target.state_dict().items()}
    mbae.load_state_dict({**state, **moved})  # one that has them loads them
    assert all(torch.equal(value, before[key] + 1.0) for key, value in target.state_dict().items())


def test_the_step_s_trust_region_and_the_critic_options_reach_the_components():
    agent = agent_for("mbae.max_step=0.5", "algo.balance_row_groups=true", "algo.decoupled_scoring=true")
    loss = agent.loss_steps["cacla"].loss
    assert agent.mbae.max_step == 0.5 and loss.balance_row_groups and loss.decoupled_scoring
    assert agent_for().mbae.max_step is None
