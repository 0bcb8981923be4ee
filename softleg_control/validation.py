"""The one check every parameter record runs on its numeric fields (no ROS)."""

from __future__ import annotations

import math

from softleg_control.errors import ParameterError

__all__ = ['finite_parameter']


def finite_parameter(name: str, value) -> float:
    """``value`` as a float, after checking it is a finite number (bools are not numbers).

    Raises
    ------
    ParameterError
        ``'<name> must be a number, got ...'`` or ``'<name> must be finite, got ...'``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{name} must be a number, got {value!r}')
    if not math.isfinite(value):
        raise ParameterError(f'{name} must be finite, got {value!r}')
    return float(value)
