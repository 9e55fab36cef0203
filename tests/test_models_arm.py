"""The models-only arm, ``mbae.enabled=true mbae.p=0``: every model and DYNA step of the MBAE arm, and no nudge."""
import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.trainer import Trainer

from conftest import short_run

# the reference preset (the default: the gate, MBAE among the exploring actions) and the schema's defaults
PRESETS = {"reference": [], "defaults": ["preset=none"]}


def _policy_actions(overrides: list[str], observations: TensorDict) -> TensorDict:
    cfg = compose_config(["env.obs_norm=false", "seed=0", *overrides])
    torch.manual_seed(0)
    agent = make_agent(cfg, make_env(cfg.env))
    # the gate's temperature below 1, so that both kinds of row (the sample and the mean) occur
    if agent.gate is not None:
        agent.gate.step(200_000)
    torch.manual_seed(1)
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        return agent.policy(observations.clone())


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_p0_changes_no_action(preset):
    observations = TensorDict({"observation": torch.randn(512, 10) * 4}, [512])
    base = PRESETS[preset]
    without_models = _policy_actions([*base, "mbae.enabled=false"], observations)
    models_only = _policy_actions([*base, "mbae.enabled=true", "mbae.p=0"], observations)
    with_mbae = _policy_actions([*base, "mbae.enabled=true", "mbae.p=1"], observations)
    torch.testing.assert_close(models_only["action"], without_models["action"], rtol=0, atol=0)
    assert not models_only["mbae"].any()
    # the same draws with the nudge on do change actions: the comparison above can fail
    assert with_mbae["mbae"].any()
    changed = with_mbae["mbae"].squeeze(-1)
    assert not torch.equal(with_mbae["action"][changed], without_models["action"][changed])


def _optimizer_steps(trainer: Trainer) -> dict[str, int]:
    """Each loss step's optimiser steps so far (Adam's per-parameter count)."""
    counts = {}
    for name, step in trainer.agent.loss_steps.items():
        states = list(step.optimizer.state.values())
        counts[name] = int(max(float(state["step"]) for state in states)) if states else 0
    return counts


def _trained(tmp_path, p: float) -> Trainer:
    # one update per 8 frames
    cfg = compose_config(short_run({"optim.utd_ratio": 0.125, "mbae.enabled": "true", "mbae.p": p}))
    trainer = Trainer(cfg, tmp_path / f"p{p}")
    trainer.train()
    return trainer


def test_p0_keeps_every_model_update_and_dyna_step(tmp_path):
    models_only = _trained(tmp_path, 0.0)
    with_mbae = _trained(tmp_path, 0.25)
    steps = _optimizer_steps(models_only)
    assert steps == _optimizer_steps(with_mbae)
    # the world model (the cGAN's generator and discriminator), the reward model and DYNA all trained
    assert {"world_model", "reward_model", "dyna"} <= set(steps)
    assert steps["world_model"] == steps["cacla"] == models_only.run.updates > 100
    # DYNA on every 5th update, the first included
    assert steps["dyna"] == math.ceil(models_only.run.updates / 5)
    stored = models_only.replay_buffer[:]
    assert not stored["mbae"].any()
    assert with_mbae.replay_buffer[:]["mbae"].any()
