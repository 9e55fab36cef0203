"""Benchmark: each loss step of the pipeline against the same arithmetic in plain torch, side by side.

The pipeline's steps are the reference preset's on the 10-D particle world (``make_agent``: CACLA with TD
weighting on the exploring rows and a hard target copy, the cGAN world model, the reward model, DYNA), on
replay-shaped batches of 32. The plain versions compute the same losses with the same network sizes and
activations, the same Adam (foreach) and learning rates, and no TensorDict, no LossModule and no
``to_module``: the floor the pipeline's overhead sits on. Both run in this process on one thread, timed in
alternating runs (``interleaved_seconds``), by wall clock and by this process's CPU time. Prints ms per step
and the ratio, and writes them to a JSON file. ``--breakdown`` also times the parts of the CACLA step on
both sides (:func:`cacla_breakdown`): where its extra time goes.

Usage::

    python -m benchmarks.bench_floor --out docs/results/bench_floor.json
    python -m benchmarks.bench_floor --breakdown --out docs/results/bench_floor.json
"""
from __future__ import annotations

import argparse
import json
import os
import platform
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from tensordict import TensorDict
from torch import nn

from benchmarks.bench_speed import CLOCKS, interleaved_seconds
from torchrl_mbae.modules import DenseNetMLP
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.loss_step import LossStep

DIM, BATCH = 10, 32


def replay_batch(rows: int = BATCH, *, seed: int = 0) -> TensorDict:
    """A replay sample of the particle world's shapes, with the row masks the reference preset's CACLA reads."""
    generator = torch.Generator().manual_seed(seed)
    return TensorDict({
        "observation": torch.randn(rows, DIM, generator=generator),
        "action": torch.rand(rows, DIM, generator=generator) * 2 - 1,
        "exploratory": torch.rand(rows, 1, generator=generator) < 0.5,
        "mbae": torch.zeros(rows, 1, dtype=torch.bool),
        ("next", "observation"): torch.randn(rows, DIM, generator=generator),
        ("next", "reward"): torch.randn(rows, 1, generator=generator) * 0.1,
        ("next", "done"): torch.zeros(rows, 1, dtype=torch.bool),
        ("next", "terminated"): torch.zeros(rows, 1, dtype=torch.bool),
    }, [rows])


def _mlp(sizes: Sequence[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width_in, width_out in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(width_in, width_out), nn.LeakyReLU()]
    return nn.Sequential(*layers[:-1])


class PlainSteps:
    """The reference preset's four updates in plain torch, on the tensors of a :func:`replay_batch`."""

    def __init__(self, cfg) -> None:
        network, world = cfg.network, cfg.world_model
        self.gamma, self.noise_dim = cfg.algo.gamma, world.noise_dim
        self.mse_coeff, self.adversarial_coeff = world.mse_coeff, world.adversarial_coeff
        self.actor = _mlp([DIM, *network.actor_hidden, DIM])
        self.value = _mlp([DIM, *network.value_hidden, 1])
        self.target_value = _mlp([DIM, *network.value_hidden, 1]).requires_grad_(False)
        self.target_value.load_state_dict(self.value.state_dict())
        activation = nn.LeakyReLU
        self.generator = DenseNetMLP(2 * DIM + self.noise_dim, DIM, num_cells=world.hidden,
                                     activation_class=activation, dropout=world.dropout)
        self.discriminator = DenseNetMLP(3 * DIM, 1, num_cells=world.discriminator_hidden,
                                         activation_class=activation, dropout=world.dropout)
        self.reward = DenseNetMLP(2 * DIM, 1, num_cells=world.reward_hidden, activation_class=activation,
                                  dropout=world.dropout)
        optim = cfg.optim

        def adam(*groups):
            return torch.optim.Adam([{"params": list(module.parameters()), "lr": lr} for module, lr in groups],
                                    foreach=True)

        self.cacla_optimizer = adam((self.actor, optim.actor_lr), (self.value, optim.value_lr))
        self.world_optimizer = adam((self.generator, world.lr), (self.discriminator, world.discriminator_lr))
        self.reward_optimizer = adam((self.reward, world.reward_lr))
        self.dyna_optimizer = adam((self.value, cfg.dyna.lr))
        self.target_interval, self.updates = cfg.algo.target_update_interval, 0

    def cacla_loss(self, s, a, explored, r, s_next, terminated) -> torch.Tensor:
        v = self.value(s)
        with torch.no_grad():
            target = r + self.gamma * (~terminated) * self.target_value(s_next)
        delta = (target - v.detach()).squeeze(-1)
        trains = (delta > 0) & explored.squeeze(-1)
        error = (self.actor(s) - a).pow(2).mean(-1) * delta
        actor_loss = torch.where(trains, error, 0.0).sum() / trains.sum().clamp_min(1)
        return (v - target).pow(2).mean() + actor_loss

    def cacla(self, s, a, explored, r, s_next, terminated) -> None:
        loss = self.cacla_loss(s, a, explored, r, s_next, terminated)
        self.cacla_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.cacla_optimizer.step()
        self.updates += 1
        if self.updates % self.target_interval == 0:
            self.target_value.load_state_dict(self.value.state_dict())

    def _generate(self, s, a):
        return self.generator(s, a, torch.randn(s.shape[0], self.noise_dim))

    def world_model(self, s, a, s_next) -> None:
        fake = self._generate(s, a)
        real_score = self.discriminator(s, a, s_next)
        fake_score = self.discriminator(s, a, fake.detach())
        self.discriminator.requires_grad_(False)
        generator_score = self.discriminator(s, a, fake)
        self.discriminator.requires_grad_(True)
        generator_loss = (self.mse_coeff * (fake - s_next).pow(2).mean(-1)
                          + self.adversarial_coeff * (generator_score - 1).pow(2).squeeze(-1)).mean()
        discriminator_loss = 0.5 * ((real_score - 1).pow(2) + fake_score.pow(2)).mean()
        self.world_optimizer.zero_grad(set_to_none=True)
        (generator_loss + discriminator_loss).backward()
        self.world_optimizer.step()

    def reward_model(self, s, a, r) -> None:
        loss = (self.reward(s, a) - r).pow(2).mean()
        self.reward_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.reward_optimizer.step()

    def dyna(self, s, a, s_next, terminated) -> None:
        with torch.no_grad():
            model_next = self._generate(s, a)
            target = self.target_value(s_next)
        error = (self.value(model_next) - target).pow(2).squeeze(-1)
        kept = ~terminated.squeeze(-1)
        loss = torch.where(kept, error, 0.0).sum() / kept.sum().clamp_min(1)
        self.dyna_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.dyna_optimizer.step()

    def calls(self, batch: TensorDict) -> dict[str, Callable[[], None]]:
        s, a, explored = batch["observation"], batch["action"], batch["exploratory"]
        r, s_next, terminated = batch["next", "reward"], batch["next", "observation"], batch["next", "terminated"]
        return {
            "cacla": lambda: self.cacla(s, a, explored, r, s_next, terminated),
            "world_model": lambda: self.world_model(s, a, s_next),
            "reward_model": lambda: self.reward_model(s, a, r),
            "dyna": lambda: self.dyna(s, a, s_next, terminated),
        }


def cacla_breakdown(step: LossStep, plain: PlainSteps, batch: TensorDict, *, repeats: int, number: int) -> dict:
    """ms of each part of the CACLA step, the pipeline's (``step``, a :class:`LossStep` of a ``CACLALoss``) and
    the plain version's, on ``batch``: the critic's ``V(s)``, the TD target (``V_target(s')``), the actor's mean,
    the δ diagnostics (the plain version has none), the rest of the loss's forward (masks, reductions, its
    output), and the backward pass with the optimiser step (the step less its forward)."""
    loss = step.loss
    s, a, explored = batch["observation"], batch["action"], batch["exploratory"]
    r, s_next, terminated = batch["next", "reward"], batch["next", "observation"], batch["next", "terminated"]
    prediction = loss._state_value(batch, loss.value_network_params).detach()
    td_error = loss._td_error(batch, prediction)[0]

    def plain_target():
        with torch.no_grad():
            return r + plain.gamma * (~terminated) * plain.target_value(s_next)

    parts = {
        "value": (lambda: loss._state_value(batch, loss.value_network_params), lambda: plain.value(s)),
        "td_target": (lambda: loss._td_error(batch, prediction), plain_target),
        "actor_mean": (lambda: loss._actor_mean(batch), lambda: plain.actor(s)),
        "diagnostics": (lambda: loss._td_error_diagnostics(batch, td_error), lambda: None),
        "forward": (lambda: loss(batch.clone()), lambda: plain.cacla_loss(s, a, explored, r, s_next, terminated)),
        "step": (lambda: step(batch.clone()), lambda: plain.cacla(s, a, explored, r, s_next, terminated)),
    }
    calls = {f"{part}/{side}": call for part, pair in parts.items() for side, call in zip(("pipeline", "plain"), pair)}
    seconds = interleaved_seconds(calls, repeats=repeats, number=number)
    ms = {part: {side: 1e3 * seconds[f"{part}/{side}"]["cpu"] for side in ("pipeline", "plain")} for part in parts}
    named = ("value", "td_target", "actor_mean", "diagnostics")
    ms["rest_of_forward"] = {side: ms["forward"][side] - sum(ms[part][side] for part in named)
                             for side in ("pipeline", "plain")}
    ms["backward_and_optimiser"] = {side: ms["step"][side] - ms["forward"][side] for side in ("pipeline", "plain")}
    return ms


def run(*, repeats: int, number: int, overrides: Sequence[str] = (), breakdown: bool = False) -> dict:
    """ms per step of each of the agent's loss steps and of its plain version, and their ratios."""
    cfg = compose_config(["preset=particle10d_reference", "env.obs_norm=false", *overrides])
    torch.manual_seed(0)
    agent = make_agent(cfg, make_env(cfg.env))
    plain = PlainSteps(cfg)
    batch = replay_batch()
    plain_calls = plain.calls(batch)
    result: dict = {"batch": BATCH, "overrides": list(overrides), "ms_per_step": {}, "ratio": {}}
    for name, step in agent.loss_steps.items():
        seconds = interleaved_seconds({"pipeline": lambda step=step: step(batch.clone()),
                                       "plain": plain_calls[name]}, repeats=repeats, number=number)
        result["ms_per_step"][name] = {side: {clock: 1e3 * value for clock, value in by_clock.items()}
                                       for side, by_clock in seconds.items()}
        result["ratio"][name] = {clock: seconds["pipeline"][clock] / seconds["plain"][clock] for clock in CLOCKS}
    if breakdown:
        result["cacla_breakdown_ms_cpu"] = cacla_breakdown(agent.loss_steps["cacla"], plain, batch,
                                                           repeats=repeats, number=number)
    return result


def main(argv: Sequence[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--number", type=int, default=200, help="steps a timed run")
    parser.add_argument("--override", action="append", default=[], help="a config override")
    parser.add_argument("--breakdown", action="store_true", help="also time the parts of the CACLA step")
    parser.add_argument("--out", type=Path, help="write the result to this JSON file")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    result = run(repeats=args.repeats, number=args.number, overrides=args.override, breakdown=args.breakdown)
    result["machine"] = {"platform": platform.platform(), "cpus": os.cpu_count()}
    print("step          pipeline ms   plain ms   ratio (wall, cpu)")
    for name, sides in result["ms_per_step"].items():
        ratio = result["ratio"][name]
        print(f"{name:13} {sides['pipeline']['wall']:10.3f} {sides['plain']['wall']:10.3f}   "
              f"{ratio['wall']:.2f}, {ratio['cpu']:.2f}")
    if args.breakdown:
        print("CACLA step, by part   pipeline ms   plain ms   (cpu)")
        for part, sides in result["cacla_breakdown_ms_cpu"].items():
            print(f"{part:22} {sides['pipeline']:10.3f} {sides['plain']:10.3f}")
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
