"""The config schema: one shape per section, one-line errors, derived values."""
import itertools
import math
import os
import re
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from torchrl_mbae.pipeline.config import CONFIG_DIR, ConfigError, check_overrides, compose_config, validate_config
from torchrl_mbae.pipeline.config.checks import check_schema
from torchrl_mbae.pipeline.config.learners import ALGO_SCHEMAS
from torchrl_mbae.pipeline.config.rules import Range
from torchrl_mbae.pipeline.config.schema import EVAL_MAX_NUM_ENVS, TrainConfig, section_schema

REPO = Path(__file__).resolve().parents[1]


def group_options(group: str) -> list[str]:
    return sorted(path.stem for path in (CONFIG_DIR / group).glob("*.yaml"))


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["collector.total_frame=10"],
         "collector.total_frame is not a config key: the collector section has total_frames, frames_per_batch, "
         "num_envs, init_random_frames, kind, num_workers"),
        (["+foo=1"],
         "foo is not a config key: the config has seed, device, resume, init_from, resume_force, progress_bar, num_threads, "
         "num_seeds, preset, env, algo, exploration, mbae, world_model, dyna, collector, replay_buffer, optim, network, eval, checkpoint, "
         "logger, guard"),
        (["+mbae.q=1"], "mbae.q is not a config key: the mbae section has enabled, p, action_lr_init, action_lr_end, "
         "annealing_num_steps, schedule, max_step, normalize, random_length, "
         "num_samples, start_from, step_scale, use_reward_model, value_use_target, gated, compile"),
        (["mbae.exploring_only=true"], "mbae.exploring_only is now mbae.gated"),
        (["algo.exploratory_only=true"], "algo.exploratory_only is now algo.actor_exploratory_only"),
        (["mbae.temperature_min=0.3"], "mbae.temperature_min is now exploration.temperature_min (mbae.schedule=temperature "
         "follows the exploration section's τ)"),
        (["mbae.max_step=0"], "mbae.max_step=0.0 is invalid: must be a finite positive number"),
        (["env.kwargs.foo=1"], "env.kwargs.foo is not set in the config: add it with +env.kwargs.foo=..."),
        (["collector.total_frames=abc"], "collector.total_frames='abc' is invalid: must be an integer"),
        (["collector.total_frames=1.5"], "collector.total_frames=1.5 is invalid: must be an integer"),
        (["mbae.enabled=maybe"], "mbae.enabled='maybe' is invalid: must be true or false"),
        (["optim.grad_clip=big"], "optim.grad_clip='big' is invalid: must be a number or null"),
        (["env=partcle"], "env='partcle' is invalid: must be one of " + ", ".join(group_options("env"))),
        (["mbae=of"], "mbae='of' is invalid: must be one of off, on"),
        (["+experiment=nope"], "experiment='nope' is invalid: must be one of " + ", ".join(group_options("experiment"))),
        (["collector.total_frames=-5"], "collector.total_frames=-5 is invalid: must be a positive integer"),
        (["collector.init_random_frames=-1"], "collector.init_random_frames=-1 is invalid: must be a non-negative integer"),
        (["optim.actor_lr=inf"], "optim.actor_lr=inf is invalid: must be a finite positive number"),
        (["optim.weight_decay=-0.1"], "optim.weight_decay=-0.1 is invalid: must be a finite non-negative number"),
        (["mbae.p=nan"], "mbae.p=nan is invalid: must be a finite number in [0, 1]"),
        (["algo.var_beta=1"], "algo.var_beta=1.0 is invalid: must be a finite number in (0, 1)"),
        (["world_model.dropout=1"], "world_model.dropout=1.0 is invalid: must be a finite number in [0, 1)"),
        (["network.actor_hidden=[]"], "network.actor_hidden=[] is invalid: must be a non-empty list of positive integers"),
        (["algo.weighting=adv"], "algo.weighting='adv' is invalid: must be one of none, td, var"),
        (["mbae.normalize=unit"], "mbae.normalize='unit' is invalid: must be one of std, l2, none"),
        (["world_model.type=vae"], "world_model.type='vae' is invalid: must be one of gan, mse"),
        (["logger.backend=mlflow"], "logger.backend='mlflow' is invalid: must be one of csv, tensorboard, wandb"),
        (["eval.episodes=4", "eval.num_envs=8"], "eval.num_envs=8 is invalid: must not exceed eval.episodes=4"),
        (["env.backend=gym"], "env.id is missing: env.backend=gym needs a gymnasium id (env 'particle')"),
        (["algo=td3", "preset=none", "algo.std=abc"], "algo.std='abc' is invalid: must be a number"),
        (["algo.name=td3"], "algo.name='td3' is invalid: algo=cacla chose the learner: choose it with algo=td3"),
        (["algo.weighting=none", "algo.normalize_advantage=true"],
         "algo.normalize_advantage=True is invalid: needs algo.weighting='td', not 'none'"),
        (["optim.value_lr=-1"], "optim.value_lr=-1.0 is invalid: must be a finite positive number"),
    ],
)
def test_each_bad_key_or_value_is_one_exact_line(overrides, message):
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config(overrides))
    assert str(error.value) == message


@pytest.mark.parametrize("overrides, owners, learner", [
    (["algo.policy_noise=0.3"], "algo=td3", "cacla"),
    (["algo=cacla_on_policy", "preset=none", "algo.tau=0.1"], "algo=cacla and algo=sac and algo=td3", "cacla_on_policy"),
    (["algo=sac", "preset=none", "algo.std=abc"], "algo=cacla and algo=cacla_on_policy and algo=ppo and algo=td3",
     "sac"),
])
def test_a_key_of_another_learner_is_one_line_naming_the_key_and_the_learner(overrides, owners, learner):
    """Each learner has its own algo keys: another learner's is an error, not ignored."""
    key = overrides[-1].split("=")[0]
    keys = ", ".join(schema_field.name for schema_field in fields(ALGO_SCHEMAS[learner]))
    with pytest.raises(ConfigError) as error:
        compose_config(overrides)
    assert str(error.value) == f"{key} is a key of {owners}, not of algo={learner}, which has {keys}"


def test_every_range_rejects_non_finite_numbers():
    """inf and nan fail every numeric range of the schema, every learner's algo keys too, with the key named."""
    sections = [(section.name, section_schema([section.name]), []) for section in fields(TrainConfig)]
    sections += [("algo", schema, [f"algo={learner}", "preset=none"]) for learner, schema in ALGO_SCHEMAS.items()]
    checked = 0
    for name, schema, overrides in sections:
        if schema is None:
            continue
        for schema_field in fields(schema):
            rule = schema_field.metadata.get("rule")
            if not isinstance(rule, Range) or rule.integer:
                continue
            for bad in (math.inf, -math.inf, math.nan):
                cfg = compose_config(overrides)
                cfg[name][schema_field.name] = bad
                problem = check_schema(cfg)
                assert problem is not None and problem.startswith(f"{name}.{schema_field.name}={bad!r} is invalid")
            checked += 1
    assert checked >= 30


def test_every_combination_of_the_shipped_groups_composes_and_validates():
    loggers = [name for name in group_options("logger") if name == "csv" or _installed(name)]
    combinations = itertools.product(
        group_options("env"), group_options("algo"), group_options("mbae"), group_options("world_model"), loggers
    )
    for env, algo, mbae, world_model, logger in combinations:
        # each env's own preset is CACLA's; with no preset, every learner goes with every env
        cfg = compose_config([f"env={env}", f"algo={algo}", f"mbae={mbae}", f"world_model={world_model}",
                              f"logger={logger}", *([] if algo == "cacla" else ["preset=none"])])
        validate_config(cfg)
        assert (cfg.env.name, cfg.algo.name, cfg.mbae.enabled, cfg.world_model.type, cfg.logger.backend) == (
            env, algo, mbae == "on", world_model, logger)
    # a preset by name chooses its env; an env's own (<env>_default) comes with the env
    for preset in group_options("preset"):
        if not preset.endswith("_default"):
            validate_config(compose_config([f"preset={preset}"]))
    for experiment in group_options("experiment"):
        validate_config(compose_config([f"+experiment={experiment}"]))


def _installed(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(name) is not None


@pytest.mark.parametrize("group, section", [("mbae", "mbae"), ("world_model", "world_model")])
def test_a_section_has_one_shape_whatever_the_group_choice(group, section):
    shapes = {option: OmegaConf.to_container(compose_config([f"{group}={option}"])[section]).keys()
              for option in group_options(group)}
    assert len({tuple(keys) for keys in shapes.values()}) == 1
    # so arms of a sweep share their overrides
    off = compose_config(["mbae=off", "mbae.annealing_num_steps=300000", "world_model=mse", "world_model.noise_dim=4"])
    assert off.mbae.enabled is False and off.mbae.annealing_num_steps == 300000


def test_the_group_aliases_set_what_their_key_sets():
    assert compose_config(["mbae=off"]) == compose_config(["mbae.enabled=false"])
    assert compose_config(["world_model=mse"]) == compose_config(["world_model.type=mse"])


@pytest.mark.parametrize("overrides, num_envs", [
    (["eval.episodes=5"], 5),
    ([f"eval.episodes={EVAL_MAX_NUM_ENVS + 30}"], EVAL_MAX_NUM_ENVS),
    (["eval.episodes=8", "eval.num_envs=2"], 2),
    (["env=membrane_hw_target", "eval.episodes=4"], 1),
])
def test_eval_num_envs_follows_the_episodes(overrides, num_envs):
    cfg = compose_config(overrides)
    validate_config(cfg)
    assert cfg.eval.num_envs == num_envs


def test_a_sweep_is_checked_job_by_job_before_it_starts():
    check_overrides(["seed=0,1", "mbae.enabled=true,false"], multirun=True)
    with pytest.raises(ConfigError, match=r"^mbae.p=2.0 is invalid: must be a finite number in \[0, 1\]$"):
        check_overrides(["seed=0,1", "mbae.p=0.5,2"], multirun=True)
    with pytest.raises(ConfigError, match=r"^mbae='maybe' is invalid: must be one of off, on$"):
        check_overrides(["mbae=on,maybe"], multirun=True)


@pytest.mark.parametrize("arguments, message", [
    (["+foo=1"], "config error: foo is not a config key: the config has seed,"),
    (["-m", "seed=0,1", "env=particle,partcle"], "config error: env='partcle' is invalid: must be one of"),
])
def test_train_py_fails_with_one_line_before_any_job(tmp_path, arguments, message):
    result = subprocess.run(
        [sys.executable, str(REPO / "train.py"), *arguments, f"hydra.run.dir={tmp_path}", f"hydra.sweep.dir={tmp_path}"],
        cwd=tmp_path, env={**os.environ, "RL_WARNINGS": "0"}, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(message), result.stderr
    assert list(tmp_path.iterdir()) == []


def test_help_explains_every_key():
    repo = Path(__file__).resolve().parents[1]
    result = subprocess.run([sys.executable, str(repo / "train.py"), "--help"], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    # the groups a user chooses from, not the per-learner schemas algo= selects
    groups = result.stdout.split("== Config groups ==\n")[1].split("\n\n")[0].splitlines()
    assert [line.split(":")[0] for line in groups] == ["algo", "env", "experiment", "logger", "mbae", "preset",
                                                       "world_model"]
    assert "algo: cacla, cacla_on_policy, ppo, sac, td3" in groups
    keys = [line.strip() for line in result.stdout.splitlines() if line.startswith("  ") and " (" in line]
    assert len(keys) > 100
    # each with its type, default, allowed values and why
    assert ("mbae.p (float, default 0.25; a finite number in [0, 1]): the probability, per action (of the exploring "
            "ones with mbae.gated), that MBAE moves it") in keys
    assert not [line for line in keys if not re.match(r"^\S+ \(.*?\): \S", line)], "a key without its why"
    # each learner's own algo keys, with its own defaults, after its heading
    blocks = result.stdout.split("\n[")
    td3 = next(block for block in blocks if block.startswith("algo=td3]"))
    assert "  algo.std (float, default 0.1; a finite positive number): AdditiveGaussianModule's std" in td3
    for learner, schema in ALGO_SCHEMAS.items():
        block = next(block for block in blocks if block.startswith(f"algo={learner}]"))
        shared = next(block for block in blocks if block.startswith("algo]"))
        for schema_field in fields(schema):
            assert f"  algo.{schema_field.name} (" in block + shared, (learner, schema_field.name)
