"""What a trained particle-world agent has learned: its value landscape, MBAE's direction, where it gets stuck.

For each run directory (loaded with :func:`torchrl_mbae.pipeline.load.load_run`) it measures, over
``--episodes`` deterministic evaluation episodes:

- ``value_along_rays``: the mean of ``V(α·u)`` over random unit directions ``u`` in the normalised
  observation space, for ``α`` in 0..3 (a good critic is highest at 0, where the target is);
- ``cos_value_gradient``: the mean cosine between ``−∂V/∂s`` and ``target − position`` at the
  evaluation start states (1: the critic's slope points at the target);
- ``cos_action``, ``sign_agreement``: the same cosine for the deterministic action, and the share of
  its coordinates whose sign is that of ``target − position`` (1 for the proportional controller; a
  move is refused whole, so one coordinate pushing into a wall stops the particle);
- for a learner with Q-networks (TD3, SAC: ``V`` is a :class:`~torchrl_mbae.modules.PolicyStateValue`),
  the slope its actor climbs, ``∂Q/∂a`` at the deterministic action: ``cos_q_action_gradient`` and
  ``q_action_gradient_sign_agreement`` at the start states and, with ``_refused``, at the states of
  refused moves; ``q_action_gradient_outward`` (and ``_refused``) is the share of the action's coordinates
  where ``∂Q/∂a`` has the action's own sign, pushing the coordinate on towards its bound; at refused moves,
  ``refused_wrong_sign_turned`` is the share of the action's wrong-sign
  coordinates (the ones pushing into the wall) where ``∂Q/∂a`` points back, and ``refused_at_bound``
  the share of all the action's coordinates within 1 % of the bound, where a tanh actor's own
  gradient is nearly zero;
- ``cos_mbae_delta``: the same cosine for MBAE's ``Δ`` at the policy mean, or at the deterministic
  action for a learner whose actor writes no mean (runs with MBAE only); ``cos_mbae_delta_true_model``
  the same with the world's own dynamics (:func:`particle_dynamics`, refusals ignored) in place of the
  learned world model (the learned value and reward model stay); ``cos_world_model_step`` the mean
  cosine between the change of observation the world model predicts there and the true one, and
  ``cos_world_model_jacobian`` (``_at_zero``) that between the model's Jacobian in the action and the
  true one, at that action (at the zero action), and with ``_accepted`` / ``_refused`` at the episodes'
  states and actions whose move was accepted / refused: ``Δ``'s two factors, the model and the value;
- ``refused_fraction``, ``stuck_episodes`` (episodes with over half their moves refused),
  ``median_final_distance``, ``mean_abs_action``;
- ``value_at_start`` and ``discounted_return``: the mean of ``V`` at the start states, and of the
  deterministic policy's discounted return from them in the rewards the learner saw
  (``replay_buffer.reward_bounds``), over the horizon where ``γ^t`` falls to 1 %, ignoring the
  truncation that a critic bootstraps through. A critic of the deterministic policy (TD3's, SAC's)
  should match it; a critic of the exploring policy (CACLA's, PPO's) need not.

Usage::

    python -m research.particle_diagnostics outputs/sweeps/particle10d/*/seed_0 \\
        --out docs/results/particle10d/diagnostics.json
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.modules import MBAEExploration, PolicyStateValue
from torchrl_mbae.pipeline.builders.common import make_reward_scaling
from torchrl_mbae.pipeline.env import observation_norm_stats
from torchrl_mbae.pipeline.load import load_run, run_config

# the discounted return is summed until gamma ** t falls below this
DISCOUNT_TAIL = 0.01


def value_along_rays(value, observation_dim: int, *, radii=(0.0, 0.5, 1.0, 2.0, 3.0), directions: int = 64):
    """``{α: mean V(α·u)}`` over random unit directions ``u``."""
    units = torch.nn.functional.normalize(torch.randn(directions, observation_dim), dim=-1)
    with torch.no_grad():
        return {
            float(radius): value(TensorDict(observation=radius * units, batch_size=[directions]))["state_value"]
            .mean()
            .item()
            for radius in radii
        }


def alignment(vector: torch.Tensor, direction: torch.Tensor) -> tuple[float, float]:
    """The mean cosine between ``vector`` and ``direction``, and the share of coordinates of the same sign."""
    cosine = torch.cosine_similarity(vector, direction, dim=-1).mean().item()
    return cosine, (vector.sign() == direction.sign()).float().mean().item()


def refused_moves(rows: TensorDictBase) -> torch.Tensor:
    """Whether each row's move was refused: a refused move leaves the whole observation as it was.

    (Not ``reward < -1.9``: an accepted move more than 30.4 from the target is rewarded below that in 10-D.)
    """
    return (rows["next", "observation"] == rows["observation"]).all(-1)


def q_action_gradient(value: PolicyStateValue, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """``∂/∂a min_i Q_i(s, a)``: the direction in which TD3's and SAC's actors move their action."""
    action = action.detach().requires_grad_(True)
    qvalue = value.action_value(TensorDict(observation=observation, action=action, batch_size=action.shape[:-1]))
    (gradient,) = torch.autograd.grad(qvalue.sum(), action)
    return gradient


def q_gradient_measures(
    value: PolicyStateValue, start: TensorDictBase, rollout: TensorDictBase, refused: torch.Tensor, high: torch.Tensor
) -> dict:
    """The ``∂Q/∂a`` measures above, at the start states and at the states whose move was refused."""
    to_target = start["target"] - start["position"]
    gradient = q_action_gradient(value, start["observation"], start["action"])
    cosine, signs = alignment(gradient, to_target)
    result = {
        "cos_q_action_gradient": cosine,
        "q_action_gradient_sign_agreement": signs,
        # the slope's sign agreement with the action itself: it pushes those coordinates on to the bound
        "q_action_gradient_outward": alignment(gradient, start["action"])[1],
    }
    stuck = rollout[refused.bool()]
    if stuck.numel() == 0:
        return result
    to_target = stuck["target"] - stuck["position"]
    gradient = q_action_gradient(value, stuck["observation"], stuck["action"])
    cosine, signs = alignment(gradient, to_target)
    wrong_sign = stuck["action"].sign() != to_target.sign()
    turned = gradient.sign() == to_target.sign()
    return {
        **result,
        "cos_q_action_gradient_refused": cosine,
        "q_action_gradient_sign_agreement_refused": signs,
        "q_action_gradient_outward_refused": alignment(gradient, stuck["action"])[1],
        "refused_wrong_sign_turned": turned[wrong_sign].float().mean().item(),
        "refused_at_bound": (stuck["action"].abs() >= 0.99 * high).float().mean().item(),
    }


def particle_dynamics(exploration: MBAEExploration, observation_scale: torch.Tensor) -> TensorDictModule:
    """The particle world's next observation, in the learner's normalised observation space, as a world model.

    An accepted move adds the action to the position, so the offset ``target − position`` (the first
    ``n_dims`` entries) falls by it and the position, when observed, rises by it; the ObservationNorm
    divides both by its scale. Refused moves are ignored: this is the smooth dynamics a perfect model of
    the accepted moves would have.
    """

    def step(observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        observe_position = observation.shape[-1] > action.shape[-1]
        change = torch.cat([-action, action], -1) if observe_position else -action
        return observation + change / observation_scale

    return TensorDictModule(step, in_keys=[exploration.observation_key, exploration.action_key],
                            out_keys=["next_observation"])


def action_jacobian(
    model: TensorDictModuleBase, observation: torch.Tensor, action: torch.Tensor, *,
    observation_key: str = "observation", action_key: str = "action",
) -> torch.Tensor:
    """``∂f(s, a)/∂a`` per row, ``[N, observation_dim, action_dim]`` (for one draw of a stochastic model)."""
    leaf = action.detach().requires_grad_(True)
    with torch.enable_grad():
        inputs = TensorDict({observation_key: observation, action_key: leaf}, batch_size=action.shape[:1])
        predicted = model(inputs).get(model.out_keys[0])
        # rows are independent, so the gradient of a summed output coordinate is every row's own
        rows = [torch.autograd.grad(predicted[:, i].sum(), leaf, retain_graph=True)[0]
                for i in range(predicted.shape[-1])]
    return torch.stack(rows, dim=1)


def jacobian_cosine(
    learned: TensorDictModuleBase, true_model: TensorDictModuleBase, observation: torch.Tensor, action: torch.Tensor,
    *, observation_key: str = "observation", action_key: str = "action",
) -> float:
    """The mean cosine between the two models' ``∂f/∂a`` (flattened), row by row."""
    keys = {"observation_key": observation_key, "action_key": action_key}
    learned_jacobian, true_jacobian = (action_jacobian(model, observation, action, **keys).flatten(1)
                                       for model in (learned, true_model))
    return torch.cosine_similarity(learned_jacobian, true_jacobian, dim=-1).mean().item()


def world_model_factors(
    exploration: MBAEExploration, true_model: TensorDictModule, observation: torch.Tensor, action: torch.Tensor,
    to_target: torch.Tensor,
) -> dict:
    """``Δ``'s cosine with ``to_target`` through ``true_model``, and the learned model's step and Jacobian against the true ones.

    The Jacobians are compared at ``action`` and at the zero action (the middle of the action box).
    """
    learned = exploration.world_model

    def step(model: TensorDictModule) -> torch.Tensor:
        inputs = TensorDict({exploration.observation_key: observation, exploration.action_key: action},
                            batch_size=action.shape[:1])
        with torch.no_grad():
            return model(inputs).get(model.out_keys[0]) - observation

    predicted_step, true_step = step(learned), step(true_model)
    keys = {"observation_key": exploration.observation_key, "action_key": exploration.action_key}
    exploration.world_model = true_model
    try:
        delta = exploration.action_delta(observation, action, policy_scale=torch.ones_like(action))
    finally:
        exploration.world_model = learned
    return {
        "cos_mbae_delta_true_model": torch.cosine_similarity(delta, to_target, dim=-1).mean().item(),
        "cos_world_model_step": torch.cosine_similarity(predicted_step, true_step, dim=-1).mean().item(),
        "cos_world_model_jacobian": jacobian_cosine(learned, true_model, observation, action, **keys),
        "cos_world_model_jacobian_at_zero": jacobian_cosine(
            learned, true_model, observation, torch.zeros_like(action), **keys
        ),
    }


def discounted_return(reward: torch.Tensor, terminated: torch.Tensor, gamma: float) -> torch.Tensor:
    """``Σ_t γ^t r_t`` per row of ``[rows, time]`` rewards, up to and including each row's first termination."""
    ended_before = torch.cumsum(terminated.float(), dim=-1) - terminated.float()
    discount = gamma ** torch.arange(reward.shape[-1], dtype=reward.dtype)
    return (reward * discount * (ended_before == 0)).sum(-1)


def diagnose(run_dir: Path, *, episodes: int, seed: int, world_model: TensorDictModuleBase | None = None) -> dict:
    """The measurements above for one run; with ``world_model``, MBAE's measures use it in place of the run's own."""
    torch.manual_seed(seed)
    saved = run_config(run_dir)
    episode_steps, gamma = saved.env.max_episode_steps, saved.algo.gamma
    # one rollout long enough for the discounted return; its first episode_steps steps are the episode
    horizon = max(episode_steps, math.ceil(math.log(DISCOUNT_TAIL) / math.log(gamma)))
    env, agent, cfg = load_run(run_dir, overrides=[f"env.max_episode_steps={horizon}"], num_envs=episodes, seed=seed)
    if world_model is not None:
        if agent.mbae is None:
            raise ValueError(f"{run_dir}: a world_model was given, but the run has no MBAE (mbae.enabled is false)")
        agent.mbae.world_model = world_model
    start = env.reset()
    to_target = start["target"] - start["position"]
    observation = start["observation"].clone().requires_grad_(True)
    value = agent.value(TensorDict(observation=observation, batch_size=observation.shape[:1]))["state_value"]
    (value_gradient,) = torch.autograd.grad(value.sum(), observation)
    # the first n_dims entries of the observation are target - position, with or without observe_position
    offset_gradient = value_gradient[..., : to_target.shape[-1]]
    result = {
        "run": str(run_dir),
        "episodes": episodes,
        "value_along_rays": value_along_rays(agent.value, start["observation"].shape[-1]),
        "cos_value_gradient": torch.cosine_similarity(-offset_gradient, to_target, dim=-1).mean().item(),
    }
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        acted = agent.actor(start.clone())
    result["cos_action"], result["sign_agreement"] = alignment(acted["action"], to_target)
    if agent.mbae is not None:
        # CACLA's actor writes its mean; TD3's and SAC's write the deterministic action only
        loc = acted.get(agent.mbae.loc_key, acted["action"])
        delta = agent.mbae.action_delta(start["observation"], loc, policy_scale=torch.ones_like(loc))
        result["cos_mbae_delta"] = torch.cosine_similarity(delta, to_target, dim=-1).mean().item()
        stats = observation_norm_stats(env)
        scale = torch.ones(start["observation"].shape[-1]) if stats is None else stats[1]
        true_model = particle_dynamics(agent.mbae, scale)
        result.update(world_model_factors(agent.mbae, true_model, start["observation"], loc, to_target))
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        rollout = env.rollout(horizon, agent.actor, tensordict=start.clone(), auto_reset=False,
                              break_when_any_done=False)
    scaling = make_reward_scaling(cfg)
    learner_view = rollout if scaling is None else scaling(rollout.clone())
    result.update(
        value_at_start=value.mean().item(),
        discounted_return=discounted_return(
            learner_view["next", "reward"].squeeze(-1), learner_view["next", "terminated"].squeeze(-1), gamma
        ).mean().item(),
    )
    rollout = rollout[:, :episode_steps]
    refused = refused_moves(rollout).float()
    final_distance = (rollout["next", "target"] - rollout["next", "position"])[:, -1].norm(dim=-1)
    result.update(
        refused_fraction=refused.mean().item(),
        stuck_episodes=(refused.mean(-1) > 0.5).float().mean().item(),
        median_final_distance=final_distance.median().item(),
        mean_abs_action=rollout["action"].abs().mean().item(),
    )
    if agent.mbae is not None:
        # the model's slope where the episodes' moves were accepted and where they were refused (and so
        # changed nothing: there the data's own slope is zero)
        for name, rows in (("accepted", rollout[~refused.bool()]), ("refused", rollout[refused.bool()])):
            if rows.numel():
                result[f"cos_world_model_jacobian_{name}"] = jacobian_cosine(
                    agent.mbae.world_model, true_model, rows["observation"], rows["action"],
                    observation_key=agent.mbae.observation_key, action_key=agent.mbae.action_key,
                )
    if isinstance(agent.value, PolicyStateValue):
        high = env.action_spec_unbatched.space.high
        result.update(q_gradient_measures(agent.value, acted, rollout, refused, high))
    return result


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=10_000)
    parser.add_argument("--out", type=Path, default=Path("outputs/particle_diagnostics.json"))
    args = parser.parse_args(argv)
    results = [diagnose(run, episodes=args.episodes, seed=args.seed) for run in args.runs]
    for result in results:
        rays = ", ".join(f"{radius:g}: {value:.1f}" for radius, value in result["value_along_rays"].items())
        print(f"{result['run']}\n  V along rays {{{rays}}}; cos(-dV/ds, to target) {result['cos_value_gradient']:.2f}; "
              f"cos(MBAE delta, to target) {result.get('cos_mbae_delta', float('nan')):.2f}\n"
              f"  cos(action, to target) {result['cos_action']:.2f}, sign agreement {result['sign_agreement']:.2f}; "
              f"refused {result['refused_fraction']:.2f}, stuck episodes {result['stuck_episodes']:.2f}, "
              f"median final distance {result['median_final_distance']:.2f}, mean |a| {result['mean_abs_action']:.2f}\n"
              f"  V at the start {result['value_at_start']:.1f}, discounted return {result['discounted_return']:.1f}")
        if "cos_q_action_gradient" in result:
            print(f"  dQ/da: cos with the way to the target {result['cos_q_action_gradient']:.2f}, "
                  f"sign agreement {result['q_action_gradient_sign_agreement']:.2f}; at refused moves "
                  f"{result.get('cos_q_action_gradient_refused', float('nan')):.2f}, "
                  f"{result.get('q_action_gradient_sign_agreement_refused', float('nan')):.2f}, wrong-sign "
                  f"coordinates turned {result.get('refused_wrong_sign_turned', float('nan')):.2f}, "
                  f"at the bound {result.get('refused_at_bound', float('nan')):.2f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
