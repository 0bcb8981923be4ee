"""Animations of a recorded run: the robot drawn from its bag (matplotlib), written by Pillow.

Each frame of the leg (:class:`LegScene`) shows, in the sagittal plane (forward to the right,
up):

- the two segments from the recorded joint angles ``x1, x2`` (``/joint_states``), the foot
  pinned at the origin, the knee and the body (a disc at the hip);
- the two springs in series with the motors, as zigzag arcs from the motor's side, at the
  spring's rest angle moved by the motor displacement (``x_rest + d``, a square), to its link
  (``x1`` at the foot, ``x2`` at the hip): the arc spans the spring's deflection, so its length
  is the spring torque over ``k``;
- the manifold reference as a ghost: the leg at ``(theta, X_r)`` of the controller state, the
  configuration the Eigenmanifold prescribes for the measured swing angle;
- an energy bar: the controller's model energy ``E(X)`` (``energy`` of the state) against the
  band ``[E-, E+]`` (shaded), the true energy as a tick;
- the simulated time and the playback speed.

Each frame of the quadruped (:class:`QuadrupedScene`) shows, side on:

- the body, a bar from the hind hips to the front hips, at its true pose ``(x, z, psi)``
  (``/body/odometry``, :func:`~softleg_control.bags.reading.load_body`), and each leg's two
  links from the recorded spring angles ``y`` (``/joint_states``) at the absolute angles
  ``x = y - psi`` (``docs/MODEL.md`` sec. 9: the knee ``b (sin x2, cos x2)`` below the hip,
  the foot ``b (sin x1, cos x1)`` below the knee); left legs solid, right legs (which move
  alike in the planar model) pale behind them; the floor at ``z = 0``;
- the manifold reference as a ghost body: the controller state's ``X_<c>`` for each
  coordinate ``c`` it prescribes, its estimate of ``c`` for the mode's own;
- the simulated time, the playback speed and the controller's model energy.

Each frame of a robot given by its description (:class:`ChainScene`, any chain: the run's
``robot_description``) shows, side on (the description's ``x`` to the right, ``z`` up):

- every link as a segment from its parent's frame to its own (its joint), a leaf link on to
  twice its centre of mass (the far end of a uniform rod), from MuJoCo's forward kinematics of
  the recorded joint angles
  (:meth:`~softleg_control.models.description.DescriptionModel.link_poses`);
- the simulated time, the playback speed and the controller's model energy when recorded.

Frame ``k`` shows simulated time ``start + k speed / fps``: ``speed = 1`` is real time. Files:
``.gif`` through matplotlib's ``PillowWriter`` (Pillow), ``.mp4`` through its ``FFMpegWriter``
where an ``ffmpeg`` executable is on ``PATH`` (else a :class:`RecordingError` says so).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softleg_control.bags.leg_metrics import true_energy_series
from softleg_control.bags.reading import BodySeries, Run
from softleg_control.bags.runs import controller_parameters, run_label, run_model
from softleg_control.errors import RecordingError
from softleg_control.models import companion, robot_class

__all__ = ['AnimationResult', 'ChainScene', 'LegScene', 'QuadrupedScene', 'animate',
           'frame_times', 'scene_class', 'still_strip']

FORMATS = ('.gif', '.mp4')
"""File types :func:`animate` writes."""

_LINK = '#3a6fd8'
_BODY = '#d9572f'
_GHOST = '#9a9a9a'
_SPRING = '#2f9e44'
_BAND = '#ffd43b'

SIZE = (6.4, 4.8)
"""Frame size [inch] of the animations and strips."""
DPI = 100.0
"""Pixels per inch of :data:`SIZE`: 640 x 480 frames, in which the springs' zigzags read."""


@dataclass(frozen=True)
class AnimationResult:
    """What :func:`animate` wrote.

    Attributes
    ----------
    path : Path
    frames : int
    fps : float
        Frames per second of the file [1/s].
    speed : float
        Simulated seconds per second of playback.
    size : int
        File size [bytes].
    render_time : float
        Wall time of drawing and encoding [s].
    """

    path: Path
    frames: int
    fps: float
    speed: float
    size: int
    render_time: float


def frame_times(run: Run, fps: float, speed: float = 1.0, start: float = 0.0,
                duration: float | None = None) -> np.ndarray:
    """Simulated times [s] of the frames: ``start + k speed / fps`` within the run.

    Raises
    ------
    RecordingError
        If ``fps`` or ``speed`` is not > 0, or no frame falls within the run.
    """
    if not (fps > 0.0 and math.isfinite(fps)):
        raise RecordingError(f'fps must be > 0, got {fps!r}')
    if not (speed > 0.0 and math.isfinite(speed)):
        raise RecordingError(f'speed must be > 0, got {speed!r}')
    end = float(run.t[-1]) if duration is None else min(float(run.t[-1]), start + duration)
    count = int(math.floor((end - start) * fps / speed + 1e-9)) + 1
    if start < 0.0 or count < 1:
        raise RecordingError(f'no frame between start {start!r} s and {end!r} s of '
                             f'{run.name!r}')
    return start + np.arange(count) * speed / fps


def _nearest(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the last sample of ``t`` at or before each of ``times``."""
    return np.clip(np.searchsorted(t, times + 1e-12, side='right') - 1, 0, len(t) - 1)


def _zigzag(centre, radius: float, a0: float, a1: float, teeth: int = 7) -> np.ndarray:
    """Points ``(n, 2)`` of a zigzag arc about ``centre`` from ``a0`` to ``a1`` [rad].

    Angles from the up axis, positive forward; ``radius`` [m].
    """
    angles = np.linspace(a0, a1, 2 * teeth + 1)
    radii = radius * (1.0 + 0.35 * (np.arange(angles.size) % 2 * 2 - 1))
    return np.column_stack([centre[0] + radii * np.sin(angles),
                            centre[1] + radii * np.cos(angles)])


class _Scene(ABC):
    """What every robot's scene shares: its matplotlib ``figure``, the frame, the release.

    A robot names its scene in its model's ``companions`` (``scene``); :attr:`needs_body`
    scenes take the run's body pose (:func:`~softleg_control.bags.reading.load_body`).
    """

    figure: object
    needs_body: bool = False

    def _check_robot(self, run: Run) -> None:
        """Refuse a run of another robot than the one this scene draws."""
        cls = robot_class(run.parameters.get('simulator', {}))
        if scene_class(run) is not type(self):
            raise RecordingError(f'{run.name!r}: {type(self).__name__} draws another robot, '
                                 f'this bag is of robot {cls.name!r}')

    @abstractmethod
    def draw(self, t: float) -> None:
        """Set the artists to time ``t`` [s] of the run."""

    def image(self, t: float) -> np.ndarray:
        """The frame at ``t`` [s] as an RGB array ``(h, w, 3)``."""
        self.draw(t)
        self.figure.canvas.draw()
        return np.asarray(self.figure.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        """Release the figure."""
        import matplotlib.pyplot as plt

        plt.close(self.figure)


class LegScene(_Scene):
    """The figure of one run and its artists; :meth:`draw` shows simulated time ``t`` [s].

    Parameters
    ----------
    run : Run
        A run of the leg with the controller state (``theta``, ``X_r``, ``energy``).
    size : tuple of float
        Figure size [inch].
    speed : float
        Shown next to the time.

    Raises
    ------
    RecordingError
        If the run is not the leg's or lacks the controller state.
    """

    def __init__(self, run: Run, size: tuple[float, float] = SIZE,
                 speed: float = 1.0) -> None:
        import matplotlib.pyplot as plt

        from softleg_control.config import leg_parameters
        from softleg_control.control.controller import ControllerGains

        self._check_robot(run)
        simulator = run.parameters.get('simulator', {})
        missing = [name for name in ('theta', 'X_r', 'energy') if name not in run.state]
        if missing:
            raise RecordingError(f'{run.name!r}: no controller state {missing} to draw the '
                                 'manifold reference and the energy')
        self.run = run
        self.leg = leg_parameters(simulator) if simulator else run_model(run).params
        self.model = run_model(run)
        gains = ControllerGains.from_parameters(controller_parameters(run))
        self.band = (gains.energy_lower, gains.energy_upper)
        self._state_t = (run.state_t_ns - run.t_ns[0]) * 1e-9
        _, self._true = true_energy_series(run)
        self.speed = speed
        b = self.leg.link_length
        self._rest = 0.5 * self.leg.rest_knee_bend

        self.figure = fig = plt.figure(figsize=size, dpi=100)
        ax = fig.add_axes((0.02, 0.08, 0.70, 0.88))
        ax.set_aspect('equal')
        ax.set_xlim(-1.1 * b, 1.1 * b)
        ax.set_ylim(-0.08 * b, 2.2 * b)
        ax.axis('off')
        ax.axhline(0.0, color='#444444', lw=1.5)
        ax.add_patch(plt.Rectangle((-1.1 * b, -0.08 * b), 2.2 * b, 0.08 * b,
                                   color='#dddddd', lw=0))
        self._ghost, = ax.plot([], [], '-', color=_GHOST, lw=12, alpha=0.5,
                               solid_capstyle='round', label='manifold (theta, X_r)')
        self._springs = [ax.plot([], [], '-', color=_SPRING, lw=3.5, zorder=4)[0]
                         for _ in range(2)]
        self._motors, = ax.plot([], [], 's', color=_SPRING, ms=8, zorder=4,
                                label='motor, spring')
        self._command_t = (run.command_t_ns - run.t_ns[0]) * 1e-9
        self._leg, = ax.plot([], [], '-', color=_LINK, lw=5, solid_capstyle='round',
                             label='leg')
        self._knee, = ax.plot([], [], 'o', color=_LINK, ms=7, mec='white', mew=1.0)
        self._body = plt.Circle((0.0, 0.0), 0.09 * b, color=_BODY, zorder=5)
        ax.add_patch(self._body)
        ax.plot([0.0], [0.0], 'o', color='#222222', ms=7, zorder=6)
        self._clock = ax.text(-1.05 * b, 2.15 * b, '', fontsize=9, va='top', family='monospace')
        ax.text(1.05 * b, 2.15 * b, run_label(run), fontsize=8, va='top', ha='right')
        ax.legend(loc='lower left', fontsize=7, frameon=False, bbox_to_anchor=(0.0, 0.04))

        bar = fig.add_axes((0.80, 0.12, 0.07, 0.80))
        energy = run.state['energy']
        finite = np.concatenate([energy[np.isfinite(energy)], self.band,
                                 self._true[np.isfinite(self._true)]])
        pad = 0.1 * (self.band[1] - self.band[0])
        bar.set_ylim(float(finite.min()) - pad, float(finite.max()) + pad)
        bar.set_xlim(0.0, 1.0)
        bar.set_xticks([])
        bar.axhspan(*self.band, color=_BAND, alpha=0.6, lw=0)
        bar.tick_params(labelsize=7)
        bar.set_title('E [J]', fontsize=8)
        self._bar = bar.bar([0.5], [0.0], width=0.6, color=_LINK, bottom=0.0)[0]
        self._bar_floor = bar.get_ylim()[0]
        self._true_tick, = bar.plot([0.05, 0.95], [np.nan, np.nan], color=_BODY, lw=2)

    def _points(self, x1: float, x2: float) -> np.ndarray:
        b = self.leg.link_length
        knee = (b * math.sin(x1), b * math.cos(x1))
        hip = (knee[0] + b * math.sin(x2), knee[1] + b * math.cos(x2))
        return np.array([(0.0, 0.0), knee, hip])

    def draw(self, t: float) -> None:
        """Update the artists to simulated time ``t`` [s] (the samples at or before it)."""
        run = self.run
        i = int(_nearest(run.t, np.array([t]))[0])
        j = int(_nearest(self._state_t, np.array([t]))[0])
        x1, x2 = run.position[i]
        points = self._points(x1, x2)
        self._leg.set_data(points[:, 0], points[:, 1])
        self._knee.set_data([points[1, 0]], [points[1, 1]])
        self._body.center = tuple(points[2])
        b = self.leg.link_length
        d1, d2 = (0.0, 0.0)
        if len(run.command):
            d1, d2 = run.command[int(_nearest(self._command_t, np.array([t]))[0])]
        # spring 1 about the foot on x1 (rest +phi0/2); spring 2 about the hip on x2 (rest
        # -phi0/2), drawn on the link's hip-to-knee direction pi + x2
        motor = (self._rest + d1, math.pi - self._rest + d2)
        self._springs[0].set_data(*_zigzag(points[0], 0.3 * b, motor[0], x1).T)
        self._springs[1].set_data(*_zigzag(points[2], 0.3 * b, motor[1], math.pi + x2).T)
        self._motors.set_data(
            [points[0, 0] + 0.3 * b * math.sin(motor[0]),
             points[2, 0] + 0.3 * b * math.sin(motor[1])],
            [points[0, 1] + 0.3 * b * math.cos(motor[0]),
             points[2, 1] + 0.3 * b * math.cos(motor[1])])
        theta, reference = run.state['theta'][j], run.state['X_r'][j]
        if math.isfinite(theta) and math.isfinite(reference):
            g1, g2 = self.model.polar_to_joint(theta, reference)
            ghost = self._points(float(g1), float(g2))
            self._ghost.set_data(ghost[:, 0], ghost[:, 1])
        energy = run.state['energy'][j]
        floor = self._bar_floor
        self._bar.set_y(floor)
        self._bar.set_height((energy - floor) if math.isfinite(energy) else 0.0)
        self._true_tick.set_ydata([self._true[i]] * 2)
        self._clock.set_text(f't = {t:5.2f} s\n(x{self.speed:g})')


class QuadrupedScene(_Scene):
    """The quadruped's figure and its artists (module docstring); :meth:`draw` shows time ``t``.

    Parameters
    ----------
    run : Run
        A run of the quadruped (``robot: quadruped``) with the controller state.
    body : BodySeries
        The run's ``/body/odometry`` (:func:`~softleg_control.bags.reading.load_body`).
    size : tuple of float
        Figure size [inch].
    speed : float
        Shown next to the time.

    Raises
    ------
    RecordingError
        If the run is not the quadruped's, lacks a joint or the controller state.
    """

    needs_body = True

    def __init__(self, run: Run, body: BodySeries, size: tuple[float, float] = SIZE,
                 speed: float = 1.0) -> None:
        import matplotlib.pyplot as plt

        from softleg_control.description.quadruped import JOINT_NAMES
        from softleg_control.models.quadruped import LEG_NAMES, LEG_SIDES, quadruped_parameters

        self._check_robot(run)
        simulator = run.parameters.get('simulator', {})
        missing = [n for n in JOINT_NAMES if n not in run.joint_names]
        missing += [n for n in ('x', 'z', 'psi', 'energy') if n not in run.state]
        if missing:
            raise RecordingError(f'{run.name!r}: no joint state or controller state {missing}')
        self.run = run
        self.body = body
        self.params = params = quadruped_parameters(simulator)
        self._columns = [run.joint_names.index(n) for n in JOINT_NAMES]
        self._sides = LEG_SIDES
        self._body_t = (body.t_ns - run.t_ns[0]) * 1e-9
        self._state_t = (run.state_t_ns - run.t_ns[0]) * 1e-9
        self.speed = speed
        b, a = params.leg.link_length, params.hip_offset
        x = body.q[0]
        left, right = float(x.min()) - a - 1.6 * b, float(x.max()) + a + 1.6 * b
        top = float(body.q[1].max()) + a + 0.3 * b

        self.figure = fig = plt.figure(figsize=size, dpi=100)
        ax = fig.add_axes((0.02, 0.02, 0.96, 0.96))
        ax.set_aspect('equal')
        ax.set_xlim(left, right)
        ax.set_ylim(-0.3 * b, top)
        ax.axis('off')
        ax.axhline(0.0, color='#444444', lw=1.5)
        ax.add_patch(plt.Rectangle((left, -0.3 * b), right - left, 0.3 * b,
                                   color='#dddddd', lw=0))
        self._ghost, = ax.plot([], [], '-', color=_GHOST, lw=10, alpha=0.5,
                               solid_capstyle='round', label='manifold body')
        self.legs = {}
        for i, leg in enumerate(LEG_NAMES):
            behind = leg.endswith('right')
            self.legs[leg], = ax.plot([], [], 'o-', color=_LINK, lw=2.5 if behind else 4,
                                      ms=4, alpha=0.35 if behind else 1.0,
                                      solid_capstyle='round', zorder=3 if behind else 4,
                                      label=None if behind or i else 'legs (right pale)')
        self._bar, = ax.plot([], [], '-', color=_BODY, lw=8, solid_capstyle='round', zorder=5,
                             label='body')
        self._clock = ax.text(left + 0.05 * b, top - 0.05 * b, '', fontsize=8, va='top',
                              family='monospace')
        controller = run.parameters.get('controller', {})
        ax.text(right - 0.05 * b, top - 0.05 * b, f'{controller.get("mode", "")} mode, target '
                f'{controller.get("amplitude_target", math.nan):g}', fontsize=7, va='top',
                ha='right')
        ax.legend(loc='lower center', fontsize=7, frameon=False, ncol=3,
                  bbox_to_anchor=(0.5, -0.02))

    def _hips(self, x: float, z: float, psi: float) -> np.ndarray:
        """Hips ``(4, 2)`` [m] of the body at ``(x, z, psi)``: ``s a`` along its axis."""
        a = self.params.hip_offset
        return np.array([(x + s * a * math.cos(psi), z + s * a * math.sin(psi))
                         for s in self._sides])

    def leg_points(self, t: float) -> dict[str, np.ndarray]:
        """Hip, knee and foot ``(3, 2)`` [m] of each leg at time ``t`` [s] (as drawn)."""
        run = self.run
        i = int(_nearest(run.t, np.array([t]))[0])
        x, z, psi = self.body.q[:, int(_nearest(self._body_t, np.array([t]))[0])]
        y = run.position[i, self._columns]
        b = self.params.leg.link_length
        points = {}
        for k, (leg, hip) in enumerate(zip(self.legs, self._hips(x, z, psi), strict=True)):
            x1, x2 = y[2 * k] - psi, y[2 * k + 1] - psi
            knee = hip - b * np.array([math.sin(x2), math.cos(x2)])
            points[leg] = np.array([hip, knee, knee - b * np.array([math.sin(x1),
                                                                    math.cos(x1)])])
        return points

    def draw(self, t: float) -> None:
        """Update the artists to simulated time ``t`` [s] (the samples at or before it)."""
        points = self.leg_points(t)
        for leg, line in self.legs.items():
            line.set_data(points[leg][:, 0], points[leg][:, 1])
        front, hind = points['front_left'][0], points['hind_left'][0]
        self._bar.set_data([hind[0], front[0]], [hind[1], front[1]])
        state = self.run.state
        j = int(_nearest(self._state_t, np.array([t]))[0])
        pose = [state.get(f'X_{c}', state[c])[j] for c in ('x', 'z', 'psi')]
        if all(math.isfinite(v) for v in pose):
            hips = self._hips(*pose)
            self._ghost.set_data([hips[2, 0], hips[0, 0]], [hips[2, 1], hips[0, 1]])
        self._clock.set_text(f't = {t:5.2f} s (x{self.speed:g})\n'
                             f'E = {state["energy"][j]:.3f} J')


class ChainScene(_Scene):
    """Any robot description's figure (module docstring); :meth:`draw` shows time ``t``.

    Parameters
    ----------
    run : Run
        A run whose simulator parameters carry ``robot_description`` (and ``springs_file``).
    size : tuple of float
        Figure size [inch].
    speed : float
        Shown next to the time.

    Raises
    ------
    RecordingError
        If the run has no description or lacks one of its joints.
    """

    def __init__(self, run: Run, size: tuple[float, float] = SIZE,
                 speed: float = 1.0) -> None:
        import matplotlib.pyplot as plt

        from softleg_control.models import model_from_parameters

        self._check_robot(run)
        simulator = run.parameters.get('simulator', {})
        self.model = model = model_from_parameters(simulator)
        missing = [n for n in model.joints if n not in run.joint_names]
        if missing:
            raise RecordingError(f'{run.name!r}: no joint state of {missing}')
        self.run = run
        self._columns = [run.joint_names.index(n) for n in model.joints]
        parents = model.link_parents
        # the bones: parent to child frames apart (a rigid distance: at the first state as ever)
        first, _ = model.from_joints(run.position[0, self._columns],
                                     np.zeros(len(self._columns)))
        rest, _ = model.link_poses(np.asarray(first, dtype=float))
        self._bones = [(parent, link) for link, parent in enumerate(parents)
                       if parent >= 0 and np.linalg.norm(rest[link] - rest[parent]) > 1e-9]
        self._tips = {i: 2.0 * centre for i, centre in enumerate(model.link_centres)
                      if i not in parents}
        self._state_t = (run.state_t_ns - run.t_ns[0]) * 1e-9
        self._energy = run.state.get('energy')
        self.speed = speed
        # the extent of every drawn point over (up to) 200 frames of the run
        drawn = [self.segments(float(t)) for t in np.linspace(run.t[0], run.t[-1], 200)]
        extent = np.concatenate(drawn).reshape(-1, 2)
        low, high = extent.min(axis=0), extent.max(axis=0)
        pad = 0.1 * float(max(high - low)) + 1e-3
        low, high = low - pad, high + pad

        self.figure = fig = plt.figure(figsize=size, dpi=100)
        ax = fig.add_axes((0.02, 0.02, 0.96, 0.96))
        ax.set_aspect('equal')
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.axis('off')
        self._links = [ax.plot([], [], 'o-', color=_LINK, lw=4, ms=5, solid_capstyle='round')[0]
                       for _ in drawn[0]]
        self._clock = ax.text(low[0] + 0.02 * (high[0] - low[0]), high[1], '', fontsize=8,
                              va='top', family='monospace')
        ax.text(high[0], high[1], run_label(run), fontsize=7, va='top', ha='right')

    def segments(self, t: float) -> np.ndarray:
        """The drawn segments ``(segments, 2, 2)`` [m] (side view ``x, z``) at time ``t`` [s].

        A parent's frame to each child's apart from it (the parent link's body, up to the
        child's joint), then each leaf link's frame to twice its centre of mass.
        """
        i = int(_nearest(self.run.t, np.array([t]))[0])
        model = self.model
        q, _ = model.from_joints(self.run.position[i, self._columns],
                                 np.zeros(len(self._columns)))
        positions, rotations = model.link_poses(np.asarray(q, dtype=float))
        segments = [(positions[parent], positions[link]) for parent, link in self._bones]
        segments += [(positions[leaf], positions[leaf] + _rotate(rotations[leaf], tip))
                     for leaf, tip in self._tips.items()]
        return np.array(segments)[:, :, [0, 2]]

    def draw(self, t: float) -> None:
        """Update the artists to simulated time ``t`` [s] (the samples at or before it)."""
        segments = self.segments(t)
        for segment, line in zip(segments, self._links, strict=True):
            line.set_data(segment[:, 0], segment[:, 1])
        text = f't = {t:5.2f} s (x{self.speed:g})'
        if self._energy is not None and len(self._energy):
            j = int(_nearest(self._state_t, np.array([t]))[0])
            text += f'\nE = {self._energy[j]:.4f} J'
        self._clock.set_text(text)


def _rotate(quaternion: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``vector`` turned by the unit ``quaternion`` ``(w, x, y, z)``."""
    import mujoco

    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(vector, dtype=float), quaternion)
    return out


def scene_class(run: Run) -> type[_Scene]:
    """The scene class of ``run``'s robot (its model's ``scene`` companion).

    Raises
    ------
    RecordingError
        If the robot has no scene (a plug-in model that names none).
    """
    cls = robot_class(run.parameters.get('simulator', {}))
    scene = companion(cls, 'scene')
    if scene is None:
        raise RecordingError(f'{run.name!r}: robot {cls.name!r} has no scene to draw (its '
                             "model's companions name no 'scene')")
    return scene


def _scene(run: Run, body: BodySeries | None, size: tuple[float, float], speed: float = 1.0):
    """The scene of ``run``'s robot (:func:`scene_class`), with ``body`` where it needs one."""
    scene = scene_class(run)
    if not scene.needs_body:
        return scene(run, size, speed)
    if body is None:
        raise RecordingError(f'{run.name!r}: {scene.__name__} draws the body at its '
                             '/body/odometry pose; pass body (load_body of the bag)')
    return scene(run, body, size, speed)


def animate(run: Run, path: str | Path, *, speed: float = 1.0, fps: float = 15.0,
            start: float = 0.0, duration: float | None = None, dpi: float = DPI,
            size: tuple[float, float] = SIZE,
            body: BodySeries | None = None) -> AnimationResult:
    """Write the animation of ``run`` to ``path`` (``.gif`` or ``.mp4``; module docstring).

    Parameters
    ----------
    speed : float
        Simulated seconds per playback second (1: real time).
    fps : float
        Frames per second of the file.
    start, duration : float
        The simulated time span shown [s] (default: all of the run).
    dpi : float
        Pixels per inch of ``size`` [inch].
    body : BodySeries, optional
        The body pose of a quadruped run (:func:`~softleg_control.bags.reading.load_body`).

    Raises
    ------
    RecordingError
        On an unknown suffix, a missing ``ffmpeg`` for ``.mp4``, bad ``fps``/``speed``, or a
        run the scenes cannot draw (a quadruped without ``body``).
    """
    from matplotlib import animation

    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise RecordingError(f'animation file {str(path)!r}: the suffix must be one of '
                             f'{list(FORMATS)}')
    if path.suffix.lower() == '.mp4':
        if not animation.writers.is_available('ffmpeg'):
            raise RecordingError(f'{str(path)!r}: .mp4 needs an ffmpeg executable on PATH '
                                 '(none found); write a .gif instead')
        writer = animation.FFMpegWriter(fps=fps)
    else:
        writer = animation.PillowWriter(fps=fps)
    times = frame_times(run, fps, speed, start, duration)
    begin = time.perf_counter()
    scene = _scene(run, body, size, speed)
    try:
        movie = animation.FuncAnimation(scene.figure, scene.draw, frames=times,
                                        cache_frame_data=False)
        path.parent.mkdir(parents=True, exist_ok=True)
        movie.save(path, writer=writer, dpi=dpi)
    finally:
        scene.close()
    return AnimationResult(path, len(times), float(fps), float(speed), path.stat().st_size,
                           time.perf_counter() - begin)


def still_strip(run: Run, path: str | Path, times, *, dpi: float = DPI,
                size: tuple[float, float] = SIZE, body: BodySeries | None = None) -> Path:
    """Write the frames at simulated ``times`` [s] side by side as one PNG (Pillow).

    ``body``: as for :func:`animate`.
    """
    from PIL import Image

    scene = _scene(run, body, size)
    try:
        scene.figure.set_dpi(dpi)
        images = [scene.image(float(t)) for t in times]
    finally:
        scene.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.concatenate(images, axis=1)).save(path, optimize=True)
    return path
