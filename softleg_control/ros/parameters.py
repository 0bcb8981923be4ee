"""Parameter descriptors and checks shared by the softleg nodes.

The parameters of the robot a node runs (its model's
:attr:`~softleg_control.models.base.MechanicalModel.parameter_groups`: ``leg.*`` for the leg,
``leg.*`` and ``quadruped.*`` for the quadruped, none for a description), and the checks every
node runs on the parameters it is given (:class:`CheckedParameters`), the ``-p`` values of the
process's command line among them (:func:`use_command_line`: rcl drops some silently).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from softleg_control.config import did_you_mean
from softleg_control.errors import ConfigError, ParameterError
from softleg_control.models.base import MechanicalModel

__all__ = ['CheckedParameters', 'double_descriptor', 'text_descriptor', 'model_parameters',
           'declare_model_parameters', 'check_given', 'GivenParameter', 'bare_node_name',
           'command_line_parameters', 'use_command_line', 'wrong_type']


def double_descriptor(description: str, unit: str, low: float, high: float,
                      read_only: bool = False) -> ParameterDescriptor:
    """Descriptor of a double in ``[low, high]``, its unit appended to the description."""
    return ParameterDescriptor(
        description=f'{description} [{unit}]' if unit else description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)])


def text_descriptor(description: str, read_only: bool = True,
                    constraints: str = '') -> ParameterDescriptor:
    """Descriptor of a non-numeric parameter (string, list), read-only unless said."""
    return ParameterDescriptor(description=description, read_only=read_only,
                               additional_constraints=constraints)


def model_parameters(model: type[MechanicalModel]) -> dict[str, tuple[float, ParameterDescriptor]]:
    """``{name: (default, descriptor)}`` of the node parameters of ``model``'s groups.

    Every :class:`~softleg_control.models.base.ParameterGroup` of the model: ``<prefix>.<field>``
    doubles, read-only, in ``[low, high]`` with their unit.
    """
    return {f'{group.prefix}.{name}': (
                float(getattr(group.defaults, name)),
                double_descriptor(f'{group.what} {name.replace("_", " ")} (robot: {model.name}; '
                                  'restart to change)', unit, low, high, read_only=True))
            for group in model.parameter_groups
            for name, (unit, low, high) in group.ranges.items()}


def declare_model_parameters(declare: Callable[[str, Any, ParameterDescriptor], Any],
                             model: type[MechanicalModel]) -> None:
    """Declare the parameters of ``model``'s groups (:func:`model_parameters`) by ``declare``.

    ``declare(name, default, descriptor)`` is the node's ``declare_parameter`` or a wrapper.
    """
    for name, (default, descriptor) in model_parameters(model).items():
        declare(name, default, descriptor)


@dataclass(frozen=True)
class GivenParameter:
    """One ``-p [NODE:]NAME:=VALUE`` of the command line.

    Attributes
    ----------
    node : str
        The node named before the parameter (``softleg_controller``, ``/**``), ``''`` if none.
    name : str
    value : Any
        The value parsed as YAML, as rcl parses it (``300`` an integer, ``high`` a string).
    text : str
        The argument as typed.
    """

    node: str
    name: str
    value: Any
    text: str

    def applies_to(self, node_name: str) -> bool:
        """Whether the parameter is meant for the node ``node_name`` (or every node)."""
        return not self.node or '*' in self.node or bare_node_name(self.node) == node_name


def bare_node_name(node: str) -> str:
    """``/ns/softleg_controller`` -> ``softleg_controller``."""
    return node.strip('/').split('/')[-1]


def command_line_parameters(argv: list[str]) -> list[GivenParameter]:
    """The ``-p`` / ``--param`` arguments of the ``--ros-args`` parts of ``argv``.

    Raises
    ------
    ConfigError
        If one is not ``[NODE:]NAME:=VALUE`` or its value is not YAML, naming the argument.
    """
    given, ros = [], False
    for i, flag in enumerate(argv):
        text = argv[i + 1] if i + 1 < len(argv) else None
        if flag in ('--ros-args', '--'):
            ros = flag == '--ros-args'
        elif ros and flag in ('-p', '--param'):
            target, sep, value = (text or '').partition(':=')
            node, _, name = target.rpartition(':')
            if not sep or not name:
                raise ConfigError(f'{flag} {text!r}: expected [NODE:]NAME:=VALUE')
            try:
                parsed = yaml.safe_load(value)
            except yaml.YAMLError as err:
                raise ConfigError(f'{flag} {text!r}: the value is not YAML '
                                  f'({" ".join(str(err).split())})') from err
            given.append(GivenParameter(node, name, parsed, text))
    return given


_COMMAND_LINE: list[GivenParameter] = []   # the process's, set by use_command_line


def use_command_line(argv: list[str]) -> None:
    """Make the nodes of this process check the types of the ``-p`` values of ``argv``.

    :meth:`CheckedParameters.refuse_undeclared` checks them; ``run_node`` calls this before
    ``rclpy.init``.

    Raises
    ------
    ConfigError
        As :func:`command_line_parameters`.
    """
    _COMMAND_LINE[:] = command_line_parameters(argv)


class CheckedParameters:
    """Mixin of the softleg nodes (before :class:`rclpy.node.Node` in the bases).

    - An integer given for a double parameter (``-p kp:=300``, ``kp: 300`` in a params file,
      ``--set controller.kp=300``) is taken as that double, not refused by rclpy's type check;
      an override of another type (``kp:=true``, ``kp: high``) is refused naming the node,
      the parameter, its type and the value (:func:`wrong_type`).
    - :meth:`refuse_undeclared`, called once everything is declared, refuses the overrides the
      node does not declare (``kpp``, ``alpah``) with the closest declared name.
    - A live change of an undeclared parameter (``ros2 param set /softleg_controller kpp 1.0``,
      both parameter services) is refused naming it, with the closest declared name; a live
      value of the wrong type (``kp:='high'``, ``alpha:=1``) is refused naming the parameter
      and its type (rclpy's own reason names neither).
    """

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        """:meth:`rclpy.node.Node.declare_parameter`; an integer override of a double a double.

        Raises
        ------
        ParameterError
            If the override is of another type than ``value`` (:func:`wrong_type`), where
            rclpy's own exception names neither the node nor the value's type in words; a
            descriptor with ``dynamic_typing`` takes any type (its node checks the value).
        """
        override = self._parameter_overrides.get(name)
        dynamic = descriptor is not None and descriptor.dynamic_typing
        if override is not None and value not in (None, []) and not ignore_override \
                and not dynamic:
            reason = wrong_type(self.get_name(), name, Parameter.Type.from_parameter_value(value),
                                override.value)
            if reason:
                raise ParameterError(reason)
            if override.type_ == Parameter.Type.INTEGER and isinstance(value, float):
                self._parameter_overrides[name] = Parameter(name, value=float(override.value))
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def refuse_undeclared(self, shared: Callable[[str], bool] = lambda name: False) -> None:
        """Refuse every given parameter the node did not declare, except ``shared(name)`` ones.

        ``shared`` names parameters of the ``/**`` section meant for the other nodes (the
        recorder's: the leg's). ``qos_overrides.*`` are rclpy's own.

        A ``-p`` value of the process's command line (:func:`use_command_line`) of another type
        than the parameter is refused too: rcl drops it silently when a params file sets the
        same parameter (``-p softleg_controller:kp:=high`` after a file's ``kp: 400.0``: the
        node would run with 400).

        Raises
        ------
        ParameterError
            ``'unknown parameter 'kpp' of softleg_controller (did you mean 'kp'?)'``, ``-p
            kp:=high: parameter 'kp' of softleg_controller must be a double, got the string
            'high'``.
        """
        declared = list(self._parameters)
        for name in self._parameter_overrides:
            if name in self._parameters or name.startswith('qos_overrides.') or shared(name):
                continue
            raise ParameterError(f'unknown parameter {name!r} of {self.get_name()}'
                                 f'{did_you_mean(name, declared)}')
        for given in _COMMAND_LINE:
            if given.applies_to(self.get_name()) and self.has_parameter(given.name):
                expected = Parameter.Type(self.describe_parameter(given.name).type)
                reason = wrong_type(self.get_name(), given.name, expected, given.value)
                if reason:
                    raise ParameterError(f'-p {given.text}: {reason}')

    def set_parameters(self, parameter_list):
        """:meth:`Node.set_parameters`, each through :meth:`set_parameters_atomically`."""
        return [self.set_parameters_atomically([parameter]) for parameter in parameter_list]

    def set_parameters_atomically(self, parameter_list):
        """:meth:`rclpy.node.Node.set_parameters_atomically`; undeclared or wrong-typed refused.

        Returns the failed ``SetParametersResult`` naming the first undeclared parameter
        (``unknown parameter 'kpp' of softleg_controller (did you mean 'kp'?)``) or the first
        of the wrong type (``parameter 'kp' of softleg_controller must be a double, got the
        string 'high'``); rclpy's own reasons name neither.
        """
        for parameter in parameter_list:
            if not self.has_parameter(parameter.name):
                return SetParametersResult(
                    successful=False, reason=f'unknown parameter {parameter.name!r} of '
                    f'{self.get_name()}{did_you_mean(parameter.name, self._parameters)}')
            expected = Parameter.Type(self.describe_parameter(parameter.name).type)
            if parameter.type_ not in (expected, Parameter.Type.NOT_SET):
                return SetParametersResult(successful=False, reason=wrong_type(
                    self.get_name(), parameter.name, expected, parameter.value, integers=False))
        return super().set_parameters_atomically(parameter_list)


def check_given(node: str, declared: Mapping[str, tuple[Any, ParameterDescriptor]],
                given: Mapping[str, Any]) -> None:
    """The checks a node runs on the parameters it is given, for a runner without the node.

    What :class:`CheckedParameters` and rclpy's ``declare_parameter`` refuse: a name the node
    does not declare, a value of another type (an integer for a double is that double), a
    number outside its descriptor's range (NaN included). ``declared`` is the node's
    ``{name: (default, descriptor)}``
    (:func:`~softleg_control.ros.node_main.declared_descriptors`).

    Raises
    ------
    ParameterError
        Naming the node, the parameter and the value, as the node does.
    """
    for name, value in given.items():
        if name not in declared:
            if name.startswith('qos_overrides.'):
                continue
            raise ParameterError(f'unknown parameter {name!r} of {node}'
                                 f'{did_you_mean(name, declared)}')
        descriptor = declared[name][1]
        if isinstance(value, tuple):
            value = list(value)
        why = wrong_type(node, name, Parameter.Type(descriptor.type), value)
        if why:
            raise ParameterError(why)
        for bounds in (*descriptor.floating_point_range, *descriptor.integer_range):
            if not bounds.from_value <= value <= bounds.to_value:
                raise ParameterError(f'parameter {name!r} of {node} must be in '
                                     f'[{bounds.from_value:g}, {bounds.to_value:g}], got '
                                     f'{value!r}')


def wrong_type(owner: str, name: str, expected: Parameter.Type, value: Any,
               integers: bool = True) -> str:
    """Why ``value`` cannot be parameter ``name`` (type ``expected``) of ``owner``, or ``''``.

    An integer is a double when ``integers`` (:class:`CheckedParameters` takes it as one on
    the command line and in files), an empty list any array.

    Returns
    -------
    str
        ``"parameter 'kp' of softleg_controller must be a double, got the string 'high'"``.
    """
    try:
        given = Parameter.Type.from_parameter_value(value)
    except TypeError:   # a value no parameter can hold (a dict, a mixed list)
        given = None
    double = integers and expected == Parameter.Type.DOUBLE and given == Parameter.Type.INTEGER
    if given == expected or expected == Parameter.Type.NOT_SET or double \
            or (isinstance(value, list) and not value and expected.name.endswith('_ARRAY')):
        return ''
    what = f'the {_type_name(given)} {value!r}' if given is not None else repr(value)
    kind = _type_name(expected)
    return f'parameter {name!r} of {owner} must be {"an" if kind[0] in "aeiou" else "a"} ' \
           f'{kind}, got {what}'


def _type_name(kind: Parameter.Type) -> str:
    """``Parameter.Type.STRING_ARRAY`` -> ``'string array'``."""
    return kind.name.lower().replace('_', ' ')
