"""The runs of a sweep: their parameters from the config and the overrides, and how they end.

Parameters come from the robot's parameter file (``config/softleg.yaml`` for the leg: the
model's :attr:`~softleg_control.models.base.MechanicalModel.runs`, with its default duration,
and whether it runs the paper's alpha sweep or one mode at an amplitude) unless ``--config``;
the sweep's own options override them, and ``--set controller.kp=300`` /
``--set simulator.initial.theta=0.1`` any other (values in YAML syntax). ``--set
leg.link_mass=0.15`` sets the leg of both nodes (the ``/**`` section: the controller knows the
links), ``--set simulator.leg.link_mass=0.15`` the simulated leg's only (links unknown to the
controller). What the nodes would refuse is refused before any run starts
(:func:`check_as_nodes`), whichever runner runs it.

A run in progress stops at its next step when :data:`STOP` is set (the CLI's signal handler),
raising :class:`Interrupted`; a finished run returns its :class:`RunOutcome`.
"""

from __future__ import annotations

import argparse
import functools
import json
from dataclasses import dataclass
from typing import Any

import yaml

from softleg_control.bags.reading import CUSTOM_KEYS
from softleg_control.config import config_file, did_you_mean, leg_parameters, load_parameters
from softleg_control.control.controller import ControllerGains
from softleg_control.errors import ConfigError, SoftlegError
from softleg_control.models import DEFAULT_ROBOT, MODELS, model_from_parameters, robot_class
from softleg_control.models.base import MechanicalModel
from softleg_sim.simulation import settings_from_parameters

__all__ = [
    'run_robot',
    'LOCKSTEP_TIMEOUT',
    'RunSpec',
    'RunOutcome',
    'StopRequest',
    'STOP',
    'Interrupted',
    'check_as_nodes',
    'build_specs',
    'parse_set',
]

LOCKSTEP_TIMEOUT = 30.0
"""Shortest ``lockstep_timeout`` [s] of the experiment's simulator. Past it the simulator steps
without the command, which breaks determinism; with every node in one process the command only
comes late when the machine stalls, so the experiment waits rather than diverge (its own stall
detection, ``run_ros(timeout=...)``, still ends a dead run)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the sweep: its bag name and the flat parameters of both nodes.

    Attributes
    ----------
    name : str
        Bag directory name (``alpha_0.5``).
    alpha : float
        Energy gain [N m].
    simulator, controller : dict
        Flat parameters (``leg.*`` included) of ``softleg_simulator`` / ``softleg_controller``.
    backend : str
        ``ros`` or ``headless``.
    """

    name: str
    alpha: float
    simulator: dict[str, Any]
    controller: dict[str, Any]
    backend: str

    @property
    def duration(self) -> float:
        """Simulated time of the run [s]."""
        return float(self.simulator['duration'])

    def custom_data(self) -> dict[str, str]:
        """The run's parameters for the bag's ``metadata.yaml`` (read back by the analysis)."""
        leg = leg_parameters(self.simulator)
        run = {'alpha': self.alpha, 'duration': self.duration, 'backend': self.backend,
               'robot': self.simulator.get('robot', DEFAULT_ROBOT),
               'profile': self.simulator.get('profile'), 'seed': self.simulator.get('seed'),
               'mode': self.simulator.get('mode')}
        return {CUSTOM_KEYS['leg']: json.dumps({f: getattr(leg, f)
                                                for f in leg.__dataclass_fields__}),
                CUSTOM_KEYS['controller']: json.dumps(self.controller),
                CUSTOM_KEYS['simulator']: json.dumps(self.simulator),
                CUSTOM_KEYS['run']: json.dumps(run)}


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended.

    Attributes
    ----------
    steps : int
        Joint states recorded.
    wall_time : float
        Wall time of the run [s] (start of the nodes or loop to the closed bag).
    status : str
        ``complete``, or why the simulation stopped (fall, singularity).
    lockstep_timeouts : int
        Steps the lockstep simulator took without the command (0: deterministic).
    lost_states : int
        A realtime run's published joint states the recorder does not hold.
    unanswered : int
        A realtime run's recorded joint states without a recorded command.
    """

    steps: int
    wall_time: float
    status: str
    lockstep_timeouts: int = 0
    lost_states: int = 0
    unanswered: int = 0


class StopRequest:
    """The signal (SIGINT, SIGTERM) that asked a sweep to stop, 0 while none did.

    The run in progress stops at its next step, its bag is closed (or removed when it holds
    nothing) and :class:`Interrupted` is raised.
    """

    def __init__(self) -> None:
        self.signal = 0

    def is_set(self) -> bool:
        """Whether a stop was asked for."""
        return self.signal != 0


STOP = StopRequest()
"""The sweep's stop request, set by its signal handler."""


class Interrupted(SoftlegError):
    """A run stopped by :data:`STOP` (Ctrl-C, SIGTERM).

    ``time`` is the simulated time the run reached [s].
    """

    def __init__(self, name: str, time: float) -> None:
        super().__init__(f'{name} interrupted at t = {time:.1f} s')
        self.time = time


NODE_GROUPS = ('controller', 'simulator')
"""The nodes ``--set GROUP.NAME=VALUE`` addresses by name."""


SHARED_GROUPS = tuple(sorted({group.prefix for cls in MODELS.values()
                             for group in cls.parameter_groups}))
"""The robots' parameter groups (``leg``, ``quadruped``), of the ``/**`` section:
``--set leg.NAME=VALUE`` sets every node's."""


def _set_value(text: str, option: str = '--set') -> tuple[tuple[str, ...], str, Any]:
    """``(nodes, name, value)`` of a ``--set`` argument (module docstring).

    ``controller.NAME=V`` / ``simulator.NAME=V`` set that node's ``NAME``; ``leg.NAME=V`` sets
    ``leg.NAME`` of both, as the ``/**`` section of the parameter file does. ``option`` is
    the option named in errors (``softleg-sweep``'s ``--grid``).
    """
    key, sep, value = text.partition('=')
    group, dot, name = key.partition('.')
    if sep and dot and name and group in SHARED_GROUPS:
        return NODE_GROUPS, key, yaml.safe_load(value)
    if not sep or not dot or group not in NODE_GROUPS or not name:
        close = did_you_mean(group, NODE_GROUPS + SHARED_GROUPS)
        raise ConfigError(f'{option} {text!r}: expected controller.NAME=VALUE, '
                          'simulator.NAME=VALUE or leg.NAME=VALUE (both nodes)'
                          + (close.replace("'?", f".{name}'?") if close and name else close))
    return (group,), name, yaml.safe_load(value)


@functools.cache
def _node_descriptors(node: str) -> tuple[str, dict[str, tuple[Any, Any]]]:
    """The node name and ``{parameter: (default, descriptor)}`` of ``node`` built with defaults.

    ``node`` is ``controller`` or ``simulator``; the node itself is built once (its one list).
    """
    from softleg_control.ros.node_main import declared_descriptors

    if node == 'controller':
        from softleg_control.ros.controller_node import ControllerNode as make_node
    else:
        from softleg_sim.ros.simulator_node import SimulatorNode as make_node
    return declared_descriptors(make_node)


def _declared_descriptors(node: str, robot: type[MechanicalModel]
                          ) -> tuple[str, dict[str, tuple[Any, Any]]]:
    """The node name and ``{parameter: (default, descriptor)}`` of ``node`` running ``robot``.

    The default node's declarations with its robot's parameter groups replaced by ``robot``'s
    (:func:`~softleg_control.ros.parameters.model_parameters`), as the node declares them.
    """
    from softleg_control.ros.parameters import model_parameters

    name, declared = _node_descriptors(node)
    default = robot_class({})
    return name, {**{key: value for key, value in declared.items()
                     if key not in model_parameters(default)},
                  **model_parameters(robot)}


def _declared(node: str, robot: type[MechanicalModel]) -> dict[str, Any]:
    """Defaults of the parameters the node of ``--set node.NAME`` declares for ``robot``."""
    return {name: default for name, (default, _) in _declared_descriptors(node, robot)[1].items()}


def check_as_nodes(simulator: dict[str, Any], controller: dict[str, Any]) -> None:
    """Refuse what the nodes would refuse of these parameters (``--backend headless`` too).

    The nodes' own checks (:func:`~softleg_control.ros.parameters.check_given` on their
    declarations): an unknown name, a wrong type, a value out of its range.

    Raises
    ------
    ParameterError
        Naming the node, the parameter and the value.
    """
    from softleg_control.ros.parameters import check_given

    for group, params in (('simulator', simulator), ('controller', controller)):
        check_given(*_declared_descriptors(group, robot_class(params)), params)


def _declared_value(node: str, name: str, value: Any, option: str,
                    robot: type[MechanicalModel]) -> Any:
    """``value`` of ``--set node.name=value`` as the node takes it.

    An integer for a double parameter is that double (``kp=300`` is ``300.0``).

    Raises
    ------
    ConfigError
        If the node declares no ``name`` (with the closest name it declares) or ``value`` is
        of another type than the parameter (``alpha=abc``), naming ``option``.
    """
    from rclpy.parameter import Parameter

    from softleg_control.ros.parameters import wrong_type

    declared = _declared(node, robot)
    if name not in declared:
        raise ConfigError(f'{option} {node}.{name}: softleg_{node} has no parameter {name!r}'
                          f'{did_you_mean(name, declared)}')
    if declared[name] not in (None, []):
        reason = wrong_type(f'softleg_{node}', name,
                            Parameter.Type.from_parameter_value(declared[name]), value)
        if reason:
            raise ConfigError(f'{option} {node}.{name}={value}: {reason}')
    if isinstance(declared[name], float) and isinstance(value, int) \
            and not isinstance(value, bool):
        return float(value)
    return value


def parse_set(text: str, option: str = '--set', robot: type[MechanicalModel] | None = None
              ) -> list[tuple[str, str, Any]]:
    """``(node, name, value)`` of each node a ``--set`` argument sets, as the node takes it.

    ``robot`` is the model class the nodes run (default :data:`DEFAULT_ROBOT`'s): its
    parameter groups are the ones they declare.

    Raises
    ------
    ConfigError
        If ``text`` is malformed, names no parameter or gives a value of the wrong type,
        naming ``option``.
    """
    nodes, name, value = _set_value(text, option)
    robot = robot_class({}) if robot is None else robot
    return [(node, name, _declared_value(node, name, value, option, robot)) for node in nodes]


def run_robot(args: argparse.Namespace) -> type[MechanicalModel]:
    """The model class of the robot a command line runs (``--robot-description``, ``--robot``).

    Raises
    ------
    ParameterError
        If ``--robot`` names no model.
    """
    description = getattr(args, 'robot_description', None)
    return robot_class({'robot': getattr(args, 'robot', None) or DEFAULT_ROBOT,
                        'robot_description': '' if description is None else str(description)})


def build_specs(args: argparse.Namespace) -> list[RunSpec]:
    """The runs of the sweep from the config file and the command line.

    One run per ``args.alpha``; ``args.alpha = None`` gives the one run at the controller's
    ``alpha`` of the config and the ``--set`` overrides (``softleg-sweep``'s runs).

    Raises
    ------
    ConfigError
        If the config cannot be read or a ``--set`` is malformed.
    SoftlegError
        If the resulting simulator or controller parameters are invalid.
    """
    description = getattr(args, 'robot_description', None)
    cls = run_robot(args)
    defaults = cls.runs
    path = config_file(defaults.config if args.config == 'softleg.yaml' else args.config)
    simulator = load_parameters(path, 'softleg_simulator')
    controller = load_parameters(path, 'softleg_controller')
    duration = defaults.duration if args.duration is None else args.duration
    simulator.update(duration=float(duration), mode='realtime' if args.realtime
                     else 'lockstep')
    if args.profile is not None:
        simulator['profile'] = args.profile
    if args.seed is not None:
        simulator['seed'] = args.seed
    robot = {'robot': cls.name}
    if description is not None:
        robot.update(robot_description=str(description),
                     springs_file='' if args.springs is None else str(args.springs))
    simulator.update(robot)
    controller.update(robot)
    if defaults.by_mode:
        mode = model_from_parameters(controller).mode(args.mode or controller.get('mode') or None)
        amplitude = (defaults.amplitudes.get(mode.name) if args.amplitude is None
                     else args.amplitude)
        if amplitude is None:
            raise ConfigError(f'{mode.label} of {cls.name} has no default amplitude: give '
                              '--amplitude (the target of its modal coordinate '
                              f'{mode.coordinate!r} about the equilibrium)')
        controller.update(mode=str(mode.key), regulator='adaptive',
                          amplitude_target=float(amplitude),
                          embedding_amplitude=2.0 * float(amplitude))
    params = {'controller': controller, 'simulator': simulator}
    for text in args.set:
        for node, name, value in parse_set(text, robot=cls):
            if args.alpha is not None and node == 'controller' and name == 'alpha':
                raise ConfigError(f'--set {text!r}: the sweep sets alpha; give it as --alpha')
            params[node][name] = value
    if args.backend == 'ros':   # stored as run: wait_for_subscribers, lockstep_timeout
        simulator.update(wait_for_subscribers=2, lockstep_timeout=max(
            float(simulator.get('lockstep_timeout', 0.0)), LOCKSTEP_TIMEOUT))
    settings_from_parameters(simulator)  # validate once, before any run starts
    leg_parameters(controller)
    if defaults.by_mode:
        ControllerGains.from_parameters(controller)
        check_as_nodes(simulator, controller)
        name = f'{controller["mode"]}_{controller.get("amplitude_target", 0.0):g}'
        return [RunSpec(name, float(controller.get('alpha', 0.0)), dict(simulator),
                        dict(controller), args.backend)]
    specs = []
    # no --alpha (args.alpha None, softleg-sweep): the one run at the controller's own alpha
    for alpha in args.alpha if args.alpha is not None else [controller['alpha']]:
        params = dict(controller, alpha=float(alpha))
        ControllerGains.from_parameters(params)  # validate before any run starts
        check_as_nodes(simulator, params)   # what the nodes refuse, the headless backend too
        specs.append(RunSpec(f'alpha_{alpha:g}', float(alpha), dict(simulator), params,
                             args.backend))
    return specs
