"""Building the data collector: one process, several processes (in step or asynchronous), or Ray actors.

Every kind is one of TorchRL's collectors; :func:`make_collector` only chooses it and sets it up
so that the workers run the trainer's policy:

=============== ======================================= ==============================================
``kind``        TorchRL collector                       a yielded batch
=============== ======================================= ==============================================
``single``      :class:`~torchrl.collectors.Collector`  ``frames_per_batch`` frames from the one env,
                                                        stepped in the trainer's process
``multi_sync``  :class:`~torchrl.collectors.            ``frames_per_batch`` frames, an equal share
                MultiSyncCollector`                     from each of ``num_workers`` processes
``multi_async`` :class:`~torchrl.collectors.            ``frames_per_batch`` frames from whichever of
                MultiAsyncCollector`                    ``num_workers`` processes is ready first
``ray``         :class:`~torchrl.collectors.            as ``multi_async``, from ``num_workers`` Ray
                distributed.RayCollector`               actors (needs ``pip install -e '.[ray]'``)
=============== ======================================= ==============================================

**What reaches the workers.** The workers of ``multi_sync`` and ``multi_async`` get a copy of the
policy and, on each :meth:`~torchrl.collectors.BaseCollector.update_policy_weights_`, TorchRL's
:class:`~torchrl.weight_update.SharedMemWeightSyncScheme` in its ``atomic`` mode copies
``TensorDict.from_module(policy)`` into them: every parameter *and buffer* of the policy, so with
MBAE also the world model, the value network, the reward model and MBAE's annealing buffers
(``frames``, ``action_lr``, ``temperature``). A worker applies the copy between two policy calls,
so one action never mixes two versions, and ``update_policy_weights_`` returns once every worker
has it. Ray's :class:`~torchrl.weight_update.RayWeightSyncScheme` sends the same TensorDict.
``single`` runs the trainer's policy object itself. What the policy only *holds* without
registering it (a module kept in ``__dict__``) is not part of ``from_module`` and is never synced.

**The bounded lag.** The trainer calls ``update_policy_weights_`` once after the updates of each
batch (and ``policy.step(frames)``, MBAE's annealing, before it, with the frames of the batch from
whichever worker they came). A policy call on a worker therefore uses the weights of the latest
completed update round: with ``single`` and ``multi_sync`` a whole batch is collected with the
weights after the previous batch's updates (the lag is one batch, as in a single process); with
``multi_async`` and ``ray`` a batch in flight switches to the new weights between two steps, so each
frame lags by at most one update round, and the annealing by at most the frames collected since
the last round. The workers never call ``step()`` themselves: the annealing counters are the
trainer's, counted once per collected frame, and travel with the weights.

**Determinism.** ``single`` is bit-for-bit reproducible for a given seed. The multi-worker kinds
give each worker env its own seed (``seed``, then the following ones, through
:meth:`~torchrl.collectors.BaseCollector.set_seed`), but the order in which asynchronous workers
deliver, the point in a batch at which new weights arrive and the workers' own random streams
(policy sampling, MBAE's draws) depend on scheduling: their runs are statistically equivalent,
not identical.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import BaseCollector, Collector, MultiAsyncCollector, MultiSyncCollector
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType
from torchrl.weight_update import SharedMemWeightSyncScheme

from torchrl_mbae.choices import COLLECTOR_KINDS
from torchrl_mbae.pipeline.checkpoint import tensordict_from_state, tensordict_state
from torchrl_mbae.pipeline.config.preflight import ray_available
from torchrl_mbae.pipeline.seed_batch import SeedBatchedPolicy

__all__ = ["collector_env_state", "load_collector_env_state", "make_collector"]


def make_collector(
    create_env_fn: EnvBase | Callable[[], EnvBase],
    policy: TensorDictModuleBase,
    *,
    kind: str = "single",
    num_workers: int = 1,
    frames_per_batch: int,
    total_frames: int = -1,
    init_random_frames: int = 0,
    exploration_type: ExplorationType = ExplorationType.RANDOM,
    device: str | torch.device = "cpu",
    seed: int | None = None,
    ray_init_config: dict[str, Any] | None = None,
) -> BaseCollector:
    """The TorchRL collector of ``kind`` running ``policy`` in the envs ``create_env_fn`` makes.

    Args:
        create_env_fn: the env (``single`` only) or a picklable function that makes one; each
            worker calls it once.
        policy: what the collector runs; the workers get copies, synced by
            ``collector.update_policy_weights_()`` (see the module docstring).

    Keyword Args:
        kind: one of :data:`torchrl_mbae.choices.COLLECTOR_KINDS`.
        num_workers: processes (or Ray actors) stepping envs; 1 for ``single``.
        frames_per_batch: frames in each yielded batch, whatever the kind (``multi_sync`` takes
            ``frames_per_batch / num_workers`` from each worker, so it must divide).
        total_frames: frames after which the iteration stops (-1: never).
        init_random_frames: frames collected with random actions before the policy runs.
        exploration_type: the interaction type the policy runs under.
        device: where the policy runs and the batches are stored.
        seed: seeds the workers' envs (worker ``i`` gets the ``i``-th seed of the chain
            :meth:`~torchrl.envs.EnvBase.set_seed` returns); ``None`` leaves them as made.
        ray_init_config: keyword arguments of ``ray.init`` (``ray`` only), used when Ray is not
            initialised yet; default: join the cluster that ``RAY_ADDRESS`` names, else start a
            local instance with ``num_workers`` CPUs.

    Examples:
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env = ParticleEnv(n_dims=2, batch_size=[4], seed=0)
        >>> collector = make_collector(env, RandomPolicy(env.action_spec), frames_per_batch=32, total_frames=64)
        >>> [batch.numel() for batch in collector]
        [32, 32]
        >>> collector.shutdown()
    """
    if kind not in COLLECTOR_KINDS:
        raise ValueError(f"collector kind {kind!r} is not one of {', '.join(COLLECTOR_KINDS)}")
    if not isinstance(num_workers, int) or num_workers < 1:
        raise ValueError(f"num_workers={num_workers!r} must be an integer >= 1")
    if kind == "single" and num_workers != 1:
        raise ValueError(f"num_workers={num_workers} needs a multi-worker kind; kind='single' steps one env")
    if kind != "single" and isinstance(create_env_fn, EnvBase):
        raise TypeError(f"kind={kind!r} makes an env in each worker: give a function that makes one, not an env")
    if kind == "multi_sync" and frames_per_batch % num_workers:
        raise ValueError(f"frames_per_batch={frames_per_batch} must be a multiple of num_workers={num_workers} "
                         "with kind='multi_sync' (each worker collects an equal share)")
    common = {
        "frames_per_batch": frames_per_batch,
        "total_frames": total_frames,
        "init_random_frames": init_random_frames,
        "exploration_type": exploration_type,
        "device": device,
    }
    if kind == "single":
        # the pipeline builds every transform the policy needs itself; a seed batch's policy, whose tensors its
        # batch holds, has no tensor to find the device of, which the collector trusts anyway after a warning
        trust = {"trust_policy": True} if isinstance(policy, SeedBatchedPolicy) else {}
        collector = Collector(create_env_fn, policy, auto_register_policy_transforms=False, **trust, **common)
    elif kind == "ray":
        collector = _make_ray_collector(create_env_fn, policy, num_workers=num_workers,
                                        ray_init_config=ray_init_config, common=common)
    else:
        collector_class = MultiSyncCollector if kind == "multi_sync" else MultiAsyncCollector
        collector = collector_class(
            [create_env_fn] * num_workers,
            policy,
            # a private copy per worker, replaced between two policy calls on update_policy_weights_()
            weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)},
            # left alone, TorchRL lowers the trainer's own thread count by the number of workers
            num_threads=torch.get_num_threads(),
            auto_register_policy_transforms=False,
            **common,
        )
    if seed is not None:
        collector.set_seed(seed)
    return collector


def collector_env_state(collector: Collector) -> dict[str, Any]:
    """The envs' state between two steps that a single-process collector holds (its *carrier*, and its
    trajectory counter), as plain data for a checkpoint; :func:`load_collector_env_state` puts it back.

    Examples:
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env = ParticleEnv(n_dims=2, batch_size=[2], seed=0)
        >>> collector = make_collector(env, RandomPolicy(env.action_spec), frames_per_batch=8, total_frames=16)
        >>> _ = next(iter(collector))
        >>> state = collector_env_state(collector)
        >>> load_collector_env_state(collector, state)
        >>> collector_env_state(collector)["tensordict"]["batch_size"]
        [2]
        >>> collector.shutdown()
    """
    # TorchRL keeps both privately and has no API to save or restore them
    return {
        "tensordict": tensordict_state(collector._carrier),
        "traj_pool": collector._traj_pool.state_dict() if collector.track_traj_ids else None,
    }


def load_collector_env_state(collector: Collector, state: dict[str, Any]) -> None:
    """Restores what :func:`collector_env_state` returned into a collector of the same envs."""
    collector._carrier.update(tensordict_from_state(state["tensordict"]))
    if state["traj_pool"] is not None and collector.track_traj_ids:
        collector._traj_pool.load_state_dict(state["traj_pool"])


def _make_ray_collector(create_env_fn: Callable[[], EnvBase], policy: TensorDictModuleBase, *, num_workers: int,
                        ray_init_config: dict[str, Any] | None, common: dict[str, Any]) -> BaseCollector:
    if not ray_available():
        raise ImportError("kind='ray' needs Ray: pip install -e '.[ray]'")
    from torchrl.collectors.distributed import RayCollector

    if common["total_frames"] < 0:  # RayCollector stops at once on its own "never" (-1)
        common = {**common, "total_frames": float("inf")}
    collector = RayCollector(
        [create_env_fn] * num_workers,
        policy,
        num_collectors=num_workers,
        sync=False,
        # one CPU per actor: Ray's default configuration asks for more than a small machine has
        remote_configs={"num_cpus": 1},
        # RAY_ADDRESS names a running cluster, which ray.init joins; CPUs are then the cluster's
        ray_init_config=ray_init_config or ({} if os.environ.get("RAY_ADDRESS") else {"num_cpus": num_workers}),
        collector_kwargs={"auto_register_policy_transforms": False},
        **common,
    )
    # Ray's weight sync starts on the first update; the actors' copies are the policy's already,
    # but the first call also sets up the channel that later ones reuse
    collector.update_policy_weights_(policy)
    return collector
