"""Components that put MBAE under other learners: V from Q and an actor, PPO's behaviour log-prob,
and action optimisation."""
import re

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torchrl.data import Bounded, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, ProbabilisticActor, TanhModule, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss, SACLoss, TD3Loss

from torchrl_mbae.modules import (
    ActionOptimization,
    BehaviourLogProb,
    MBAEExploration,
    PolicyStateValue,
    make_gaussian_actor,
    make_value_network,
)

OBS_DIM, ACTION_DIM = 4, 3
SPEC = Bounded(-1.0, 1.0, (ACTION_DIM,))


def linear_module(fn, in_keys, out_key):
    return TensorDictModule(fn, in_keys=in_keys, out_keys=[out_key])


def td3_actor_and_loss():
    actor = TensorDictSequential(
        TensorDictModule(MLP(in_features=OBS_DIM, out_features=ACTION_DIM, num_cells=[16]), ["observation"], ["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=SPEC),
    )
    qvalue = ValueOperator(MLP(in_features=OBS_DIM + ACTION_DIM, out_features=1, num_cells=[16]),
                           in_keys=["observation", "action"])
    return actor, TD3Loss(actor, qvalue, action_spec=SPEC)


def test_policy_value_is_the_min_over_the_losses_trained_q_networks():
    torch.manual_seed(0)
    actor, loss = td3_actor_and_loss()
    value = PolicyStateValue(actor, loss.qvalue_network, qvalue_params=loss.qvalue_network_params)
    observation = torch.randn(6, OBS_DIM)
    result = value(TensorDict(observation=observation, batch_size=[6]))
    assert set(result.keys()) == {"observation", "state_value"}
    per_net = []
    for index in range(2):
        with loss.qvalue_network_params[index].to_module(loss.qvalue_network):
            per_net.append(loss.qvalue_network(actor(TensorDict(observation=observation, batch_size=[6])))["state_action_value"])
    per_net = torch.stack(per_net)
    # the loss's two Q-nets differ (TorchRL resamples the copies), and the value is their minimum
    assert not torch.allclose(per_net[0], per_net[1])
    torch.testing.assert_close(result["state_value"], per_net.amin(0))


def test_sac_policy_value_uses_the_policy_mode():
    torch.manual_seed(0)
    actor = ProbabilisticActor(
        TensorDictModule(
            torch.nn.Sequential(MLP(in_features=OBS_DIM, out_features=2 * ACTION_DIM, num_cells=[16]),
                                NormalParamExtractor()),
            ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"], spec=SPEC, distribution_class=TanhNormal,
        distribution_kwargs={"low": SPEC.space.low, "high": SPEC.space.high},
    )
    qvalue = ValueOperator(MLP(in_features=OBS_DIM + ACTION_DIM, out_features=1, num_cells=[16]),
                           in_keys=["observation", "action"])
    loss = SACLoss(actor, qvalue, action_spec=SPEC)
    value = PolicyStateValue(actor, loss.qvalue_network, qvalue_params=loss.qvalue_network_params)
    td = TensorDict(observation=torch.randn(5, OBS_DIM), batch_size=[5])
    # under the collector's RANDOM exploration the actor would sample; the value uses its mode
    with set_exploration_type(ExplorationType.RANDOM):
        first, second = value(td.clone())["state_value"], value(td.clone())["state_value"]
    torch.testing.assert_close(first, second)


def test_mbae_climbs_q_of_the_policy_through_the_world_model():
    # Q(s, a) = c·s + d·a and π(s) = W s make V(s) = (c + Wᵀd)·s; with s' = s + a the MBAE step is
    # exactly action_lr · (c + Wᵀd) for normalize="none", so the gradient passes the actor and Q alike
    c, d = torch.tensor([1.0, -2.0, 0.5]), torch.tensor([0.3, 0.2, -1.0])
    weight = torch.tensor([[0.5, 0.0, 1.0], [0.0, -1.0, 0.0], [2.0, 0.0, 0.0]])
    actor = linear_module(lambda s: s @ weight.T, ["observation"], "action")
    qvalue = linear_module(lambda s, a: (s @ c + a @ d).unsqueeze(-1), ["observation", "action"], "state_action_value")
    world_model = linear_module(lambda s, a: s + a, ["observation", "action"], "predicted_next_observation")
    mbae = MBAEExploration(world_model, PolicyStateValue(actor, qvalue), spec=Unbounded(shape=(3,)), p=1.0,
                           normalize="none", random_length=False, action_lr_init=0.5)
    td = TensorDict({"observation": torch.randn(4, 3), "action": torch.zeros(4, 3)}, [4])
    with torch.no_grad():
        td = mbae(td)
    assert td["mbae"].all()
    torch.testing.assert_close(td["action"], (0.5 * (c + weight.T @ d)).expand(4, 3))


def test_policy_value_rejects_unstacked_params():
    actor, loss = td3_actor_and_loss()
    with pytest.raises(ValueError, match=re.escape("got batch_size=[]")):
        PolicyStateValue(actor, loss.qvalue_network, qvalue_params=loss.qvalue_network_params[0])


def ppo_batch(with_behaviour_log_prob: bool) -> tuple[TensorDict, ProbabilisticActor, ClipPPOLoss]:
    torch.manual_seed(0)
    actor = make_gaussian_actor(OBS_DIM, SPEC, std=0.3, return_log_prob=True)
    value = make_value_network(OBS_DIM)
    world_model = linear_module(lambda s, a: s + a.sum(-1, keepdim=True), ["observation", "action"], "next_pred")
    mbae = MBAEExploration(world_model, value, spec=SPEC, p=0.5, policy_scale_key="scale")
    modules = [actor, mbae] + ([BehaviourLogProb(actor)] if with_behaviour_log_prob else [])
    policy = TensorDictSequential(*modules)
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        batch = policy(TensorDict(observation=torch.randn(64, OBS_DIM), batch_size=[64]))
    batch["advantage"] = torch.randn(64, 1)
    batch["value_target"] = torch.randn(64, 1)
    return batch, actor, ClipPPOLoss(actor, value)


def test_behaviour_log_prob_is_that_of_the_action_taken():
    batch, actor, loss = ppo_batch(with_behaviour_log_prob=True)
    assert 0 < batch["mbae"].float().mean() < 1
    expected = actor.get_dist(batch.clone()).log_prob(batch["action"])
    torch.testing.assert_close(batch["action_log_prob"], expected, rtol=0, atol=0)
    assert not batch["action_log_prob"].requires_grad
    # at the collection parameters every PPO ratio is exactly 1
    result = loss(batch)
    assert result["max_ratio"].item() == 1.0 and result["mean_ratio"].item() == 1.0
    assert result["kl_approx"].item() == 0.0


def test_without_the_recomputation_the_ppo_ratio_is_wrong_where_mbae_acted():
    batch, actor, loss = ppo_batch(with_behaviour_log_prob=False)
    changed = batch["mbae"].squeeze(-1)
    taken = actor.get_dist(batch.clone()).log_prob(batch["action"])
    assert not torch.isclose(batch["action_log_prob"][changed], taken[changed]).any()
    # the actor's own log-prob is that of its sample before the spec clipped it to the bounds: it is
    # right only where MBAE did not act and the sample was inside the bounds
    inside = batch["action"].abs().lt(1.0).all(-1)
    assert (~changed & ~inside).any()
    torch.testing.assert_close(batch["action_log_prob"][~changed & inside], taken[~changed & inside])
    assert not torch.isclose(batch["action_log_prob"][~changed & ~inside], taken[~changed & ~inside]).any()
    assert loss(batch)["max_ratio"].item() != 1.0


def test_behaviour_log_prob_needs_a_probabilistic_actor():
    with pytest.raises(TypeError, match="needs a probabilistic actor \\(with get_dist\\), got TensorDictModule"):
        BehaviourLogProb(linear_module(lambda s: s, ["observation"], "action"))


def quadratic_problem(matrix: torch.Tensor, target: torch.Tensor, **mbae_kwargs) -> MBAEExploration:
    """V(s) = -||s - target||², s' = s + matrix · a; the action unbounded unless a ``spec`` is given."""
    mbae_kwargs.setdefault("spec", Unbounded(shape=(matrix.shape[1],)))
    world_model = linear_module(lambda s, a: s + a @ matrix.T, ["observation", "action"], "next_pred")
    value = linear_module(lambda s: -(s - target).pow(2).sum(-1, keepdim=True), ["observation"], "state_value")
    return MBAEExploration(world_model, value, random_length=False, **mbae_kwargs)


def test_action_optimization_converges_to_the_optimum_of_a_quadratic_value():
    matrix = torch.tensor([[1.0, 0.5], [0.0, 1.0]])
    target, state = torch.tensor([1.0, -2.0]), torch.tensor([[0.5, 0.5], [-1.0, 2.0]])
    # gradient ascent with step 0.2 contracts by at most 1 - 0.4·λ_min(MᵀM) ≈ 0.76 per iteration
    optimize = ActionOptimization(quadratic_problem(matrix, target, normalize="none", action_lr_init=0.2),
                                  num_iterations=80)
    td = optimize(TensorDict({"observation": state, "action": torch.zeros(2, 2)}, [2]))
    optimum = torch.linalg.solve(matrix, (target - state).T).T
    torch.testing.assert_close(td["action"], optimum, atol=1e-5, rtol=0)


def test_action_optimization_stays_in_the_bounds_and_near_the_optimum_with_fixed_length_steps():
    matrix, target = torch.eye(2), torch.tensor([0.3, 5.0])
    state = torch.zeros(1, 2)
    spec = Bounded(-1.0, 1.0, (2,))
    constrained = ActionOptimization(quadratic_problem(matrix, target, normalize="none", action_lr_init=0.25,
                                                       spec=spec), num_iterations=60)
    td = constrained(TensorDict({"observation": state, "action": torch.zeros(1, 2)}, [1]))
    # the box-constrained optimum of a separable quadratic is the clipped unconstrained one
    torch.testing.assert_close(td["action"], torch.tensor([[0.3, 1.0]]), atol=1e-5, rtol=0)
    unit_steps = ActionOptimization(quadratic_problem(matrix, torch.tensor([0.3, 0.8]), normalize="l2",
                                                      action_lr_init=0.05), num_iterations=40)
    td = unit_steps(TensorDict({"observation": state, "action": torch.zeros(1, 2)}, [1]))
    assert (td["action"] - torch.tensor([[0.3, 0.8]])).norm() <= 0.05


def test_action_optimization_rejects_a_bad_iteration_count():
    mbae = quadratic_problem(torch.eye(2), torch.zeros(2))
    with pytest.raises(ValueError, match=re.escape("num_iterations must be a positive int, got 0.")):
        ActionOptimization(mbae, num_iterations=0)


def test_td_lambda_advantage_is_gae_on_collected_trajectories():
    # on-policy CACLA uses CACLALoss's TDLambda estimator (with delay_value=False) as its GAE:
    # on a collector's [envs, time] batch (s'_t = s_{t+1} within an episode) the two are one number
    from torchrl.objectives.value import GAE, TDLambdaEstimator

    torch.manual_seed(0)
    value = make_value_network(3, hidden_sizes=(8,))
    states = torch.randn(2, 9, 3)
    next_states = states[:, 1:].clone()
    done = torch.zeros(2, 8, 1, dtype=torch.bool)
    done[0, 3] = True  # env 0 terminates at t = 3 and restarts from a fresh state at t = 4
    next_states[0, 3] = torch.randn(3)
    terminated = done.clone()
    done[1, -1] = True  # env 1 is truncated at the end of the batch
    batch = TensorDict({"observation": states[:, :-1], ("next", "observation"): next_states,
                        ("next", "reward"): torch.randn(2, 8, 1), ("next", "done"): done,
                        ("next", "terminated"): terminated}, [2, 8])
    gae = GAE(gamma=0.9, lmbda=0.95, value_network=value)(batch.clone())
    td_lambda = TDLambdaEstimator(gamma=0.9, lmbda=0.95, value_network=value)(batch.clone())
    torch.testing.assert_close(td_lambda["advantage"], gae["advantage"])


def test_the_pipeline_s_adam_steps_the_same_numbers_as_torch_s_default_adam():
    from torchrl_mbae.pipeline.builders.common import make_adam

    def trained(make_optimizer):
        torch.manual_seed(0)
        actor, value = torch.nn.Linear(4, 3), torch.nn.Linear(4, 1)
        optimizer = make_optimizer(actor, value)
        inputs = torch.randn(32, 4)
        for _ in range(20):
            optimizer.zero_grad(set_to_none=True)
            (actor(inputs).pow(2).mean() + value(inputs).pow(2).mean()).backward()
            optimizer.step()
        return [*actor.parameters(), *value.parameters()]

    ours = trained(lambda actor, value: make_adam([(actor, 1e-2), (value, 1e-3)]))
    default = trained(lambda actor, value: torch.optim.Adam(
        [{"params": actor.parameters(), "lr": 1e-2}, {"params": value.parameters(), "lr": 1e-3}]))
    assert all(torch.equal(a, b) for a, b in zip(ours, default))
    assert not torch.equal(ours[0], trained(lambda actor, value: torch.optim.SGD(actor.parameters(), lr=1e-2))[0])
