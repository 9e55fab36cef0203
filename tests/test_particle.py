"""The N-D particle world: specs, the reward and termination rules, batching and seeding."""
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from torchrl_mbae_envs.particle import ParticleEnv


def place(env: ParticleEnv, position, target):
    """Resets ``env`` to the given position and target (broadcast over its batch)."""
    state = TensorDict(
        position=torch.as_tensor(position, dtype=torch.float32).expand(*env.batch_size, env.n_dims),
        target=torch.as_tensor(target, dtype=torch.float32).expand(*env.batch_size, env.n_dims),
        batch_size=env.batch_size,
    )
    return env.reset(state, set_state=True)


def step(env: ParticleEnv, td: TensorDict, action) -> TensorDict:
    td["action"] = torch.as_tensor(action, dtype=torch.float32).expand(*env.batch_size, env.n_dims)
    return env.step(td)["next"]


def unit(n_dims: int, axis: int = 0, value: float = 1.0) -> list[float]:
    vector = [0.0] * n_dims
    vector[axis] = value
    return vector


@pytest.mark.parametrize("batch_size", [(), (4,), (2, 3)])
def test_specs(batch_size):
    env = ParticleEnv(n_dims=5, batch_size=batch_size, seed=0)
    check_env_specs(env)
    assert env.action_spec.shape == (*batch_size, 5)
    assert (env.action_spec.space.low == -1).all() and (env.action_spec.space.high == 1).all()


def test_default_is_ten_dimensional_with_100_step_episodes():
    env = ParticleEnv(seed=0)
    assert env.n_dims == 10 and env.max_steps == 100
    td = env.rollout(200, break_when_any_done=True)
    # a random walk never reaches the goal, so the episode runs the full 100 steps
    assert td.shape == (100,)
    assert td["next", "truncated"][-1].item() and not td["next", "terminated"].any()


def test_observation_is_target_minus_position_and_action_moves_the_particle():
    env = ParticleEnv(n_dims=3, seed=0)
    td = place(env, [0.0, 1.0, -2.0], [3.0, 3.0, 3.0])
    assert torch.allclose(td["observation"], torch.tensor([3.0, 2.0, 5.0]))
    nxt = step(env, td, [0.5, -0.5, 1.0])
    assert torch.allclose(nxt["position"], torch.tensor([0.5, 0.5, -1.0]))
    assert torch.allclose(nxt["observation"], torch.tensor([2.5, 2.5, 4.0]))
    distance = torch.tensor([2.5, 2.5, 4.0]).norm()
    assert nxt["reward"].item() == pytest.approx(-distance.item() / 16)


def test_goal_bonus_and_termination():
    env = ParticleEnv(n_dims=10, seed=0)
    td = place(env, [0.0] * 10, unit(10, 0, 0.5))
    nxt = step(env, td, unit(10, 0, 0.47))
    # 0.03 from the target: inside the 0.1 goal radius
    assert nxt["terminated"].item() and nxt["done"].item() and not nxt["truncated"].item()
    assert nxt["reward"].item() == pytest.approx(2.0 - 0.03 / 16, abs=1e-5)


def test_near_miss_gets_no_bonus():
    env = ParticleEnv(n_dims=10, seed=0)
    td = place(env, [0.0] * 10, unit(10, 0, 0.5))
    nxt = step(env, td, unit(10, 0, 0.35))
    assert not nxt["done"].item()
    assert nxt["reward"].item() == pytest.approx(-0.15 / 16, abs=1e-5)


def test_move_out_of_bounds_is_refused_with_penalty():
    env = ParticleEnv(n_dims=4, seed=0)
    td = place(env, [7.5, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0])
    nxt = step(env, td, [1.0, 0.0, 0.0, 0.0])
    assert torch.equal(nxt["position"], td["position"])
    assert nxt["reward"].item() == pytest.approx(-7.5 / 16 - 2.0)
    # the boundary itself is inside the box
    nxt = step(env, td, [0.5, 0.0, 0.0, 0.0])
    assert nxt["position"][0].item() == 8.0
    assert nxt["reward"].item() == pytest.approx(-8.0 / 16)


@pytest.mark.parametrize(
    "corner",
    [[4.0, 4.0, 4.0], [-8.0, -8.0, -8.0], [4.0, -4.0, 4.0], [-8.0, 8.0, 8.0]],
    ids=["plus4", "minus8", "mixed4", "mixed8"],
)
def test_move_into_obstacle_is_refused_with_penalty(corner):
    env = ParticleEnv(n_dims=3, seed=0)
    start = [corner[0] - 0.5 * (1 if corner[0] > 0 else -1), *corner[1:]]
    td = place(env, start, [0.0, 0.0, 0.0])
    action = [corner[0] - start[0], 0.0, 0.0]
    nxt = step(env, td, action)
    assert torch.equal(nxt["position"], td["position"])
    distance = torch.tensor(start).norm().item()
    assert nxt["reward"].item() == pytest.approx(-distance / 16 - 2.0, abs=1e-5)
    # without obstacles the same move is accepted
    free = ParticleEnv(n_dims=3, obstacles=False, seed=0)
    nxt = step(free, place(free, start, [0.0, 0.0, 0.0]), action)
    assert torch.allclose(nxt["position"], torch.tensor(corner))
    assert nxt["reward"].item() == pytest.approx(-torch.tensor(corner).norm().item() / 16, abs=1e-5)


def test_near_an_obstacle_but_outside_its_radius_is_free():
    env = ParticleEnv(n_dims=2, seed=0)
    td = place(env, [3.0, 4.0], [0.0, 0.0])
    nxt = step(env, td, [0.85, 0.0])
    assert torch.allclose(nxt["position"], torch.tensor([3.85, 4.0]))


def test_non_finite_action_is_refused():
    env = ParticleEnv(n_dims=2, seed=0)
    td = place(env, [1.0, 1.0], [0.0, 0.0])
    nxt = step(env, td, [float("nan"), 0.0])
    assert torch.equal(nxt["position"], td["position"])
    assert nxt["reward"].item() < -2.0


def test_truncation_after_max_steps():
    env = ParticleEnv(n_dims=2, max_steps=3, seed=0)
    td = place(env, [0.0, 0.0], [5.0, 5.0])
    for expected in (False, False, True):
        nxt = step(env, td, [0.0, 0.0])
        assert nxt["truncated"].item() is expected and not nxt["terminated"].item()
        td = nxt


def test_batch_environments_are_independent():
    batched = ParticleEnv(n_dims=3, batch_size=[3], seed=0)
    positions = torch.tensor([[0.0, 0.0, 0.0], [7.5, 0.0, 0.0], [3.5, 4.0, 4.0]])
    targets = torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    actions = torch.tensor([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    td = batched.reset(TensorDict(position=positions, target=targets, batch_size=[3]), set_state=True)
    td["action"] = actions
    together = batched.step(td)["next"]
    single = ParticleEnv(n_dims=3, seed=0)
    for i in range(3):
        alone = step(single, place(single, positions[i], targets[i]), actions[i])
        for key in ("position", "reward", "terminated", "done"):
            assert torch.equal(together[key][i], alone[key]), key
    # one reaches the goal, one hits the wall, one hits an obstacle
    assert together["terminated"].squeeze(-1).tolist() == [True, False, False]
    assert (together["reward"][1:] < -2).all()


def test_partial_reset_keeps_the_other_environments():
    env = ParticleEnv(n_dims=2, batch_size=[2], seed=0)
    td = env.reset(
        TensorDict(position=torch.tensor([[0.0, 0.0], [1.0, 1.0]]), target=torch.tensor([[0.5, 0.0], [5.0, 5.0]]),
                   batch_size=[2]),
        set_state=True,
    )
    td["action"] = torch.tensor([[0.5, 0.0], [0.5, 0.5]])
    _, td = env.step_and_maybe_reset(td)
    # env 0 reached its goal and restarted; env 1 carries on from where it moved
    assert td["elapsed"].squeeze(-1).tolist() == [0, 1]
    assert torch.allclose(td["position"][1], torch.tensor([1.5, 1.5]))
    assert not torch.allclose(td["target"][0], torch.tensor([0.5, 0.0]))


def test_seeding_reproduces_resets():
    first = ParticleEnv(n_dims=4, batch_size=[5], seed=123).reset()
    again = ParticleEnv(n_dims=4, batch_size=[5], seed=123).reset()
    other = ParticleEnv(n_dims=4, batch_size=[5], seed=124).reset()
    assert torch.equal(first["position"], again["position"]) and torch.equal(first["target"], again["target"])
    assert not torch.equal(first["position"], other["position"])
    env = ParticleEnv(n_dims=4, batch_size=[5], seed=0)
    env.set_seed(123)
    assert torch.equal(env.reset()["position"], first["position"])


def test_resets_start_inside_the_box_and_outside_obstacles():
    env = ParticleEnv(n_dims=1, batch_size=[4000], seed=0)
    td = env.reset()
    for key in ("position", "target"):
        assert (td[key].abs() <= 8).all()
        assert not env.in_obstacle(td[key]).any()
    assert ((td["target"] - td["position"]).norm(dim=-1) >= env.goal_radius).all()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"n_dims": 0}, "n_dims=0"),
        ({"max_steps": 0}, "max_steps=0"),
        ({"goal_radius": -1.0}, "goal_radius=-1.0"),
    ],
)
def test_bad_arguments_name_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ParticleEnv(**kwargs)


def test_placed_state_outside_the_box_is_rejected():
    env = ParticleEnv(n_dims=2, seed=0)
    with pytest.raises(ValueError, match=r"position=\[9.0, 0.0\].*within \[-8.0, 8.0\]"):
        place(env, [9.0, 0.0], [0.0, 0.0])


def test_observe_position_appends_the_position():
    env = ParticleEnv(n_dims=3, observe_position=True, batch_size=[2], seed=0)
    check_env_specs(env)
    td = env.rollout(3)
    assert td["observation"].shape == (2, 3, 6)
    assert torch.equal(td["observation"][..., :3], td["target"] - td["position"])
    assert torch.equal(td["observation"][..., 3:], td["position"])
