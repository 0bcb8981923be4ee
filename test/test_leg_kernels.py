"""The leg's compiled maps (``softleg_control.models.leg_kernels``) against its float path.

The control step's own equality with the Python step is a property of any joint-state stream
(``test/test_fuzz_controller.py``); it cannot see a map entry the step multiplies by zero (in the
swing mode the PD acceleration of the modal coordinate is 0, so ``M_tt`` never counts). Here each
compiled map is held to :class:`LegModel`'s float path directly, to the last bit, on random states
of the massless and the link-mass leg, and refuses where the Python map raises.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softleg_control.errors import StateError
from softleg_control.models import leg_kernels as lk


@pytest.fixture(params=['leg_model', 'links_model'], ids=['massless', 'link_mass'])
def leg(request):
    return request.getfixturevalue(request.param)


def _bits(value):
    return np.asarray(value, dtype=float).tobytes()


def test_compiled_maps_equal_the_float_path(leg):
    # 500 states about the equilibrium: swing +-0.6 rad, leg length 0.3-0.68 m (2 b = 0.7 m),
    # rates of a few rad/s, generalized forces of tens of N m / N.
    c = lk.constants(leg)
    rng = np.random.default_rng(11)
    for _ in range(500):
        theta, r = float(rng.uniform(-0.6, 0.6)), float(rng.uniform(0.3, 0.68))
        (x1, x2), (v1, v2) = leg.to_joints((theta, r), tuple(rng.normal(0.0, 2.0, 2).tolist()))
        y, y_dot = np.array([x1, x2]), np.array([v1, v2])
        q, q_dot = np.empty(2), np.empty(2)
        assert lk.from_joints(c, y, y_dot, q, q_dot)
        assert (_bits(q), _bits(q_dot)) == tuple(map(_bits, leg.from_joints((x1, x2),
                                                                             (v1, v2))))
        X, X_dot = tuple(q.tolist()), tuple(q_dot.tolist())
        assert _bits(lk.energy(c, q, q_dot)) == _bits(leg.energy(X, X_dot))
        mass = np.empty((2, 2))
        assert lk.mass_matrix(c, q, mass)
        assert _bits(mass) == _bits(leg.mass_matrix(X))
        tau = rng.normal(0.0, 20.0, 2)
        torques = np.empty(2)
        assert lk.joint_torques(c, q, tau, torques)
        assert _bits(torques) == _bits(leg.joint_torques(X, tuple(tau.tolist())))


@pytest.mark.parametrize('r', [0.0, -0.1, 0.7, 0.8, math.nan, math.inf])
def test_compiled_maps_refuse_where_the_float_path_raises(leg, r):
    # A leg length outside (0, r_max) (r_max = 2 b cos(MIN_KNEE_BEND / 2) just below 0.7 m) or
    # non-finite: the Python maps raise a StateError, the compiled ones return False (NaN for
    # the energy), and the control step declines.
    c = lk.constants(leg)
    q, q_dot = np.array([0.1, r]), np.array([0.0, 0.0])
    with pytest.raises(StateError):
        leg.mass_matrix((0.1, r))
    assert not lk.mass_matrix(c, q, np.empty((2, 2)))
    assert not lk.joint_torques(c, q, np.array([1.0, 1.0]), np.empty(2))
    assert math.isnan(lk.energy(c, q, q_dot))


@pytest.mark.parametrize(('x1', 'x2'), [(0.3, 0.3), (0.3, 0.5), (2.0, -1.2), (math.nan, 0.0)])
def test_from_joints_refuses_a_straight_folded_or_bad_knee(leg, x1, x2):
    # phi = x1 - x2 must lie in [MIN_KNEE_BEND, pi): straight (0), bent backwards (< 0), fully
    # folded (3.2 > pi), or a NaN joint: the Python map raises, the compiled one refuses.
    with pytest.raises(StateError):
        leg.from_joints((x1, x2), (0.0, 0.0))
    assert not lk.from_joints(lk.constants(leg), np.array([x1, x2]), np.zeros(2),
                              np.empty(2), np.empty(2))
