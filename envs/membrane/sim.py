"""The Membrane robot's simulation core, shared by the gymnasium tasks and the device emulator.

:class:`MembraneSim` loads ``membrane.xml``, keeps the objects of one task (the ball for
``"target"``, two boxes for ``"stack"``) and offers a small, gymnasium-free API: place things,
send five pin-velocity commands, read the state, draw it.

Coordinates are planar: ``x`` is horizontal, ``y`` is *up* (MuJoCo's ``z`` axis; the model's
out-of-plane axis is MuJoCo's ``y``). Lengths are in model units (1 u = 1 cm of the physical
robot), velocities in u/s. See docs/membrane.md.
"""
from __future__ import annotations

from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from torchrl_mbae_envs.membrane.drawing import MembraneGeometry, View, draw_scene

MODEL_PATH = Path(__file__).with_name("membrane.xml")

#: Seconds per control period (50 Hz).
CONTROL_DT = 1.0 / 50.0
NUM_PINS = 5
TASKS = ("target", "stack")
_TASK_BODIES = {"target": ("ball",), "stack": ("box0", "box1")}

#: Horizontal range of random object starts and targets: one ball diameter clear of the walls.
OBJECT_X_RANGE = (4.0, 22.7)
#: Heights from which a random ball is dropped: above the highest membrane surface (7 u).
BALL_DROP_Y_RANGE = (10.0, 14.0)
#: Random stack starts, as in the original task: box 1's centre this many box sides above the
#: flat membrane's surface, so that it lands on box 0 where their x ranges overlap.
BOX1_DROP_HEIGHT_IN_SIDES = 1.6
#: Random targets: between a ball resting on the lowered membrane and a short toss above the
#: raised one (a resting ball's centre spans 2.5 to 9 u).
TARGET_Y_RANGE = (3.0, 10.0)


def checked_positive(name: str, value: float, *, what: str) -> float:
    """``value`` as a float, if it is a positive finite number; else a ``ValueError`` naming ``name``.

    ``what`` ends the message, saying what is allowed: ``"a positive distance in u"``.

    >>> checked_positive("box1_offset", 0.5, what="a positive distance in u")
    0.5
    """
    if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
        raise ValueError(f"{name}={value!r}: must be {what}")
    return float(value)


class MembraneSim:
    """MuJoCo simulation of the five-pin Membrane robot, one control period per :meth:`step`.

    Args:
        task: ``"target"`` (one ball) or ``"stack"`` (two boxes).

    Keyword Args:
        substeps: physics steps per control period of 1/50 s (the timestep is
            ``CONTROL_DT / substeps``). Defaults to 10.
        seed: seed of the generator that :meth:`reset` uses when it is given no ``rng``.

    Examples:
        >>> import numpy as np
        >>> sim = MembraneSim("target", seed=0)
        >>> sim.reset(pin_positions=np.zeros(5), ball_xy=(13.35, 2.5))
        >>> for _ in range(10):
        ...     sim.step(np.ones(5))  # all pins up at full speed
        >>> bool(sim.pin_positions.min() > 3.0)
        True
        >>> sim.draw(width=320, height=400).shape
        (400, 320, 3)
    """

    def __init__(self, task: Literal["target", "stack"] = "target", *, substeps: int = 10,
                 seed: int | None = None) -> None:
        if task not in TASKS:
            raise ValueError(f"task must be one of {TASKS}, got {task!r}")
        if not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
        self._task = task
        self._substeps = int(substeps)
        self._model = _compile_task_model(task, timestep=CONTROL_DT / self._substeps)
        self._data = mujoco.MjData(self._model)
        self._rng = np.random.default_rng(seed)
        self._renderer: mujoco.Renderer | None = None

        model = self._model
        pin_joints = [model.joint(f"pin{i}") for i in range(NUM_PINS)]
        self._pin_qpos = np.array([j.qposadr[0] for j in pin_joints])
        self._pin_qvel = np.array([j.dofadr[0] for j in pin_joints])
        self._hinge_qpos = np.array([model.joint(f"link{i}_hinge").qposadr[0] for i in range(NUM_PINS - 1)])
        self._slide_qpos = np.array([model.joint(f"link{i}_slide").qposadr[0] for i in range(NUM_PINS - 1)])
        self._bodies = _TASK_BODIES[task]
        # Per object: the (x, y, angle) joints' qpos and dof addresses.
        self._object_qpos = {b: np.array([model.joint(f"{b}_{a}").qposadr[0] for a in ("x", "z", "rot")])
                             for b in self._bodies}
        self._object_qvel = {b: np.array([model.joint(f"{b}_{a}").dofadr[0] for a in ("x", "z", "rot")])
                             for b in self._bodies}
        self._geometry = _read_geometry(model, task)
        self._target = np.zeros(2)
        self.reset()

    # ------------------------------------------------------------------ placing and stepping

    def reset(self, *, rng: np.random.Generator | None = None,
              pin_positions: np.ndarray | None = None,
              ball_xy: np.ndarray | None = None,
              ball_velocity: np.ndarray | None = None,
              target_xy: np.ndarray | None = None,
              box_positions: np.ndarray | None = None,
              box1_offset: float | None = None) -> None:
        """Place the robot and the task's objects; what is not given is drawn at random.

        Random draws, target task: pins uniform over the travel; the ball at a uniform x in
        ``OBJECT_X_RANGE``, dropped at rest from a height in ``BALL_DROP_Y_RANGE``; the target
        uniform over ``OBJECT_X_RANGE`` times ``TARGET_Y_RANGE``. Stack task, as the original
        robotic-drl task: pins at the bottom of the travel (a flat membrane); box 0 resting on
        it and box 1's centre ``BOX1_DROP_HEIGHT_IN_SIDES`` box sides above its surface, each at
        an independent uniform x in ``OBJECT_X_RANGE`` (so box 1 falls onto box 0 when their x
        ranges overlap). Pins start at rest, holding their positions. Given positions are used
        as they are: an object placed inside the membrane is pushed out by the contacts.

        Keyword Args:
            rng: generator for the random draws (defaults to the one seeded at construction).
            pin_positions: ``(5,)`` pin positions within :attr:`travel`.
            ball_xy, ball_velocity: ``(2,)`` ball centre and velocity (target task only).
            target_xy: ``(2,)`` target point (target task only).
            box_positions: ``(2, 2)`` box centres, one row per box, boxes upright and at rest
                (stack task only).
            box1_offset: random stack starts only: box 1's x uniform within this distance (u) of
                box 0's, inside ``OBJECT_X_RANGE``, rather than independent of it (a start-state
                curriculum: the smaller, the more starts land on or next to box 0).
        """
        rng = self._rng if rng is None else rng
        if self._task != "target" and any(v is not None for v in (ball_xy, ball_velocity, target_xy)):
            raise ValueError(f"ball_xy, ball_velocity and target_xy belong to the target task; "
                             f"this simulation runs the {self._task!r} task")
        if self._task != "stack" and (box_positions is not None or box1_offset is not None):
            raise ValueError(f"box_positions and box1_offset belong to the stack task; this simulation runs the "
                             f"{self._task!r} task")
        if box1_offset is not None:
            box1_offset = checked_positive("box1_offset", box1_offset, what="a positive distance in u")
        low, high = self.travel
        if pin_positions is None:
            pins = rng.uniform(low, high, size=NUM_PINS) if self._task == "target" else np.full(NUM_PINS, low)
        else:
            pins = _as_vector(pin_positions, NUM_PINS, "pin_positions")
            if np.any(pins < low) or np.any(pins > high):
                raise ValueError(f"pin_positions must lie within the travel [{low}, {high}], got {pins}")

        data = self._data
        mujoco.mj_resetData(self._model, data)
        self._place_membrane(pins)
        if self._task == "target":
            xy = (np.array([rng.uniform(*OBJECT_X_RANGE), rng.uniform(*BALL_DROP_Y_RANGE)])
                  if ball_xy is None else self._checked_object_xy(ball_xy, "ball_xy", self._geometry.ball_radius))
            velocity = np.zeros(2) if ball_velocity is None else _as_vector(ball_velocity, 2, "ball_velocity")
            self._place_object("ball", xy, velocity)
            self._target = (np.array([rng.uniform(*OBJECT_X_RANGE), rng.uniform(*TARGET_Y_RANGE)])
                            if target_xy is None else _as_vector(target_xy, 2, "target_xy"))
        else:
            boxes = (self._random_box_positions(rng, pins, box1_offset) if box_positions is None
                     else self._checked_boxes(box_positions))
            for body, xy in zip(self._bodies, boxes):
                self._place_object(body, xy, np.zeros(2))
        mujoco.mj_forward(self._model, data)

    def step(self, pin_velocity_command: np.ndarray) -> None:
        """Advance one control period (:attr:`control_dt`) under five pin-velocity commands.

        Args:
            pin_velocity_command: ``(5,)`` commands in ``[-1, 1]``; values outside are clipped.
                A command of 1 drives a pin up at :attr:`max_pin_speed`.
        """
        command = _as_vector(pin_velocity_command, NUM_PINS, "pin_velocity_command")
        self._data.ctrl[:] = np.clip(command, -1.0, 1.0) * self._geometry.max_pin_speed
        mujoco.mj_step(self._model, self._data, nstep=self._substeps)

    # ------------------------------------------------------------------ reading the state

    @property
    def task(self) -> str:
        """``"target"`` or ``"stack"``."""
        return self._task

    @property
    def geometry(self) -> MembraneGeometry:
        """The model's dimensions."""
        return self._geometry

    @property
    def control_dt(self) -> float:
        """Seconds per :meth:`step`."""
        return CONTROL_DT

    @property
    def substeps(self) -> int:
        """Physics steps per :meth:`step`."""
        return self._substeps

    @property
    def travel(self) -> tuple[float, float]:
        """``(low, high)`` pin travel."""
        return self._geometry.travel

    @property
    def max_pin_speed(self) -> float:
        """Pin speed (u/s) commanded by a command of 1."""
        return self._geometry.max_pin_speed

    @property
    def membrane_x(self) -> np.ndarray:
        """``(5,)`` x coordinates of the pins."""
        return self._geometry.pin_x.copy()

    @property
    def time(self) -> float:
        """Simulated seconds since the last :meth:`reset`."""
        return float(self._data.time)

    @property
    def pin_positions(self) -> np.ndarray:
        """``(5,)`` pin positions (heights of the pin heads' centres)."""
        return self._data.qpos[self._pin_qpos].copy()

    @property
    def pin_velocities(self) -> np.ndarray:
        """``(5,)`` pin velocities."""
        return self._data.qvel[self._pin_qvel].copy()

    @property
    def ball_position(self) -> np.ndarray:
        """``(2,)`` ball centre (target task)."""
        return self._object_state("ball", "ball_position", velocity=False)[:2]

    @property
    def ball_velocity(self) -> np.ndarray:
        """``(2,)`` ball velocity (target task)."""
        return self._object_state("ball", "ball_velocity", velocity=True)[:2]

    @property
    def target(self) -> np.ndarray:
        """``(2,)`` target point (target task)."""
        if self._task != "target":
            raise AttributeError(f"target belongs to the target task; this simulation runs the {self._task!r} task")
        return self._target.copy()

    @property
    def box_positions(self) -> np.ndarray:
        """``(2, 2)`` box centres, one row per box (stack task)."""
        return self._box_states("box_positions", velocity=False)[:, :2]

    @property
    def box_velocities(self) -> np.ndarray:
        """``(2, 2)`` box velocities (stack task)."""
        return self._box_states("box_velocities", velocity=True)[:, :2]

    @property
    def box_angles(self) -> np.ndarray:
        """``(2,)`` box angles in radians, counter-clockwise in the drawn view (stack task)."""
        return self._box_states("box_angles", velocity=False)[:, 2]

    def membrane_height(self, x: np.ndarray | float) -> np.ndarray:
        """Height of the membrane's top surface at ``x``: the links' line plus their thickness."""
        return np.interp(x, self._geometry.pin_x, self.pin_positions) + self._geometry.link_radius

    @property
    def model(self) -> mujoco.MjModel:
        """The compiled MuJoCo model (for tools that need more than this API)."""
        return self._model

    @property
    def data(self) -> mujoco.MjData:
        """The MuJoCo data; changing it bypasses this class's checks."""
        return self._data

    # ------------------------------------------------------------------ pictures

    def draw(self, width: int = 480, height: int = 600, *, view: View = "schematic") -> np.ndarray:
        """Draw the current state with OpenCV (no OpenGL needed).

        Args:
            width, height: image size in pixels.

        Keyword Args:
            view: ``"schematic"`` (frame, pins, links, objects and the target on white) or
                ``"camera"`` (what the fixed tracking camera sees: no target, a perspective
                given by :func:`torchrl_mbae_envs.membrane.drawing.camera_homography`).

        Returns:
            A ``(height, width, 3)`` BGR ``uint8`` image.
        """
        boxes = (np.column_stack([self.box_positions, self.box_angles]) if self._task == "stack" else None)
        return draw_scene(
            self._geometry,
            pin_positions=self.pin_positions,
            ball_position=self.ball_position if self._task == "target" else None,
            box_poses=boxes,
            target=self._target if self._task == "target" else None,
            width=width, height=height, view=view,
        )

    def render(self, width: int = 480, height: int = 600, *, camera: str = "front") -> np.ndarray:
        """Render the scene with MuJoCo's OpenGL renderer.

        Returns:
            A ``(height, width, 3)`` RGB ``uint8`` image.

        Raises:
            ValueError: for a size beyond the offscreen buffer set in ``membrane.xml``.
            RuntimeError: when no OpenGL context can be made (no display, no EGL/OSMesa). Use
                :meth:`draw` there.
        """
        max_width, max_height = self._model.vis.global_.offwidth, self._model.vis.global_.offheight
        if not (0 < width <= max_width and 0 < height <= max_height):
            raise ValueError(f"render size must be within the model's offscreen buffer of {max_width}x{max_height} "
                             f"pixels, got {width}x{height}")
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (width, height):
            self.close()
            try:
                self._renderer = mujoco.Renderer(self._model, height=height, width=width)
            except Exception as error:  # mujoco raises FatalError, or a GL backend its own type
                raise RuntimeError(
                    "MuJoCo's renderer needs an OpenGL context, and none could be made here "
                    f"({type(error).__name__}: {error}). Set MUJOCO_GL to 'egl' or 'osmesa' on a "
                    "machine that has them, or use the state-drawn picture: MembraneSim.draw(), "
                    "or render_mode='state_drawn' for the gymnasium environments."
                ) from error
        self._renderer.update_scene(self._data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        """Free the OpenGL renderer, if one was made."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ internals

    def _place_membrane(self, pins: np.ndarray) -> None:
        # Solve the closed chain for the given pin heights: each link pair lies on the straight
        # line between neighbouring pin heads, so the equality constraints start satisfied.
        data, spacing = self._data, np.diff(self._geometry.pin_x)
        rise = np.diff(pins)
        data.qpos[self._pin_qpos] = pins
        data.qpos[self._hinge_qpos] = np.arctan2(rise, spacing)
        data.qpos[self._slide_qpos] = np.hypot(rise, spacing) - spacing
        data.act[:] = pins  # the servos' setpoints: hold the pins where they are

    def _place_object(self, body: str, xy: np.ndarray, velocity: np.ndarray) -> None:
        self._data.qpos[self._object_qpos[body]] = (xy[0], xy[1], 0.0)
        self._data.qvel[self._object_qvel[body]] = (velocity[0], velocity[1], 0.0)

    def _object_state(self, body: str, name: str, *, velocity: bool) -> np.ndarray:
        if body not in self._object_qpos:
            raise AttributeError(f"{name} belongs to the target task; this simulation runs the {self._task!r} task")
        source = self._data.qvel[self._object_qvel[body]] if velocity else self._data.qpos[self._object_qpos[body]]
        return source.copy()

    def _box_states(self, name: str, *, velocity: bool) -> np.ndarray:
        if self._task != "stack":
            raise AttributeError(f"{name} belongs to the stack task; this simulation runs the {self._task!r} task")
        return np.stack([self._object_state(b, name, velocity=velocity) for b in self._bodies])

    def _checked_object_xy(self, xy: np.ndarray, name: str, radius: float) -> np.ndarray:
        xy = _as_vector(xy, 2, name)
        (left, right), (floor, ceiling) = self._geometry.frame_x, self._geometry.frame_y
        if not (left + radius <= xy[0] <= right - radius and floor + radius <= xy[1] <= ceiling - radius):
            raise ValueError(f"{name} must keep the object inside the frame (x in [{left + radius}, "
                             f"{right - radius}], y in [{floor + radius}, {ceiling - radius}]), got {xy}")
        return xy

    def _checked_boxes(self, box_positions: np.ndarray) -> np.ndarray:
        boxes = np.asarray(box_positions, dtype=np.float64)
        if boxes.shape != (2, 2):
            raise ValueError(f"box_positions must have shape (2, 2), got {boxes.shape}")
        return np.stack([self._checked_object_xy(xy, f"box_positions[{i}]", self._geometry.box_half_size)
                         for i, xy in enumerate(boxes)])

    def _random_box_positions(self, rng: np.random.Generator, pins: np.ndarray,
                              box1_offset: float | None) -> np.ndarray:
        if box1_offset is None:
            xs = rng.uniform(*OBJECT_X_RANGE, size=2)
        else:
            low, high = OBJECT_X_RANGE
            box0_x = rng.uniform(low, high)
            xs = np.array([box0_x, rng.uniform(max(low, box0_x - box1_offset), min(high, box0_x + box1_offset))])
        half = self._geometry.box_half_size
        # membrane_height() reads the placed pins; these are about to be placed
        surface = np.interp(xs, self._geometry.pin_x, pins) + self._geometry.link_radius
        return np.column_stack([xs, surface + np.array([half, 2.0 * half * BOX1_DROP_HEIGHT_IN_SIDES])])


def _compile_task_model(task: str, *, timestep: float) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
    for body in {b for bodies in _TASK_BODIES.values() for b in bodies} - set(_TASK_BODIES[task]):
        spec.delete(spec.body(body))
    # Objects sit at the origin so that their slide joints' values are world coordinates.
    for body in _TASK_BODIES[task]:
        spec.body(body).pos = [0.0, 0.0, 0.0]
    spec.option.timestep = timestep
    return spec.compile()


def _read_geometry(model: mujoco.MjModel, task: str) -> MembraneGeometry:
    def inner_face(name: str, axis: int, side: int) -> float:
        geom = model.geom(name)
        return float(geom.pos[axis] + side * geom.size[axis])

    travel = model.jnt_range[model.joint("pin0").id]
    return MembraneGeometry(
        pin_x=np.array([model.body(f"pin{i}").pos[0] for i in range(NUM_PINS)]),
        travel=(float(travel[0]), float(travel[1])),
        pin_radius=float(model.geom("pin0").size[0]),
        link_radius=float(model.geom("link0_a").size[0]),
        link_length=2.0 * float(model.geom("link0_a").size[1]),
        ball_radius=float(model.geom("ball").size[0]) if task == "target" else None,
        box_half_size=float(model.geom("box0").size[0]) if task == "stack" else None,
        frame_x=(inner_face("wall_left", 0, +1), inner_face("wall_right", 0, -1)),
        frame_y=(inner_face("floor", 2, +1), inner_face("ceiling", 2, -1)),
        max_pin_speed=float(model.actuator_ctrlrange[0, 1]),
    )


def _as_vector(value: np.ndarray, size: int, name: str) -> np.ndarray:
    vector = np.asarray(value, dtype=np.float64)
    if vector.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got shape {vector.shape}")
    if not np.all(np.isfinite(vector)):
        raise ValueError(f"{name} must be finite, got {vector}")
    return vector
