"""Exceptions of softleg: each names the offending quantity and value."""

from __future__ import annotations

__all__ = [
    'SoftlegError',
    'ParameterError',
    'StateError',
    'SingularStateError',
    'ConfigError',
    'EmbeddingError',
    'NormalModeError',
    'RecordingError',
    'FallError',
    'CommandError',
    'OutputError',
    'DescriptionError',
    'IdentificationError',
    'ClusterError',
    'MissingExtraError',
]


class SoftlegError(Exception):
    """Base class of every error softleg raises on purpose."""


class ParameterError(SoftlegError, ValueError):
    """A parameter is out of range, non-finite or inconsistent with another."""


class StateError(SoftlegError, ValueError):
    """A state is malformed or non-finite."""


class SingularStateError(StateError):
    """A state at or beyond the straight-leg singularity (or a fully folded knee)."""


class ConfigError(SoftlegError):
    """A configuration file cannot be found, read or understood."""


class FallError(StateError):
    """The simulated leg fell: its swing angle went beyond the fall limit."""


class CommandError(SoftlegError, ValueError):
    """A motor command is malformed, non-finite or beyond the displacement limit."""


class RecordingError(SoftlegError):
    """A bag cannot be written or read: existing output, unknown topic type, bad bag."""


class EmbeddingError(SoftlegError):
    """An Eigenmanifold embedding cannot be fitted, or a saved one cannot be read or trusted."""


class NormalModeError(SoftlegError):
    """No exact swing normal mode of the requested amplitude: the family ends before it."""


class OutputError(SoftlegError):
    """An output path cannot be used: a file where a folder is wanted, or the reverse."""


class DescriptionError(ParameterError):
    """A robot description (URDF, MJCF, springs YAML) is malformed or describes no model."""


class IdentificationError(SoftlegError):
    """Bags cannot identify the robot: too short, too little excitation, unphysical fit."""


class ClusterError(SoftlegError):
    """A Dask cluster cannot be reached, or what answers at its address is not one."""


class MissingExtraError(SoftlegError, ImportError):
    """An optional library a feature needs is not installed (the message names the extra)."""
