"""Mechanical models written outside softleg's tree, as a user would: the engine's other truth.

Neither is a robot of softleg: they exist to test the engine (modes by index, continuation
scale, plug-ins) on models nobody fitted it to.

- :class:`KerschenPeeters`: the 2-DoF cubic system of Kerschen, Peeters et al. (2009),
  ``x1'' + 2 x1 - x2 + 0.5 x1^3 = 0``, ``x2'' + 2 x2 - x1 = 0`` (unit masses), in physical
  coordinates; ``unit`` writes it in other length units (``1e3``: millimetres), the same system.
- :class:`ElasticDoublePendulum`: a hanging double pendulum (point masses at the link ends) with
  a series-elastic spring on each joint, joint coordinates (shoulder, elbow relative).

Each is vectorized the way the engine calls it: ``q``, ``q_dot`` tuples of floats or of arrays
of any shape (the coordinate axis first).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from softleg_control.errors import StateError
from softleg_control.models.base import MechanicalModel

__all__ = ['KerschenParameters', 'KerschenPeeters', 'PendulumParameters',
           'ElasticDoublePendulum']


def _finite(*values) -> None:
    if not all(np.all(np.isfinite(v)) for v in values):
        raise StateError(f'state must be finite, got {values!r}')


@dataclass(frozen=True)
class KerschenParameters:
    """``unit``: metres per length unit of the coordinates (1.0: metres, 1e-3: millimetres)."""

    unit: float = 1.0
    cubic: float = 0.5


class KerschenPeeters(MechanicalModel):
    """``x1'' + 2 x1 - x2 + c x1^3 = 0``, ``x2'' + 2 x2 - x1 = 0``; unit masses [kg]."""

    name = 'kerschen'
    Parameters = KerschenParameters
    coordinates = ('x1', 'x2')
    joints = ('x1', 'x2')
    modes: dict[str, int] = {}

    def __init__(self, params: KerschenParameters | None = None) -> None:
        self.params = params if params is not None else KerschenParameters()
        unit = 'm' if self.params.unit == 1.0 else f'{self.params.unit:g} m'
        self.units = (unit, unit)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> KerschenPeeters:
        fields = asdict(KerschenParameters())
        return cls(KerschenParameters(**{k: params.get(f'kerschen.{k}', v)
                                         for k, v in fields.items()}))

    def mass_matrix(self, q):
        x1, _ = q
        m = self.params.unit ** 2          # kg m^2 per unit^2
        one = np.ones_like(np.asarray(x1, dtype=float))
        eye = np.array([[m, 0.0], [0.0, m]])
        return eye * one[..., None, None]

    def potential(self, q):
        x1, x2 = q
        u, c = self.params.unit, self.params.cubic
        y1, y2 = u * np.asarray(x1), u * np.asarray(x2)
        return y1 * y1 + y2 * y2 - y1 * y2 + 0.25 * c * y1 ** 4

    def acceleration(self, q, q_dot, tau=None):
        x1, x2 = q
        _finite(x1, x2, *q_dot)
        u, c = self.params.unit, self.params.cubic
        y1, y2 = u * np.asarray(x1, dtype=float), u * np.asarray(x2, dtype=float)
        a1 = -2.0 * y1 + y2 - c * y1 ** 3
        a2 = -2.0 * y2 + y1
        if tau is not None:
            a1 = a1 + np.asarray(tau[0]) / u
            a2 = a2 + np.asarray(tau[1]) / u
        return np.array([a1 / u, a2 / u])

    def from_joints(self, y, y_dot):
        return tuple(y), tuple(y_dot)

    def to_joints(self, q, q_dot):
        return tuple(q), tuple(q_dot)

    def joint_torques(self, q, tau_q):
        return tuple(tau_q)

    @property
    def joint_stiffness(self) -> tuple[float, float]:
        return (2.0 * self.params.unit ** 2,) * 2

    def check(self, q) -> None:
        _finite(*q)

    def margin(self, y) -> float:
        return math.inf

    def rest_guess(self) -> np.ndarray:
        return np.array([0.1, -0.1]) / self.params.unit


@dataclass(frozen=True)
class PendulumParameters:
    """Masses [kg], lengths [m], joint stiffnesses [N m/rad], gravity [m/s^2]."""

    mass1: float = 1.0
    mass2: float = 1.0
    length1: float = 0.5
    length2: float = 0.5
    stiffness1: float = 15.0
    stiffness2: float = 5.0
    gravity: float = 9.81


class ElasticDoublePendulum(MechanicalModel):
    """Hanging double pendulum, springs ``k1 q1^2 / 2 + k2 q2^2 / 2`` on its joints.

    ``q = (q1, q2)``: the upper link's angle from hanging down, the elbow's relative angle
    [rad]; ``V = -(m1 + m2) g l1 cos q1 - m2 g l2 cos(q1 + q2) + springs``.
    """

    name = 'double_pendulum'
    Parameters = PendulumParameters
    coordinates = ('q1', 'q2')
    units = ('rad', 'rad')
    joints = ('shoulder', 'elbow')
    modes: dict[str, int] = {}

    def __init__(self, params: PendulumParameters | None = None) -> None:
        self.params = params if params is not None else PendulumParameters()

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any]) -> ElasticDoublePendulum:
        fields = asdict(PendulumParameters())
        return cls(PendulumParameters(**{k: params.get(f'pendulum.{k}', v)
                                         for k, v in fields.items()}))

    def _terms(self, q):
        p = self.params
        q1, q2 = (np.asarray(v, dtype=float) for v in q)
        c2 = np.cos(q2)
        m11 = p.mass1 * p.length1 ** 2 + p.mass2 * (p.length1 ** 2 + p.length2 ** 2
                                                    + 2.0 * p.length1 * p.length2 * c2)
        m12 = p.mass2 * (p.length2 ** 2 + p.length1 * p.length2 * c2)
        m22 = p.mass2 * p.length2 ** 2 + 0.0 * c2
        return q1, q2, m11, m12, m22

    def mass_matrix(self, q):
        _, _, m11, m12, m22 = self._terms(q)
        m11, m12, m22 = np.broadcast_arrays(m11, m12, m22)
        return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)

    def potential(self, q):
        p = self.params
        q1, q2 = (np.asarray(v, dtype=float) for v in q)
        return (-(p.mass1 + p.mass2) * p.gravity * p.length1 * np.cos(q1)
                - p.mass2 * p.gravity * p.length2 * np.cos(q1 + q2)
                + 0.5 * p.stiffness1 * q1 ** 2 + 0.5 * p.stiffness2 * q2 ** 2)

    def acceleration(self, q, q_dot, tau=None):
        p = self.params
        _finite(*q, *q_dot)
        q1, q2, m11, m12, m22 = self._terms(q)
        v1, v2 = (np.asarray(v, dtype=float) for v in q_dot)
        h = p.mass2 * p.length1 * p.length2 * np.sin(q2)
        g2 = p.mass2 * p.gravity * p.length2 * np.sin(q1 + q2)
        f1 = h * (2.0 * v1 * v2 + v2 * v2) - (p.mass1 + p.mass2) * p.gravity * p.length1 * np.sin(
            q1) - g2 - p.stiffness1 * q1
        f2 = -h * v1 * v1 - g2 - p.stiffness2 * q2
        if tau is not None:
            f1 = f1 + tau[0]
            f2 = f2 + tau[1]
        det = m11 * m22 - m12 * m12
        return np.array([(m22 * f1 - m12 * f2) / det, (m11 * f2 - m12 * f1) / det])

    def from_joints(self, y, y_dot):
        return tuple(y), tuple(y_dot)

    def to_joints(self, q, q_dot):
        return tuple(q), tuple(q_dot)

    def joint_torques(self, q, tau_q):
        return tuple(tau_q)

    @property
    def joint_stiffness(self) -> tuple[float, float]:
        return self.params.stiffness1, self.params.stiffness2

    def check(self, q) -> None:
        _finite(*q)

    def margin(self, y) -> float:
        return math.inf

    def rest_guess(self) -> np.ndarray:
        return np.array([0.05, -0.05])
