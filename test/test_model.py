"""The leg model against the facts of docs/MODEL.md section 3 and independent formulas."""

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from softleg_control.errors import ParameterError, SingularStateError, StateError
from softleg_control.models.base import MechanicalModel
from softleg_control.models.leg import LegModel, LegParameters, leg_parameters


def test_default_leg_reproduces_the_reference_facts(model):
    # Independent computation quoted in docs/MODEL.md section 3, to 5 significant digits:
    # half a unit of the last quoted digit.
    swing, _ = model.linear_frequencies()
    assert model.equilibrium_radius() == pytest.approx(0.65272, abs=5e-6)
    assert model.equilibrium_energy() == pytest.approx(19.763, abs=5e-4)
    assert swing == pytest.approx(4.9082, abs=5e-5)
    assert 2.0 * math.pi / swing == pytest.approx(1.2801, abs=5e-5)


def test_equilibrium_is_a_rest_point(model):
    r = model.equilibrium_radius()
    theta_ddot, r_ddot = model.acceleration((0.0, r), (0.0, 0.0))
    # r* is a Brent root to 1e-15 m; the radial stiffness is ~160 m/s^2 per m.
    assert abs(theta_ddot) < 1e-12
    assert abs(r_ddot) < 1e-11


def test_linear_frequencies_match_finite_difference_of_the_dynamics(model):
    # omega^2 = -d(acceleration)/d(coordinate) at the equilibrium (the two modes decouple).
    r = model.equilibrium_radius()
    h = 1e-6
    d_theta = (model.acceleration((h, r), (0.0, 0.0))[0]
               - model.acceleration((-h, r), (0.0, 0.0))[0]) / (2 * h)
    d_r = (model.acceleration((0.0, r + h), (0.0, 0.0))[1]
           - model.acceleration((0.0, r - h), (0.0, 0.0))[1]) / (2 * h)
    swing, radial = model.linear_frequencies()
    # Central differences: O(h^2) truncation + O(eps / h) rounding, ~1e-8 relative.
    assert swing ** 2 == pytest.approx(-d_theta, rel=1e-7)
    assert radial ** 2 == pytest.approx(-d_r, rel=1e-7)


def test_polar_potential_equals_the_joint_space_spring_and_gravity_potential(model):
    # docs/MODEL.md section 2 with delta = 0:
    # V(x) = m g b (cos x1 + cos x2) + k/2 (x1 - phi0/2)^2 + k/2 (x2 + phi0/2)^2.
    p = model.params
    rng = np.random.default_rng(1)
    theta = rng.uniform(-0.6, 0.6, 50)
    r = rng.uniform(0.3, 0.69, 50)
    x1, x2 = model.polar_to_joint(theta, r)
    phi0 = p.rest_knee_bend
    joint_v = (p.mass * p.gravity * p.link_length * (np.cos(x1) + np.cos(x2))
               + 0.5 * p.stiffness * ((x1 - phi0 / 2) ** 2 + (x2 + phi0 / 2) ** 2))
    np.testing.assert_allclose(model.potential((theta, r)), joint_v, rtol=1e-12, atol=1e-12)


def test_kinetic_energy_equals_body_speed_squared(model):
    # T = m/2 |p_dot|^2 with p = b (sin x1 + sin x2, cos x1 + cos x2), differentiated by hand.
    p = model.params
    rng = np.random.default_rng(2)
    x2 = rng.uniform(-0.8, 0.2, 40)
    x1 = x2 + rng.uniform(0.2, 2.5, 40)
    x1_dot, x2_dot = rng.normal(size=(2, 40))
    px_dot = p.link_length * (np.cos(x1) * x1_dot + np.cos(x2) * x2_dot)
    py_dot = -p.link_length * (np.sin(x1) * x1_dot + np.sin(x2) * x2_dot)
    theta, r = model.joint_to_polar(x1, x2)
    q_dot = model.joint_to_polar_velocity(x1, x2, x1_dot, x2_dot)
    np.testing.assert_allclose(model.kinetic_energy((theta, r), q_dot),
                               0.5 * p.mass * (px_dot ** 2 + py_dot ** 2), rtol=1e-12)


def test_joint_polar_round_trip_and_jacobian(model):
    x1, x2 = 0.9, 0.1
    theta, r = model.joint_to_polar(x1, x2)
    assert model.polar_to_joint(theta, r) == pytest.approx((x1, x2), abs=1e-14)
    h = 1e-7
    numeric = np.array([
        [(a - b) / (2 * h) for a, b in zip(model.joint_to_polar(x1 + h, x2),
                                           model.joint_to_polar(x1 - h, x2), strict=True)],
        [(a - b) / (2 * h) for a, b in zip(model.joint_to_polar(x1, x2 + h),
                                           model.joint_to_polar(x1, x2 - h), strict=True)],
    ]).T
    np.testing.assert_allclose(model.jacobian(x1, x2), numeric, atol=1e-8)
    tau = model.polar_to_joint_torque(x1, x2, 0.3, -2.0)
    np.testing.assert_allclose(tau, model.jacobian(x1, x2).T @ [0.3, -2.0], atol=1e-15)


def test_scalar_and_array_evaluation_agree(model):
    theta = np.array([-0.3, 0.0, 0.4])
    r = np.array([0.5, 0.6, 0.68])
    theta_dot = np.array([1.0, -2.0, 0.5])
    r_dot = np.array([0.1, 0.0, -0.3])
    energies = model.energy((theta, r), (theta_dot, r_dot))
    accelerations = np.array(model.acceleration((theta, r), (theta_dot, r_dot), (0.2, 1.0)))
    for i in range(3):
        q, q_dot = (float(theta[i]), float(r[i])), (float(theta_dot[i]), float(r_dot[i]))
        assert isinstance(model.energy(q, q_dot), float)
        assert model.energy(q, q_dot) == pytest.approx(energies[i], rel=1e-14)
        np.testing.assert_allclose(model.acceleration(q, q_dot, (0.2, 1.0)),
                                   accelerations[:, i], rtol=1e-13)


def test_free_undamped_motion_conserves_energy(model):
    # DOP853 at rtol = atol = 1e-12 over 20 s (about 15 swings): the energy drift is bounded by
    # the integration error, far below the 1e-9 relative budget.
    state0 = [0.3, model.equilibrium_radius() - 0.02, 0.0, 0.1]
    sol = solve_ivp(lambda t, s: model.state_derivative(s), (0.0, 20.0), state0,
                    method='DOP853', rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    t = np.linspace(0.0, 20.0, 2001)
    theta, r, theta_dot, r_dot = sol.sol(t)
    energy = model.energy((theta, r), (theta_dot, r_dot))
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-9


@pytest.mark.parametrize('field, value', [
    ('mass', 0.0), ('mass', -3.0), ('link_length', 0.0), ('stiffness', -1.0),
    ('gravity', 0.0), ('rest_knee_angle', 0.0), ('rest_knee_angle', math.pi),
    ('mass', math.nan), ('stiffness', math.inf), ('mass', '3'), ('mass', True),
])
def test_bad_leg_parameter_raises_with_field_and_value(field, value):
    with pytest.raises(ParameterError, match=rf'leg\.{field}') as info:
        LegParameters(**{field: value})
    assert repr(value if isinstance(value, (str, bool)) else float(value)) in str(info.value)


def test_leg_that_cannot_stand_is_refused():
    with pytest.raises(ParameterError, match='no upright equilibrium.*5.0 N m/rad'):
        LegModel(LegParameters(stiffness=5.0)).linear_frequencies()


@pytest.mark.parametrize('call', [
    lambda m: m.joint_to_polar(0.2, 0.2),                 # straight leg, phi = 0
    lambda m: m.joint_to_polar(0.0, 0.3),                 # bent backwards, phi < 0
    lambda m: m.joint_to_polar(2.0, -1.2),                # folded, phi >= pi
    lambda m: m.energy((0.0, 0.7), (0.0, 0.0)),           # r = 2 b
    lambda m: m.acceleration((0.0, 0.71), (0.0, 0.0)),    # r > 2 b
    lambda m: m.energy((0.0, [0.5, 0.7]), (0.0, 0.0)),    # one singular entry in an array
    lambda m: m.knee_angle(0.0),                          # r = 0
])
def test_singular_states_raise(model, call):
    with pytest.raises(SingularStateError, match=r'rad|m'):
        call(model)


@pytest.mark.parametrize('call', [
    lambda m: m.energy((math.nan, 0.6), (0.0, 0.0)),
    lambda m: m.energy((0.0, 0.6), (math.inf, 0.0)),
    lambda m: m.acceleration((0.0, math.nan), (0.0, 0.0)),
    lambda m: m.joint_to_polar(np.array([0.5, math.nan]), 0.1),
])
def test_non_finite_states_raise(model, call):
    with pytest.raises(StateError, match='finite'):
        call(model)


# --------------------------------------------------------------------------- link masses

def test_link_mass_leg_reproduces_the_reference_facts(links_model):
    # docs/MODEL.md section 8 (independent computation), 5 significant digits.
    theta, r = links_model.equilibrium()
    swing, radial = links_model.linear_frequencies()
    assert r == pytest.approx(0.64949, abs=5e-6)
    assert links_model.equilibrium_energy() == pytest.approx(20.7210, abs=5e-5)
    assert swing == pytest.approx(4.7789, abs=5e-5)
    assert radial == pytest.approx(11.628, abs=5e-4)
    # theta* = 0.00641785 rad: quoted as 0.0064179, the 5-digit rounding of the 6-digit value
    # (the 10-digit value 0.0064178497 rounds to ...78): within one unit of the last digit.
    assert theta == pytest.approx(0.0064179, abs=1e-7)
    assert theta == pytest.approx(0.00641785, abs=5e-9)


def test_link_mass_equilibrium_is_the_decoupled_joint_space_root(links_model):
    # At rest the joint-space potential V = G1 cos x1 + G2 cos x2 + k/2 ((x1 - phi0/2)^2 +
    # (x2 + phi0/2)^2) has a gradient whose components depend on one angle each:
    # k (x1 - phi0/2) = G1 sin x1 and k (x2 + phi0/2) = G2 sin x2, two scalar roots (Brent),
    # independent of the 2-D root the model finds in polar coordinates.
    from scipy.optimize import brentq
    p, body = links_model.params, links_model.body
    half = 0.5 * p.rest_knee_bend
    x1 = brentq(lambda x: p.stiffness * (x - half) - body.gravity_1 * math.sin(x), 0.3, 1.5,
                xtol=1e-16, rtol=1e-15)
    x2 = brentq(lambda x: p.stiffness * (x + half) - body.gravity_2 * math.sin(x), -1.5, -0.1,
                xtol=1e-16, rtol=1e-15)
    theta, r = links_model.equilibrium()
    assert theta == pytest.approx(0.5 * (x1 + x2), abs=1e-15)
    assert r == pytest.approx(2.0 * p.link_length * math.cos(0.5 * (x1 - x2)), abs=1e-15)


def test_link_mass_polar_mass_matrix_is_the_joint_space_one_transformed(links_model):
    # M_q = G^T M_x G with G = dx/dq = [[1, -1/(2 s)], [1, 1/(2 s)]], s = sqrt(b^2 - r^2/4),
    # M_x = [[M11, h cos phi], [h cos phi, M22]] (docs/MODEL.md section 8).
    p, body = links_model.params, links_model.body
    rng = np.random.default_rng(7)
    theta = rng.uniform(-0.5, 0.5, 20)
    r = rng.uniform(0.3, 0.69, 20)
    s = np.sqrt(p.link_length ** 2 - r ** 2 / 4)
    x1, x2 = links_model.polar_to_joint(theta, r)
    for i in range(20):
        h_cos = body.h * math.cos(x1[i] - x2[i])
        mass_x = np.array([[body.m11, h_cos], [h_cos, body.m22]])
        g = np.array([[1.0, -0.5 / s[i]], [1.0, 0.5 / s[i]]])
        np.testing.assert_allclose(links_model.mass_matrix((theta[i], r[i])), g.T @ mass_x @ g,
                                   rtol=1e-13)
    # The links break the theta -> -theta symmetry: M_tr = (M22 - M11) / (2 s) != 0.
    assert links_model.symmetry is None and LegModel().symmetry == (-1, 1)


def test_a_model_declares_no_symmetry_unless_it_says_so():
    # MechanicalModel's default is None (a property, like the leg's own override)
    class Asymmetric(LegModel):
        symmetry = MechanicalModel.symmetry

    assert LegModel(LegParameters()).symmetry == (-1, 1)  # theta -> -theta, massless links
    assert Asymmetric(LegParameters()).symmetry is None


def test_the_protocol_is_what_a_new_robot_must_provide():
    # base.py's items 3 to 8 and from_parameters (1, 2 are attributes): a subclass missing one
    # of them cannot be made
    assert MechanicalModel.__abstractmethods__ == {
        'mass_matrix', 'potential', 'acceleration', 'from_joints', 'to_joints', 'joint_torques',
        'joint_stiffness', 'check', 'margin', 'rest_guess', 'from_parameters'}

    class Incomplete(MechanicalModel):
        pass

    with pytest.raises(TypeError, match='abstract'):
        Incomplete()


def test_an_equilibrium_search_that_breaks_down_is_a_parameter_error():
    # with link masses the leg has no closed-form equilibrium: the base class's root search runs,
    # and a model whose equations fail there (here: a division by zero) gets a ParameterError
    class Broken(LegModel):
        def acceleration(self, q, q_dot, tau=None):
            raise ZeroDivisionError('float division by zero')

    with pytest.raises(ParameterError, match='no equilibrium near .*division by zero'):
        Broken(LegParameters(link_mass=0.15, link_inertia=0.0015)).equilibrium()


def test_an_unstable_equilibrium_is_refused_with_its_mode(links_model):
    # the base class's linear modes (the link-mass leg has no closed form): flipping the sign
    # of K_theta_theta makes the swing mode unstable while the radial mode stays stable, and
    # the lowest omega^2 of K v = omega^2 M v (computed here) is the one refused
    class Unstable(LegModel):
        def stiffness_matrix(self):
            stiffness = super().stiffness_matrix()
            stiffness[0, 0] = -stiffness[0, 0]
            return stiffness

    leg = Unstable(links_model.params)
    mass = np.asarray(leg.mass_matrix(tuple(leg.equilibrium())), dtype=float)
    omega_sq = scipy.linalg.eigh(leg.stiffness_matrix(), mass, eigvals_only=True)
    assert omega_sq[0] < 0.0 < omega_sq[1]
    with pytest.raises(ParameterError, match=r'unstable, omega\^2 = (np\.float64\()?-') as caught:
        leg.linear_modes()
    printed = str(caught.value).split('omega^2 = ')[1].split()[0]
    assert float(printed.removeprefix('np.float64(').rstrip(')')) == pytest.approx(
        omega_sq[0], rel=1e-12)


def test_linear_frequency_of_each_mode_by_name():
    # the leg's modes: swing (theta, the default) and radial (r), in linear_modes' order
    leg = LegModel(LegParameters())
    swing, radial = leg.linear_modes().frequencies
    assert leg.linear_frequency() == leg.linear_frequency('swing') == swing
    assert leg.linear_frequency('radial') == radial != swing
    assert leg.mode_name(0) == 'swing' and leg.mode_name(1) == 'radial'


def test_displacements_and_modal_index():
    # k = 25 N m/rad on both joints: d = tau / k
    leg = LegModel(LegParameters())
    assert leg.displacements((2.5, -5.0)) == (0.1, -0.2)
    assert (leg.modal_index(), leg.modal_index('swing'), leg.modal_index('radial')) == (0, 0, 1)
    with pytest.raises(ParameterError, match="no mode 'twist'"):
        leg.modal_index('twist')


def test_massless_leg_follows_the_papers_polar_equations():
    # The paper's equations with generalized torques (docs/MODEL.md section 2), written here
    # independently of the joint-space route the model takes.
    model = LegModel()
    p = model.params
    b, g, gamma = p.link_length, p.gravity, p.gamma
    rng = np.random.default_rng(8)
    theta, r = rng.uniform(-0.5, 0.5, 30), rng.uniform(0.3, 0.69, 30)
    theta_dot, r_dot = rng.normal(size=(2, 30))
    tau_theta, tau_r = rng.normal(size=(2, 30))
    upsilon = np.arccos(1 - r ** 2 / (2 * b ** 2))
    theta_ddot = (-2 * r_dot * theta_dot / r + g * np.sin(theta) / r - 2 * gamma * theta / r ** 2
                  + tau_theta / (p.mass * r ** 2))
    r_ddot = (r * theta_dot ** 2 - g * np.cos(theta)
              - gamma * (upsilon - p.rest_knee_angle) / np.sqrt(4 * b ** 2 - r ** 2)
              + tau_r / p.mass)
    got = model.acceleration((theta, r), (theta_dot, r_dot), (tau_theta, tau_r))
    np.testing.assert_allclose(got[0], theta_ddot, rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(got[1], r_ddot, rtol=1e-11, atol=1e-11)


def test_link_mass_leg_conserves_energy_and_maps_joints_both_ways(links_model):
    state0 = [0.25, links_model.equilibrium_radius() + 0.01, 0.3, -0.05]
    sol = solve_ivp(lambda t, s: links_model.state_derivative(s), (0.0, 10.0), state0,
                    method='DOP853', rtol=1e-12, atol=1e-12, dense_output=True)
    theta, r, theta_dot, r_dot = sol.sol(np.linspace(0.0, 10.0, 1001))
    energy = links_model.energy((theta, r), (theta_dot, r_dot))
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-9
    y, y_dot = links_model.to_joints((theta, r), (theta_dot, r_dot))
    q, q_dot = links_model.from_joints(y, y_dot)
    np.testing.assert_allclose(q, (theta, r), atol=1e-14)
    np.testing.assert_allclose(q_dot, (theta_dot, r_dot), atol=1e-12)


def test_rigid_body_energy_is_the_sum_over_every_mass():
    # LegBody against the energy of each mass written out (docs/MODEL.md section 8), with
    # unequal lower and upper links so that each lever arm counts: body m at
    # p = b (sin x1 + sin x2, cos x1 + cos x2), link centres c1 = c (sin x1, cos x1) and
    # c2 = b (sin x1, cos x1) + c (sin x2, cos x2), c = b / 2; inertias I1, I2 about them.
    from softleg_control.models.leg import LegBody

    leg = LegParameters(link_mass=0.05, link_inertia=0.0004)
    body = LegBody.of(leg, lower_mass=0.2, lower_inertia=0.002, upper_mass=0.1,
                      upper_inertia=0.001)
    m, b, g, k = leg.mass, leg.link_length, leg.gravity, leg.stiffness
    c = b / 2
    m1, m2, i1, i2 = 0.25, 0.15, 0.0024, 0.0014
    rng = np.random.default_rng(9)
    x2 = rng.uniform(-0.8, 0.2, 30)
    x1 = x2 + rng.uniform(0.2, 2.5, 30)
    v1, v2 = rng.normal(size=(2, 30))
    d1, d2 = rng.normal(scale=0.1, size=(2, 30))
    height = m * b * (np.cos(x1) + np.cos(x2)) + m1 * c * np.cos(x1) + m2 * (
        b * np.cos(x1) + c * np.cos(x2))
    half = 0.5 * leg.rest_knee_bend
    springs = 0.5 * k * ((x1 - half - d1) ** 2 + (x2 + half - d2) ** 2)
    np.testing.assert_allclose(body.potential(x1, x2, d1, d2, xp=np), g * height + springs,
                               rtol=1e-13)

    def speed_sq(dx, dy):
        return dx ** 2 + dy ** 2

    body_speed = speed_sq(b * (np.cos(x1) * v1 + np.cos(x2) * v2),
                          -b * (np.sin(x1) * v1 + np.sin(x2) * v2))
    c1_speed = speed_sq(c * np.cos(x1) * v1, -c * np.sin(x1) * v1)
    c2_speed = speed_sq(b * np.cos(x1) * v1 + c * np.cos(x2) * v2,
                        -b * np.sin(x1) * v1 - c * np.sin(x2) * v2)
    kinetic = 0.5 * (m * body_speed + m1 * c1_speed + m2 * c2_speed + i1 * v1 ** 2
                     + i2 * v2 ** 2)
    np.testing.assert_allclose(body.kinetic_energy(x1, x2, v1, v2, xp=np), kinetic, rtol=1e-13)


def test_knee_angle_and_its_derivative_at_known_bends(model):
    # docs/MODEL.md: r = 2 b cos(phi / 2), Upsilon = pi - phi, so dUpsilon/dr = -dphi/dr
    # = 1 / (b sin(phi / 2)). phi = pi/2: r = sqrt(2) b, Upsilon = pi/2, dUpsilon/dr = sqrt(2)/b;
    # phi = pi/3: r = sqrt(3) b, Upsilon = 2 pi/3, dUpsilon/dr = 2/b. Rounding only: 1e-14.
    b = model.params.link_length
    for r, upsilon, slope in ((math.sqrt(2.0) * b, math.pi / 2, math.sqrt(2.0) / b),
                              (math.sqrt(3.0) * b, 2.0 * math.pi / 3, 2.0 / b)):
        assert model.knee_angle(r) == pytest.approx(upsilon, rel=1e-14)
        assert model.knee_angle_derivative(r) == pytest.approx(slope, rel=1e-14)


def test_a_negative_leg_length_is_a_fully_folded_knee(model):
    with pytest.raises(SingularStateError, match=r'r = -0\.1 m: the knee is fully folded'):
        model.knee_angle(-0.1)


def test_numpy_scalars_take_the_scalar_path(model):
    # "math for Python/numpy scalars" (leg._backend): numpy and int scalars give Python floats,
    # as plain floats do, not numpy scalars
    for theta, r in ((0.1, 0.6), (np.float64(0.1), np.float64(0.6)), (np.int64(0), 0.6)):
        px, py = model.body_position(theta, r)
        assert type(px) is float and type(py) is float


def test_massless_leg_modes_are_mass_orthonormal_axes(model):
    # M_q = m diag(r*^2, 1): the shapes are the axes scaled to unit modal mass,
    # (1 / (sqrt(m) r*), 0) and (0, 1 / sqrt(m)); S^T M S = I to rounding
    m, r = model.params.mass, model.equilibrium_radius()
    shapes = model.linear_modes().shapes
    np.testing.assert_allclose(shapes, np.diag([1.0 / (math.sqrt(m) * r), 1.0 / math.sqrt(m)]),
                               rtol=1e-15, atol=0.0)
    mass = np.asarray(model.mass_matrix((0.0, r)), dtype=float)
    np.testing.assert_allclose(shapes.T @ mass @ shapes, np.eye(2), rtol=0.0, atol=1e-15)


def test_flat_leg_parameters_take_the_leg_keys_and_refuse_unknown_ones():
    # the node's flat parameters: 'leg.*' keys set their field, other prefixes are not the leg's
    params = {'leg.mass': 4.0, 'leg.stiffness': 30.0, 'controller.alpha': 0.5}
    assert leg_parameters(params) == LegParameters(mass=4.0, stiffness=30.0)
    assert LegModel.from_parameters(params).params == LegParameters(mass=4.0, stiffness=30.0)
    with pytest.raises(ParameterError, match=r"unknown leg parameter 'leg\.masse'; known: \["):
        leg_parameters({'leg.masse': 4.0})


def test_polar_mass_matrix_of_arrays_stacks_the_points_first(links_model):
    # shape (..., 2, 2): entry [i] is the matrix of point i, as the scalar call gives it
    theta, r = np.array([-0.2, 0.1, 0.3]), np.array([0.45, 0.6, 0.68])
    matrices = links_model.mass_matrix((theta, r))
    assert matrices.shape == (3, 2, 2)
    for i in range(3):
        np.testing.assert_allclose(matrices[i], links_model.mass_matrix((float(theta[i]),
                                                                      float(r[i]))), rtol=1e-15)
