"""MBAE in a hand-written TorchRL pipeline: no Hydra, no train.py, just the components.

Run it from the repository root: ``python docs/examples/custom_pipeline.py``. It trains CACLA with
MBAE exploration on the 10-D particle world for a few thousand frames and prints the evaluation
return before and after. ``tests/test_docs_examples.py`` runs it too.
"""
import torch
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs import ObservationNorm, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SoftUpdate

from torchrl_mbae_envs.particle import ParticleEnv
from torchrl_mbae.modules import (
    DenseNetMLP,
    DeterministicDynamicsModel,
    MBAEExploration,
    make_gaussian_actor,
    make_value_network,
)
from torchrl_mbae.objectives import CACLALoss, WorldModelLoss


def main(total_frames: int = 3_200) -> tuple[float, float]:
    torch.manual_seed(0)
    env = TransformedEnv(
        ParticleEnv(n_dims=10, batch_size=[16], seed=0),
        # the particle world's observation lies in [-16, 16]^10; scale it to about unit size
        ObservationNorm(loc=0.0, scale=1 / 6.5, in_keys=["observation"]),
    )
    env.append_transform(StepCounter())
    env.append_transform(RewardSum())
    obs_dim, action_spec = 10, env.action_spec_unbatched

    actor = make_gaussian_actor(obs_dim, action_spec, std=0.2)
    value = make_value_network(obs_dim)
    world_model = DeterministicDynamicsModel(DenseNetMLP(obs_dim + 10, obs_dim, num_cells=(64, 64)))
    # the exploration module: actor first, then MBAE nudges a quarter of the sampled actions
    mbae = MBAEExploration(action_spec, world_model, value, p=0.25, annealing_num_steps=total_frames,
                           policy_scale_key="scale")
    policy = TensorDictSequential(actor, mbae)

    cacla = CACLALoss(actor, value)
    cacla.make_value_estimator(gamma=0.95)
    target_update = SoftUpdate(cacla, tau=0.01)
    world_model_loss = WorldModelLoss(world_model)
    optimizer = torch.optim.Adam(
        [
            {"params": actor.parameters(), "lr": 1e-3},
            {"params": value.parameters(), "lr": 1e-3},
            {"params": world_model.parameters(), "lr": 1e-3},
        ]
    )
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(50_000), batch_size=128)
    collector = Collector(env, policy, frames_per_batch=320, total_frames=total_frames,
                          exploration_type=ExplorationType.RANDOM, auto_register_policy_transforms=False)

    def evaluate() -> float:
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            rollout = env.rollout(100, actor, break_when_any_done=False)
        done = rollout["next", "done"].squeeze(-1)
        first_done = (done.long().cumsum(-1) - done.long()) == 0
        return (rollout["next", "reward"].squeeze(-1) * first_done).sum(-1).mean().item()

    before = evaluate()
    for data in collector:
        buffer.extend(data.reshape(-1))
        for _ in range(20):
            batch = buffer.sample()
            losses = cacla(batch)
            loss = losses["loss_actor"] + losses["loss_value"] + world_model_loss(batch)["loss_world_model"]
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            target_update.step()
        mbae.step(data.numel())
    collector.shutdown()
    after = evaluate()
    print(f"eval return before {before:.1f}, after {after:.1f}; MBAE step size now {mbae.action_lr.item():.2f}")
    return before, after


if __name__ == "__main__":
    main()
