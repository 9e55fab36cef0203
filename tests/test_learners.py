"""TD3, SAC, PPO and on-policy CACLA in the pipeline, with MBAE on and off."""
import csv
import re
from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import AdditiveGaussianModule

from torchrl_mbae.modules import BehaviourLogProb, MBAEExploration, PolicyStateValue
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import ConfigError, compose_config, validate_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.trainer import Trainer

# 3 batches of 200 frames on the particle world, small updates
SMOKE = [
    "collector.total_frames=600",
    "collector.frames_per_batch=200",
    "collector.num_envs=4",
    "collector.init_random_frames=200",
    "replay_buffer.size=5000",
    "replay_buffer.batch_size=64",
    "optim.utd_ratio=0.05",
    "eval.every_frames=600",
    "eval.episodes=2",
    "eval.num_envs=2",
    "checkpoint.every_frames=0",
    "env.obs_norm_init_steps=200",
    "progress_bar=false",
]
# on-policy learners: no random warm-up, two epochs per batch; PPO's of two minibatches
ON_POLICY = ["collector.init_random_frames=0", "algo.num_epochs=2"]
PPO = [*ON_POLICY, "algo.minibatch_size=100"]
# each learner, its extra overrides, and a scalar its update logs
LEARNERS = {
    "td3": ([], "td3_critic/loss_qvalue"),
    "sac": ([], "sac/loss_alpha"),
    "ppo": (PPO, "ppo/loss_objective"),
    "cacla_on_policy": (ON_POLICY, "cacla/loss_value"),
}


def logged(run_dir: Path, name: str) -> list[float]:
    path = run_dir / "logs" / "scalars" / f"{name}.csv"
    if not path.is_file():
        return []
    with open(path) as file:
        return [float(value) for _, value in csv.reader(file)]


@pytest.mark.parametrize("mbae", ["true", "false"])
@pytest.mark.parametrize("algo", sorted(LEARNERS))
def test_learner_trains_with_and_without_mbae(algo, mbae, tmp_path):
    extra, update_scalar = LEARNERS[algo]
    cfg = compose_config([f"algo={algo}", "preset=none", f"mbae.enabled={mbae}", *SMOKE, *extra])
    trainer = Trainer(cfg, tmp_path)
    before = {name: param.detach().clone() for name, param in trainer.agent.actor.named_parameters()}
    summary = trainer.train()
    assert summary["frames"] == 600 and torch.isfinite(torch.tensor(summary["eval_reward"]))
    values = logged(tmp_path, update_scalar)
    assert values and all(torch.isfinite(torch.tensor(values)))
    if mbae == "true":
        assert 0 < max(logged(tmp_path, "mbae/fraction")) < 1
        # the world model trains on replay batches, on-policy learners' too
        assert logged(tmp_path, "world_model/generator_mse")
    else:
        assert not logged(tmp_path, "mbae/fraction")
    if algo in ("ppo", "cacla_on_policy") and mbae == "false":
        # on-policy: the learner never samples the replay buffer, which only a world model would use
        assert summary["updates"] == 0
    on_policy = trainer.agent.on_policy
    if on_policy is None:
        assert summary["on_policy_steps"] == 0
    else:
        # every batch (no warm-up): its epochs of steps, over minibatches (PPO) or the whole batch
        steps_per_epoch = -(-200 // on_policy.minibatch_size) if on_policy.minibatch_size else 1
        assert summary["on_policy_steps"] == 3 * on_policy.num_epochs * steps_per_epoch > 0
    if algo != "cacla_on_policy":
        # (on-policy CACLA moves its actor only once the critic finds positive advantages)
        moved = [not torch.equal(before[name], param) for name, param in trainer.agent.actor.named_parameters()]
        assert any(moved)


def test_a_resumed_on_policy_run_keeps_counting_its_steps(tmp_path):
    overrides = ["algo=ppo", "preset=none", "mbae.enabled=false", *SMOKE, *PPO, "collector.total_frames=400"]
    first = Trainer(compose_config(overrides), tmp_path / "first")
    assert first.train()["on_policy_steps"] == 2 * 2 * 2  # batches x epochs x minibatches
    resumed = Trainer(compose_config([*overrides, "collector.total_frames=600", f"resume={tmp_path / 'first'}"]),
                      tmp_path / "second")
    assert resumed.run.on_policy_steps == 8
    assert resumed.train()["on_policy_steps"] == 12


def test_td3_explores_with_gaussian_noise_then_mbae_on_min_q_of_the_policy():
    cfg = compose_config(["algo=td3", "preset=none", "env.obs_norm=false"])
    agent = make_agent(cfg, make_env(cfg.env))
    explore, mbae = agent.policy.module
    actor, noise = explore.module
    assert actor is agent.actor and isinstance(noise, AdditiveGaussianModule) and isinstance(mbae, MBAEExploration)
    value = mbae.value_network
    assert isinstance(value, PolicyStateValue)
    # MBAE climbs the Q-networks the loss trains, not the Q-module's initial weights
    assert value.qvalue_params is agent.modules["td3"].qvalue_network_params


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_off_policy_mbae_nudges_the_action_by_about_the_noise_std_not_across_the_box(algo):
    # the particle world's actions are in [-1, 1]^10; TD3's noise std is 0.1
    torch.manual_seed(0)
    cfg = compose_config([f"algo={algo}", "preset=none", "env.obs_norm=false", "mbae.p=1.0"])
    env = make_env(cfg.env, num_envs=64, seed=0)
    agent = make_agent(cfg, env)
    mbae = agent.policy.module[-1]
    batch = env.reset()
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        explored = agent.policy.module[0](batch)
        before = explored.get("action").clone()
        after = mbae(explored)
    moved = (after.get("action") - before).norm(dim=-1)
    assert after.get("mbae").all()
    # the reference's rule: |N(0, 1)| times the normalised gradient (norm about sqrt(10)) times 0.1
    assert 0.05 < moved.mean() < 0.6 and moved.max() < 2.0


def test_ppo_with_mbae_collects_batches_whose_ratio_is_one():
    cfg = compose_config(["algo=ppo", "preset=none", "env.obs_norm=false", "collector.num_envs=4", "mbae.p=0.5"])
    env = make_env(cfg.env, num_envs=4, seed=0)
    agent = make_agent(cfg, env)
    assert isinstance(list(agent.policy.module)[-1], BehaviourLogProb)
    collector = Collector(env, agent.policy, frames_per_batch=200, total_frames=200,
                          exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch["mbae"].any()
    agent.on_policy.advantage(batch)
    result = agent.on_policy.step.loss(batch.reshape(-1))
    assert result["max_ratio"].item() == 1.0 and result["kl_approx"].item() == 0.0


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["algo=td3", "preset=none", "dyna.every=5"],
         "dyna.every=5 is invalid: DYNA trains a state-value network against its target; algo=td3 has none: "
         "set dyna.every=0"),
        (["algo=cacla_on_policy", "preset=none", "dyna.every=5"],
         "dyna.every=5 is invalid: DYNA trains a state-value network against its target; algo=cacla_on_policy "
         "has none: set dyna.every=0"),
        (["algo=sac", "preset=none", "mbae.step_scale=policy_std"],
         "mbae.step_scale='policy_std' is invalid: algo=sac's policy has no action-space std: use mbae.step_scale=range"),
        (["algo=ppo", "preset=none", "mbae.value_use_target=true"],
         "mbae.value_use_target=True is invalid: algo=ppo has no target value network"),
    ],
)
def test_mbae_options_a_learner_cannot_give_fail_in_one_line(overrides, message):
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        validate_config(compose_config(overrides))
