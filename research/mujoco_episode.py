"""A trained policy on a MuJoCo task against random and zero actions, and a picture strip of one episode.

The MuJoCo counterpart of :mod:`~research.membrane_episode`, for ``env=halfcheetah``
(HalfCheetah-v5), ``env=reacher`` (Reacher-v5), ``env=biped2d`` (Biped2DImitation-v0) and ``env=dmc``
(dm_control) runs. The numbers (the deterministic trained policy, uniformly random actions and zero
actions over the same episodes) come from
:func:`~research.policy_comparison.compare_with_baselines`, which prints them and
writes them to a JSON file beside the PNG.

The picture needs no OpenGL: every ``--every``-th step of one deterministic episode, up to
``--frames`` of them, each visible geom is projected from the simulator state onto the plane the
task moves in and drawn with matplotlib in its own colour. Side views (x-z) show the HalfCheetah,
the biped and dm_control's walkers, one panel per frame that follows the body, with the ground
line; the Reacher (and dm_control's other tasks in the ground plane) is seen from above (x-y).

Usage::

    python -m research.mujoco_episode <run dir> --out docs/img/halfcheetah_trained.png [--episodes 10] [--every 25] [--seed 3] [--frames 8]
"""
from __future__ import annotations

import argparse
import copy
import functools
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np
import torch
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from omegaconf import DictConfig
from scipy.spatial import ConvexHull, QhullError
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

from research.policy_comparison import add_comparison_arguments, compare_with_baselines

__all__ = ["PLANES", "Simulator", "draw_geoms", "draw_strip", "geom_colour", "geom_outline", "is_visible",
           "record_episode", "segment_ends", "simulator_of", "view_plane", "write_episode_strip"]

#: The picture planes: the world axes along the picture's horizontal and vertical axes. The viewer
#: looks along minus their cross product: from -y at x-z (a side view), from +z at x-y (from above).
PLANES: dict[str, np.ndarray] = {"xz": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                                 "xy": np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])}
#: Tasks that move in the ground plane, seen from above (env names, and dm_control domains); the
#: others are seen from the side.
TOP_VIEW_TASKS = ("reacher", "point_mass", "swimmer")
#: The geom groups MuJoCo's viewers show by default (``mjvOption.geomgroup``).
VISIBLE_GROUPS = (0, 1, 2)
# MuJoCo's default geom rgba: a geom with a material and this rgba takes the material's colour
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
# the unit circle, counter-clockwise, as 48 points
_ANGLES = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
_CIRCLE = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)
_GROUND_COLOUR = "0.25"
_PANEL_HEIGHT_IN = 2.4


class Simulator(NamedTuple):
    """The MuJoCo model and data behind an env, and the simulated time of one env step (seconds)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    dt: float


def simulator_of(env: EnvBase) -> Simulator:
    """The live MuJoCo model and data of an unbatched torchrl ``GymEnv`` or ``DMControlEnv`` (transformed or not).

    Gymnasium's MuJoCo envs (the biped included) hold them as ``model`` and ``data`` of the
    unwrapped env; dm_control's as ``physics.model.ptr`` and ``physics.data.ptr``. Raises
    ``TypeError`` for an env with no MuJoCo simulator.
    """
    base = env.base_env if isinstance(env, TransformedEnv) else env
    wrapped = getattr(base, "_env", None)
    frame_skip = getattr(base, "frame_skip", 1)
    if hasattr(wrapped, "physics"):
        physics = wrapped.physics
        return Simulator(physics.model.ptr, physics.data.ptr, wrapped.control_timestep() * frame_skip)
    unwrapped = getattr(wrapped, "unwrapped", None)
    if not isinstance(getattr(unwrapped, "model", None), mujoco.MjModel):
        raise TypeError(f"{type(base).__name__} has no MuJoCo model: only Gymnasium MuJoCo and dm_control envs are drawn")
    return Simulator(unwrapped.model, unwrapped.data, unwrapped.dt * frame_skip)


def view_plane(env_cfg: DictConfig) -> str:
    """The picture plane of a config's task: ``"xy"`` (from above) for :data:`TOP_VIEW_TASKS`, else ``"xz"``.

    >>> from omegaconf import OmegaConf
    >>> view_plane(OmegaConf.create({"name": "reacher", "backend": "gym"}))
    'xy'
    >>> view_plane(OmegaConf.create({"name": "dmc", "backend": "dmc", "domain": "cheetah"}))
    'xz'
    """
    task = env_cfg.domain if env_cfg.backend == "dmc" else env_cfg.name
    return "xy" if task in TOP_VIEW_TASKS else "xz"


def geom_colour(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """A geom's rgba as MuJoCo shows it: its material's unless its own rgba differs from the default."""
    rgba = model.geom_rgba[geom_id]
    material = model.geom_matid[geom_id]
    if material >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        return model.mat_rgba[material].copy()
    return rgba.copy()


def is_visible(model: mujoco.MjModel, geom_id: int) -> bool:
    """Whether MuJoCo's viewers show a geom by default: in :data:`VISIBLE_GROUPS` and not fully transparent."""
    return int(model.geom_group[geom_id]) in VISIBLE_GROUPS and geom_colour(model, geom_id)[3] > 0.0


def segment_ends(model: mujoco.MjModel, data: mujoco.MjData, geom_id: int) -> np.ndarray:
    """World positions ``(2, 3)`` of the two ends of a capsule's or a cylinder's axis (the capsule's sphere centres)."""
    half_axis = data.geom_xmat[geom_id].reshape(3, 3)[:, 2] * model.geom_size[geom_id, 1]
    return np.stack([data.geom_xpos[geom_id] - half_axis, data.geom_xpos[geom_id] + half_axis])


def _hull(points: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points, counter-clockwise; the two extreme points when they are collinear."""
    try:
        return points[ConvexHull(points).vertices]
    except QhullError:
        direction = points[np.argmax(np.linalg.norm(points - points[0], axis=1))] - points[0]
        along = points @ direction
        return points[[np.argmin(along), np.argmax(along)]]


def _stadium(start: np.ndarray, end: np.ndarray, radius: float) -> np.ndarray:
    """The round-capped band of ``radius`` around the 2-D segment from ``start`` to ``end``, counter-clockwise."""
    direction = end - start
    heading = np.arctan2(direction[1], direction[0])  # 0 where the segment is a point: then a circle
    half_turn = heading + np.linspace(-np.pi / 2, np.pi / 2, 25)
    return np.concatenate([end + radius * np.stack([np.cos(half_turn), np.sin(half_turn)], axis=1),
                           start - radius * np.stack([np.cos(half_turn), np.sin(half_turn)], axis=1)])


def geom_outline(model: mujoco.MjModel, data: mujoco.MjData, geom_id: int, *, plane: str) -> np.ndarray | None:
    """The outline ``(n, 2)`` of a geom projected onto a picture plane (orthographically), counter-clockwise.

    Reads the pose in ``data`` (``geom_xpos``, ``geom_xmat``: run the kinematics first). A sphere
    is a circle and a capsule the round-capped band (a stadium) between the projections of its end
    points; an ellipsoid projects to its exact silhouette ellipse, a cylinder to the hull of its
    two rim circles, a box to the hull of its corners (a rotated rectangle when it turns in the
    plane) and a mesh to the hull of its vertices. Planes, height fields and SDFs have no outline
    (``None``).
    """
    axes = PLANES[plane]
    kind = model.geom_type[geom_id]
    size = model.geom_size[geom_id]
    centre = data.geom_xpos[geom_id]
    rotation = data.geom_xmat[geom_id].reshape(3, 3)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return axes @ centre + size[0] * _CIRCLE
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return _stadium(*(segment_ends(model, data, geom_id) @ axes.T), size[0])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        # the silhouette of {x: |S⁻¹Rᵀ(x - c)| <= 1} is the ellipse of shape matrix P R S² Rᵀ Pᵀ
        shape = axes @ rotation @ np.diag(size**2) @ rotation.T @ axes.T
        values, vectors = np.linalg.eigh(shape)
        return axes @ centre + _CIRCLE @ (vectors * np.sqrt(np.clip(values, 0.0, None))).T
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        rim = size[0] * (_CIRCLE[:, :1] * rotation[:, 0] + _CIRCLE[:, 1:] * rotation[:, 1])
        points = np.concatenate([end + rim for end in segment_ends(model, data, geom_id)])
    elif kind == mujoco.mjtGeom.mjGEOM_BOX:
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
        points = centre + (signs * size) @ rotation.T
    elif kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom_id]
        start = model.mesh_vertadr[mesh]
        points = centre + model.mesh_vert[start : start + model.mesh_vertnum[mesh]] @ rotation.T
    else:
        return None
    return _hull(points @ axes.T)


def draw_geoms(ax: Axes, model: mujoco.MjModel, data: mujoco.MjData, *, plane: str) -> dict[int, Polygon]:
    """Draw one frame: every visible geom's :func:`geom_outline` on ``ax``, in its colour, the nearest on top.

    A plane (the floor) whose normal is the picture's vertical axis becomes a ground line at its
    height (in side views); other planes, and invisible geoms (:func:`is_visible`), are not drawn.
    Returns the drawn patches by geom id.

    >>> import matplotlib.figure
    >>> model = mujoco.MjModel.from_xml_string(
    ...     '<mujoco><worldbody><geom type="plane" size="1 1 1"/><geom name="ball" pos="0.3 0 0.5" size="0.1"/>'
    ...     '</worldbody></mujoco>')
    >>> data = mujoco.MjData(model); mujoco.mj_kinematics(model, data)
    >>> ax = matplotlib.figure.Figure().subplots()
    >>> patches = draw_geoms(ax, model, data, plane="xz")
    >>> list(patches), len(ax.lines), patches[1].get_xy().max(axis=0).round(3).tolist()
    ([1], 1, [0.4, 0.6])
    """
    axes = PLANES[plane]
    toward_viewer = np.cross(axes[0], axes[1])
    outlines = []
    for geom_id in range(model.ngeom):
        if not is_visible(model, geom_id):
            continue
        if model.geom_type[geom_id] == mujoco.mjtGeom.mjGEOM_PLANE:
            normal = data.geom_xmat[geom_id].reshape(3, 3)[:, 2]
            if abs(axes[1] @ normal) > 1.0 - 1e-6:
                ax.axhline(axes[1] @ data.geom_xpos[geom_id], color=_GROUND_COLOUR, lw=1.0, zorder=1)
            continue
        outline = geom_outline(model, data, geom_id, plane=plane)
        if outline is not None:
            outlines.append((toward_viewer @ data.geom_xpos[geom_id], geom_id, outline))
    patches = {}
    # patches of one zorder are drawn in the order they are added: the farthest first
    for _, geom_id, outline in sorted(outlines, key=lambda entry: entry[:2]):
        colour = geom_colour(model, geom_id)
        edge = (*(0.6 * colour[:3]), colour[3])
        patches[geom_id] = ax.add_patch(Polygon(outline, closed=True, facecolor=colour, edgecolor=edge, lw=0.5,
                                                zorder=2))
    return patches


def record_episode(env: EnvBase, policy: TensorDictModuleBase, *, every: int,
                   frames: int) -> list[tuple[int, mujoco.MjData]]:
    """Snapshots of the simulator at steps 0, ``every``, 2 ``every``, ... of one deterministic episode.

    At most ``frames`` of them, fewer when the episode ends first. ``env`` is unbatched; its
    ``step_count`` (the pipeline's ``StepCounter``) numbers the steps. Each snapshot is a copy of the
    MuJoCo data with its kinematics run, so its geom poses belong to its ``qpos``.
    """
    simulator = simulator_of(env)
    snapshots = []

    def snapshot(step: int) -> None:
        data = copy.copy(simulator.data)
        mujoco.mj_kinematics(simulator.model, data)
        snapshots.append((step, data))

    def record(_, td) -> None:
        step = int(td.get("step_count"))
        if step % every == 0 and len(snapshots) < frames:
            snapshot(step)

    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        start = env.reset()
        snapshot(0)
        # the callback follows every step but the last
        env.rollout((frames - 1) * every + 1, policy, tensordict=start, auto_reset=False, callback=record,
                    break_when_any_done=True)
    return snapshots


def draw_strip(model: mujoco.MjModel, snapshots: list[tuple[int, mujoco.MjData]], *, plane: str, dt: float,
               path: Path, title: str) -> None:
    """Draw the snapshots side by side, one panel each labelled with its time (step · ``dt``), into a PNG.

    The panels share one scale and size. In side views each panel follows the body along x (its
    ticks give the position), and all share the heights; in views from above all panels show the
    same area.
    """
    fig = Figure(layout="constrained")
    panels = fig.subplots(1, len(snapshots), squeeze=False)[0]
    low, high = [], []  # each panel's drawn extent
    for ax, (step, data) in zip(panels, snapshots):
        points = np.concatenate([patch.get_xy() for patch in draw_geoms(ax, model, data, plane=plane).values()])
        grounds = [line.get_ydata()[0] for line in ax.lines]
        low.append([points[:, 0].min(), min([points[:, 1].min(), *grounds])])
        high.append(points.max(axis=0))
        ax.set_title(f"t = {step * dt:.2f} s", fontsize=9)
    low, high = np.array(low), np.array(high)
    span = high.max(axis=0) - low.min(axis=0)
    centres = np.tile((high.max(axis=0) + low.min(axis=0)) / 2, (len(snapshots), 1))
    if plane == "xz":  # a side view: each panel follows the body along x
        span[0] = (high[:, 0] - low[:, 0]).max()
        centres[:, 0] = (low[:, 0] + high[:, 0]) / 2
    span += 0.16 * span.max()
    span[0] = max(span[0], 0.7 * span[1])  # room for the tick labels under a tall body
    for ax, centre in zip(panels, centres):
        ax.set_xlim(centre[0] - span[0] / 2, centre[0] + span[0] / 2)
        ax.set_ylim(centre[1] - span[1] / 2, centre[1] + span[1] / 2)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.locator_params(nbins=3)
    for ax in panels[1:]:
        ax.tick_params(labelleft=False)
    axis_names = {"xz": ("x (m)", "z (m)"), "xy": ("x (m)", "y (m)")}[plane]
    panels[0].set_xlabel(axis_names[0], fontsize=8)
    panels[0].set_ylabel(axis_names[1], fontsize=8)
    panel_width = _PANEL_HEIGHT_IN * float(min(span[0] / span[1], 2.5))
    fig.set_size_inches(len(snapshots) * panel_width + 0.6, _PANEL_HEIGHT_IN + 0.6)
    fig.suptitle(title, fontsize=10)
    # a tight box holds the title where it is wider than the panels
    fig.savefig(path, dpi=120, bbox_inches="tight", pad_inches=0.05)


def write_episode_strip(env: EnvBase, policy: TensorDictModuleBase, cfg: DictConfig, path: Path, *, every: int,
                        frames: int, plane: str | None = None) -> dict:
    """Record one deterministic episode and draw its strip into ``path`` (a ``PictureWriter``).

    ``plane`` defaults to the task's :func:`view_plane`. Returns the JSON entries ``view`` (the
    plane), ``picture_steps`` (the steps drawn) and ``dt`` (seconds per step).
    """
    plane = plane or view_plane(cfg.env)
    simulator = simulator_of(env)
    snapshots = record_episode(env, policy, every=every, frames=frames)
    task = f"dm_control {cfg.env.domain}-{cfg.env.task}" if cfg.env.backend == "dmc" else cfg.env.id
    view = {"xz": "from the side", "xy": "from above"}[plane]
    draw_strip(simulator.model, snapshots, plane=plane, dt=simulator.dt, path=path,
               title=f"{task}: one episode of the trained policy (deterministic), {view}")
    return {"view": plane, "picture_steps": [step for step, _ in snapshots], "dt": simulator.dt}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_comparison_arguments(parser, episodes=10)
    parser.add_argument("--every", type=int, default=25, help="a frame every this many steps")
    parser.add_argument("--frames", type=int, default=8, help="the most frames in the strip")
    parser.add_argument("--plane", choices=sorted(PLANES), default=None,
                        help="the picture plane; by default xy (from above) for the reacher, xz (from the side) else")
    args = parser.parse_args(argv)
    write_picture = functools.partial(write_episode_strip, every=args.every, frames=args.frames, plane=args.plane)
    return compare_with_baselines(args.run, picture=args.out, write_picture=write_picture, episodes=args.episodes,
                                  seed=args.seed, eval_seed=args.eval_seed, by_start=args.by_start)


if __name__ == "__main__":
    main()
