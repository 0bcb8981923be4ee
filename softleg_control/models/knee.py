"""The knee's singular limit, shared by the leg's maths and its compiled kernels (numpy-free).

Its own module so that :mod:`~softleg_control.models.leg`, :mod:`~softleg_control.models.quadruped`
and the kernels (:mod:`~softleg_control.models.leg_kernels`) read one value without importing
each other.
"""

__all__ = ['MIN_KNEE_BEND']

MIN_KNEE_BEND = 1e-6
"""Smallest knee bend ``phi`` [rad] the model accepts; ``phi = 0`` is the straight leg."""
