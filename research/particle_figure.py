"""The paper's Fig. 2 for a trained 2-D particle run: the layout and policy, the world model's error, MBAE's direction.

One image, four panels, for a run of ``train.py env.n_dims=2`` with MBAE on:

- (a, left) the layout: the box, the obstacles (drawn enlarged: their collision radius is 0.1),
  the target, a start position and the deterministic policy's path from it;
- (a, right) the policy's mean action as a unit arrow at every grid position, coloured by
  ``V(s)``, for the same target;
- (b) the world model's error over the plane, ``‖f(s, π(s)) − s'‖`` in world units, with ``s'``
  the environment's real next state under the policy's mean action ``π(s)``;
- (c) MBAE's direction: the unit vector of ``Δ`` at the policy mean, coloured by its cosine with
  the direction to the target.

The world model, the value and the actor are put in eval mode, so dropout is off and (b) and (c)
show the model's mean prediction; the cGAN's noise still enters. Positions inside an obstacle are
left blank.

Usage::

    python -m research.particle_figure --run outputs/particle2d \\
        --out docs/img/particle2d_fig2.png
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from research.particle_states import observation_norm, place, step
from torchrl_mbae.pipeline.load import load_run

__all__ = ["grid_positions", "plane_fields", "policy_path", "main"]


def grid_positions(bound: float, points: int) -> torch.Tensor:
    """A ``points × points`` grid over ``[-bound, bound]²`` (rows: y, columns: x), flattened to ``[points², 2]``.

    Examples:
        >>> grid_positions(1.0, 3)[:4]
        tensor([[-1., -1.],
                [ 0., -1.],
                [ 1., -1.],
                [-1.,  0.]])
    """
    axis = torch.linspace(-bound, bound, points)
    y, x = torch.meshgrid(axis, axis, indexing="ij")
    return torch.stack([x.reshape(-1), y.reshape(-1)], -1)


def plane_fields(env, agent, *, target: torch.Tensor, points: int) -> dict[str, np.ndarray]:
    """Policy direction, value, world-model error and MBAE direction at every grid position.

    ``env`` is the run's env (from :func:`~torchrl_mbae.pipeline.load.load_run`) with a batch of
    ``points²``; ``target`` is the target position, shape ``[2]``.
    """
    base = env.base_env
    position = grid_positions(base.bound - 1e-3, points)
    inside = ~base.in_obstacle(position)
    start = place(env, position, target)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        acted = agent.actor(start.clone())
        value = agent.value(start.clone())["state_value"].squeeze(-1)
        stepped = step(env, acted)
    loc = acted["loc"]
    world_model = agent.modules["world_model"]
    with torch.no_grad():
        predicted = world_model(start.clone().set("action", loc)).get(world_model.out_keys[0])
    # the observation is normalised: back to world units through the normalisation's scale
    _, scale = observation_norm(env)
    error = ((predicted - stepped["observation"]) * scale).norm(dim=-1)
    delta = agent.mbae.action_delta(start["observation"], loc, policy_scale=torch.ones_like(loc))
    to_target = target - position

    def blank(values: torch.Tensor) -> np.ndarray:
        values = values.detach().clone().float()
        values[~inside] = float("nan")
        return values.numpy()

    return {
        "position": position.numpy(),
        "policy": blank(torch.nn.functional.normalize(loc.clamp(-1.0, 1.0), dim=-1)),
        "value": blank(value),
        "world_model_error": blank(error),
        "mbae": blank(torch.nn.functional.normalize(delta, dim=-1)),
        "mbae_cos": blank(torch.cosine_similarity(delta, to_target, dim=-1)),
    }


def policy_path(env, agent, *, start: torch.Tensor, target: torch.Tensor, steps: int) -> np.ndarray:
    """The deterministic policy's positions from ``start`` until the target or ``steps`` steps, ``[T + 1, 2]``."""
    batch = env.base_env.batch_size
    state = place(env, start.expand(*batch, 2).clone(), target)
    path = [start]
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        for _ in range(steps):
            state = step(env, agent.actor(state))
            path.append(state["position"][0])
            if state["terminated"][0]:
                break
    return torch.stack(path).numpy()


def draw(fields: dict[str, np.ndarray], path: np.ndarray, *, target, start, obstacles, bound, points, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, y = fields["position"][:, 0], fields["position"][:, 1]
    # about 21 arrows per axis
    every = max(round(points / 21), 1)
    arrows = (np.arange(points)[:, None] % every == 0) & (np.arange(points)[None, :] % every == 0)
    arrows = arrows.reshape(-1)
    figure, axes = plt.subplots(2, 2, figsize=(11, 10.5))

    def frame(axis, title):
        axis.set_xlim(-bound, bound)
        axis.set_ylim(-bound, bound)
        axis.set_aspect("equal")
        axis.set_title(title, fontsize=10)
        axis.scatter(obstacles[:, 0], obstacles[:, 1], marker="s", s=60, color="tab:green", zorder=3)
        axis.scatter(*target, s=90, color="tab:red", zorder=4)

    layout = axes[0, 0]
    frame(layout, "(a) layout: agent (blue), target (red), obstacles (green, enlarged)\nand the policy's path")
    layout.plot(path[:, 0], path[:, 1], color="tab:blue", lw=1.2)
    layout.scatter(*start, s=90, color="tab:blue", zorder=4)

    policy = axes[0, 1]
    frame(policy, "(a) policy mean, unit arrows, coloured by V(s)")
    quiver = policy.quiver(
        x[arrows], y[arrows], fields["policy"][arrows, 0], fields["policy"][arrows, 1], fields["value"][arrows],
        cmap="jet", scale=25, width=0.005,
    )
    figure.colorbar(quiver, ax=policy, shrink=0.8, label="V(s)")

    error = axes[1, 0]
    frame(error, "(b) world model error ‖f(s, π(s)) − s′‖ (world units)")
    image = error.imshow(
        fields["world_model_error"].reshape(points, points), origin="lower", extent=(-bound, bound, -bound, bound),
        cmap="viridis",
    )
    figure.colorbar(image, ax=error, shrink=0.8)

    mbae = axes[1, 1]
    frame(mbae, "(c) MBAE direction Δ/‖Δ‖ at the policy mean,\ncoloured by cos(Δ, target − position)")
    quiver = mbae.quiver(
        x[arrows], y[arrows], fields["mbae"][arrows, 0], fields["mbae"][arrows, 1], fields["mbae_cos"][arrows],
        cmap="coolwarm_r", clim=(-1, 1), scale=25, width=0.005,
    )
    figure.colorbar(quiver, ax=mbae, shrink=0.8, label="cosine")
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=90)
    plt.close(figure)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a train.py run directory (env.n_dims=2, MBAE on)")
    parser.add_argument("--out", type=Path, required=True, help="the image to write (.png)")
    parser.add_argument("--target", type=float, nargs=2, default=(2.5, -1.5))
    parser.add_argument("--start", type=float, nargs=2, default=(-5.0, 4.5))
    parser.add_argument("--points", type=int, default=41, help="grid points per axis")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.manual_seed(args.seed)
    env, agent, cfg = load_run(args.run, num_envs=args.points**2, seed=args.seed)
    if cfg.env.backend != "particle" or cfg.env.n_dims != 2 or agent.mbae is None:
        raise SystemExit(
            f"{args.run}: need a 2-D particle run with MBAE on, got env.backend={cfg.env.backend} "
            f"env.n_dims={cfg.env.get('n_dims')} mbae.enabled={cfg.mbae.enabled}"
        )
    for module in agent.modules.values():
        module.eval()
    target, start = torch.tensor(args.target), torch.tensor(args.start)
    fields = plane_fields(env, agent, target=target, points=args.points)
    path = policy_path(env, agent, start=start, target=target, steps=cfg.env.max_episode_steps)
    base = env.base_env
    corners = [(sx * c, sy * c) for c in base._obstacle_corners for sx in (-1, 1) for sy in (-1, 1)]
    draw(fields, path, target=args.target, start=args.start, obstacles=np.array(corners), bound=base.bound,
         points=args.points, out=args.out)
    summary = {
        "mean_world_model_error": float(np.nanmean(fields["world_model_error"])),
        "mean_cos_mbae_to_target": float(np.nanmean(fields["mbae_cos"])),
        "final_distance": float(np.linalg.norm(path[-1] - np.asarray(args.target))),
    }
    print(f"wrote {args.out}: " + ", ".join(f"{key}={value:.3f}" for key, value in summary.items()))
    return summary


if __name__ == "__main__":
    main()
