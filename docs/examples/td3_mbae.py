"""TD3 + MBAE in a hand-written TorchRL loop: TorchRL's TD3Loss, our MBAEExploration and world model.

Run it from the repository root: ``python docs/examples/td3_mbae.py``. It trains TD3 on the 10-D
particle world, with MBAE after TD3's Gaussian action noise. MBAE climbs V(s') = min_i Q_i(s', π(s'))
of the world model's predicted next state (:class:`~torchrl_mbae.modules.PolicyStateValue`). It
prints the evaluation return before and after, and the fraction of actions MBAE set. A few thousand
frames are far too few for TD3 to improve the return (``python docs/examples/td3_mbae.py``: −314.9
before, −324.3 after the default 3,200 frames); the loop is the point. ``tests/test_docs_examples.py``
runs it too.
"""
import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import ObservationNorm, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, AdditiveGaussianModule, TanhModule
from torchrl.objectives import SoftUpdate, TD3Loss

from torchrl_mbae_envs.particle import ParticleEnv
from torchrl_mbae.modules import (
    DenseNetMLP,
    DeterministicDynamicsModel,
    MBAEExploration,
    PolicyStateValue,
    make_qvalue_network,
)
from torchrl_mbae.objectives import WorldModelLoss


def main(total_frames: int = 3_200, updates_per_batch: int = 80, lr: float = 1e-3) -> dict:
    torch.manual_seed(0)
    env = TransformedEnv(
        ParticleEnv(n_dims=10, batch_size=[16], seed=0),
        # the particle world's observation lies in [-16, 16]^10; scale it to about unit size
        ObservationNorm(loc=0.0, scale=1 / 6.5, in_keys=["observation"]),
    )
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    obs_dim, action_spec = 10, env.action_spec_unbatched
    action_dim = action_spec.shape[-1]

    # TD3's networks, as in TorchRL's sota-implementations/td3 (smaller): a tanh-squashed actor, twin Q
    actor = TensorDictSequential(
        TensorDictModule(MLP(in_features=obs_dim, out_features=action_dim, num_cells=[64, 64]),
                         in_keys=["observation"], out_keys=["param"]),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=action_spec),
    )
    qvalue = make_qvalue_network(obs_dim, action_dim, hidden_sizes=(64, 64))
    td3 = TD3Loss(actor, qvalue, action_spec=action_spec, num_qvalue_nets=2, policy_noise=0.2, noise_clip=0.5)
    # the reference code's discount on the particle world (docs/design.md, "Learning"); TorchRL's sota TD3 uses 0.99
    td3.make_value_estimator(gamma=0.8)
    target_update = SoftUpdate(td3, eps=0.995)
    world_model = DeterministicDynamicsModel(DenseNetMLP(obs_dim + action_dim, obs_dim, num_cells=(64, 64)))
    world_model_loss = WorldModelLoss(world_model)

    # the value MBAE climbs: TD3's actor and the twin Q-networks the loss trains (not qvalue's own weights)
    value = PolicyStateValue(actor, td3.qvalue_network, qvalue_params=td3.qvalue_network_params)
    # steps of 0.1 -> 0.01 half-ranges: the reference's 1 -> 0.1 in units of the 0.1 noise std (docs/learners.md)
    mbae = MBAEExploration(action_spec, world_model, value, p=0.25, action_lr_init=0.1, action_lr_end=0.01,
                           annealing_num_steps=total_frames)
    policy = TensorDictSequential(
        actor, AdditiveGaussianModule(action_spec, sigma_init=1.0, sigma_end=1.0, std=0.1), mbae
    )

    actor_optimizer = torch.optim.Adam(td3.actor_network_params.values(True, True), lr=lr)
    critic_optimizer = torch.optim.Adam(td3.qvalue_network_params.values(True, True), lr=lr)
    world_model_optimizer = torch.optim.Adam(world_model.parameters(), lr=lr)
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(50_000), batch_size=128)
    collector = Collector(env, policy, frames_per_batch=320, total_frames=total_frames, init_random_frames=320,
                          exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)

    def evaluate() -> float:
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            rollout = env.rollout(100, actor, break_when_any_done=False)
        done = rollout["next", "done"].squeeze(-1)
        first_done = (done.long().cumsum(-1) - done.long()) == 0
        return (rollout["next", "reward"].squeeze(-1) * first_done).sum(-1).mean().item()

    before, mbae_fractions, critic_losses = evaluate(), [], []
    for data in collector:
        # collect: MBAE set the actions where data["mbae"] is True (none in the random warm-up batch)
        buffer.extend(data.reshape(-1))
        mbae_fractions.append(data["mbae"].float().mean().item())
        # update: the critic every step, the actor and the targets every second one (TD3's delay)
        for _ in range(updates_per_batch):
            batch = buffer.sample()
            loss_qvalue, _ = td3.value_loss(batch)
            critic_optimizer.zero_grad()
            loss_qvalue.backward()
            critic_optimizer.step()
            critic_losses.append(loss_qvalue.item())
            world_model_optimizer.zero_grad()
            world_model_loss(batch)["loss_world_model"].backward()
            world_model_optimizer.step()
            if len(critic_losses) % 2 == 0:
                loss_actor, _ = td3.actor_loss(batch)
                actor_optimizer.zero_grad()
                loss_actor.backward()
                actor_optimizer.step()
                target_update.step()
        policy[1].step(data.numel())
        mbae.step(data.numel())
    collector.shutdown()
    after, mbae_fraction = evaluate(), sum(mbae_fractions[1:]) / max(len(mbae_fractions) - 1, 1)
    print(f"eval return before {before:.1f}, after {after:.1f}; MBAE set {mbae_fraction:.0%} of the actions")
    return {"before": before, "after": after, "mbae_fraction": mbae_fraction, "critic_losses": critic_losses}


if __name__ == "__main__":
    main()
