"""Parameter descriptors and checks shared by the softleg nodes.

The leg parameters they all declare, the quadruped body's the controller and the simulator
declare, and the checks every node runs on the parameters it is
given (:class:`CheckedParameters`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from softleg_control.config import did_you_mean
from softleg_control.errors import ParameterError
from softleg_control.models.leg import LegParameters
from softleg_control.models.quadruped import PREFIX as QUADRUPED_PREFIX
from softleg_control.models.quadruped import QuadrupedParameters

__all__ = ['LEG_RANGES', 'QUADRUPED_RANGES', 'CheckedParameters', 'double_descriptor',
           'text_descriptor', 'declare_leg_parameters', 'declare_quadruped_parameters',
           'check_given']

LEG_RANGES = {   # leg.<field>: (unit, low, high); LegParameters checks the open bounds
    # (link_mass, link_inertia >= 0: 0 is the paper's massless links)
    'mass': ('kg', 0.0, 1e3),
    'link_length': ('m', 0.0, 10.0),
    'stiffness': ('N m/rad', 0.0, 1e5),
    'rest_knee_angle': ('rad', 0.0, math.pi),
    'gravity': ('m/s^2', 0.0, 100.0),
    'link_mass': ('kg', 0.0, 1e3),
    'link_inertia': ('kg m^2', 0.0, 1e3),
}

QUADRUPED_RANGES = {   # quadruped.<field>: (unit, low, high); QuadrupedParameters checks > 0
    'body_mass': ('kg', 0.0, 1e3),
    'pitch_inertia': ('kg m^2', 0.0, 1e3),
    'hip_offset': ('m', 0.0, 10.0),
}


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


def declare_leg_parameters(declare: Callable[[str, Any, ParameterDescriptor], Any]) -> None:
    """Declare ``leg.*`` (read-only, defaults of :class:`LegParameters`) through ``declare``.

    ``declare(name, default, descriptor)`` is the node's ``declare_parameter`` or a wrapper.
    """
    defaults = LegParameters()
    for name, (unit, low, high) in LEG_RANGES.items():
        declare(f'leg.{name}', getattr(defaults, name),
                double_descriptor(f'leg {name} (restart to change)', unit, low, high,
                                  read_only=True))


def declare_quadruped_parameters(declare: Callable[[str, Any, ParameterDescriptor], Any]) -> None:
    """Declare ``quadruped.*`` (read-only, defaults of :class:`QuadrupedParameters`).

    The body of ``robot: quadruped`` (its legs are the ``leg.*``); ``declare`` as for
    :func:`declare_leg_parameters`.
    """
    defaults = QuadrupedParameters()
    for name, (unit, low, high) in QUADRUPED_RANGES.items():
        declare(f'{QUADRUPED_PREFIX}{name}', getattr(defaults, name),
                double_descriptor(f'quadruped (robot: quadruped) {name.replace("_", " ")} '
                                  f'(restart to change)', unit, low, high, read_only=True))


class CheckedParameters:
    """Mixin of the softleg nodes (before :class:`rclpy.node.Node` in the bases).

    - An integer given for a double parameter (``-p kp:=300``, ``kp: 300`` in a params file,
      ``--set controller.kp=300``) is taken as that double, not refused by rclpy's type check.
    - :meth:`refuse_undeclared`, called once everything is declared, refuses the overrides the
      node does not declare (``kpp``, ``alpah``) with the closest declared name.
    - A live change of an undeclared parameter (``ros2 param set /softleg_controller kpp 1.0``,
      both parameter services) is refused naming it, with the closest declared name; a live
      value of the wrong type (``kp:='high'``, ``alpha:=1``) is refused naming the parameter
      and its type (rclpy's own reason names neither).
    """

    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        """:meth:`rclpy.node.Node.declare_parameter`, an integer override of a double a double."""
        override = self._parameter_overrides.get(name)
        if isinstance(value, float) and override is not None \
                and override.type_ == Parameter.Type.INTEGER:
            self._parameter_overrides[name] = Parameter(name, value=float(override.value))
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def refuse_undeclared(self, shared: Callable[[str], bool] = lambda name: False) -> None:
        """Refuse every given parameter the node did not declare, except ``shared(name)`` ones.

        ``shared`` names parameters of the ``/**`` section meant for the other nodes (the
        recorder's: the leg's). ``qos_overrides.*`` are rclpy's own.

        Raises
        ------
        ParameterError
            ``'unknown parameter 'kpp' of softleg_controller (did you mean 'kp'?)'``.
        """
        declared = list(self._parameters)
        for name in self._parameter_overrides:
            if name in self._parameters or name.startswith('qos_overrides.') or shared(name):
                continue
            raise ParameterError(f'unknown parameter {name!r} of {self.get_name()}'
                                 f'{did_you_mean(name, declared)}')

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
                return SetParametersResult(
                    successful=False, reason=f'parameter {parameter.name!r} of '
                    f'{self.get_name()} must be a {_type_name(expected)}, got the '
                    f'{_type_name(parameter.type_)} {parameter.value!r}')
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
        expected = Parameter.Type(descriptor.type)
        if expected == Parameter.Type.DOUBLE and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        try:
            kind = Parameter(name, value=list(value) if isinstance(value, tuple) else value).type_
        except TypeError:
            kind = None
        if expected != Parameter.Type.NOT_SET and kind != expected:
            raise ParameterError(f'parameter {name!r} of {node} must be a '
                                 f'{_type_name(expected)}, got {value!r}')
        for bounds in (*descriptor.floating_point_range, *descriptor.integer_range):
            if not bounds.from_value <= value <= bounds.to_value:
                raise ParameterError(f'parameter {name!r} of {node} must be in '
                                     f'[{bounds.from_value:g}, {bounds.to_value:g}], got '
                                     f'{value!r}')


def _type_name(kind: Parameter.Type) -> str:
    """``Parameter.Type.STRING_ARRAY`` -> ``'string array'``."""
    return kind.name.lower().replace('_', ' ')
