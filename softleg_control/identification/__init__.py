"""Identifying the robot from its bags: a designed excitation, a least-squares fit (no ROS).

:mod:`~softleg_control.identification.excitation` is the motor excitation law,
:mod:`~softleg_control.identification.excite` runs it on the simulator and records it,
:mod:`~softleg_control.identification.fit` fits the physical parameters from the recorded joint
positions and commands, :mod:`~softleg_control.identification.cli` is ``softleg-identify``.
"""
