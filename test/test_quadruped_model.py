"""The planar quadruped against docs/MODEL.md section 9 and independent derivations."""

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from softleg_control.errors import ParameterError, SingularStateError, StateError
from softleg_control.jit import NUMBA, python_calls
from softleg_control.models import quadruped_kernels as qk
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import (
    QuadrupedModel,
    QuadrupedParameters,
    quadruped_parameters,
)

# Link masses small enough for the pinned-feet quadruped to keep an equilibrium: every leg
# leans forward under its links' weight (the single leg's theta* > 0), and the soft sway
# (36.75 N/m) gives way; with the single leg's 0.15 kg links it has none.
LINKS = LegParameters(link_mass=0.05, link_inertia=5e-4)


pytestmark = pytest.mark.robot('quadruped')


@pytest.fixture(scope='module')
def heavy():
    return QuadrupedModel(QuadrupedParameters(leg=LINKS))


def _states(model, count, seed):
    """Random body states around the equilibrium, shape (3, count) each."""
    rng = np.random.default_rng(seed)
    q = model.equilibrium()[:, None] + rng.uniform(-1, 1, (3, count)) * [[0.03], [0.02], [0.05]]
    return q, rng.normal(size=(3, count)) * [[0.2], [0.1], [0.5]]


def test_default_quadruped_reproduces_the_reference_facts(model):
    # docs/MODEL.md section 9 (independent computation), to the quoted digits: half a unit of
    # the last one.
    x, z, psi = model.equilibrium()
    assert abs(x) < 1e-12 and abs(psi) < 1e-12
    assert z == pytest.approx(0.652716, abs=5e-7)
    assert model.equilibrium_energy() == pytest.approx(79.0537, abs=5e-5)
    modes = model.linear_modes()
    assert modes.names == ('sway', 'heave', 'pitch')
    assert modes.frequency('sway') == pytest.approx(1.7500, abs=5e-5)
    assert modes.frequency('heave') == pytest.approx(12.667, abs=5e-4)
    assert modes.frequency('pitch') == pytest.approx(30.891, abs=5e-4)
    sway, heave, pitch = modes.shapes.T
    assert sway[2] / sway[0] == pytest.approx(-0.8235, abs=5e-5)
    assert pitch[0] / pitch[2] == pytest.approx(0.0275, abs=5e-5)
    assert abs(sway[1]) < 1e-12 and abs(pitch[1]) < 1e-12
    assert abs(heave[0]) < 1e-12 and abs(heave[2]) < 1e-12


def test_equilibrium_and_modes_against_four_single_legs(model):
    # At (0, z, 0) every foot is under its hip, so each leg is the single leg of
    # section 1 carrying M/4 = 3 kg: z* = r*, E* = 4 E_leg*. Expanding V to second order
    # about q* (massless links, m = M/4, K_r = m omega_r^2 the leg's radial stiffness, the
    # leg's spring pre-load dV_spring/dr = -m g and r = r* + dz_h + dx_h^2 / (2 r*)):
    #   V2 = sum_s [k (dx/r* + dpsi)^2 + K_r/2 (dz + s a dpsi)^2 - m g dx^2 / (2 r*)]
    # so K_zz = 4 K_r (heave = the leg's radial mode) and in (x, psi)
    #   K = [[8k/r*^2 - M g/r*, 8k/r*], [8k/r*, 8k + 4 a^2 K_r]],  mass diag(M, I).
    p = model.params
    leg = LegModel(p.leg_load)
    r = leg.equilibrium_radius()
    _, radial = leg.linear_frequencies()
    k, big_m, g, a = p.leg.stiffness, p.body_mass, p.leg.gravity, p.hip_offset
    k_r = 0.25 * big_m * radial ** 2
    stiffness = np.array([[8 * k / r ** 2 - big_m * g / r, 8 * k / r],
                          [8 * k / r, 8 * k + 4 * a * a * k_r]])
    omega_sq, shapes = scipy.linalg.eigh(stiffness, np.diag([big_m, p.pitch_inertia]))
    modes = model.linear_modes()
    # r* is a Brent root to 1e-15 m and z* a hybrid-Powell root to 1e-14. The generic
    # stiffness (Richardson differences, step 1e-3 m) is 2.3e-8 relative off in heave, where
    # the radial spring stiffens fast towards the straight leg (r*/2b = 0.93; a 1e-4 m step
    # gives 1e-12): frequencies to 2e-8.
    assert model.equilibrium()[1] == pytest.approx(r, abs=1e-12)
    assert model.equilibrium_energy() == pytest.approx(4 * leg.equilibrium_energy(), rel=1e-13)
    assert modes.frequency('heave') == pytest.approx(radial, rel=2e-8)
    assert modes.frequency('sway') == pytest.approx(math.sqrt(omega_sq[0]), rel=2e-8)
    assert modes.frequency('pitch') == pytest.approx(math.sqrt(omega_sq[1]), rel=2e-8)
    sway, _, pitch = modes.shapes.T
    assert sway[2] / sway[0] == pytest.approx(shapes[1, 0] / shapes[0, 0], rel=1e-8)
    assert pitch[0] / pitch[2] == pytest.approx(shapes[0, 1] / shapes[1, 1], rel=1e-8)


def test_equilibrium_is_a_rest_point(model, heavy):
    for m in (model, heavy):
        a = m.acceleration(tuple(m.equilibrium()), (0.0, 0.0, 0.0))
        # Root to a relative step of 1e-14; the stiffest direction is ~1e3 s^-2.
        assert np.max(np.abs(a)) < 1e-10


def test_link_masses_lean_the_body_forward(heavy):
    # Every leg leans forward under its links (as the single leg, theta* > 0); the body
    # follows along the sway mode (forward and nose-down).
    x, z, psi = heavy.equilibrium()
    assert x > 0.0 and psi < 0.0
    assert QuadrupedModel(QuadrupedParameters(leg=LegParameters(link_mass=0.15,
                                                                link_inertia=0.0015))
                          ).symmetry is None
    with pytest.raises(ParameterError, match='no equilibrium'):
        QuadrupedModel(QuadrupedParameters(leg=LegParameters(link_mass=0.15,
                                                             link_inertia=0.0015))).equilibrium()


@pytest.mark.parametrize('which', ['model', 'heavy'])
def test_free_motion_conserves_energy(which, request):
    # All three modes excited; DOP853 at rtol = atol = 1e-11 holds E (~80 J) to ~1e-10 J
    # over 3 s; a wrong Coriolis or velocity-product term would drift by orders more.
    m = request.getfixturevalue(which)
    q0 = m.equilibrium() + [0.02, 0.01, 0.03]
    state = np.concatenate([q0, [0.1, -0.05, 0.2]])
    energy = m.energy(tuple(state[:3]), tuple(state[3:]))
    solution = solve_ivp(lambda t, s: m.state_derivative(s), (0.0, 3.0), state,
                         method='DOP853', rtol=1e-11, atol=1e-11, dense_output=False)
    assert solution.success
    drift = np.max(np.abs(m.energy(solution.y[:3], solution.y[3:]) - energy))
    assert drift < 1e-8


def test_mass_matrix_is_the_kinetic_energy_of_every_mass(heavy):
    # T = 1/2 M |c_dot|^2 + 1/2 I psi_dot^2 + sum_links (1/2 ml |c_dot|^2 + 1/2 Il x_dot^2),
    # with the link centres c1 = c (sin x1, cos x1), c2 = b (sin x1, cos x1) + c (sin x2,
    # cos x2) above the foot and their rates by central differences of the positions along
    # q_dot (O(h^2) = 1e-12 relative at h = 1e-6 s, rounding ~1e-10).
    p = heavy.params
    b, c, ml, il = p.leg.link_length, 0.5 * p.leg.link_length, LINKS.link_mass, \
        LINKS.link_inertia
    q, q_dot = _states(heavy, 20, 3)
    h = 1e-6

    def points(qq):
        x1, x2 = heavy.link_angles(qq)
        lower = c * np.stack([np.sin(x1), np.cos(x1)])
        upper = b * np.stack([np.sin(x1), np.cos(x1)]) + c * np.stack([np.sin(x2), np.cos(x2)])
        return x1, x2, lower, upper

    plus, minus = points(q + h * q_dot), points(q - h * q_dot)
    rates = [(u - v) / (2 * h) for u, v in zip(plus, minus, strict=True)]
    direct = (0.5 * p.body_mass * (q_dot[0] ** 2 + q_dot[1] ** 2)
              + 0.5 * p.pitch_inertia * q_dot[2] ** 2
              + 0.5 * il * np.sum(rates[0] ** 2 + rates[1] ** 2, 0)
              + 0.5 * ml * np.sum(rates[2] ** 2 + rates[3] ** 2, (0, 1)))
    np.testing.assert_allclose(heavy.kinetic_energy(q, q_dot), direct, rtol=1e-8)


def test_legs_reach_from_the_pinned_feet_to_the_hips(model):
    # hip = foot + b (sin x1 + sin x2, cos x1 + cos x2), hips at (x +- a cos psi,
    # z +- a sin psi), feet at (+-a, 0); knees bent forward (x1 > x2).
    q, _ = _states(model, 15, 4)
    x1, x2 = model.link_angles(q)
    b, a = model.params.leg.link_length, model.params.hip_offset
    for i, s in enumerate((1, 1, -1, -1)):
        np.testing.assert_allclose(s * a + b * (np.sin(x1[i]) + np.sin(x2[i])),
                                   q[0] + s * a * np.cos(q[2]), atol=1e-14)
        np.testing.assert_allclose(b * (np.cos(x1[i]) + np.cos(x2[i])),
                                   q[1] + s * a * np.sin(q[2]), atol=1e-14)
        assert np.all(x1[i] > x2[i])


def test_joint_maps_round_trip(model):
    q, q_dot = _states(model, 25, 5)
    y, y_dot = model.to_joints(q, q_dot)
    assert y.shape == (8, 25) and y_dot.shape == (8, 25)
    # Spring angles are the link angles plus the pitch, y = x + psi.
    x1, _ = model.link_angles(q)
    np.testing.assert_allclose(y[0::2], x1 + q[2], atol=1e-15)
    # Rates are the time derivative of the angles (central difference, O(h^2) ~ 1e-12).
    h = 1e-6
    numeric = (model.to_joints(q + h * q_dot, q_dot)[0]
               - model.to_joints(q - h * q_dot, q_dot)[0]) / (2 * h)
    np.testing.assert_allclose(y_dot, numeric, atol=1e-8)
    back, back_dot = model.from_joints(y, y_dot)
    np.testing.assert_allclose(back, q, atol=1e-13)
    np.testing.assert_allclose(back_dot, q_dot, atol=1e-12)


def test_from_joints_is_the_least_squares_foot_fit(model):
    # Inconsistent angles (noise 0.01 rad): the pose minimizing the summed squared errors of
    # the four feet, each placed from its angles in the body frame, against an independent
    # solver (Levenberg-Marquardt from the true pose).
    rng = np.random.default_rng(6)
    q = model.equilibrium() + [0.03, -0.02, 0.05]
    y, _ = model.to_joints(q, (0.0, 0.0, 0.0))
    y = y + rng.normal(scale=0.01, size=8)
    b, a = model.params.leg.link_length, model.params.hip_offset
    sides = np.array([1.0, 1.0, -1.0, -1.0])
    foot_body = np.stack([sides * a - b * (np.sin(y[0::2]) + np.sin(y[1::2])),
                          -b * (np.cos(y[0::2]) + np.cos(y[1::2]))])

    def residual(pose):
        x, z, psi = pose
        world_x = x + np.cos(psi) * foot_body[0] - np.sin(psi) * foot_body[1]
        world_z = z + np.sin(psi) * foot_body[0] + np.cos(psi) * foot_body[1]
        return np.concatenate([world_x - sides * a, world_z])

    expected = least_squares(residual, q, method='lm', xtol=1e-15, ftol=1e-15).x
    fitted, _ = model.from_joints(y, np.zeros(8))
    np.testing.assert_allclose(fitted, expected, atol=1e-12)


def test_joint_torques_do_the_virtual_work_of_the_generalized_forces(model, heavy):
    # tau_q . dq = tau_y . dy for every small dq, with dy = to_joints(q + dq) - to_joints(q)
    # by central differences (independent of the analytic A = dy/dq), and the least-norm
    # choice lies in the range of A: tau_y = A w, so no joint torque is wasted on the null
    # space of A^T (internal loads between the legs).
    rng = np.random.default_rng(7)
    for m in (model, heavy):
        q = m.equilibrium() + rng.uniform(-0.03, 0.03, 3)
        tau_q = rng.normal(size=3) * [5.0, 20.0, 2.0]
        tau_y = m.joint_torques(q, tau_q)
        assert tau_y.shape == (8,)
        h = 1e-6
        columns = []
        for e in np.eye(3):
            columns.append((m.to_joints(q + h * e, np.zeros(3))[0]
                            - m.to_joints(q - h * e, np.zeros(3))[0]) / (2 * h))
        a = np.stack(columns, -1)
        np.testing.assert_allclose(a.T @ tau_y, tau_q, rtol=1e-7, atol=1e-7)
        w, *_ = np.linalg.lstsq(a, tau_y, rcond=None)
        np.testing.assert_allclose(a @ w, tau_y, atol=1e-7)


def test_generalized_forces_enter_the_acceleration(model):
    # M q_ddot = f + tau: the difference of two accelerations is M^-1 tau.
    q, q_dot = _states(model, 5, 8)
    tau = np.array([[3.0], [-10.0], [0.5]])
    difference = model.acceleration(q, q_dot, tau) - model.acceleration(q, q_dot)
    np.testing.assert_allclose(difference, np.broadcast_to(tau / [[12.0], [12.0], [0.4]], (3, 5)),
                               rtol=1e-12)


def test_mirror_symmetry_holds_exactly_when_declared(model, heavy):
    # (x, z, psi) -> (-x, z, -psi) about q* = (0, z*, 0); velocities likewise.
    s = np.array(model.symmetry)[:, None]
    assert model.symmetry == (-1, 1, -1)
    q, q_dot = _states(model, 10, 9)
    np.testing.assert_allclose(model.potential(s * q), model.potential(q), rtol=1e-13)
    np.testing.assert_allclose(model.acceleration(s * q, s * q_dot),
                               s * model.acceleration(q, q_dot), atol=1e-11)
    # With link masses the mirror does not map the dynamics onto themselves: none declared.
    assert heavy.symmetry is None
    assert not np.allclose(heavy.potential(s * q), heavy.potential(q), rtol=1e-6)


def test_margin_and_singular_states(model):
    # At q* each knee is bent phi* = 2 arccos(z* / (2 b)).
    q = model.equilibrium()
    y, _ = model.to_joints(q, np.zeros(3))
    b = model.params.leg.link_length
    assert model.margin(y) == pytest.approx(2 * math.acos(q[1] / (2 * b)), rel=1e-12)
    # Hips 0.71 m above their feet: every leg is longer than 2 b = 0.7 m.
    with pytest.raises(SingularStateError, match='straight-leg singularity'):
        model.check((0.0, 0.71, 0.0))
    # Nose down by 0.2 rad lifts the hind hips to z - a sin(psi) = 0.7096 m over feet
    # 0.006 m behind them: the hind legs straighten, the front ones (0.59 m) do not.
    with pytest.raises(SingularStateError, match='hind_left'):
        model.to_joints((0.0, 0.65, -0.2), (0.0, 0.0, 0.0))
    with pytest.raises(StateError, match='psi'):
        model.acceleration((0.0, 0.6, math.nan), (0.0, 0.0, 0.0))
    with pytest.raises(StateError, match='8 entries'):
        model.from_joints(np.zeros(7), np.zeros(7))


def test_parameters_from_flat_keys():
    model = QuadrupedModel.from_parameters({'leg.stiffness': 30.0, 'quadruped.body_mass': 10.0,
                                            'quadruped.hip_offset': 0.25, 'rate': 1000.0})
    assert model.params == QuadrupedParameters(leg=LegParameters(stiffness=30.0),
                                               body_mass=10.0, hip_offset=0.25)
    assert quadruped_parameters({}) == QuadrupedParameters()
    with pytest.raises(ParameterError, match='quadruped.mass'):
        quadruped_parameters({'quadruped.mass': 12.0})
    with pytest.raises(ParameterError, match='pitch_inertia'):
        QuadrupedParameters(pitch_inertia=0.0)
    assert model.joints[0] == 'front_left_joint1' and model.joints[-1] == 'hind_right_joint2'
    assert model.joint_stiffness == (30.0,) * 8


@pytest.mark.parametrize('which', ['model', 'heavy'])
def test_float_fast_path_equals_the_numpy_path(which, request):
    # The control loop passes tuples of floats: the math path must give the array path's
    # values (same formulas; rounding only).
    model = request.getfixturevalue(which)
    q, q_dot = _states(model, 10, seed=7)
    tau = np.random.default_rng(8).normal(size=(3, 10))
    for k in range(10):
        fq, fqd = tuple(map(float, q[:, k])), tuple(map(float, q_dot[:, k]))
        y, y_dot = model.to_joints(q[:, k], q_dot[:, k])
        fast = model.from_joints(tuple(map(float, y)), tuple(map(float, y_dot)))
        np.testing.assert_allclose(np.array(fast), np.array(model.from_joints(y, y_dot)),
                                   atol=1e-12)
        np.testing.assert_allclose(model.joint_torques(fq, tuple(map(float, tau[:, k]))),
                                   model.joint_torques(q[:, k], tau[:, k]), rtol=1e-10,
                                   atol=1e-10)
        assert model.potential(fq) == pytest.approx(float(model.potential(q[:, k])), abs=1e-10)
        assert model.kinetic_energy(fq, fqd) == pytest.approx(
            float(model.kinetic_energy(q[:, k], q_dot[:, k])), abs=1e-12)
        assert model.energy(fq, fqd) == pytest.approx(
            float(model.energy(q[:, k], q_dot[:, k])), abs=1e-10)
        assert model.margin(tuple(map(float, y))) == pytest.approx(model.margin(y), abs=1e-15)
        np.testing.assert_allclose(np.array(model.mass_matrix(fq)), model.mass_matrix(q[:, k]),
                                   atol=1e-12)
    with pytest.raises(SingularStateError):
        model.potential((0.0, 0.71, 0.0))
    with pytest.raises(StateError):
        model.from_joints((math.nan,) * 8, (0.0,) * 8)


@pytest.mark.parametrize('which', ['model', 'heavy'])
def test_float_path_is_the_kernels_compiled_or_not(which, request):
    # The float path runs quadruped_kernels' functions: compiled once built (numba; the
    # controller's compiled step builds them) and as their Python text before (and inside
    # python_calls, what answers at start-up) they give the same bits, every call on its own
    # arguments (a list changed in place between two calls is the new state).
    model = request.getfixturevalue(which)
    if NUMBA:
        for name in ('from_joints', 'joint_torques', 'potential', 'check', 'energy',
                     'mass_matrix'):
            assert getattr(qk, name).dispatcher is not None   # built: the compiled path
    q, q_dot, tau = [0.01, 0.64, 0.02], (0.1, -0.2, 0.3), (1.0, -2.0, 0.5)
    y, y_dot = (tuple(v.tolist()) for v in model.to_joints(np.array(q), np.array(q_dot)))

    def maps():
        values = [model.from_joints(y, y_dot), model.joint_torques(q, tau), model.potential(q),
                  model.kinetic_energy(q, q_dot)]
        if which == 'model':
            values += [model.energy(q, q_dot), model.mass_matrix(q)]
        return values

    compiled = maps()
    with python_calls():
        python = maps()
    assert repr(python) == repr(compiled)   # repr: every float's shortest round trip
    before = model.joint_torques(q, tau)
    q[2] = -0.02
    assert model.joint_torques(q, tau) != before
    assert model.joint_torques(q, tau) == model.joint_torques(tuple(q), tau)
    if which == 'model':
        with pytest.raises(StateError, match='body rates'):
            model.energy(tuple(q), (math.nan, 0.0, 0.0))
    with pytest.raises(StateError, match='generalized forces'):
        model.joint_torques(q, (math.inf, 0.0, 0.0))
