"""softleg's topics: their default names and message types, in one place (no ROS).

``docs/MODEL.md`` section 5. The nodes take these as the defaults of their ``*_topic``
parameters; the experiment, the recorder and the analysis use them by name (the message types:
:data:`softleg_control.bags.recording.KNOWN_TOPICS`).
"""

from __future__ import annotations

__all__ = ['CLOCK', 'JOINT_STATES', 'COMMANDS', 'CONTROLLER_STATE', 'DIAGNOSTICS',
           'BODY_ODOMETRY', 'FOOT_CONTACTS', 'ROBOT_DESCRIPTION', 'TF', 'ENERGY', 'SOURCES']

CLOCK = '/clock'
"""Simulated time, published by the simulator (``rosgraph_msgs/msg/Clock``)."""

JOINT_STATES = '/joint_states'
"""Joint states, simulator or hardware -> controller (``sensor_msgs/msg/JointState``)."""

COMMANDS = '/motor_displacement_controller/commands'
"""Motor displacements [rad], controller -> simulator or hardware (``Float64MultiArray``)."""

CONTROLLER_STATE = '/softleg_controller/state'
"""The controller's per-step values by name (``sensor_msgs/msg/JointState``)."""

DIAGNOSTICS = '/diagnostics'
"""The nodes' deadline statistics at 1 Hz (``diagnostic_msgs/msg/DiagnosticArray``)."""

BODY_ODOMETRY = '/body/odometry'
"""The quadruped's ground-truth body pose and twist, simulator -> any (``nav_msgs/msg/Odometry``,
``odom`` -> ``base_link``, REP 103: orientation a rotation about +y by ``-psi``, twist in
``base_link``)."""

ROBOT_DESCRIPTION = '/robot_description'
"""The URDF (``std_msgs/msg/String``), in bags once per run (``softleg_control.bags.visuals``)."""

TF = '/tf'
"""Transforms (``tf2_msgs/msg/TFMessage``): the leg's ``foot -> ... -> body`` in bags."""

ENERGY = '/softleg/energy'
"""True energy and the band [J] in the experiment's bags (``JointState`` of named values)."""

SOURCES = '/softleg/sources'
"""The publishers of each recorded topic, in the recorder's bags (``std_msgs/msg/String``, one
JSON object per source: :mod:`softleg_control.ros.recorder_node`)."""

FOOT_CONTACTS = '/feet/contacts'
"""The quadruped's feet by name (``sensor_msgs/msg/JointState``, the controller state's layout:
``name`` ``<leg>_force_x``, ``<leg>_force_z`` [N] (floor on foot, forward and up),
``<leg>_x``, ``<leg>_z`` [m] (foot centre) per leg, values in ``position``)."""
