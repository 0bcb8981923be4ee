"""The gate window and the command saturation, the energy laws' and the step's shared pieces.

Each discontinuity is its own small pure function of floats (no ROS, no model):

- :func:`in_window`: the gate ``theta in [window_lower, window_upper]`` of paper eq. 3;
- :func:`saturate`: the symmetric clip of a motor displacement.

Both are compiled by numba (``@njit``, no ``fastmath``): the Python paths call them as
functions of floats, the compiled ones (:mod:`softleg_control.control.kernels`, the laws'
twins, :mod:`softleg_control.control.energy_law`) the very same.
"""

from __future__ import annotations

from softleg_control.jit import njit

__all__ = ['in_window', 'saturate']


@njit(cache=True)
def in_window(theta: float, lower: float, upper: float) -> bool:
    """Whether the swing angle ``theta`` [rad] lies in the closed gate ``[lower, upper]`` [rad]."""
    return lower <= theta <= upper


@njit(cache=True)
def saturate(value: float, limit: float) -> float:
    """``value`` clipped to ``[-limit, limit]`` (``limit >= 0``)."""
    return -limit if value < -limit else limit if value > limit else value
