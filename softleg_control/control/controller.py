"""The Eigenmanifold controller step: joint positions in, motor displacements out (no ROS).

The paper's control law (eq. 2) for any :class:`~softleg_control.models.base.MechanicalModel`
and one of its modes (``docs/MODEL.md`` section 10). One :meth:`Controller.step` does
everything a control period needs, so that the ROS node, the headless runner and the bag replay
run the very same code:

1. validate the measurement (``m`` finite joint positions, a stamp later than the previous one);
2. ``dt = (t_ns - t_prev_ns) * 1e-9`` [s] from the integer stamps;
3. joint velocities by the high-pass filter (:mod:`softleg_control.control.estimation`);
4. the state ``(q, q_dot)`` by the model's joint map (for the leg the polar
   ``(theta, r, theta_dot, r_dot)``);
5. the manifold reference ``(X, Xdot) = embedding.reference(x_m, x_m_dot)``: every non-modal
   coordinate from the polynomial, the modal one its own reference;
6. energy on the manifold ``E = E(X, Xdot)`` and the regulator's ``(tau_E, alpha)``
   (:mod:`softleg_control.control.regulators`), gated on ``u = x_m - x_m*`` (``theta`` for the
   massless leg, whose equilibrium is upright);
7. generalized forces ``tau_q = M(q) P (kp (X - q) + kd (Xdot - q_dot)) + alpha tau_E e_m``:
   the PD term through the model's full mass matrix, on the linear modes the velocity filter
   resolves (``P``, :func:`resolved_projection`; ``P = I`` for softleg's legs and quadrupeds),
   the energy term a generalized force [N m for the leg] on the modal coordinate alone (so the
   paper's ``alpha`` values keep their meaning); for the massless leg ``M = m diag(r^2, 1)``
   and this is ``tau_r = m (kp (X - r) + kd (Xdot - r_dot))``, ``tau_theta = alpha tau_E``;
8. joint torques by the model's map (``J^T tau_q`` for the leg), displacements ``tau_i / k_i``
   [rad], each clipped to ``[-max_displacement, max_displacement]``.

When a step cannot produce a trustworthy command it returns the **safe command**, zero
displacement on every joint (the springs alone act), with a :class:`Status` and a reason:

- ``FIRST_SAMPLE``: no previous sample, hence no velocity estimate; the filter is seeded;
- ``STALE``: more than ``state_timeout`` since the previous accepted sample; the velocity
  estimate is stale, the filter is seeded again from this sample;
- ``BAD_INPUT``: the measurement is malformed (missing, duplicated or extra-length joints,
  non-finite values, or a position beyond ``max_joint_angle``, which no joint of softleg's
  robots reaches: an outlier that would otherwise poison the velocity filter for seconds or,
  near the float range, for good); the controller state is unchanged;
- ``BAD_STAMP``: the stamp equals the previous one (state unchanged) or precedes it (the clock
  jumped back, e.g. a restarted simulator: the filter is seeded again from this sample);
- ``SINGULAR``: the model's margin to its singularity (:meth:`MechanicalModel.margin
  <softleg_control.models.base.MechanicalModel.margin>`: the smallest knee bend ``x1 - x2`` of
  softleg's legs, the distance to the joint limits of a description) is below
  ``min_knee_bend``, or the model refuses the state; velocities keep being estimated;
- ``BAD_STATE``: the model refuses a derived quantity (e.g. the manifold reference ``X``
  outside the leg's reach).

Live parameter changes replace :attr:`Controller.gains` between steps.

Compiled path: when the model has a compiled control step (:meth:`MechanicalModel.control_kernel
<softleg_control.models.base.MechanicalModel.control_kernel>`, the leg's), :meth:`Controller.step`
runs it with the energy law's compiled twin (:mod:`softleg_control.control.kernels`,
:mod:`softleg_control.control.energy_law`: the same operations, bit for bit) and this module's
Python code only for the samples it declines (every status but ``OK``), the models without a
kernel, and a velocity cutoff below one of the model's modes (the PD term then projected,
:func:`resolved_projection`). ``Controller(..., compiled=False)`` runs the Python code alone,
the reference ``test/test_fuzz_controller.py`` holds the kernel to on any stream.
"""

from __future__ import annotations

import enum
import math
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, make_dataclass, replace
from typing import Any

import numpy as np

from softleg_control.control import kernels
from softleg_control.control.estimation import VelocityEstimator
from softleg_control.control.laws import saturate
from softleg_control.control.modal import modal_torques, normal_mode_reach
from softleg_control.control.regulators import REGULATORS
from softleg_control.errors import ConfigError, ParameterError, SingularStateError, StateError
from softleg_control.jit import NUMBA
from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.models import model_from_parameters
from softleg_control.models.base import MechanicalModel
from softleg_control.validation import check_settings, setting

__all__ = ['ControllerGains', 'Status', 'ControllerOutput', 'Controller', 'select_joints',
           'controller_from_parameters', 'model_from_parameters', 'state_fields',
           'DEFAULT_EMBEDDING_ORDER', 'DEFAULT_EMBEDDING_AMPLITUDE', 'DOMAIN_MARGIN',
           'ENERGY_REFERENCES', 'absolute_band', 'task_domain', 'resolved_projection']

DEFAULT_EMBEDDING_ORDER = 4
"""Polynomial order of the embedding fitted at start-up (the paper's)."""

DEFAULT_EMBEDDING_AMPLITUDE = 0.0
"""Amplitude of the fit domain of the embedding fitted at start-up (units of the modal
coordinate); 0 = from the task (:func:`task_domain`)."""

DOMAIN_MARGIN = 1.3
"""Fit domain over the swing the task asks for (:func:`task_domain`), dimensionless.

The swing exceeds the band's: the bang-bang law injects up to ``alpha (window_upper -
window_lower)`` per gate pass after ``E`` has crossed ``E-``, the start and pushes leave the
manifold, and the PD term acts on the reference the polynomial gives there. The margin leaves
room for these and keeps the domain near the swing, where the polynomial is most accurate (a
fixed domain far beyond the swing bends the polynomial off the orbits the leg runs on:
``bench/bench_fit_domain.py``)."""

NAN = math.nan

ENERGY_REFERENCES = ('absolute', 'equilibrium')
"""Values of ``energy_reference``: the band as energies, or as energies above the equilibrium."""

def resolved_projection(model: MechanicalModel, mode_frequency: float,
                        cutoff_hz: float) -> np.ndarray | None:
    """The PD term's projection onto the linear modes the velocity estimate resolves, or None.

    ``P = V_r W_r``, shape (n, n): ``V_r`` the shapes (columns) of the linear modes at the
    equilibrium (:meth:`MechanicalModel.linear_modes`) whose frequency ``omega_j`` [rad/s] is at
    most ``max(2 pi cutoff_hz, mode_frequency)``, ``W_r`` their rows of ``V^-1 = V^T M*``. ``P
    a`` keeps the components of an acceleration ``a`` along those modes and drops the others'.
    None when every mode is resolved (``P = I``: the PD term as the paper writes it).

    Why. Above the high-pass filter's cutoff ``wc = 2 pi cutoff_hz`` the velocity estimate of a
    mode of frequency ``w`` tends to ``wc x`` (:mod:`~softleg_control.control.estimation`): the
    ``kd`` term acts on it as a stiffness, not as damping, and behind the sample-and-hold delay
    (``w dt / 2``) as a negative damping; a stiff chain (the n-link tentacle) has modes up to
    far above the control rate, which the PD term then pumps, and the torques it asks for them
    saturate the motors, whose clipping joint by joint pumps them faster still
    (``test/test_tentacle_loop.py``, BENCHMARKS.md). Left alone, such a mode is the model's own
    passive spring-mass oscillation. The controlled mode is always kept.

    Parameters
    ----------
    model : MechanicalModel
        The robot.
    mode_frequency : float
        Linear frequency of the controlled mode [rad/s].
    cutoff_hz : float
        The velocity filter's cutoff [Hz], > 0.
    """
    modes = model.linear_modes()
    resolved = modes.frequencies <= max(2.0 * math.pi * cutoff_hz, mode_frequency)
    if resolved.all():
        return None
    shapes = modes.shapes
    return shapes[:, resolved] @ np.linalg.inv(shapes)[resolved, :]


def state_fields(model: MechanicalModel, modal: int) -> tuple[str, ...]:
    """Names of the controller state message (``~/state``) for ``model`` and its mode.

    The coordinates and their rates, the reference ``X_<c>``, ``X_dot_<c>`` of each non-modal
    coordinate ``c``, ``energy``, ``tau_E``, ``alpha``, the generalized forces ``tau_<c>``, the
    displacements ``d1 .. dm`` (joint order) and ``status`` last; for the leg ``theta, r,
    theta_dot, r_dot, X_r, X_dot_r, energy, tau_E, alpha, tau_theta, tau_r, d1, d2, status``.
    Each is a :meth:`ControllerOutput.value` name.
    """
    names = model.coordinates
    others = [c for i, c in enumerate(names) if i != modal]
    return (names + tuple(f'{c}_dot' for c in names) + tuple(f'X_{c}' for c in others)
            + tuple(f'X_dot_{c}' for c in others) + ('energy', 'tau_E', 'alpha')
            + tuple(f'tau_{c}' for c in names)
            + tuple(f'd{i + 1}' for i in range(len(model.joints))) + ('status',))


@dataclass(frozen=True)
class _CommonGains:
    """Every setting of the controller step that may change between steps, validated.

    The common settings below and, composed in (:data:`ControllerGains`), the own settings of
    every registered energy law (:data:`~softleg_control.control.regulators.REGULATORS`; the
    adaptive law's ``alpha_max``, ``adaptation_kp``, ``adaptation_ki``, ``amplitude_target``:
    :class:`~softleg_control.control.adaptive.AdaptiveSettings`).

    The ``range`` in each field's metadata is the closed interval a value must lie in (the node
    turns it into its parameter descriptor); stricter and cross-field rules are checked in
    ``__post_init__``: ``energy_lower < energy_upper``, ``window_lower < 0 < window_upper``,
    ``velocity_cutoff_hz``, ``max_displacement``, ``state_timeout`` and ``min_knee_bend`` > 0.
    The ranges are not sized for one robot: what a model declares (its joints' efforts) is
    checked by :meth:`Controller.check_gains`, and a model's own defaults
    (:meth:`MechanicalModel.controller_defaults
    <softleg_control.models.base.MechanicalModel.controller_defaults>`) replace the leg's.

    Attributes
    ----------
    kp, kd : float
        PD gains onto the manifold [1/s^2], [1/s].
    alpha : float
        Energy action gain [N m]: ``tau_theta = alpha * tau_E`` (fixed-gain regulators).
    energy_lower, energy_upper : float
        Energy band ``[E-, E+]`` [J], any sign: absolute, or from the equilibrium energy
        (``energy_reference``).
    energy_reference : str
        ``absolute`` (the band is energies) or ``equilibrium`` (the band is energies above the
        model's equilibrium energy, :meth:`MechanicalModel.equilibrium_energy`).
    window_lower, window_upper : float
        Gate on theta [rad] (paper eq. 3), ``window_lower < 0 < window_upper``.
    velocity_cutoff_hz : float
        Cutoff of the high-pass velocity filter [Hz].
    max_displacement : float
        Clip of each motor displacement [rad].
    state_timeout : float
        A gap between stamps longer than this [s] restarts the velocity filter (the node's
        watchdog uses it too).
    min_knee_bend : float
        Smallest margin to the model's singularity [rad] that gets a command
        (:meth:`MechanicalModel.margin`: the knee bend ``x1 - x2`` of softleg's legs); below it,
        the safe command.
    max_joint_angle : float
        Largest plausible ``|joint position|`` [rad] (2 pi for the leg: its links stay within
        ``pi + fall angle``); beyond it the measurement is bad input.
    regulator : str
        Name in :data:`softleg_control.control.regulators.REGULATORS`.
    """

    kp: float = setting(400.0, '1/s^2', 0.0, 1e5, 'PD stiffness gain on r - X')
    kd: float = setting(40.0, '1/s', 0.0, 1e4, 'PD damping gain on r_dot - X_dot')
    alpha: float = setting(0.5, 'N m', 0.0, 1e6, 'energy action gain: tau_theta = alpha tau_E')
    energy_lower: float = setting(21.0, 'J', -1e12, 1e12, 'lower end E- of the energy band')
    energy_upper: float = setting(22.0, 'J', -1e12, 1e12, 'upper end E+ of the energy band')
    window_lower: float = setting(-0.1, 'rad', -math.pi, 0.0,
                                'lower end of the gate on theta (< 0)')
    window_upper: float = setting(0.1, 'rad', 0.0, math.pi, 'upper end of the gate on theta (> 0)')
    velocity_cutoff_hz: float = setting(20.0, 'Hz', 0.0, 1e4,
                                      'cutoff of the high-pass velocity filter (> 0)')
    max_displacement: float = setting(0.5, 'rad', 0.0, 1e6,
                                    'saturation of each motor displacement (> 0)')
    state_timeout: float = setting(0.1, 's', 0.0, 60.0,
                                 'gap after which the velocity estimate is stale (> 0)')
    min_knee_bend: float = setting(0.1, 'rad', 0.0, 1e3,
                                 'smallest margin to the singularity controlled (> 0): the knee '
                                 'bend x1 - x2 of a leg (straight = 0), joint limits else')
    max_joint_angle: float = setting(2.0 * math.pi, 'rad', 0.0, 1e6,
                                     'largest plausible |joint position| (> 0); beyond: bad input')
    energy_reference: str = field(default='absolute', metadata={
        'unit': '', 'description': 'the energy band is absolute, or above the equilibrium '
                                   f'energy: one of {list(ENERGY_REFERENCES)}'})
    regulator: str = field(default='bang_bang', metadata={
        'unit': '', 'description': f'energy regulator, one of {sorted(REGULATORS)}'})

    def __post_init__(self) -> None:
        if not isinstance(self.regulator, str) or self.regulator not in REGULATORS:
            raise ParameterError(
                f'regulator must be one of {sorted(REGULATORS)}, got {self.regulator!r}')
        if (not isinstance(self.energy_reference, str)
                or self.energy_reference not in ENERGY_REFERENCES):
            raise ParameterError(f'energy_reference must be one of {list(ENERGY_REFERENCES)}, '
                                 f'got {self.energy_reference!r}')
        check_settings(self)
        for name in ('velocity_cutoff_hz', 'max_displacement', 'state_timeout', 'min_knee_bend',
                     'max_joint_angle'):
            if getattr(self, name) <= 0.0:
                raise ParameterError(f'{name} must be > 0, got {getattr(self, name)!r}')
        if not self.energy_lower < self.energy_upper:
            raise ParameterError(
                f'energy_lower must be < energy_upper, got {self.energy_lower!r} J >= '
                f'{self.energy_upper!r} J')
        if not self.window_lower < 0.0:
            raise ParameterError(f'window_lower must be < 0 rad, got {self.window_lower!r}')
        if not self.window_upper > 0.0:
            raise ParameterError(f'window_upper must be > 0 rad, got {self.window_upper!r}')

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> _CommonGains:
        """Gains from flat parameters (e.g. :func:`softleg_control.config.load_parameters`).

        Keys that are not fields of this class are ignored; missing fields take the defaults.

        Raises
        ------
        ParameterError
            If a value is invalid.
        """
        names = {spec.name for spec in fields(cls)}
        return cls(**{name: value for name, value in params.items() if name in names})


ControllerGains = make_dataclass(
    'ControllerGains',
    [(spec.name, spec.type, field(default=spec.default, metadata=spec.metadata))
     for regulator in REGULATORS.values() if regulator.settings is not None
     for spec in fields(regulator.settings)],
    bases=(_CommonGains,), frozen=True)
"""The controller's settings: the common ones (:class:`_CommonGains`, documented there) and
every registered energy law's own, composed into one frozen dataclass."""
ControllerGains.__doc__ = _CommonGains.__doc__
ControllerGains.__module__ = __name__


class Status(enum.IntEnum):
    """Outcome of a controller step; every status but ``OK`` comes with the safe command."""

    OK = 0
    FIRST_SAMPLE = 1
    STALE = 2
    BAD_INPUT = 3
    BAD_STAMP = 4
    SINGULAR = 5
    BAD_STATE = 6


@dataclass(frozen=True, slots=True)
class ControllerOutput:
    """Result of one controller step: the command and the values it was computed from.

    Quantities the step did not reach (safe command) are empty tuples or NaN. Every value has a
    name (:meth:`value`, :func:`state_fields`), also readable as an attribute: ``out.theta``,
    ``out.r_dot``, ``out.X_r``, ``out.tau_theta``, ``out.d1`` for the leg.

    Attributes
    ----------
    t_ns : int
        Stamp of the measurement [ns].
    status : Status
        ``Status.OK`` or why the safe command was sent.
    reason : str
        Human-readable reason for a safe command ('' when OK).
    command : tuple of float
        Commanded motor displacements [rad], joint order (zeros for the safe command).
    coordinates : tuple of str
        Names of ``q`` (the model's).
    dt : float
        Time since the previous accepted sample [s].
    joint_rates : tuple of float
        Estimated joint rates [rad/s].
    q, q_dot : tuple of float
        Estimated state (units of the model's coordinates, and per second).
    X, X_dot : tuple of float
        Manifold reference, full vectors in ``q`` order (the modal entries are the state's, the
        resolved state's where the PD term is projected: :meth:`Controller._control_resolved`).
    energy : float
        ``E(X, X_dot)`` [J].
    tau_E : float
        Regulator output (dimensionless for ``bang_bang``).
    alpha : float
        Gain applied to ``tau_E`` [N m].
    tau_q : tuple of float
        Generalized forces (units of force along each coordinate: [N m], [N] for the leg).
    tau_joints : tuple of float
        Joint torques [N m] before saturation.
    saturated : bool
        Whether a displacement was clipped to ``max_displacement``.
    """

    t_ns: int
    status: Status
    reason: str
    command: tuple[float, ...]
    coordinates: tuple[str, ...] = ()
    dt: float = NAN
    joint_rates: tuple[float, ...] = ()
    q: tuple[float, ...] = ()
    q_dot: tuple[float, ...] = ()
    X: tuple[float, ...] = ()
    X_dot: tuple[float, ...] = ()
    energy: float = NAN
    tau_E: float = NAN
    alpha: float = NAN
    tau_q: tuple[float, ...] = ()
    tau_joints: tuple[float, ...] = ()
    saturated: bool = False

    @property
    def safe(self) -> bool:
        """Whether this is the safe (zero) command."""
        return self.status is not Status.OK

    def value(self, name: str) -> float:
        """The value called ``name`` (:func:`state_fields`); NaN where the step did not reach it.

        Raises
        ------
        KeyError
            If no value has that name.
        """
        if name == 'status':
            return float(self.status)
        if name in _OUTPUT_FIELDS or name.startswith('_'):
            if name in ('energy', 'tau_E', 'alpha', 'dt'):
                return getattr(self, name)
            raise KeyError(f'no controller value {name!r}')
        if name[0] == 'd' and name[1:].isdigit():
            return self.command[int(name[1:]) - 1]
        for prefix, vector in (('X_dot_', self.X_dot), ('X_', self.X), ('tau_', self.tau_q)):
            if name.startswith(prefix) and name[len(prefix):] in self.coordinates:
                return _entry(vector, self.coordinates.index(name[len(prefix):]))
        if name in self.coordinates:
            return _entry(self.q, self.coordinates.index(name))
        if name.endswith('_dot') and name[:-4] in self.coordinates:
            return _entry(self.q_dot, self.coordinates.index(name[:-4]))
        raise KeyError(f'no controller value {name!r}')

    def __getattr__(self, name: str) -> float:
        try:
            return self.value(name)
        except (KeyError, IndexError):
            raise AttributeError(name) from None


_OUTPUT_FIELDS = frozenset(ControllerOutput.__dataclass_fields__)


def _entry(vector: tuple[float, ...], index: int) -> float:
    return vector[index] if vector else NAN


def _state_index(coordinates: Sequence[str], names: Sequence[str], joints: int) -> list[int]:
    """Where each of ``names`` (:func:`state_fields`) sits in a flat output.

    The flat tuple of :meth:`Controller.state_values`: ``q + q_dot + X + X_dot + tau_q +
    command + (energy, tau_E, alpha, status)``.
    """
    n = len(coordinates)
    slots = {c: i for i, c in enumerate(coordinates)}
    for k, c in enumerate(coordinates):
        slots.update({f'{c}_dot': n + k, f'X_{c}': 2 * n + k, f'X_dot_{c}': 3 * n + k,
                      f'tau_{c}': 4 * n + k})
    slots.update({f'd{j + 1}': 5 * n + j for j in range(joints)})
    scalars = 5 * n + joints
    slots.update(energy=scalars, tau_E=scalars + 1, alpha=scalars + 2, status=scalars + 3)
    return [slots[name] for name in names]


def select_joints(names: Sequence[str], positions: Sequence[float],
                  joint_names: Sequence[str]) -> tuple[float, ...]:
    """Positions of ``joint_names``, in that order, from a joint state's parallel arrays.

    Joints not in ``joint_names`` are ignored, in any order.

    Raises
    ------
    StateError
        If the arrays differ in length, or a joint of ``joint_names`` is missing or appears
        more than once.
    """
    if len(names) != len(positions):
        raise StateError(f'{len(names)} joint names but {len(positions)} positions')
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in index and name in joint_names:
            raise StateError(f'joint {name!r} appears more than once in {list(names)!r}')
        index[name] = i
    missing = [name for name in joint_names if name not in index]
    if missing:
        raise StateError(f'joints {missing!r} missing from {list(names)!r}')
    return tuple(positions[index[name]] for name in joint_names)


class Controller:
    """Eigenmanifold stabilization and energy regulation of a model's mode, one step at a time.

    Parameters
    ----------
    model : MechanicalModel
        The robot (its parameters must be those the embedding was fitted for).
    embedding : Embedding
        The mode's embedding (:func:`~softleg_control.manifold.embedding.fit_embedding`); its
        ``reference(x_m, x_m_dot)`` is evaluated on floats every step.
    gains : ControllerGains
        Initial settings; replace :attr:`gains` to change them between steps.
    joint_names : sequence of str
        Names of the model's joints, in its joint order, for :meth:`step_joint_state`; the
        model's defaults when omitted.
    compiled : bool
        Whether to run the model's compiled control step where it has one and numba is
        installed (module docstring); False: the Python code alone.

    Raises
    ------
    ParameterError
        If the joint names do not match the model's joint count or repeat, or the embedding
        belongs to another model.
    """

    def __init__(self, model: MechanicalModel, embedding: Embedding,
                 gains: ControllerGains | None = None,
                 joint_names: Sequence[str] | None = None, compiled: bool = True) -> None:
        joint_names = tuple(model.joints if joint_names is None else joint_names)
        m = len(model.joints)
        if len(joint_names) != m or len(set(joint_names)) != m:
            raise ParameterError(f'joint_names must be {m} distinct names for the '
                                 f'{model.name} model, got {list(joint_names)!r}')
        if embedding.model != model.name:
            raise ParameterError(f'the embedding is for the {embedding.model!r} model, not '
                                 f'{model.name!r}')
        if model.coordinates[embedding.modal] != embedding.coordinates[0]:
            raise ParameterError(f'the embedding\'s modal coordinate {embedding.coordinates[0]!r}'
                                 f' is not the coordinate {embedding.modal} of the model, '
                                 f'{list(model.coordinates)}')
        self.model = model
        self.embedding = embedding
        self.joint_names = joint_names
        self.modal = embedding.modal
        self._n = len(model.coordinates)
        self._modal_equilibrium = embedding.modal_equilibrium
        self._stiffness = model.joint_stiffness
        self._safe = (0.0,) * m
        self.state_fields = state_fields(model, self.modal)
        """Names of the controller state message, ``status`` last (:meth:`state_values`)."""
        self._nan = (NAN,) * self._n
        self.state_index = _state_index(model.coordinates, self.state_fields, m)
        """Where each of :attr:`state_fields` sits in :meth:`flat_values`."""
        self._estimator = VelocityEstimator(m)
        self._gains = gains if gains is not None else ControllerGains()
        self.check_gains(self._gains)
        self._active = self._absolute(self._gains)
        self._regulator = self._new_regulator(self._gains.regulator)
        """The energy law bound to the model, with its state (the Python step's)."""
        self._mode_frequency = model.mode(embedding.mode, embedding.coordinates[0]).frequency
        self.projection: np.ndarray | None = None
        """The PD term's ``P`` (:func:`resolved_projection`), None for ``P = I``."""
        self._modal_rows: np.ndarray | None = None
        """Where :attr:`projection` is not None: the modal coordinate's row ``p`` of it twice,
        ``[[p, 0], [0, p]]`` (2, 2n), and the offset of the resolved ``(x_m, v_m) = rows @ [q,
        q_dot] + (q*_m - p . q*, 0)``."""
        self._modal_offset: np.ndarray | None = None
        self._pd: np.ndarray | None = None
        """``[kp P, kd P]`` (n, 2n) where :attr:`projection` is not None: the PD term's
        accelerations ``_pd @ [X - q, X_dot - q_dot]`` in one product."""
        self._state = np.zeros(2 * self._n)
        """``[q, q_dot]`` of the step, and ``[X - q, X_dot - q_dot]`` (buffers, resolved step)."""
        self._error = np.zeros(2 * self._n)
        self._resolve(self._gains.velocity_cutoff_hz)
        self._t_ns: int | None = None
        polynomial = isinstance(embedding, Embedding)
        self.kernel = None
        """``(step, constants)`` of the model's compiled step, or None (:meth:`step`; an
        embedding that is not a polynomial :class:`Embedding` runs in Python)."""
        self.tables = embedding.horner_tables() if polynomial else None
        """The embedding's tables the kernel reads."""
        self.gains_array = self._kernel_gains(self._active)
        """The kernel's view of :attr:`gains` (:func:`.kernels.gains_array`)."""
        self.law_kernel = self._law_kernel()
        """The energy law's compiled twin the kernel calls (:attr:`.EnergyLaw.kernel`)."""
        self.clock = np.zeros(2, dtype=np.int64)
        """The kernel's ``[t_prev_ns, seeded]``: while :attr:`compiled`, the filter's and the
        law's state live in :attr:`clock` and :attr:`memory` (``[positions, velocities, law
        state]``)."""
        self.memory = np.zeros(2 * m + self._regulator.law.memory)
        self.out = np.zeros(kernels.output_size(self._n, m))
        """The kernel's output of the last step it did."""
        self._y = np.zeros(m)
        self._slices = kernels.output_slices(self._n, m)
        if compiled:
            self.kernel = self.load_kernel()
            self.law_kernel = self._law_kernel()

    def load_kernel(self) -> tuple[Any, np.ndarray] | None:
        """The model's compiled step, compiled (or loaded from numba's cache) for this controller.

        None without numba, a kernel of the model or a polynomial embedding. Changes nothing of
        the controller (another thread may call it while this one steps); :meth:`use_kernel`
        runs what it returns.
        """
        if not (NUMBA and isinstance(self.embedding, Embedding)):
            return None
        kernel = self.model.control_kernel()
        if kernel is not None:
            step, constants = kernel
            # Compile (or load) now, not at the first sample of a run: a step on no previous
            # sample is declined at once and changes nothing. Through numba's own dispatcher
            # (jit.Jitted's), which compiles even inside jit.python_calls.
            getattr(step, 'dispatcher', step)(
                constants, self.tables, self.gains_array, self._regulator.law.kernel,
                self.modal, self._modal_equilibrium, self._y.copy(), 0,
                np.zeros(2, dtype=np.int64), self.memory.copy(), self.out.copy())
        return kernel

    def use_kernel(self, kernel: tuple[Any, np.ndarray] | None) -> None:
        """Run ``kernel`` (:meth:`load_kernel`'s; None: the Python step) from the next step on.

        Between two steps; the velocity filter's and the law's memory carry over, so the
        commands are those the controller would have given with ``kernel`` from the start.
        """
        if self.compiled:
            self._to_python()
        self.kernel = kernel
        self.law_kernel = self._law_kernel()
        if self.compiled:
            self._to_arrays()

    def flat_values(self, out: ControllerOutput) -> tuple[float, ...]:
        """``q + q_dot + X + X_dot + tau_q + command + (energy, tau_E, alpha, status)`` of ``out``.

        NaN where the step did not reach a value, the status as its code: the head of the
        kernel's output (:data:`~softleg_control.control.kernels.OUTPUT`).
        """
        nan = self._nan
        return ((out.q or nan) + (out.q_dot or nan) + (out.X or nan) + (out.X_dot or nan)
                + (out.tau_q or nan) + out.command
                + (out.energy, out.tau_E, out.alpha, float(out.status)))

    def state_values(self, out: ControllerOutput) -> list[float]:
        """Values of :attr:`state_fields` in ``out`` (NaN where not reached; status as code).

        ``[out.value(name) for name in state_fields]``, read through :meth:`flat_values` by
        :attr:`state_index` (``test/test_controller.py`` checks both agree).
        """
        flat = self.flat_values(out)
        return [flat[i] for i in self.state_index]

    @property
    def gains(self) -> ControllerGains:
        """Current settings; assigning takes effect at the next step."""
        return self._gains

    @gains.setter
    def gains(self, gains: ControllerGains) -> None:
        if not isinstance(gains, ControllerGains):
            raise ParameterError(f'gains must be ControllerGains, got {gains!r}')
        self.check_gains(gains)
        compiled = self.compiled
        if compiled:
            self._to_python()
        previous = self._gains
        if gains.regulator != previous.regulator:
            self._regulator = self._new_regulator(gains.regulator)
        self._gains = gains
        if gains.velocity_cutoff_hz != previous.velocity_cutoff_hz:
            self._resolve(gains.velocity_cutoff_hz)
        elif (gains.kp, gains.kd) != (previous.kp, previous.kd):
            self._set_pd()
        self._active = self._absolute(gains)
        self.gains_array = self._kernel_gains(self._active)
        self.law_kernel = self._law_kernel()
        if self.compiled:
            self._to_arrays()

    def _resolve(self, cutoff_hz: float) -> None:
        """:attr:`projection` for the velocity filter's cutoff ``cutoff_hz`` [Hz]."""
        self.projection = resolved_projection(self.model, self._mode_frequency, cutoff_hz)
        if self.projection is not None:
            rest = np.asarray(self.model.equilibrium(), dtype=float)
            row = self.projection[self.modal]
            self._modal_rows = np.zeros((2, 2 * self._n))
            self._modal_rows[0, :self._n] = self._modal_rows[1, self._n:] = row
            self._modal_offset = np.array((rest[self.modal] - float(row @ rest), 0.0))
        self._set_pd()

    def _set_pd(self) -> None:
        """``_pd`` of :attr:`projection` and the gains' ``kp``, ``kd``."""
        if self.projection is not None:
            self._pd = np.hstack((self._gains.kp * self.projection,
                                  self._gains.kd * self.projection))

    def _new_regulator(self, name: str):
        """A fresh law ``name`` for the model and the embedding's mode."""
        return REGULATORS[name](model=self.model, mode=self.embedding.mode,
                                modal_coordinate=self.embedding.coordinates[0])

    def _absolute(self, gains: ControllerGains) -> ControllerGains:
        """:func:`absolute_band` of ``gains`` for the controller's model."""
        return absolute_band(gains, self.model)

    def _kernel_gains(self, gains: ControllerGains) -> np.ndarray:
        """:attr:`gains_array` of ``gains`` (the energy law's ``params`` included)."""
        return kernels.gains_array(gains, self._regulator.parameters(gains))

    def _law_kernel(self):
        """The energy law's compiled twin where the model's kernel runs, else None."""
        return None if self.kernel is None else self._regulator.law.kernel

    @property
    def compiled(self) -> bool:
        """Whether the next normal step runs the compiled kernel.

        The model has one, and the PD term acts on every mode (:attr:`projection` None): the
        kernels compute the paper's PD; a cutoff below some mode's frequency runs the Python
        step, which projects it.
        """
        return self.kernel is not None and self.projection is None

    def check_gains(self, gains: ControllerGains) -> None:
        """Check what ``gains`` need of the model.

        Where the model declares its joints' efforts (:attr:`MechanicalModel.effort_limits`),
        the energy law's torques (:attr:`.EnergyLaw.torques`: ``alpha`` of ``bang_bang``)
        must not ask more than they give on the modal coordinate at the equilibrium
        (:func:`~.modal.modal_torques`) and ``max_displacement`` not more than
        ``effort_i / k_i``. The law must make its parameters of the gains
        (:attr:`.EnergyLaw.parameters`: e.g. an ``amplitude_target`` with a normal mode).

        Raises
        ------
        ParameterError
            If a setting is beyond the model's efforts, or the law refuses the gains (reason
            in the message).
        """
        law = REGULATORS[gains.regulator]
        efforts = self.model.effort_limits
        if efforts is not None:
            torque = modal_torques(self.model, self.embedding.mode,
                                   self.embedding.coordinates[0])
            for name in law.torques:
                value = getattr(gains, name)
                over = [j for j, (t, e) in enumerate(zip(torque, efforts, strict=True))
                        if abs(t) * value > e]
                if over:
                    j = over[0]
                    raise ParameterError(
                        f'{name} = {value!r} N m needs {abs(torque[j]) * value:.6g} N m of joint '
                        f'{self.joint_names[j]!r}, beyond its effort {efforts[j]!r} N m')
            for j, (e, k) in enumerate(zip(efforts, self._stiffness, strict=True)):
                if gains.max_displacement * k > e:
                    raise ParameterError(
                        f'max_displacement = {gains.max_displacement!r} rad needs '
                        f'{gains.max_displacement * k:.6g} N m of joint {self.joint_names[j]!r},'
                        f' beyond its effort {e!r} N m')
        law.parameters(self._absolute(gains), self.model, self.embedding.mode,
                       self.embedding.coordinates[0])

    def reset(self) -> None:
        """Forget every previous sample (the next step is a first sample) and regulator state."""
        self._estimator.reset()
        self._regulator = self._new_regulator(self._gains.regulator)
        self._t_ns = None
        self.clock[:] = 0
        self.memory[:] = 0.0

    def _safe_output(self, t_ns: int, status: Status, reason: str, **values) -> ControllerOutput:
        return ControllerOutput(t_ns, status, reason, self._safe, self.model.coordinates,
                                **values)

    def step_joint_state(self, names: Sequence[str], positions: Sequence[float],
                         t_ns: int) -> ControllerOutput:
        """:meth:`step` on a joint state's ``name`` / ``position`` arrays (any order, extras)."""
        if len(positions) == len(names) and tuple(names) == self.joint_names:
            return self.step(positions, t_ns)   # already in joint order, no extras
        try:
            selected = select_joints(names, positions, self.joint_names)
        except StateError as err:
            return self._safe_output(t_ns, Status.BAD_INPUT, str(err))
        return self.step(selected, t_ns)

    def step(self, positions: Sequence[float], t_ns: int) -> ControllerOutput:
        """One control step from joint positions [rad] (joint order) stamped ``t_ns`` [ns].

        Never raises on bad input: see the module docstring for the safe command.
        """
        if not self.compiled:
            return self._step(positions, t_ns)
        if type(t_ns) is int and -2**63 <= t_ns < 2**63:
            y = self._y
            try:
                if len(positions) == len(y):
                    y[:] = positions
                    step, constants = self.kernel
                    if step(constants, self.tables, self.gains_array, self.law_kernel,
                            self.modal, self._modal_equilibrium, y, t_ns, self.clock,
                            self.memory, self.out) == kernels.DONE:
                        return self.kernel_output(t_ns)
            except (TypeError, ValueError):
                pass   # not numbers: the Python step says so
        self._to_python()
        out = self._step(positions, t_ns)
        self._to_arrays()
        return out

    def kernel_output(self, t_ns: int) -> ControllerOutput:
        """The :class:`ControllerOutput` of the kernel's last step (:attr:`out`), at ``t_ns``."""
        o = self.out.tolist()
        at = self._slices
        command = tuple(o[at['command']])
        return ControllerOutput(
            t_ns, Status.OK, '', command, self.model.coordinates, o[at['dt']],
            tuple(o[at['joint_rates']]), tuple(o[at['q']]), tuple(o[at['q_dot']]),
            tuple(o[at['X']]), tuple(o[at['X_dot']]), o[at['energy']], o[at['tau_E']],
            o[at['alpha']], tuple(o[at['tau_q']]), tuple(o[at['tau_joints']]),
            o[at['saturated']] != 0.0)

    def _to_python(self) -> None:
        """The state the kernel keeps (:attr:`clock`, :attr:`memory`) to the Python step.

        The filter's and the law's. ``clock[1]``: 0 no previous sample, 1 the arrays hold it,
        2 the Python objects do (a stamp beyond int64, which the kernel declines until the
        filter restarts).
        """
        m = len(self._safe)
        self._regulator.state = self.memory[2 * m:].tolist()
        if self.clock[1] != 2:
            seeded = bool(self.clock[1])
            memory = self.memory.tolist()
            self._estimator.restore(tuple(memory[:m]) if seeded else None,
                                    tuple(memory[m:2 * m]))
            self._t_ns = int(self.clock[0]) if seeded else None

    def _to_arrays(self) -> None:
        """The Python step's state to the kernel's arrays (:meth:`_to_python` reversed).

        :attr:`memory` is made anew when the law's state has another length (a law changed).
        """
        m = len(self._safe)
        previous, velocities = self._estimator.state
        state = self._regulator.state
        if len(self.memory) != 2 * m + len(state):
            self.memory = np.zeros(2 * m + len(state))
        self.memory[2 * m:] = state
        if previous is None or self._t_ns is None:
            self.clock[:] = 0
            self.memory[:2 * m] = 0.0
        elif -2**63 <= self._t_ns < 2**63:
            self.clock[0] = self._t_ns
            self.clock[1] = 1
            self.memory[:m] = previous
            self.memory[m:2 * m] = velocities
        else:
            self.clock[:] = (0, 2)

    def _step(self, positions: Sequence[float], t_ns: int) -> ControllerOutput:
        """The Python step (:meth:`step` without the kernel)."""
        gains = self._gains
        m = len(self._safe)
        try:
            y = tuple(map(float, positions))
        except (TypeError, ValueError) as err:
            return self._safe_output(t_ns, Status.BAD_INPUT,
                                     f'expected {m} joint positions [rad], got {positions!r}: '
                                     f'{err}')
        if len(y) != m:
            return self._safe_output(t_ns, Status.BAD_INPUT,
                                     f'expected {m} joint positions [rad], got {len(y)}')
        limit = gains.max_joint_angle
        # A finite sum: every entry finite, so max() finds the largest (one that overflows
        # takes the check entry by entry, which the NaN of a non-finite entry fails).
        if not (math.isfinite(sum(y)) and max(map(abs, y)) <= limit) and not all(
                map(limit.__ge__, map(abs, y))):
            if not all(map(math.isfinite, y)):
                return self._safe_output(t_ns, Status.BAD_INPUT,
                                         f'joint positions must be finite, got {list(y)!r}')
            return self._safe_output(
                t_ns, Status.BAD_INPUT, f'joint positions {list(y)!r} rad are beyond '
                f'max_joint_angle {gains.max_joint_angle!r} rad: not a joint state of this robot')
        previous = self._t_ns
        if previous is None:
            self._seed(y, t_ns)
            return self._safe_output(t_ns, Status.FIRST_SAMPLE,
                                     'first sample: no velocity estimate yet')
        if t_ns <= previous:
            reason = f'stamp {t_ns} ns is not after the previous {previous} ns'
            if t_ns < previous:
                self._seed(y, t_ns)
                reason += ': clock jumped back, velocity filter restarted'
            return self._safe_output(t_ns, Status.BAD_STAMP, reason)
        dt = (t_ns - previous) * 1e-9
        if dt > gains.state_timeout:
            self._seed(y, t_ns)
            return self._safe_output(
                t_ns, Status.STALE, f'{dt!r} s since the previous sample exceeds state_timeout '
                f'{gains.state_timeout!r} s: velocity filter restarted')
        y_dot = self._estimator.advance(y, dt, gains.velocity_cutoff_hz)   # y, dt checked above
        self._t_ns = t_ns
        margin = self.model.margin(y)
        if margin < gains.min_knee_bend:
            return self._safe_output(
                t_ns, Status.SINGULAR, f'{self.model.margin_name} {margin!r} rad is below '
                f'min_knee_bend {gains.min_knee_bend!r} rad', dt=dt, joint_rates=y_dot)
        try:
            return self._control(y, y_dot, dt, t_ns, gains)
        except SingularStateError as err:
            return self._safe_output(t_ns, Status.SINGULAR, str(err), dt=dt, joint_rates=y_dot)
        except StateError as err:
            return self._safe_output(t_ns, Status.BAD_STATE, str(err), dt=dt, joint_rates=y_dot)

    def _seed(self, y: tuple[float, ...], t_ns: int) -> None:
        self._estimator.reset()
        self._estimator.update(y, 0.0, self._gains.velocity_cutoff_hz)
        self._t_ns = t_ns

    def _control(self, y, y_dot, dt: float, t_ns: int,
                 gains: ControllerGains) -> ControllerOutput:
        model, modal = self.model, self.modal
        q, q_dot = model.from_joints(y, y_dot)
        if self.projection is not None:
            return self._control_resolved(q, q_dot, y_dot, dt, t_ns, gains)
        X, X_dot = self.embedding.reference(q[modal], q_dot[modal])
        energy = model.energy(X, X_dot)
        tau_E, alpha = self._regulator(energy, q[modal] - self._modal_equilibrium, q_dot[modal],
                                       dt, self._active)
        kp, kd = gains.kp, gains.kd
        accel = [kp * (x_ref - x) + kd * (v_ref - v)
                 for x_ref, x, v_ref, v in zip(X, q, X_dot, q_dot, strict=True)]
        mass = model.mass_matrix(q)
        rows = mass.tolist() if isinstance(mass, np.ndarray) else mass
        tau_q = [sum(map(operator.mul, row, accel)) for row in rows]
        tau_q[modal] += alpha * tau_E
        tau_joints = tuple(model.joint_torques(q, tau_q))
        limit = gains.max_displacement
        raw = tuple(map(operator.truediv, tau_joints, self._stiffness))
        command = tuple([saturate(d, limit) for d in raw])
        return ControllerOutput(
            t_ns, Status.OK, '', command, model.coordinates, dt, tuple(y_dot), tuple(q),
            tuple(q_dot), tuple(X), tuple(X_dot), energy, tau_E, alpha, tuple(tau_q),
            tau_joints, command != raw)

    def _control_resolved(self, q, q_dot, y_dot, dt: float, t_ns: int,
                          gains: ControllerGains) -> ControllerOutput:
        """:meth:`_control` with the PD term on the resolved modes (:attr:`projection` ``P``).

        The reference and the energy law read the resolved state ``x = q* + P (q - q*)``, ``v
        = P q_dot`` (the modal coordinate without the ripple of the modes left alone: its row
        of ``P`` alone), and the PD accelerations ``P (kp (X - x) + kd (X_dot - v))`` are
        projected too, computed as ``[kp P, kd P] [X - q, X_dot - q_dot]`` (the same: ``P`` is
        a projection; one product by the matrix made when ``kp``, ``kd`` or ``P`` change);
        matrix products on preallocated ``[q, q_dot]`` and error buffers, as a chain with modes
        beyond the filter has many coordinates (``(x_m, v_m)`` one product too). The command is
        ``tau / k`` where no displacement is beyond ``max_displacement``, else clipped. The
        model's mass matrix at a float state is an array or nested sequences (``@`` takes both).
        """
        model, modal, n = self.model, self.modal, self._n
        state, error = self._state, self._error
        state[:n] = q
        state[n:] = q_dot
        x_m, v_m = (self._modal_rows @ state + self._modal_offset).tolist()
        X, X_dot = self.embedding.reference(x_m, v_m)
        energy = model.energy(X, X_dot)
        tau_E, alpha = self._regulator(energy, x_m - self._modal_equilibrium, v_m, dt,
                                       self._active)
        error[:n] = X
        error[n:] = X_dot
        error -= state
        tau_q = (model.mass_matrix(q) @ (self._pd @ error)).tolist()
        tau_q[modal] += alpha * tau_E
        tau_joints = tuple(model.joint_torques(q, tau_q))
        limit = gains.max_displacement
        raw = tuple(map(operator.truediv, tau_joints, self._stiffness))
        if all(map(limit.__ge__, map(abs, raw))):   # NaN fails: clipped below, saturated
            command = raw
        else:   # np.clip's wrapper costs more at n = 20
            divided = np.array(raw)
            np.minimum(divided, limit, out=divided)
            command = tuple(np.maximum(divided, -limit, out=divided).tolist())
        return ControllerOutput(
            t_ns, Status.OK, '', command, model.coordinates, dt, tuple(y_dot), tuple(q),
            tuple(q_dot), X, X_dot, energy, tau_E, alpha, tuple(tau_q), tau_joints,
            command != raw)


def absolute_band(gains: ControllerGains, model: MechanicalModel) -> ControllerGains:
    """``gains`` with an absolute energy band [J] (itself when it is absolute already)."""
    if gains.energy_reference == 'absolute':
        return gains
    rest = model.equilibrium_energy()
    return replace(gains, energy_lower=rest + gains.energy_lower,
                   energy_upper=rest + gains.energy_upper, energy_reference='absolute')


def task_domain(model: MechanicalModel, gains: ControllerGains, mode: int | str | None = None,
                modal_coordinate: str | None = None) -> float:
    """Fit domain amplitude ``A`` (units of the modal coordinate) of the swing ``gains`` ask for.

    ``A = DOMAIN_MARGIN * s``, :data:`DOMAIN_MARGIN` above the task's swing ``s``: the energy
    law's swing setting (:attr:`.EnergyLaw.swing`, ``amplitude_target`` of ``adaptive``) when
    it is not 0, else the reach of the exact normal mode whose energy is the band's upper end
    ``E+`` (:func:`~softleg_control.control.modal.normal_mode_reach`: the larger turning point
    from the equilibrium, ``energy_reference`` applied).

    Raises
    ------
    ParameterError
        If ``E+`` is not above the model's equilibrium energy or has no normal mode (set the
        domain explicitly then, ``embedding_amplitude``).
    """
    swing = REGULATORS[gains.regulator].swing
    if swing is not None and getattr(gains, swing) != 0.0:
        return DOMAIN_MARGIN * getattr(gains, swing)
    upper = absolute_band(gains, model).energy_upper
    try:
        swing = normal_mode_reach(model, upper, mode, modal_coordinate)
    except ParameterError as err:
        raise ParameterError(f'no fit domain from the energy band (set embedding_amplitude): '
                             f'{err}') from None
    return DOMAIN_MARGIN * swing


def controller_from_parameters(params: Mapping[str, Any], compiled: bool = True,
                               model: MechanicalModel | None = None) -> Controller:
    """The controller the node builds, from flat parameters of the ``softleg_controller`` node.

    ``params`` as :func:`softleg_control.config.load_parameters` (path, ``'softleg_controller'``)
    returns them: ``robot`` and its parameters (``leg.*``) or ``robot_description`` /
    ``springs_file`` (:func:`~softleg_control.models.model_from_parameters`), ``mode`` (a
    1-based index in ascending linear frequency or a declared name; empty: the model's
    default), ``modal_coordinate`` (empty: the mode's own), ``joint_names``, the
    :class:`ControllerGains` fields (missing ones: the model's
    :meth:`~softleg_control.models.base.MechanicalModel.controller_defaults`, else the
    defaults) and ``embedding_file`` (loaded if not empty) or ``embedding_order`` /
    ``embedding_amplitude`` (fitted; 0 or missing: :func:`task_domain` of the gains). The
    headless runner and the replay use this to get the node's controller without ROS;
    ``compiled`` as :class:`Controller`'s; ``model`` the model already built from ``params``
    (the node's), else built here.

    Raises
    ------
    ParameterError
        If a model parameter, the mode or a gain is invalid, or the fit domain cannot come from
        the task (:func:`task_domain`).
    ConfigError
        If the embedding file was fitted for another model or mode.
    EmbeddingError
        If the embedding file cannot be read or the fit fails.
    """
    if model is None:
        model = model_from_parameters(params)
    mode = params.get('mode')
    coordinate = params.get('modal_coordinate') or None
    chosen = model.mode(None if mode == '' else mode, coordinate)
    gains = ControllerGains.from_parameters({**model.controller_defaults(), **params})
    path = params.get('embedding_file', '')
    if path:
        embedding = Embedding.load(path)
        if (not embedding.fitted_for(model) or embedding.mode != chosen.key
                or embedding.modal != chosen.modal):
            raise ConfigError(f'embedding file {path!r} was fitted for mode {embedding.mode!r} '
                              f'(modal coordinate {embedding.coordinates[0]!r}) of '
                              f'{embedding.model} {embedding.parameters!r}, not for '
                              f'{chosen.label} (modal coordinate {chosen.coordinate!r}) of '
                              f'{model!r}')
    else:
        amplitude = params.get('embedding_amplitude', DEFAULT_EMBEDDING_AMPLITUDE)
        if amplitude == 0.0:
            amplitude = task_domain(model, gains, chosen.index, chosen.coordinate)
        embedding = fit_embedding(model, params.get('embedding_order', DEFAULT_EMBEDDING_ORDER),
                                  amplitude, chosen.index, chosen.coordinate)
    return Controller(model, embedding, gains, params.get('joint_names') or None, compiled)
