"""Benchmark: the four speed ratios of MBAE against its baselines, each measured side by side.

(a) ``policy``: one policy call at batch 64 under ``torch.no_grad()`` (as a collector makes it),
    the Gaussian actor alone against the actor followed by MBAE (cGAN world model, ``p = 0.25``,
    the pipeline's sizes and step scale); with ``--compile`` also MBAE built with ``use_compile=True``.
(b) ``pipeline``: the training pipeline's frames/s on the 10-D particle world, the default MBAE
    run against the CACLA-only run (``mbae=off``), at the default update ratio, in alternating
    rounds; ``--pipeline-override`` adds overrides to the MBAE arm (e.g. ``mbae.compile=true``).
(c) ``collector``: a TorchRL ``Collector``'s frames/s on the Membrane target task, the actor
    followed by MBAE against the actor alone (Gaussian exploration only), in alternating rounds; with
    ``--compile`` also the actor followed by MBAE with ``mbae.compile=true``.
(d) ``update``: one optimisation step of the pipeline's CACLA loss against TorchRL's ``DDPGLoss``
    with the same network sizes (128-64), batch (256) and optimiser, in alternating rounds.

Every ratio is "MBAE (or ours) over the baseline" measured in one process, so both sides see the
same machine load. Each is measured twice: in wall-clock time and in this process's CPU time
(``time.process_time``; everything runs on one thread in this process). On a shared, loaded
machine the CPU-time ratio is the stable one: the wall clock also counts the time the process
waits for a core. Prints them and writes them, with the raw timings, to a JSON file.

Usage::

    python benchmarks/bench_speed.py --out docs/results/bench_speed.json
    python benchmarks/bench_speed.py --only policy update --compile
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType
from torchrl.modules import MLP, ValueOperator
from torchrl.objectives import DDPGLoss, SoftUpdate

from torchrl_mbae.modules import ConditionalGANGenerator, DenseNetMLP, MBAEExploration
from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.builders.common import make_adam
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.threads import keep_num_threads
from torchrl_mbae.pipeline.trainer import Trainer

PARTS = ("policy", "pipeline", "collector", "update")


CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


def timed(call: Callable[[], object]) -> dict[str, float]:
    """Seconds ``call()`` took, by clock (``"wall"``, ``"cpu"``).

    Examples:
        >>> sorted(timed(lambda: sum(range(100))))
        ['cpu', 'wall']
    """
    starts = {name: clock() for name, clock in CLOCKS.items()}
    call()
    return {name: clock() - starts[name] for name, clock in CLOCKS.items()}


def collector_rates(env, policy, *, frames: int, frames_per_batch: int, num_threads: int = 1) -> dict[str, float]:
    """Frames per second, by clock, of a TorchRL Collector running ``policy`` in ``env`` for ``frames`` frames.

    Examples:
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env = ParticleEnv(n_dims=2, batch_size=[4], seed=0)
        >>> rates = collector_rates(env, RandomPolicy(env.action_spec), frames=80, frames_per_batch=40)
        >>> sorted(rates), rates["wall"] > 0
        (['cpu', 'wall'], True)
    """
    # a previous collector closed the env, and TorchRL's SerialEnv.close raised the thread count
    with keep_num_threads(num_threads):
        collector = Collector(env, policy, frames_per_batch=frames_per_batch, total_frames=frames,
                              exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)
        seconds = timed(lambda: [None for _ in collector])
        collector.shutdown()
    return {clock: frames / value for clock, value in seconds.items()}


def interleaved_seconds(
    calls: dict[str, Callable[[], object]], *, repeats: int, number: int
) -> dict[str, dict[str, float]]:
    """Median seconds per call of each of ``calls`` by clock, timed in alternating runs of ``number`` calls.

    Examples:
        >>> seconds = interleaved_seconds({"a": lambda: None, "b": lambda: None}, repeats=2, number=3)
        >>> sorted(seconds), sorted(seconds["a"])
        (['a', 'b'], ['cpu', 'wall'])
    """
    for call in calls.values():
        for _ in range(number):
            call()
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in calls}
    for _ in range(repeats):
        for name, call in calls.items():
            runs[name].append(timed(lambda call=call: [call() for _ in range(number)]))
    return {name: _median_by_clock(values, scale=1 / number) for name, values in runs.items()}


def _median_by_clock(runs: list[dict[str, float]], *, scale: float = 1.0) -> dict[str, float]:
    return {clock: scale * statistics.median(run[clock] for run in runs) for clock in CLOCKS}


def _ratios(values: dict[str, dict[str, float]], numerator: str, denominator: str) -> dict[str, float]:
    return {clock: values[numerator][clock] / values[denominator][clock] for clock in CLOCKS}


def policy_call(*, batch: int, compile: bool, repeats: int, number: int) -> dict:
    """(a): ms per policy call of the actor and of actor + MBAE, and MBAE's compile time."""
    torch.manual_seed(0)
    dim, noise_dim = 10, 8
    spec = Bounded(-torch.ones(dim), torch.ones(dim), (dim,))
    actor = make_gaussian_actor(dim, spec)
    world_model = ConditionalGANGenerator(DenseNetMLP(2 * dim + noise_dim, dim), noise_dim=noise_dim)
    value = make_value_network(dim)
    options = {"spec": spec, "p": 0.25, "policy_scale_key": "scale"}
    policies = {"actor": actor, "actor+mbae": TensorDictSequential(actor, MBAEExploration(world_model, value, **options))}
    data = TensorDict({"observation": torch.randn(batch, dim)}, [batch])
    result: dict = {}
    if compile:
        compiled = TensorDictSequential(actor, MBAEExploration(world_model, value, use_compile=True, **options))
        start = time.perf_counter()
        with torch.no_grad():
            # the chosen rows vary in number: a few calls compile the shapes the timing will see
            for _ in range(5):
                compiled(data.clone())
        result["compile_seconds"] = time.perf_counter() - start
        policies["actor+mbae[compile]"] = compiled

    def calling(policy):
        def call():
            with torch.no_grad():
                policy(data.clone())

        return call

    seconds = interleaved_seconds({name: calling(policy) for name, policy in policies.items()},
                                  repeats=repeats, number=number)
    result["ms_per_call"] = {name: {clock: 1e3 * value for clock, value in by_clock.items()}
                             for name, by_clock in seconds.items()}
    result["ratios"] = {name: _ratios(seconds, name, "actor") for name in seconds if name != "actor"}
    return result


def pipeline_fps(*, frames: int, rounds: int, mbae_overrides: list[str]) -> dict:
    """(b): training frames/s of the default MBAE run and of the CACLA-only run, alternating."""
    common = [
        f"collector.total_frames={frames}",
        # the updates start after one batch, so that the run is at its steady-state update ratio
        "collector.init_random_frames=1000",
        "eval.every_frames=0",
        "checkpoint.every_frames=0",
        "progress_bar=false",
    ]
    arms = {"mbae": ["mbae=on", *mbae_overrides], "cacla": ["mbae=off"]}
    fps: dict[str, list[dict[str, float]]] = {name: [] for name in arms}
    for _ in range(rounds):
        for name, overrides in arms.items():
            with tempfile.TemporaryDirectory() as run_dir:
                trainer = Trainer(compose_config([*common, *overrides]), run_dir)
                seconds = timed(trainer.train)
            fps[name].append({clock: frames / value for clock, value in seconds.items()})
    median = {name: _median_by_clock(values) for name, values in fps.items()}
    return {"frames_per_run": frames, "rounds": rounds, "mbae_overrides": mbae_overrides,
            "fps": median, "fps_all_rounds": fps, "ratio": _ratios(median, "mbae", "cacla")}


def collector_fps(*, frames: int, rounds: int, num_envs: int, mbae_overrides: list[str], compile: bool) -> dict:
    """(c): Collector frames/s on the Membrane target task, actor + MBAE against the actor alone.

    With ``compile``, also actor + MBAE built with ``mbae.compile=true`` (the same seed, so the same
    networks), in the same alternating rounds; its warm-up round compiles it.
    """
    overrides = ["env=membrane_target", f"collector.num_envs={num_envs}", *mbae_overrides]
    cfg = compose_config(overrides)
    torch.manual_seed(cfg.seed)
    env = make_env(cfg.env, num_envs=num_envs, seed=cfg.seed)
    agent = make_agent(cfg, env)
    frames_per_batch = 10 * num_envs

    policies = {"mbae": agent.policy, "gaussian": agent.actor}
    if compile:
        torch.manual_seed(cfg.seed)
        policies["mbae[compile]"] = make_agent(compose_config([*overrides, "mbae.compile=true"]), env).policy
    for policy in policies.values():  # warm-up
        collector_rates(env, policy, frames=frames, frames_per_batch=frames_per_batch)
    fps: dict[str, list[dict[str, float]]] = {name: [] for name in policies}
    for _ in range(rounds):
        for name, policy in policies.items():
            fps[name].append(collector_rates(env, policy, frames=frames, frames_per_batch=frames_per_batch))
    median = {name: _median_by_clock(values) for name, values in fps.items()}
    ratios = {name: _ratios(median, name, "gaussian") for name in median if name != "gaussian"}
    return {"num_envs": num_envs, "frames_per_round": frames, "rounds": rounds, "fps": median,
            "fps_all_rounds": fps, "ratio": ratios["mbae"], "ratios": ratios}


def _ddpg_step(observation_dim: int, action_spec, cfg) -> LossStep:
    """TorchRL's DDPG at the pipeline's sizes, stepped as the pipeline steps its own losses."""
    action_dim = action_spec.shape[-1]
    hidden = list(cfg.network.actor_hidden)
    actor = TensorDictModule(
        nn.Sequential(MLP(in_features=observation_dim, out_features=action_dim, num_cells=hidden), nn.Tanh()),
        in_keys=["observation"], out_keys=["action"],
    )
    qvalue = ValueOperator(
        MLP(in_features=observation_dim + action_dim, out_features=1, num_cells=list(cfg.network.value_hidden)),
        in_keys=["observation", "action"],
    )
    loss = DDPGLoss(actor, qvalue, delay_actor=True, delay_value=True)
    loss.make_value_estimator(gamma=cfg.algo.gamma)
    # the pipeline's own optimiser builder, so that both sides step the same Adam
    optimizer = make_adam([(loss.actor_network_params, cfg.optim.actor_lr),
                           (loss.value_network_params, cfg.optim.value_lr)])
    return LossStep(loss, optimizer, target_updater=SoftUpdate(loss, tau=cfg.algo.tau))


def update_step(*, repeats: int, number: int) -> dict:
    """(d): ms per CACLA step (the pipeline's) and per TorchRL DDPGLoss step, equal sizes and batch."""
    cfg = compose_config(["mbae=off"])
    torch.manual_seed(cfg.seed)
    env = make_env(cfg.env, num_envs=cfg.collector.num_envs, seed=cfg.seed)
    agent = make_agent(cfg, env)
    batch_size = cfg.replay_buffer.batch_size
    steps = -(-batch_size // cfg.collector.num_envs)
    with torch.no_grad():
        batch = env.rollout(steps, agent.policy, break_when_any_done=False).reshape(-1)[:batch_size]
    observation_dim = env.observation_spec["observation"].shape[-1]
    ddpg = _ddpg_step(observation_dim, env.action_spec_unbatched, cfg)
    steps_by_name = {"cacla": agent.loss_steps["cacla"], "ddpg": ddpg}
    seconds = interleaved_seconds({name: (lambda step=step: step(batch)) for name, step in steps_by_name.items()},
                                  repeats=repeats, number=number)
    return {"batch_size": batch_size,
            "ms_per_step": {name: {clock: 1e3 * value for clock, value in by_clock.items()}
                            for name, by_clock in seconds.items()},
            "ratio": _ratios(seconds, "cacla", "ddpg")}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=PARTS, default=list(PARTS))
    parser.add_argument("--compile", action="store_true", help="(a), (c): also time MBAE(use_compile=True)")
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=200, help="calls per timed run in (a) and (d)")
    parser.add_argument("--pipeline-frames", type=int, default=11_000)
    parser.add_argument("--pipeline-rounds", type=int, default=2)
    parser.add_argument("--pipeline-override", action="append", default=[],
                        help="a config override for the MBAE arm of (b) and (c), repeatable")
    parser.add_argument("--collector-frames", type=int, default=5_000)
    parser.add_argument("--collector-rounds", type=int, default=3)
    parser.add_argument("--label", default="", help="a note stored in the JSON, e.g. 'before'")
    parser.add_argument("--out", type=Path, default=Path("docs/results/bench_speed.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    record: dict = {
        "label": args.label,
        "command_line": vars(args) | {"out": str(args.out)},
        "load_average_at_start": os.getloadavg(),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(), "torch": torch.__version__},
    }
    if "policy" in args.only:
        record["policy"] = policy_call(batch=args.batch, compile=args.compile,
                                       repeats=args.repeats, number=args.number)
    if "update" in args.only:
        record["update"] = update_step(repeats=args.repeats, number=args.number // 4)
    if "collector" in args.only:
        record["collector"] = collector_fps(frames=args.collector_frames, rounds=args.collector_rounds,
                                            num_envs=10, mbae_overrides=args.pipeline_override,
                                            compile=args.compile)
    if "pipeline" in args.only:
        record["pipeline"] = pipeline_fps(frames=args.pipeline_frames, rounds=args.pipeline_rounds,
                                          mbae_overrides=args.pipeline_override)
    record["load_average_at_end"] = os.getloadavg()

    print(f"load average {record['load_average_at_start']} -> {record['load_average_at_end']}")
    print("each line: wall-clock | CPU time of this process")

    def both(values: dict[str, float], spec: str) -> str:
        return " | ".join(format(values[clock], spec) for clock in CLOCKS)

    if "policy" in record:
        policy = record["policy"]
        for name, ms in policy["ms_per_call"].items():
            ratio = policy["ratios"].get(name, {clock: 1.0 for clock in CLOCKS})
            print(f"(a) {name:<22} ms per call at batch {args.batch}: {both(ms, '.3f')}; "
                  f"x the actor: {both(ratio, '.2f')}")
        if "compile_seconds" in policy:
            print(f"(a) compiling MBAE took {policy['compile_seconds']:.1f} s")
    if "pipeline" in record:
        fps = record["pipeline"]["fps"]
        print(f"(b) pipeline frames/s, particle: mbae {both(fps['mbae'], '.0f')}, cacla {both(fps['cacla'], '.0f')}, "
              f"ratio {both(record['pipeline']['ratio'], '.3f')}")
    if "collector" in record:
        fps = record["collector"]["fps"]
        for name, ratio in record["collector"]["ratios"].items():
            print(f"(c) collector frames/s, membrane target: {name} {both(fps[name], '.0f')}, "
                  f"gaussian {both(fps['gaussian'], '.0f')}, ratio {both(ratio, '.3f')}")
    if "update" in record:
        ms = record["update"]["ms_per_step"]
        print(f"(d) update at batch {record['update']['batch_size']}: cacla {both(ms['cacla'], '.2f')} ms, "
              f"ddpg {both(ms['ddpg'], '.2f')} ms, ratio {both(record['update']['ratio'], '.3f')}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2))
    print(f"wrote {args.out}")
    return record


if __name__ == "__main__":
    main()
