"""Tests of the reference exploration scheme: TemperatureGateModule, the shared temperature
schedule, and MBAEExploration restricted to the gate's exploring rows (``mask_key``)."""
from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.modules import (
    MBAEExploration,
    TemperatureGateModule,
    TemperatureSchedule,
    log_temperature,
    make_gaussian_actor,
)

DIM = 4


def test_log_temperature_values():
    assert log_temperature(0, 1000, exponent=3.0, minimum=0.35) == 1.0
    # k / K = 0.1: (1 - log 1.1)^3
    expected = (1.0 - math.log(1.1)) ** 3
    assert log_temperature(100, 1000, exponent=3.0, minimum=0.35) == pytest.approx(expected)
    # the floor is reached at (1 - log(1 + x))^3 = 0.35, x = exp(1 - 0.35^(1/3)) - 1
    floor_at = math.exp(1.0 - 0.35 ** (1 / 3)) - 1.0
    assert log_temperature(int(1000 * floor_at) + 1, 1000, exponent=3.0, minimum=0.35) == 0.35
    assert log_temperature(int(1000 * floor_at) - 5, 1000, exponent=3.0, minimum=0.35) > 0.35
    # past k / K = e - 1 the base is negative; tau stays at the floor
    assert log_temperature(10_000, 1000, exponent=1.25, minimum=0.0) == 0.0


def test_gate_and_mbae_share_one_schedule_object():
    schedule = TemperatureSchedule(annealing_num_steps=500, exponent=2.0, minimum=0.3)
    gate = TemperatureGateModule(schedule=schedule)
    mbae = MBAEExploration(make_world(), make_value(), schedule="temperature", temperature_schedule=schedule,
                           action_lr_init=1.0)
    assert gate.schedule is mbae.temperature_schedule
    total = 0
    for frames in (0, 37, 100, 250, 1000):
        # the trainer steps both with each batch's frames: τ is the schedule's at those frames, once
        gate.step(frames)
        mbae.step(frames)
        total += frames
        tau = log_temperature(total, 500, exponent=2.0, minimum=0.3)
        assert gate.temperature.item() == mbae.temperature.item() == pytest.approx(tau)
        assert mbae.action_lr.item() == pytest.approx(tau)
    # and one buffer in both state dicts
    assert torch.equal(gate.state_dict()["schedule.temperature"], mbae.state_dict()["temperature_schedule.temperature"])


def test_a_temperature_schedule_is_for_the_temperature_step_size_only():
    with pytest.raises(ValueError, match="temperature_schedule is read by schedule='temperature' only, not "
                                         "schedule='linear'"):
        MBAEExploration(make_world(), make_value(), temperature_schedule=TemperatureSchedule())
    with pytest.raises(TypeError, match="schedule must be a TemperatureSchedule, got str"):
        TemperatureGateModule(schedule="log")


def make_gate(**kwargs) -> TemperatureGateModule:
    options = dict(spec=Bounded(-1.0, 1.0, shape=(DIM,)), schedule=TemperatureSchedule(annealing_num_steps=100,
                                                                                       minimum=0.35))
    options.update(kwargs)
    return TemperatureGateModule(**options)


def make_rows(*batch: int, seed: int = 0) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    loc = torch.randn(*batch, DIM, generator=generator)
    scale = torch.full((*batch, DIM), 0.1)
    sample = (loc + scale * torch.randn(*batch, DIM, generator=generator)).clamp(-1.0, 1.0)
    return TensorDict(
        {
            "observation": torch.randn(*batch, DIM, generator=generator),
            "loc": loc,
            "scale": scale,
            "action": sample,
        },
        batch_size=list(batch),
    )


def test_gate_keeps_sample_with_probability_tau_else_projected_mean():
    torch.manual_seed(0)
    gate = make_gate()
    gate.step(10_000)
    assert gate.temperature.item() == pytest.approx(0.35)
    td = make_rows(20_000)
    sample, loc = td["action"].clone(), td["loc"].clone()
    gate(td)
    exploratory = td["exploratory"]
    assert exploratory.shape == (20_000, 1) and exploratory.dtype == torch.bool
    # 20k Bernoulli(0.35) draws: std of the share is 0.0034
    assert exploratory.float().mean().item() == pytest.approx(0.35, abs=0.015)
    rows = exploratory.squeeze(-1)
    assert torch.equal(td["action"][rows], sample[rows])
    assert torch.equal(td["action"][~rows], loc[~rows].clamp(-1.0, 1.0))
    assert gate.last_exploratory_fraction.item() == pytest.approx(exploratory.float().mean().item())


def test_gate_without_bounds_takes_the_mean_as_it_is():
    torch.manual_seed(0)
    gate = TemperatureGateModule(spec=Unbounded(shape=(DIM,)),
                                 schedule=TemperatureSchedule(annealing_num_steps=1, minimum=0.0))
    gate.step(10)
    assert gate.temperature.item() == 0.0
    td = make_rows(50)
    loc = td["loc"].clone()
    gate(td)
    assert not td["exploratory"].any()
    assert torch.equal(td["action"], loc)
    assert loc.abs().max() > 1.0  # so an unwanted projection would show


def test_gate_at_temperature_one_keeps_every_sample():
    gate = make_gate()
    td = make_rows(100)
    sample = td["action"].clone()
    gate(td)
    assert td["exploratory"].all()
    assert torch.equal(td["action"], sample)


@pytest.mark.parametrize(
    "mode", [ExplorationType.DETERMINISTIC, ExplorationType.MODE, ExplorationType.MEAN]
)
def test_gate_outside_random_mode_writes_a_false_mask_only(mode):
    gate = make_gate()
    gate.step(10_000)
    td = make_rows(3, 5)
    action = td["action"].clone()
    with set_exploration_type(mode):
        gate(td)
    assert td["exploratory"].shape == (3, 5, 1)
    assert not td["exploratory"].any()
    assert torch.equal(td["action"], action)


def test_gate_batch_shape_and_state_dict_round_trip():
    torch.manual_seed(1)
    gate = make_gate()
    gate.step(30)
    td = gate(make_rows(3, 5))
    assert td["exploratory"].shape == (3, 5, 1)
    restored = make_gate()
    restored.load_state_dict(gate.state_dict())
    assert restored.frames.item() == 30
    assert restored.temperature.item() == gate.temperature.item()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"annealing_num_steps": 0}, "annealing_num_steps must be a positive int, got 0."),
        ({"round_frames": -1}, "round_frames must be a positive int, got -1."),
        ({"exponent": 0.0}, "exponent must be > 0, got 0.0."),
        ({"minimum": 1.5}, "minimum must be in [0.0, 1.0], got 1.5."),
    ],
)
def test_the_schedule_rejects_bad_options(kwargs, message):
    with pytest.raises(ValueError) as error:
        TemperatureSchedule(**kwargs)
    assert str(error.value) == message


# ---------------------------------------------------------------- MBAE on the exploring rows only

# s' = s + a W^T and V(s) = c . s, so g = dV(s')/da = W^T c whatever s and a are.
WEIGHT = torch.tensor(
    [[1.0, 0.5, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.3], [0.2, 0.0, 0.0, 1.0]]
)
VALUE_DIRECTION = torch.tensor([1.0, -1.0, 0.5, 2.0])
GRADIENT = WEIGHT.T @ VALUE_DIRECTION


class LinearWorld(nn.Module):
    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return observation + action @ WEIGHT.T


class LinearValue(nn.Module):
    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return observation @ VALUE_DIRECTION.unsqueeze(-1)


def make_world() -> TensorDictModule:
    return TensorDictModule(LinearWorld(), in_keys=["observation", "action"], out_keys=["predicted"])


def make_value() -> TensorDictModule:
    return TensorDictModule(LinearValue(), in_keys=["observation"], out_keys=["state_value"])


def make_reference_mbae(**kwargs) -> MBAEExploration:
    options = dict(
        spec=Unbounded(shape=(DIM,)), p=0.25, mask_key="exploratory", start_from="mean",
        schedule="temperature", random_length=True, normalize="std", policy_scale_key="scale",
        temperature_schedule=TemperatureSchedule(annealing_num_steps=100, minimum=0.35),
    )
    options.update(kwargs)
    return MBAEExploration(make_world(), make_value(), **options)


def test_mbae_mask_key_only_chooses_masked_rows_with_probability_p():
    torch.manual_seed(0)
    mbae = make_reference_mbae(p=0.5)
    td = make_rows(20_000)
    mask = torch.arange(20_000).unsqueeze(-1) % 4 == 0
    td["exploratory"] = mask
    action = td["action"].clone()
    mbae(td)
    changed = td["mbae"]
    assert not (changed & ~mask).any()
    assert torch.equal(td["action"][~mask.squeeze(-1)], action[~mask.squeeze(-1)])
    # 5000 masked rows, p = 0.5: std of the share is 0.007
    assert changed[mask].float().mean().item() == pytest.approx(0.5, abs=0.03)


def test_mbae_mask_all_false_changes_nothing():
    mbae = make_reference_mbae(p=1.0)
    td = make_rows(64)
    td["exploratory"] = torch.zeros(64, 1, dtype=torch.bool)
    action = td["action"].clone()
    mbae(td)
    assert not td["mbae"].any()
    assert torch.equal(td["action"], action)


def test_mbae_mask_key_missing_from_the_tensordict_is_a_key_error():
    mbae = make_reference_mbae()
    with pytest.raises(KeyError, match="exploratory"):
        mbae(make_rows(8))


def test_reference_scheme_shares_and_step_formula():
    """TensorDictSequential(gate, MBAE) gives: the mean with prob 1 - τ; of the exploring rows a
    share ω is MBAE's, loc + τ·σ·|N(0,1)|·g/std(g); the rest keep the Gaussian sample."""
    torch.manual_seed(0)
    gate = make_gate(spec=Unbounded(shape=(DIM,)))
    mbae = make_reference_mbae()
    policy = TensorDictSequential(gate, mbae)
    for module in (gate, mbae):
        module.step(10)
    tau = log_temperature(10, 100, exponent=3.0, minimum=0.35)
    assert gate.temperature.item() == pytest.approx(tau) and mbae.action_lr.item() == pytest.approx(tau)

    num_rows = 40_000
    td = make_rows(num_rows)
    sample, loc, scale = td["action"].clone(), td["loc"].clone(), td["scale"].clone()
    policy(td)
    exploratory, by_mbae = td["exploratory"].squeeze(-1), td["mbae"].squeeze(-1)
    gaussian = exploratory & ~by_mbae
    greedy = ~exploratory
    assert not (by_mbae & ~exploratory).any()
    # shares: P(explore) = τ, P(MBAE | explore) = ω = 0.25 (std of each share below 0.005)
    assert exploratory.float().mean().item() == pytest.approx(tau, abs=0.015)
    assert by_mbae[exploratory].float().mean().item() == pytest.approx(0.25, abs=0.015)
    assert torch.equal(td["action"][greedy], loc[greedy])
    assert torch.equal(td["action"][gaussian], sample[gaussian])

    # MBAE rows: (a - loc) = τ·|n|·σ·g/std(g), one |n| per row for every dimension
    unit = GRADIENT / GRADIENT.std(correction=0)
    ratio = (td["action"][by_mbae] - loc[by_mbae]) / (scale[by_mbae] * unit)
    length = ratio[:, 0]
    torch.testing.assert_close(ratio, length.unsqueeze(-1).expand_as(ratio), rtol=1e-4, atol=1e-5)
    assert (length >= 0).all()
    # length / τ is |N(0, 1)|: mean sqrt(2/π) = 0.798, second moment 1 (n ≈ 2600 rows)
    half_normal = length / tau
    assert half_normal.mean().item() == pytest.approx(math.sqrt(2 / math.pi), abs=0.04)
    assert half_normal.pow(2).mean().item() == pytest.approx(1.0, abs=0.08)


def test_reference_scheme_in_a_collector_reaches_the_replay_buffer():
    from torchrl_mbae_envs.particle import ParticleEnv

    torch.manual_seed(0)
    env = ParticleEnv(n_dims=DIM, batch_size=[4], seed=0)
    actor = make_gaussian_actor(DIM, env.action_spec_unbatched, hidden_sizes=(16,), std=0.1)
    gate = TemperatureGateModule(spec=env.action_spec_unbatched,
                                 schedule=TemperatureSchedule(annealing_num_steps=100, minimum=0.35))
    gate.step(1_000)
    mbae = make_reference_mbae(spec=env.action_spec_unbatched, p=0.5)
    collector = Collector(
        env, TensorDictSequential(actor, gate, mbae), frames_per_batch=400, total_frames=800,
        init_random_frames=400, exploration_type=ExplorationType.RANDOM,
    )
    replay = TensorDictReplayBuffer(storage=LazyTensorStorage(1_000), batch_size=256)
    batches = []
    for data in collector:
        batches.append(data.reshape(-1))
        replay.extend(data.reshape(-1))
    collector.shutdown()
    policy_batch = batches[-1]
    assert policy_batch["exploratory"].dtype == torch.bool
    assert 0.2 < policy_batch["exploratory"].float().mean().item() < 0.5
    assert policy_batch["mbae"].any()
    stored = replay[:]
    assert stored["exploratory"].shape == (800, 1) and stored["mbae"].shape == (800, 1)
    assert torch.equal(stored["exploratory"][-400:], policy_batch["exploratory"])
    assert torch.equal(stored["mbae"][-400:], policy_batch["mbae"])
    assert not (stored["mbae"] & ~stored["exploratory"]).any()
    # the greedy rows executed the policy mean
    greedy = ~policy_batch["exploratory"].squeeze(-1)
    torch.testing.assert_close(policy_batch["action"][greedy], policy_batch["loc"][greedy].clamp(-1, 1))


def test_inverse_log_schedule_follows_the_reference_rounds():
    gate = TemperatureGateModule(schedule=TemperatureSchedule("inverse_log", initial=1.25, round_frames=1000,
                                                              minimum=0.35))
    taus = []
    for _ in range(40):
        taus.append(float(gate.temperature))
        gate.step(1000)
    # 1 for rounds 0 and 1 (1.25 / ln 3 > 1), then 1.25 / ln(r + 2), at the floor from round 34
    assert taus[:2] == [1.0, 1.0]
    assert taus[2] == pytest.approx(1.25 / math.log(4))
    assert all(a >= b for a, b in zip(taus, taus[1:]))
    assert taus[33] > 0.35 and taus[34:] == [pytest.approx(0.35)] * 6
    # within a round it does not move
    gate.step(999)
    assert float(gate.temperature) == pytest.approx(0.35)


def test_unknown_schedule_is_one_line():
    with pytest.raises(ValueError, match=r"^kind='cosine': expected one of log, inverse_log$"):
        TemperatureSchedule("cosine")
