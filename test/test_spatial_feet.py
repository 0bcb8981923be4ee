"""The spatial quadruped's legs and feet: the fast inverse kinematics and the floor it stands on.

The model's per-foot inverse kinematics (one stacked LU of the feet's blocks, from the last
solution moved to first order) against the general least-squares Newton over every leg joint;
the base pose of a joint state, solved once per state; the description's ``<softleg:floor>``
contact keeping the feet on the floor in a free heave where the engine's default does not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from softleg_control.errors import ParameterError
from softleg_control.models.description import load_description
from softleg_sim.engines.description import MujocoDescription, floor_contact

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / 'robots' / 'spatial_quadruped.urdf'


@pytest.fixture(scope='module')
def model():
    return load_description(SHIPPED)


def _poses(model, count, spread, seed=0):
    rng = np.random.default_rng(seed)
    return model.equilibrium()[:, None] + spread * rng.standard_normal((6, count))


def test_block_inverse_kinematics_equal_the_general_newton(model):
    # The feet's Jacobian over the legs is block diagonal (each leg joint moves one foot), so
    # the per-foot solve is the least-squares Newton step of the whole: both converge to the
    # feet's 1e-14 m, so the joints agree to ~1e-14 m / 0.1 m lever (1e-12 leaves margin) and
    # A = d(joints)/dq, a product of the same Jacobians, to 1e-10 relative.
    assert model._kept[2].sum() == 0 and len(model._chains) == 4
    general = load_description(SHIPPED)
    general._chains = None                   # the least-squares path over every leg joint
    for q in _poses(model, 20, 5e-3).T:
        joints, a = model._joint_map(q)
        joints_g, a_g = general._joint_map(q)
        np.testing.assert_allclose(joints, joints_g, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a, a_g, rtol=0, atol=1e-10 * np.abs(a_g).max())


def test_first_order_start_leaves_one_newton_step(model):
    # From a solution at q, the first-order start A (q' - q) at q' = q + dq is within
    # O(|dq|^2) of the answer: at dq ~ 1e-5 (a 1 ms control step) the feet start ~1e-10 m off,
    # one Newton step brings them below 1e-14 m (quadratic: ~1e-20), so the solve takes two
    # evaluations of the kinematics (the step and the check), counted through mj_kinematics'
    # calls.
    import mujoco
    q = model.equilibrium()
    model._joint_map(q)
    calls = []
    original = mujoco.mj_kinematics
    try:
        mujoco.mj_kinematics = lambda *args: (calls.append(1), original(*args))[1]
        model._joint_map(q + 1e-5 * np.array([1.0, -1.0, 2.0, 0.5, -0.5, 1.0]))
    finally:
        mujoco.mj_kinematics = original
    assert len(calls) == 2


def test_base_pose_of_a_joint_state_is_solved_once(model):
    # from_joints inverts to_joints (Gauss-Newton to a step of 1e-13: the pose to ~1e-12);
    # margin then the control law at one joint state solve the pose once (the second call is
    # the kept answer, the same floats).
    q = _poses(model, 1, 3e-3, seed=4)[:, 0]
    y, y_dot = model.to_joints(q, np.arange(6) * 0.1)
    first, first_dot = model.from_joints(tuple(map(float, y)), tuple(map(float, y_dot)))
    np.testing.assert_allclose(first, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(first_dot, np.arange(6) * 0.1, rtol=0, atol=1e-10)
    kept = model._last_pose
    again, _ = model.from_joints(tuple(map(float, y)), (0.0,) * 12)
    assert model._last_pose is kept and np.array_equal(again, first)


def _free_heave(model, impedance=None, height=0.003, duration=0.5):
    """Release the plant 3 mm above its equilibrium: ``(lowest normal force [N], drift [m])``."""
    plant = MujocoDescription(model)
    if impedance is not None:
        plant.model.pair_solimp[:, :2] = impedance
    q = model.equilibrium() + np.array([0.0, 0.0, height, 0.0, 0.0, 0.0])
    plant.reset(q, np.zeros(6))
    start = np.array(plant.foot_values()).reshape(-1, 6)[:, 3:5]
    lowest, drift = np.inf, 0.0
    for _ in range(int(round(duration / 1e-3))):
        plant.advance(2.5e-4, 4)
        feet = np.array(plant.foot_values()).reshape(-1, 6)
        lowest = min(lowest, float(feet[:, 2].min()))
        drift = max(drift, float(np.linalg.norm(feet[:, 3:5] - start, axis=1).max()))
    return lowest, drift


def test_the_described_floor_keeps_the_feet_down(model):
    # The description's floor: friction 1, impedance 0.99 on every foot pair.
    assert floor_contact(model) == {'friction': 1.0, 'impedance': 0.99}
    plant = MujocoDescription(model)
    np.testing.assert_array_equal(plant.model.pair_solimp[:, :2], 0.99)
    np.testing.assert_array_equal(plant.model.pair_friction[:, :2], 1.0)
    # A free 3 mm heave (period 0.204 s; 2.5 periods): each foot carries 9.4 N at rest, the
    # heave's inertia swings that by ~+-30 % (0.003 m * 30.8^2 rad^2/s^2 / 9.81 m/s^2), so on
    # the described floor every normal force stays above 5 N and the feet creep by tens of
    # micrometres (measured 6.85 N, 0.05 mm); on the engine's near-hard default (0.9999) the
    # feet rest ~20 nm deep, and the legs' motion lifts one off the floor for a step (measured
    # 0 N, 0.3 mm).
    lowest, drift = _free_heave(model)
    assert lowest > 5.0 and drift < 1e-4, (lowest, drift)
    lowest, drift = _free_heave(model, impedance=0.9999)
    assert lowest == 0.0, lowest


@pytest.mark.parametrize('attributes, message', [
    ('friction="0"', r'<softleg:floor> friction must be a number in \(0.0, inf\), got \'0\''),
    ('impedance="1.5"', r'<softleg:floor> impedance must be a number in \(0.0, 1.0\), got '
                        r'\'1.5\''),
    ('impedance="soft"', r'impedance must be a number in \(0.0, 1.0\), got \'soft\''),
])
def test_a_bad_floor_is_refused_in_one_line(attributes, message):
    text = SHIPPED.read_text().replace('friction="1.0" impedance="0.99"', attributes)
    with pytest.raises(ParameterError, match=message) as err:
        MujocoDescription(load_description(text))
    assert '\n' not in str(err.value)
