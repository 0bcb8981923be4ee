"""The description model's control-step paths (tuples of floats) against its array paths."""

from __future__ import annotations

import numpy as np
import pytest

from softleg_control.description.tentacle import JOINT_LIMIT, tentacle_urdf
from softleg_control.models.base import MechanicalModel
from softleg_control.models.description import load_description

LINKS = 5


@pytest.fixture(scope='module')
def tentacle():
    return load_description(tentacle_urdf(LINKS))


@pytest.fixture(scope='module')
def state():
    rng = np.random.default_rng(20)
    return (tuple(rng.uniform(-0.3, 0.3, LINKS).tolist()),
            tuple(rng.uniform(-2.0, 2.0, LINKS).tolist()))


def test_energy_in_one_pass_is_kinetic_plus_potential(tentacle, state):
    q, q_dot = state
    # The float path: V from the bodies' heights and T = 1/2 v . mj_mulM(v) after one
    # kinematics; the protocol's definition: T from the dense M(q) (the array path) plus V.
    expected = MechanicalModel.energy(tentacle, np.array(q), np.array(q_dot))
    assert isinstance(tentacle.energy(q, q_dot), float)
    # Same sums in another order: rounding of a ~1 J total, 1e-14 relative.
    assert tentacle.energy(q, q_dot) == pytest.approx(float(expected), rel=1e-14, abs=0.0)
    assert tentacle.energy(q, q_dot) > tentacle.potential(q)     # moving: T > 0


def test_springs_on_the_coordinates_map_one_to_one(tentacle, state):
    q, q_dot = state
    # The tentacle's springs act on its joints: C = I, so y = q, and the float paths return
    # the very numbers the array paths compute through C^+.
    assert tentacle._springs_on_coordinates
    y, y_dot = tentacle.from_joints(q, q_dot)
    assert y == q and y_dot == q_dot
    array_q, array_dot = tentacle.from_joints(np.array(q), np.array(q_dot))
    np.testing.assert_array_equal(array_q, q)
    np.testing.assert_array_equal(array_dot, q_dot)
    assert tentacle.joint_torques(q, q_dot) == q_dot
    np.testing.assert_array_equal(tentacle.joint_torques(np.array(q), np.array(q_dot)), q_dot)


def test_margin_is_the_nearest_limit_on_both_paths(tentacle, state):
    q, _ = state
    # Joints at +-pi/2 (JOINT_LIMIT): the margin is pi/2 - max |q_j|.
    expected = JOINT_LIMIT - max(abs(v) for v in q)
    assert tentacle.margin(q) == pytest.approx(expected, abs=1e-15)
    assert tentacle.margin(np.array(q)) == pytest.approx(expected, abs=1e-15)
