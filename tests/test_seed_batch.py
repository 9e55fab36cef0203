"""Seeds batched in one agent: each batched step equals the seeds' separate steps, and no value crosses seeds."""
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.env import make_env
from torchrl_mbae.pipeline.seed_batch import SeedBatch, SeedBatchedPolicy, clip_grad_norm_per_seed

NUM_SEEDS = 3
# the reference preset (a GAN world model with dropout, a reward model, DYNA, the gate, a hard target update),
# and an MSE world model without dropout under the schema's soft target update
CONFIGS = {
    # no dropout: under vmap it draws its masks with rand_like, not with nn.Dropout's bernoulli_ (see
    # test_dropout_under_vmap_drops_each_seeds_own_features)
    "reference": ["preset=particle10d_reference", "optim.grad_clip=1.0", "world_model.dropout=0"],
    "mse": ["preset=none", "world_model=mse", "world_model.dropout=0", "dyna.every=1", "mbae.use_reward_model=true",
            "optim.grad_clip=0.5"],
    # the remedies for the critic's optimism: per-row-type actor weights, a second critic, MBAE's trust region
    "remedies": ["preset=particle10d_reference", "world_model.dropout=0", "algo.balance_row_groups=true",
                 "algo.decoupled_scoring=true", "mbae.max_step=1.0"],
    # TorchRL's TD3Loss (its twin critics vmapped inside the seeds' vmap, its target-policy noise) with MBAE's
    # models, at small sizes
    "td3": ["algo=td3", "preset=none", "world_model=mse", "world_model.dropout=0", "network.actor_hidden=[32]",
            "network.value_hidden=[32]", "optim.grad_clip=1.0"],
    # TorchRL's SACLoss: the tanh-squashed Gaussian's reparameterised samples, the learned temperature
    "sac": ["algo=sac", "preset=none", "world_model=mse", "world_model.dropout=0", "network.actor_hidden=[32]",
            "network.value_hidden=[32]"],
}


def _agents(overrides: list[str]) -> list:
    cfg = compose_config(["env.obs_norm=false", *overrides])
    env = make_env(cfg.env, num_envs=2, seed=0)
    agents = []
    for seed in range(NUM_SEEDS):
        torch.manual_seed(seed)
        agents.append(make_agent(cfg, env))
    return agents


def _batch(seed: int, rows: int = 64) -> TensorDict:
    """Transitions of the 10-D particle world's shapes, with the row-type masks CACLA reads."""
    generator = torch.Generator().manual_seed(100 + seed)

    def randn(*shape):
        return torch.randn(*shape, generator=generator)

    return TensorDict({
        "observation": randn(rows, 10), "action": randn(rows, 10).clamp(-1, 1),
        "exploratory": torch.rand(rows, 1, generator=generator) < 0.5,
        "mbae": torch.rand(rows, 1, generator=generator) < 0.2,
        ("next", "observation"): randn(rows, 10), ("next", "reward"): randn(rows, 1),
        ("next", "done"): torch.zeros(rows, 1, dtype=torch.bool),
        ("next", "terminated"): torch.rand(rows, 1, generator=generator) < 0.05,
    }, [rows])


def _tensors(modules) -> TensorDict:
    return TensorDict.from_module(torch.nn.ModuleDict(dict(modules))).detach().clone()


@pytest.mark.parametrize("config", sorted(CONFIGS))
def test_batched_steps_equal_separate_steps(config):
    separate, batched = _agents(CONFIGS[config]), _agents(CONFIGS[config])
    # "same": every seed's random draws (GAN noise, dropout) are those of one unbatched call, so that the
    # separate calls, seeded alike, draw them too
    seeds = SeedBatch([agent.tensor_holders for agent in batched], randomness="same")
    steps = {name: step.batched(seeds) for name, step in batched[0].loss_steps.items()}
    batches = [_batch(seed) for seed in range(NUM_SEEDS)]
    for update in range(3):
        for name, step in steps.items():
            torch.manual_seed(update)
            output = step(torch.stack(batches).clone())
            for seed, agent in enumerate(separate):
                torch.manual_seed(update)
                expected = agent.loss_steps[name](batches[seed].clone())
                for key, value in expected.items():
                    torch.testing.assert_close(output[key][seed], value, rtol=1e-5, atol=1e-5,
                                               msg=f"{name} {key} seed {seed} update {update}")
    stacked = _tensors(batched[0].modules)
    for seed, agent in enumerate(separate):
        own = _tensors(agent.modules)
        for key, value in own.items(True, True):
            torch.testing.assert_close(stacked.get(key)[seed], value, rtol=1e-5, atol=1e-5, msg=f"{key} seed {seed}")


@pytest.mark.parametrize("config", ["reference", "td3", "sac"])
def test_a_seed_is_blind_to_the_others_data(config):
    """Seed 1's data perturbed, seed 0's and seed 2's parameters after every step are exactly as before."""
    results = []
    for scale in (1.0, 100.0):
        agents = _agents(CONFIGS[config])
        seeds = SeedBatch([agent.tensor_holders for agent in agents])
        batches = [_batch(seed) for seed in range(NUM_SEEDS)]
        batches[1] = batches[1].apply(lambda value: value * scale if value.is_floating_point() else value)
        torch.manual_seed(0)
        for name, step in agents[0].loss_steps.items():
            step.batched(seeds)(torch.stack(batches))
        results.append(_tensors(agents[0].modules))
    before, after = results
    changed = [key for key, value in before.items(True, True)
               if value.is_floating_point() and not torch.equal(value[1], after.get(key)[1])]
    assert changed, "the perturbation did not reach seed 1: the test could not fail"
    for key, value in before.items(True, True):
        for seed in (0, 2):
            assert torch.equal(value[seed], after.get(key)[seed]), f"{key} of seed {seed} changed"


def test_the_modules_hold_stacked_tensors_that_state_dict_saves():
    agents = _agents(CONFIGS["reference"])
    own_weights = [agent.modules["actor"].state_dict() for agent in agents]
    SeedBatch([agent.tensor_holders for agent in agents])
    stacked = agents[0].modules["actor"].state_dict()
    for key, value in stacked.items():
        assert value.shape[0] == NUM_SEEDS
        for seed in range(NUM_SEEDS):
            assert torch.equal(value[seed], own_weights[seed][key])
    # shared tensors stay shared: the CACLA loss's critic is the value network the agent holds
    value_weight = agents[0].modules["value"].module[0].weight
    assert agents[0].modules["cacla"].value_network_params["module", "0", "weight"] is value_weight


def test_per_seed_runs_each_seed_on_its_slice():
    agents = _agents(CONFIGS["reference"])
    seeds = SeedBatch([agent.tensor_holders for agent in agents])
    mbae = agents[0].modules["mbae"]
    seeds.per_seed(lambda seed: mbae.step(1000 * (seed + 1)))
    assert mbae.frames.tolist() == [1000, 2000, 3000]


def test_a_stepped_optimizer_is_refused():
    agents = _agents(CONFIGS["mse"])
    step = agents[0].loss_steps["world_model"]
    step(_batch(0))
    seeds = SeedBatch([agent.tensor_holders for agent in agents])
    with pytest.raises(ValueError, match="has stepped already"):
        step.batched(seeds)


def test_seeds_with_other_modules_are_refused():
    with pytest.raises(ValueError, match="seed 1's modules hold other tensors"):
        SeedBatch([{"linear": torch.nn.Linear(2, 1)}, {"linear": torch.nn.Linear(2, 1, bias=False)}])


def test_clip_grad_norm_per_seed_matches_torch_on_each_seed():
    weights = [torch.nn.Parameter(torch.zeros(3, 4, 5)), torch.nn.Parameter(torch.zeros(3, 5))]
    generator = torch.Generator().manual_seed(0)
    for weight, scale in zip(weights, (1.0, 3.0)):
        weight.grad = torch.randn(weight.shape, generator=generator) * scale
    expected = []
    for seed in range(3):
        slices = [torch.nn.Parameter(weight[seed].detach().clone()) for weight in weights]
        for piece, weight in zip(slices, weights):
            piece.grad = weight.grad[seed].clone()
        norm = torch.nn.utils.clip_grad_norm_(slices, 2.0)
        expected.append((norm, [piece.grad for piece in slices]))
    norms = clip_grad_norm_per_seed(weights, 2.0)
    for seed, (norm, grads) in enumerate(expected):
        torch.testing.assert_close(norms[seed], norm)
        for weight, grad in zip(weights, grads):
            torch.testing.assert_close(weight.grad[seed], grad)


def _policy_outputs(agent, observations: TensorDict, policy=None) -> TensorDict:
    with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
        return (policy or agent.policy)(observations.clone())


@pytest.mark.parametrize("seed_rows", [4])
def test_batched_policy_equals_each_seeds_policy(seed_rows):
    """Actor, gate and MBAE: each seed's rows get what that seed's own policy gives them."""
    overrides = [*CONFIGS["mse"], "exploration.gate=temperature", "mbae.gated=true", "mbae.random_length=false",
                 "mbae.p=0.5"]
    separate, batched = _agents(overrides), _agents(overrides)
    for agents in (separate, batched):
        for seed, agent in enumerate(agents):
            # a temperature below 1, and each seed's own, so that both row types occur and differ by seed
            agent.gate.step(100_000 * (seed + 1))
            agent.mbae.step(100_000 * (seed + 1))
    seeds = SeedBatch([agent.tensor_holders for agent in batched], randomness="same")
    policy = SeedBatchedPolicy(batched[0].policy, seeds)
    observations = TensorDict(observation=torch.randn(NUM_SEEDS * seed_rows, 10) * 4, batch_size=[NUM_SEEDS * seed_rows])
    torch.manual_seed(0)
    output = _policy_outputs(batched[0], observations, policy)
    assert output["mbae"].any() and output["exploratory"].any() and not output["exploratory"].all()
    for seed, agent in enumerate(separate):
        torch.manual_seed(0)
        rows = slice(seed * seed_rows, (seed + 1) * seed_rows)
        expected = _policy_outputs(agent, observations[rows])
        for key in ("action", "loc", "exploratory", "mbae"):
            torch.testing.assert_close(output[key][rows], expected[key], rtol=1e-5, atol=1e-5, msg=f"{key} seed {seed}")
    # the statistics MBAE keeps are each seed's own
    statistics = seeds.per_seed(lambda seed: batched[0].mbae.last_mean_delta_norm.item())
    for seed, agent in enumerate(separate):
        assert statistics[seed] == pytest.approx(agent.mbae.last_mean_delta_norm.item(), rel=1e-5, abs=1e-6)


def test_batched_policy_runs_the_reference_preset():
    agents = _agents(CONFIGS["reference"])
    for agent in agents:
        agent.gate.step(200_000)
        agent.mbae.step(200_000)
    seeds = SeedBatch([agent.tensor_holders for agent in agents])
    policy = SeedBatchedPolicy(agents[0].policy, seeds)
    torch.manual_seed(0)
    output = _policy_outputs(agents[0], TensorDict(observation=torch.randn(30, 10) * 4, batch_size=[30]), policy)
    assert output["action"].shape == (30, 10)
    assert output["mbae"].any()
    assert (output["action"].abs() <= 1).all()


def test_dropout_under_vmap_drops_each_seeds_own_features():
    from torchrl_mbae.modules import DenseNetMLP

    seeds = []
    for seed in range(NUM_SEEDS):
        torch.manual_seed(seed)
        seeds.append({"net": DenseNetMLP(4, 2, num_cells=(256,), dropout=0.5)})
    batch = SeedBatch(seeds)
    net = seeds[0]["net"]
    torch.manual_seed(0)
    hidden = batch.vmap(net._dropped)(torch.ones(NUM_SEEDS, 64, 256))
    dropped = (hidden == 0).float().mean(dim=(1, 2))
    assert ((dropped > 0.45) & (dropped < 0.55)).all()
    # each seed its own mask, and the kept features scaled by 1 / (1 - p)
    assert not torch.equal(hidden[0] == 0, hidden[1] == 0)
    assert set(hidden.unique().tolist()) == {0.0, 2.0}


def test_batched_td3_policy_equals_each_seeds_policy():
    """The tanh actor, its clamped Gaussian noise and MBAE on the twin critics: each seed's rows get what that
    seed's own policy gives them."""
    # a fixed step length: under vmap MBAE draws a length for every row, alone only for its chosen rows
    overrides = [*CONFIGS["td3"], "mbae.p=0.5", "mbae.random_length=false"]
    separate, batched = _agents(overrides), _agents(overrides)
    seeds = SeedBatch([agent.tensor_holders for agent in batched], randomness="same")
    policy = SeedBatchedPolicy(batched[0].policy, seeds)
    observations = TensorDict(observation=torch.randn(NUM_SEEDS * 4, 10) * 4, batch_size=[NUM_SEEDS * 4])
    torch.manual_seed(0)
    output = _policy_outputs(batched[0], observations, policy)
    assert output["mbae"].any() and not output["mbae"].all()
    for seed, agent in enumerate(separate):
        torch.manual_seed(0)
        rows = slice(seed * 4, (seed + 1) * 4)
        expected = _policy_outputs(agent, observations[rows])
        for key in ("action", "mbae"):
            torch.testing.assert_close(output[key][rows], expected[key], rtol=1e-5, atol=1e-5, msg=f"{key} seed {seed}")
