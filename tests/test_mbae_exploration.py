"""Tests of MBAEExploration on an analytic world model s' = s + W a and value V(s) = -||s - goal||^2."""
from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import (
    InteractionType,
    NormalParamExtractor,
    TensorDictModule,
    TensorDictSequential,
)
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor

from torchrl_mbae.modules import MBAEExploration, TemperatureSchedule


class LinearWorld(nn.Module):
    """s' = s + a W^T, W = I initially: a parameter so gradient leaks can be seen."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.eye(dim))

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return observation + action @ self.weight.T


class QuadraticValue(nn.Module):
    """V(s) = -||s - goal||^2."""

    def __init__(self, goal: torch.Tensor) -> None:
        super().__init__()
        self.goal = nn.Parameter(goal.clone())

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return -(observation - self.goal).pow(2).sum(-1, keepdim=True)


def make_world(dim: int) -> TensorDictModule:
    return TensorDictModule(
        LinearWorld(dim), in_keys=["observation", "action"], out_keys=["predicted"]
    )


def make_value(goal: torch.Tensor) -> TensorDictModule:
    return TensorDictModule(
        QuadraticValue(goal), in_keys=["observation"], out_keys=["state_value"]
    )


def analytic_gradient(observation, action, goal):
    """dV(s + a)/da for V(s) = -||s - goal||^2."""
    return -2.0 * (observation + action - goal)


GOAL = torch.tensor([1.0, -2.0, 0.5])


def make_mbae(**kwargs) -> MBAEExploration:
    options = dict(p=1.0, normalize="l2", random_length=False, action_lr_init=0.3, spec=Unbounded((3,)))
    options.update(kwargs)
    return MBAEExploration(make_world(3), make_value(GOAL), **options)


def make_data(*batch: int, seed: int = 0) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(*batch, 3, generator=generator),
            "action": torch.randn(*batch, 3, generator=generator) * 0.5,
        },
        batch_size=batch,
    )


def test_exact_rule_l2_direction_and_length():
    torch.manual_seed(0)
    data = make_data(64)
    out = make_mbae()(data.clone())
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    expected = data["action"] + 0.3 * g / g.norm(dim=-1, keepdim=True)
    torch.testing.assert_close(out["action"], expected)
    delta = out["action"] - data["action"]
    cosine = torch.nn.functional.cosine_similarity(delta, g, dim=-1)
    torch.testing.assert_close(cosine, torch.ones(64))
    torch.testing.assert_close(delta.norm(dim=-1), torch.full((64,), 0.3))
    assert out["mbae"].shape == (64, 1) and out["mbae"].dtype == torch.bool
    assert out["mbae"].all()


def test_normalize_none_is_the_raw_gradient():
    data = make_data(16)
    out = make_mbae(normalize="none")(data.clone())
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    torch.testing.assert_close(out["action"], data["action"] + 0.3 * g)


def test_normalize_std_divides_by_population_std():
    data = make_data(16)
    out = make_mbae(normalize="std")(data.clone())
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    std = g.std(dim=-1, correction=0, keepdim=True)
    torch.testing.assert_close(out["action"], data["action"] + 0.3 * g / std)


def test_normalize_std_for_one_dimensional_action_moves_by_lr():
    goal = torch.tensor([2.0])
    mbae = MBAEExploration(
        make_world(1), make_value(goal), p=1.0, normalize="std", random_length=False,
        action_lr_init=0.4, spec=Unbounded((1,)),
    )
    data = TensorDict(
        {"observation": torch.tensor([[0.0], [5.0]]), "action": torch.zeros(2, 1)}, [2]
    )
    out = mbae(data.clone())
    # The value rises towards the goal at 2: up for s = 0, down for s = 5.
    torch.testing.assert_close(out["action"], torch.tensor([[0.4], [-0.4]]))


def test_normalize_std_for_equal_gradient_elements_is_finite():
    mbae = make_mbae(normalize="std", action_lr_init=0.5)
    # s + a - goal = (-1, -1, -1): g = (2, 2, 2) has zero spread.
    data = TensorDict(
        {"observation": (GOAL - 1.0).unsqueeze(0), "action": torch.zeros(1, 3)}, [1]
    )
    out = mbae(data.clone())
    torch.testing.assert_close(out["action"], torch.full((1, 3), 0.5))
    assert mbae.num_nonfinite.item() == 0


@pytest.mark.parametrize("normalize", ["std", "l2", "none"])
def test_zero_gradient_gives_zero_delta_not_nan(normalize):
    mbae = make_mbae(normalize=normalize)
    # At s + a = goal the value is at its maximum: g = 0.
    data = TensorDict(
        {"observation": GOAL.expand(4, 3).clone(), "action": torch.zeros(4, 3)}, [4]
    )
    out = mbae(data.clone())
    torch.testing.assert_close(out["action"], data["action"])
    assert out["mbae"].all()
    assert mbae.num_zero_delta.item() == 4
    assert mbae.num_nonfinite.item() == 0


def test_gradient_independent_of_action_gives_zero_delta():
    # A world model that ignores the action: autograd finds no path to it.
    world = TensorDictModule(
        lambda s, a: s * 2.0, in_keys=["observation", "action"], out_keys=["predicted"]
    )
    mbae = MBAEExploration(world, make_value(GOAL), p=1.0, random_length=False, spec=Unbounded((3,)))
    data = make_data(5)
    out = mbae(data.clone())
    torch.testing.assert_close(out["action"], data["action"])
    assert mbae.num_zero_delta.item() == 5


def test_p_extremes_and_fraction():
    torch.manual_seed(1)
    data = make_data(20_000)
    none = make_mbae(p=0.0)(data.clone())
    assert not none["mbae"].any()
    torch.testing.assert_close(none["action"], data["action"])
    assert make_mbae(p=1.0)(data.clone())["mbae"].all()

    mbae = make_mbae(p=0.25)
    out = mbae(data.clone())
    mask = out["mbae"].squeeze(-1)
    assert abs(mask.float().mean().item() - 0.25) < 0.015
    assert mbae.last_changed_fraction.item() == pytest.approx(mask.float().mean().item())
    # Only the chosen samples changed.
    torch.testing.assert_close(out["action"][~mask], data["action"][~mask])
    assert (out["action"][mask] != data["action"][mask]).any(-1).all()


@pytest.mark.parametrize(
    "mode", [ExplorationType.DETERMINISTIC, ExplorationType.MODE, ExplorationType.MEAN]
)
def test_non_random_modes_pass_actions_through(mode):
    mbae = make_mbae()
    data = make_data(8)
    with set_exploration_type(mode):
        out = mbae(data.clone())
    torch.testing.assert_close(out["action"], data["action"])
    assert out["mbae"].shape == (8, 1) and not out["mbae"].any()


def test_random_mode_explores():
    with set_exploration_type(InteractionType.RANDOM):
        out = make_mbae()(make_data(8))
    assert out["mbae"].all()


def test_statistics_track_last_exploring_call_only():
    mbae = make_mbae(action_lr_init=0.3)
    mbae(make_data(10))
    assert mbae.last_changed_fraction.item() == 1.0
    assert mbae.last_mean_delta_norm.item() == pytest.approx(0.3)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        mbae(make_data(10))
    assert mbae.last_changed_fraction.item() == 1.0
    mbae.p = 0.0
    mbae(make_data(10))
    assert mbae.last_changed_fraction.item() == 0.0
    assert mbae.last_mean_delta_norm.item() == 0.0


def test_bounded_spec_scales_delta_by_half_range():
    low, high = torch.tensor([-1.0, -2.0, 0.0]), torch.tensor([3.0, 0.0, 10.0])
    spec = Bounded(low, high, (3,))
    mbae = make_mbae(spec=spec, action_lr_init=0.01)
    data = make_data(32)
    data["action"] = ((low + high) / 2).expand(32, 3).clone()
    out = mbae(data.clone())
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    expected = data["action"] + 0.01 * g / g.norm(dim=-1, keepdim=True) * (high - low) / 2
    torch.testing.assert_close(out["action"], expected)
    torch.testing.assert_close(
        mbae.action_delta(data["observation"], data["action"]), expected - data["action"]
    )


def test_bounded_spec_projects_into_bounds():
    low, high = torch.tensor([-1.0, -2.0, 0.0]), torch.tensor([3.0, 0.0, 10.0])
    mbae = make_mbae(spec=Bounded(low, high, (3,)), action_lr_init=100.0)
    data = make_data(256)
    out = mbae(data.clone())
    assert (out["action"] >= low).all() and (out["action"] <= high).all()
    # A step this large lands on a bound in every sample.
    on_bound = (out["action"] == low) | (out["action"] == high)
    assert on_bound.any(-1).all()


def test_spec_batched_like_the_env():
    spec = Bounded(-torch.ones(4, 3), torch.ones(4, 3), (4, 3))
    mbae = make_mbae(spec=spec, action_lr_init=100.0, p=0.5)
    torch.manual_seed(2)
    out = mbae(make_data(4))
    assert (out["action"].abs() <= 1).all()


def test_exploring_without_a_spec_raises_and_deterministic_calls_need_none():
    mbae = make_mbae(spec=None)
    message = "MBAEExploration has no action spec: pass spec=env.action_spec_unbatched"
    with pytest.raises(RuntimeError, match=message):
        mbae(make_data(4))
    with pytest.raises(RuntimeError, match=message):
        mbae.action_delta(torch.zeros(2, 3), torch.zeros(2, 3))
    data = make_data(4)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        out = mbae(data.clone())
    torch.testing.assert_close(out["action"], data["action"])


def test_projection_is_the_specs_own_row_by_row():
    # bounds that differ by row: each stepped row ends where Bounded.project puts its unprojected step
    low = -torch.linspace(0.2, 1.0, 6).unsqueeze(-1).expand(6, 3)
    spec = Bounded(low, -low, (6, 3))
    data = make_data(6)
    unprojected = make_mbae(action_lr_init=100.0)(data.clone())["action"]
    out = make_mbae(spec=spec, action_lr_init=100.0)(data.clone())
    torch.testing.assert_close(out["action"], spec.project(unprojected))
    assert (out["action"].abs() <= -low).all()
    assert (out["action"].abs() == -low).any(-1).all()


def test_spec_can_be_set_later_and_is_validated():
    mbae = make_mbae(spec=None, action_lr_init=100.0)
    assert mbae.spec is None
    mbae.spec = Bounded(-1.0, 1.0, (3,))
    assert isinstance(mbae.spec, Composite)
    assert (mbae(make_data(8))["action"].abs() <= 1).all()
    mbae.spec = Composite(action=Unbounded((3,)))
    assert (mbae(make_data(8))["action"].abs() > 1).any()
    with pytest.raises(TypeError, match="continuous action spec"):
        mbae.spec = Categorical(4)
    with pytest.raises(ValueError, match="finite bounds"):
        mbae.spec = Bounded(-float("inf"), 1.0, (3,))
    mbae.spec = Bounded(-torch.ones(5, 3), torch.ones(5, 3), (5, 3))
    with pytest.raises(ValueError, match=r"shape \(5, 3\), which does not broadcast"):
        mbae(make_data(8))


def test_no_gradient_leaks_and_no_graph():
    mbae = make_mbae()
    data = make_data(16)
    out = mbae(data.clone())  # gradients enabled outside
    for parameter in [*mbae.world_model.parameters(), *mbae.value_network.parameters()]:
        assert parameter.grad is None
    assert out["action"].grad_fn is None and not out["action"].requires_grad


def test_actor_graph_is_kept_for_unchanged_samples_only():
    torch.manual_seed(3)
    actor_weight = nn.Parameter(torch.ones(()))
    data = make_data(64)
    data["action"] = data["action"] * actor_weight
    out = make_mbae(p=0.5)(data)
    out["action"].sum().backward()
    # d/dw of sum(a) over the unchanged samples = sum of their base actions.
    mask = out["mbae"].squeeze(-1)
    expected = make_data(64)["action"][~mask].sum()
    torch.testing.assert_close(actor_weight.grad, expected)


def test_runs_under_no_grad():
    data = make_data(16)
    with torch.no_grad():
        out = make_mbae()(data.clone())
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    torch.testing.assert_close(out["action"], data["action"] + 0.3 * g / g.norm(dim=-1, keepdim=True))


def test_world_model_mode_is_left_alone():
    mbae = make_mbae()
    mbae.world_model.train()
    mbae.value_network.eval()
    mbae(make_data(4))
    assert mbae.world_model.training and not mbae.value_network.training


class NaNWhereFirstCoordinatePositive(nn.Module):
    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        value = -observation.pow(2).sum(-1, keepdim=True)
        return torch.where(observation[..., :1] > 0, torch.nan, value)


@pytest.mark.parametrize("bad", ["value", "world_model"])
def test_non_finite_falls_back_and_counts(bad):
    if bad == "value":
        value = TensorDictModule(
            NaNWhereFirstCoordinatePositive(), in_keys=["observation"], out_keys=["v"]
        )
        world = make_world(3)
    else:
        value = make_value(GOAL)
        world = TensorDictModule(
            lambda s, a: torch.where(s[..., :1] > 0, torch.inf, s + a),
            in_keys=["observation", "action"],
            out_keys=["predicted"],
        )
    mbae = MBAEExploration(world, value, p=1.0, random_length=False, spec=Unbounded((3,)))
    data = make_data(32)
    # The value sees the prediction s + a; the world model sees s.
    checked = data["observation"] + data["action"] if bad == "value" else data["observation"]
    bad_rows = checked[:, 0] > 0
    assert 0 < bad_rows.sum() < 32
    out = mbae(data.clone())
    assert out["action"].isfinite().all()
    torch.testing.assert_close(out["action"][bad_rows], data["action"][bad_rows])
    assert (out["action"][~bad_rows] != data["action"][~bad_rows]).any(-1).all()
    torch.testing.assert_close(out["mbae"].squeeze(-1), ~bad_rows)
    assert mbae.num_nonfinite.item() == bad_rows.sum().item()
    mbae(data.clone())
    assert mbae.num_nonfinite.item() == 2 * bad_rows.sum().item()


def test_linear_annealing_and_state_dict_round_trip():
    mbae = make_mbae(action_lr_init=1.0, action_lr_end=0.1, annealing_num_steps=100)
    assert mbae.action_lr.item() == pytest.approx(1.0)
    mbae.step(50)
    assert mbae.action_lr.item() == pytest.approx(0.55)
    mbae.step(1000)
    assert mbae.action_lr.item() == pytest.approx(0.1)
    assert mbae.temperature.item() == 1.0

    original = make_mbae(action_lr_init=1.0, action_lr_end=0.1, annealing_num_steps=100)
    original.step(30)
    original(make_data(4))
    restored = make_mbae(action_lr_init=1.0, action_lr_end=0.1, annealing_num_steps=100)
    restored.load_state_dict(original.state_dict())
    assert restored.frames.item() == 30
    assert restored.action_lr.item() == pytest.approx(0.73)
    assert restored.last_changed_fraction.item() == 1.0
    restored.step(20)
    assert restored.action_lr.item() == pytest.approx(0.55)
    # The restored step size is the one used.
    data = make_data(8)
    delta = restored(data.clone())["action"] - data["action"]
    torch.testing.assert_close(delta.norm(dim=-1), torch.full((8,), 0.55))


def test_temperature_annealing_and_state_dict_round_trip():
    def options():
        return dict(schedule="temperature", action_lr_init=2.0,
                    temperature_schedule=TemperatureSchedule(annealing_num_steps=1000, exponent=4.0, minimum=0.35))

    mbae = make_mbae(**options())
    assert mbae.temperature.item() == 1.0 and mbae.action_lr.item() == 2.0
    mbae.step(100)
    tau = (1 - math.log(1.1)) ** 4
    assert mbae.temperature.item() == pytest.approx(tau)
    assert mbae.action_lr.item() == pytest.approx(2.0 * tau)
    restored = make_mbae(**options())
    restored.load_state_dict(mbae.state_dict())
    assert restored.temperature.item() == pytest.approx(tau)
    assert restored.action_lr.item() == pytest.approx(2.0 * tau)
    # Far beyond K (past the point where 1 - log(1 + k/K) < 0): clamped at tau_min.
    restored.step(10_000)
    assert restored.temperature.item() == pytest.approx(0.35)
    assert restored.action_lr.item() == pytest.approx(0.7)


def test_start_from_mean():
    mbae = make_mbae(start_from="mean")
    assert "loc" in mbae.in_keys
    data = make_data(16)
    data["loc"] = torch.randn(16, 3)
    out = mbae(data.clone())
    g = analytic_gradient(data["observation"], data["loc"], GOAL)
    torch.testing.assert_close(out["action"], data["loc"] + 0.3 * g / g.norm(dim=-1, keepdim=True))


def test_random_length_keeps_direction_and_draws_half_normal_lengths():
    torch.manual_seed(4)
    data = make_data(4000)
    out = make_mbae(random_length=True, action_lr_init=1.0)(data.clone())
    delta = out["action"] - data["action"]
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    cosine = torch.nn.functional.cosine_similarity(delta, g, dim=-1)
    torch.testing.assert_close(cosine, torch.ones(4000))
    lengths = delta.norm(dim=-1)
    # |N(0, 1)| has mean sqrt(2/pi) and second moment 1.
    assert lengths.mean().item() == pytest.approx(math.sqrt(2 / math.pi), abs=0.03)
    assert lengths.pow(2).mean().item() == pytest.approx(1.0, abs=0.06)


class NoisyGainWorld(nn.Module):
    """s' = s + a (1 + eps), eps ~ N(0, 1) per element; counts the rows it sees."""

    rows_seen = 0

    def forward(self, observation, action):
        self.rows_seen += observation.shape[0]
        return observation + action * (1 + torch.randn_like(action))


def test_num_samples_averages_the_gradient():
    # With u = 1 + eps ~ N(1, 1): g = -2u(s + a u - goal), E[g] = -2((s - goal) + 2a).
    observation = (GOAL + 1.0).unsqueeze(0)
    action = torch.full((1, 3), 0.5)
    data = TensorDict({"observation": observation, "action": action}, [1])
    expected = -2.0 * ((observation - GOAL) + 2 * action)  # = -4 everywhere

    def delta(num_samples):
        world = NoisyGainWorld()
        mbae = MBAEExploration(
            TensorDictModule(world, in_keys=["observation", "action"], out_keys=["p"]),
            make_value(GOAL), p=1.0, normalize="none", random_length=False,
            action_lr_init=1.0, num_samples=num_samples, spec=Unbounded((3,)),
        )
        out = mbae(data.clone())
        return out["action"] - action, world.rows_seen

    torch.manual_seed(5)
    averaged, rows = delta(4000)
    assert rows == 4000
    torch.testing.assert_close(averaged, expected, atol=0.3, rtol=0)
    singles = torch.stack([delta(1)[0] for _ in range(20)])
    assert (singles - expected).abs().max() > 1.0  # a single draw is far noisier


class LinearReward(nn.Module):
    def __init__(self, weight: torch.Tensor) -> None:
        super().__init__()
        self.weight = nn.Parameter(weight)

    def forward(self, observation, action):
        return (action * self.weight).sum(-1, keepdim=True) + observation.sum(-1, keepdim=True)


def test_reward_model_mixes_gradients():
    weight = torch.tensor([3.0, -1.0, 2.0])
    reward = TensorDictModule(
        LinearReward(weight), in_keys=["observation", "action"], out_keys=["r"]
    )
    mbae = make_mbae(normalize="none", reward_model=reward, gamma=0.7, action_lr_init=1.0)
    data = make_data(8)
    out = mbae(data.clone())
    g = 0.3 * weight + 0.7 * analytic_gradient(data["observation"], data["action"], GOAL)
    torch.testing.assert_close(out["action"], data["action"] + g)
    assert reward.module.weight.grad is None


@pytest.mark.parametrize("batch", [(), (7,), (3, 5)])
def test_batch_shapes(batch):
    data = make_data(*batch)
    out = make_mbae()(data.clone())
    assert out["action"].shape == (*batch, 3)
    assert out["mbae"].shape == (*batch, 1) and out["mbae"].all()
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    torch.testing.assert_close(out["action"], data["action"] + 0.3 * g / g.norm(dim=-1, keepdim=True))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"p": 1.5}, "p must be in"),
        ({"normalize": "batch"}, "normalize must be one of"),
        ({"start_from": "mode"}, "start_from must be one of"),
        ({"schedule": "cosine"}, "schedule must be one of"),
        ({"num_samples": 0}, "num_samples must be a positive int"),
        ({"annealing_num_steps": 0}, "annealing_num_steps must be a positive int"),
        ({"action_lr_init": -1.0}, "action_lr_init must be"),
        ({"gamma": 2.0}, "gamma must be in"),
        ({"temperature_schedule": TemperatureSchedule()}, "temperature_schedule is read by schedule='temperature' only"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_mbae(**kwargs)


class PointEnv(EnvBase):
    """A batch of points in R^3 that move by their (bounded) action."""

    def __init__(self, num_envs: int = 8) -> None:
        super().__init__(batch_size=torch.Size([num_envs]))
        self.observation_spec = Composite(
            observation=Unbounded((num_envs, 3)), shape=(num_envs,)
        )
        self.action_spec = Bounded(-torch.ones(num_envs, 3), torch.ones(num_envs, 3), (num_envs, 3))
        self.reward_spec = Unbounded((num_envs, 1))

    def _reset(self, tensordict):
        return TensorDict(
            {"observation": torch.randn(*self.batch_size, 3)}, batch_size=self.batch_size
        )

    def _step(self, tensordict):
        position = tensordict["observation"] + tensordict["action"]
        done = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return TensorDict(
            {
                "observation": position,
                "reward": -position.norm(dim=-1, keepdim=True),
                "done": done,
                "terminated": done.clone(),
            },
            batch_size=self.batch_size,
        )

    def _set_seed(self, seed):
        torch.manual_seed(seed)


def test_inside_a_collector():
    torch.manual_seed(6)
    env = PointEnv()
    actor_net = nn.Sequential(nn.Linear(3, 6), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(actor_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=torch.distributions.Normal,
        spec=env.action_spec,
    )
    mbae = MBAEExploration(make_world(3), make_value(torch.zeros(3)), p=0.25)
    mbae.spec = env.action_spec_unbatched
    policy = TensorDictSequential(actor, mbae)
    collector = Collector(
        env, policy, frames_per_batch=800, total_frames=800,
        auto_register_policy_transforms=False,
    )
    batches = list(collector)
    collector.shutdown()
    data = batches[0]
    assert data["mbae"].shape == (*data.batch_size, 1) and data["mbae"].dtype == torch.bool
    fraction = data["mbae"].float().mean().item()
    assert abs(fraction - 0.25) < 0.06
    changed = data["mbae"].squeeze(-1)
    assert (data["action"][changed].abs() <= 1).all()
    # The module the collector ran is ours: its statistics moved, and nothing leaked.
    assert mbae.last_changed_fraction.item() > 0
    assert all(p.grad is None for p in policy.parameters())


def test_policy_scale_replaces_the_half_range():
    spec = Bounded(-torch.full((3,), 10.0), torch.full((3,), 10.0), (3,))
    mbae = make_mbae(spec=spec, policy_scale_key="scale", action_lr_init=0.5)
    assert "scale" in mbae.in_keys
    data = make_data(16)
    data["scale"] = torch.rand(16, 3) + 0.1
    out = mbae(data.clone())
    g = analytic_gradient(data["observation"], data["action"], GOAL)
    expected = data["action"] + 0.5 * g / g.norm(dim=-1, keepdim=True) * data["scale"]
    torch.testing.assert_close(out["action"], expected)
    # The public method gives the same step for the same inputs.
    torch.testing.assert_close(
        mbae.action_delta(data["observation"], data["action"], policy_scale=data["scale"]),
        expected - data["action"],
    )


def test_max_step_clips_each_component_of_the_step_in_units_of_the_policy_std():
    spec = Bounded(-torch.full((3,), 10.0), torch.full((3,), 10.0), (3,))
    options = dict(spec=spec, policy_scale_key="scale", action_lr_init=2.0)
    data = make_data(64)
    data["scale"] = torch.rand(64, 3) + 0.1
    free = make_mbae(**options)(data.clone())["action"] - data["action"]
    bounded = make_mbae(**options, max_step=0.5)(data.clone())["action"] - data["action"]
    # the unbounded step goes past the region somewhere; the bounded one is the same step, clipped to it
    assert ((free / data["scale"]).abs() > 0.5 + 1e-4).any()
    limit = 0.5 * data["scale"]
    torch.testing.assert_close(bounded, torch.maximum(torch.minimum(free, limit), -limit))
    # the direction within the region is kept: a component of the clipped step never changes sign
    assert (bounded * free >= 0).all()
    with pytest.raises(ValueError, match="max_step must be > 0, got 0"):
        make_mbae(**options, max_step=0)


def test_the_spec_comes_first_as_for_torchrl_s_exploration_modules():
    spec, world, value = Unbounded(shape=(2,)), make_world(2), make_value(torch.zeros(2))
    options = dict(p=1.0, normalize="l2", random_length=False)
    data = TensorDict({"observation": torch.tensor([[3.0, 4.0]]), "action": torch.zeros(1, 2)}, [1])
    results = []
    for mbae in (MBAEExploration(spec, world, value, **options), MBAEExploration(world, value, spec=spec, **options),
                 MBAEExploration(spec=spec, world_model=world, value_network=value, **options)):
        assert isinstance(mbae.spec, Composite) and mbae.world_model is world and mbae.value_network is value
        with torch.no_grad():
            results.append(mbae(data.clone())["action"])
    assert all(torch.equal(results[0], result) for result in results)


@pytest.mark.parametrize("arguments, keywords, message", [
    ((Unbounded(shape=(2,)),), {"spec": Unbounded(shape=(2,))}, "got the spec twice"),
    ((), {}, "needs world_model and value_network: MBAEExploration\\(spec, world_model, value_network\\)"),
    (("world",), {"value_network": "value"}, "world_model must be a TensorDictModuleBase, got str"),
])
def test_mbae_s_arguments_are_one_line(arguments, keywords, message):
    with pytest.raises(TypeError, match=message):
        MBAEExploration(*arguments, **keywords)
