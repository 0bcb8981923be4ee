"""The controller step: laws against their matrix form, every safe-command case, closed loop."""

import math
from dataclasses import replace

import numpy as np
import pytest

from softleg_control.config import config_file, load_parameters
from softleg_control.control.controller import (
    DOMAIN_MARGIN,
    Controller,
    ControllerGains,
    Status,
    controller_from_parameters,
    model_from_parameters,
    select_joints,
    task_domain,
)
from softleg_control.control.estimation import high_pass_pole
from softleg_control.control.modal import normal_mode_reach
from softleg_control.errors import ConfigError, ParameterError, StateError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.leg import LegModel, LegParameters

MS = 1_000_000   # [ns]


def joints(model, theta, r):
    return model.polar_to_joint(theta, r)


def two_steps(controller, first, second, dt_ns=MS):
    controller.step(first, 0)
    return controller.step(second, dt_ns)


LINK_LEG = LegParameters(link_mass=0.15, link_inertia=0.0015)


@pytest.fixture(scope='module')
def link_embedding(links_model):
    return fit_embedding(links_model, order=4, amplitude=0.5)


@pytest.mark.parametrize('links', [False, True])
def test_step_matches_the_matrix_form_of_the_laws(request, links):
    # Paper eq. 2 with the model's full mass matrix: for the link-mass leg M_q has the
    # off-diagonal M_tr = (M22 - M11) / (2 s), so the PD term on r alone also pushes theta.
    model = request.getfixturevalue('links_model' if links else 'model')
    embedding = request.getfixturevalue('link_embedding' if links else 'embedding')
    theta_star = model.equilibrium()[0]
    # Two samples 1 ms apart; the estimator's second output is (1 - a) (x - x0) / dt.
    gains = ControllerGains(kp=300.0, kd=30.0, alpha=0.5)
    controller = Controller(model, embedding, gains)
    r_star = model.equilibrium_radius()
    x0 = joints(model, 0.01, r_star - 0.004)
    x = joints(model, 0.0115, r_star - 0.0035)
    out = two_steps(controller, x0, x)
    assert out.status is Status.OK and out.reason == ''

    dt = 1e-3
    a = high_pass_pole(gains.velocity_cutoff_hz, dt)
    x_dot = (1.0 - a) / dt * (np.array(x) - np.array(x0))
    jac = model.jacobian(*x)
    b = model.params.link_length
    q = np.array([0.5 * (x[0] + x[1]), 2 * b * math.cos(0.5 * (x[0] - x[1]))])
    q_dot = jac @ x_dot
    X, X_dot = embedding(float(q[0]), float(q_dot[0]))
    # Modal coordinate theta is its own reference: X_q = (theta, X), X_q_dot = (theta_dot, X_dot).
    pd = np.asarray(model.mass_matrix(q)) @ (gains.kp * (np.array([q[0], X]) - q)
                                 + gains.kd * (np.array([q_dot[0], X_dot]) - q_dot))
    energy = model.energy((q[0], X), (q_dot[0], X_dot))
    # The gate is on theta - theta* (the equilibrium leans with link masses).
    assert energy < gains.energy_lower
    assert gains.window_lower <= q[0] - theta_star <= gains.window_upper
    tau_e = 1.0 if q_dot[0] > 0 else -1.0       # eq. 3 below the band, in the window
    tau = pd + np.array([gains.alpha * tau_e, 0.0])
    tau_x = jac.T @ tau
    delta = tau_x / model.params.stiffness

    assert out.dt == pytest.approx(dt, abs=1e-15)
    assert out.joint_rates == pytest.approx(tuple(x_dot), rel=1e-12)
    assert (out.theta, out.r, out.theta_dot, out.r_dot) == pytest.approx(
        (*q, *q_dot), rel=1e-12, abs=1e-15)
    assert (out.X_r, out.X_dot_r, out.energy, out.tau_E) == pytest.approx(
        (X, X_dot, energy, tau_e), rel=1e-12)
    assert (out.tau_theta, out.tau_r) == pytest.approx(tuple(tau), rel=1e-10, abs=1e-12)
    assert out.tau_joints == pytest.approx(tuple(tau_x), rel=1e-10)
    assert out.command == pytest.approx(tuple(delta), rel=1e-10)
    assert not out.saturated and not out.safe
    if links:
        assert abs(pd[0]) > 1e-3    # the off-diagonal mass term acts on theta


def test_first_sample_is_the_safe_command(model, embedding):
    out = Controller(model, embedding).step(joints(model, 0.0, 0.65), 123)
    assert (out.status, out.command, out.t_ns) == (Status.FIRST_SAMPLE, (0.0, 0.0), 123)
    assert math.isnan(out.theta) and 'first sample' in out.reason


@pytest.mark.parametrize(('positions', 'match'), [
    ((math.nan, 0.0), 'finite'),
    ((0.3, math.inf), 'finite'),
    ((0.3,), 'expected 2'),
    ((0.3, -0.3, 0.1), 'expected 2'),
    (None, 'expected 2'),
    (('a', 'b'), 'expected 2'),
    ((7.0, 0.0), 'max_joint_angle'),    # 7 rad > max_joint_angle = 2 pi
    ((0.3, -7.0), 'max_joint_angle'),
])
def test_bad_positions_give_the_safe_command_and_leave_the_state_alone(model, embedding,
                                                                       positions, match):
    r_star = model.equilibrium_radius()
    x0, x1, x2 = (joints(model, 0.001 * i, r_star) for i in range(3))
    clean = Controller(model, embedding)
    clean.step(x0, 0)
    clean.step(x1, MS)
    expected = clean.step(x2, 2 * MS)

    controller = Controller(model, embedding)
    controller.step(x0, 0)
    controller.step(x1, MS)
    bad = controller.step(positions, int(1.5 * MS))
    assert bad.status is Status.BAD_INPUT and bad.command == (0.0, 0.0)
    assert match in bad.reason
    assert controller.step(x2, 2 * MS) == expected


def test_gains_check_refuses_an_unreachable_amplitude_only(model, embedding):
    # amplitude_target 1 rad lies beyond the leg's family of normal modes; 0 (band) and 0.25 rad
    # are reachable: the check computes the target energy only for a non-zero amplitude
    controller = Controller(model, embedding)
    controller.check_gains(ControllerGains(regulator='adaptive'))
    controller.check_gains(ControllerGains(regulator='adaptive', amplitude_target=0.25))
    with pytest.raises(ParameterError, match='unreachable'):
        controller.check_gains(ControllerGains(regulator='adaptive', amplitude_target=1.0))


def test_repeated_stamp_is_refused_without_touching_the_state(model, embedding):
    r_star = model.equilibrium_radius()
    controller = Controller(model, embedding)
    reference = Controller(model, embedding)
    for c in (controller, reference):
        c.step(joints(model, 0.0, r_star), 0)
        c.step(joints(model, 0.001, r_star), MS)
    out = controller.step(joints(model, 0.5, r_star), MS)
    assert out.status is Status.BAD_STAMP and out.command == (0.0, 0.0)
    assert 'not after' in out.reason
    x = joints(model, 0.002, r_star)
    assert controller.step(x, 2 * MS) == reference.step(x, 2 * MS)


def test_stamp_going_back_restarts_the_filter_there(model, embedding):
    r_star = model.equilibrium_radius()
    controller = Controller(model, embedding)
    controller.step(joints(model, 0.0, r_star), 10 * MS)
    controller.step(joints(model, 0.001, r_star), 11 * MS)
    out = controller.step(joints(model, 0.0, r_star), 0)
    assert out.status is Status.BAD_STAMP and 'jumped back' in out.reason
    # Seeded at t = 0: the next step is an ordinary one, 1 ms later.
    following = controller.step(joints(model, 0.0, r_star), MS)
    assert following.status is Status.OK and following.dt == pytest.approx(1e-3)


def test_gap_longer_than_state_timeout_restarts_the_filter(model, embedding):
    r_star = model.equilibrium_radius()
    controller = Controller(model, embedding, ControllerGains(state_timeout=0.05))
    controller.step(joints(model, 0.0, r_star), 0)
    out = controller.step(joints(model, 0.01, r_star), 51 * MS)
    assert out.status is Status.STALE and out.command == (0.0, 0.0)
    assert 'state_timeout' in out.reason
    # 50 ms exactly is not more than the timeout: an ordinary step.
    assert controller.step(joints(model, 0.01, r_star), 101 * MS).status is Status.OK


@pytest.mark.parametrize('knee_bend', [0.099, 1e-7, 0.0, -0.02])
def test_near_straight_leg_gives_the_safe_command(model, embedding, knee_bend):
    # min_knee_bend = 0.1 rad by default: x1 - x2 below it is refused, down to the straight leg
    # (0) and beyond (bent backwards). The leg moves there from a bend of 0.12 rad and back.
    def leg(bend):
        return (0.05 + bend / 2, 0.05 - bend / 2)

    controller = Controller(model, embedding)
    controller.step(leg(0.12), 0)
    out = controller.step(leg(knee_bend), MS)
    assert out.status is Status.SINGULAR and out.command == (0.0, 0.0)
    assert 'knee bend' in out.reason
    # The velocity estimate kept running: x1 moved by (knee_bend - 0.12) / 2 in 1 ms.
    a = high_pass_pole(controller.gains.velocity_cutoff_hz, 1e-3)
    assert out.joint_rates[0] == pytest.approx((1 - a) * (knee_bend - 0.12) / 2 / 1e-3,
                                               rel=1e-12)
    assert controller.step(leg(0.12), 2 * MS).status is Status.OK


class _FixedReference:
    """An embedding of the leg's swing whose reference leg length is a given value."""

    model, mode, modal_equilibrium = 'leg', 'swing', 0.0
    modal, coordinates = 0, ('theta', 'r')

    def __init__(self, r, r_dot):
        self.r, self.r_dot = r, r_dot

    def reference(self, theta, theta_dot):
        return (theta, self.r), (theta_dot, self.r_dot)


def test_embedding_failure_gives_the_safe_command(model):
    r_star = model.equilibrium_radius()
    for reference, status in (((math.nan, 0.0), Status.BAD_STATE),
                              ((0.75, 0.0), Status.SINGULAR)):   # X beyond 2 b = 0.7 m
        controller = Controller(model, _FixedReference(*reference))
        out = two_steps(controller, joints(model, 0.0, r_star), joints(model, 0.0, r_star))
        assert out.status is status and out.command == (0.0, 0.0), reference
        assert out.reason


def test_command_saturates_at_max_displacement(model, embedding):
    # 3 cm below the manifold with kp = 400: tau_r ~ m kp 0.03 = 36 N, tau_x ~ b sin(phi/2) 36
    # ~ 9 N m, delta ~ 0.36 rad > 0.2 rad.
    controller = Controller(model, embedding, ControllerGains(max_displacement=0.2))
    x = joints(model, 0.0, model.equilibrium_radius() - 0.03)
    out = two_steps(controller, x, x)
    assert out.saturated
    assert max(abs(out.d1), abs(out.d2)) == 0.2
    assert abs(out.tau_joints[0] / model.params.stiffness) > 0.2


def test_new_gains_apply_at_the_next_step(model, embedding):
    # Changing the gains after step 2 gives, at step 3, exactly what a controller built with
    # the new gains from the start gives (same samples, the filter state does not depend on the
    # gains at a constant cutoff).
    r_star = model.equilibrium_radius()
    samples = [joints(model, 0.001 * i, r_star - 0.002) for i in range(3)]
    new_gains = replace(ControllerGains(), kp=800.0, alpha=0.2, regulator='continuous')
    live = Controller(model, embedding)
    fresh = Controller(model, embedding, new_gains)
    for i, x in enumerate(samples[:2]):
        old = live.step(x, i * MS)
        fresh.step(x, i * MS)
    assert old.tau_E in (-1.0, 1.0)
    live.gains = new_gains
    out = live.step(samples[2], 2 * MS)
    assert out == fresh.step(samples[2], 2 * MS)
    assert out.alpha == 0.2
    assert out.tau_E == pytest.approx(out.theta_dot * (21.5 - out.energy), rel=1e-12)
    with pytest.raises(ParameterError, match='ControllerGains'):
        live.gains = {'kp': 1.0}


def test_switching_the_law_live_keeps_the_filter(model, embedding):
    # Every law runs the compiled step with its own twin: switching the law live every 40
    # steps hands the filter state from the kernel's arrays to the Python estimator and back,
    # and starts each new law afresh (the adaptive law's state, its integral, joins the
    # kernel's memory and leaves it); every output equals, to the last bit (repr), that of a
    # Python-only controller given the same switches.
    r_star = model.equilibrium_radius()
    samples = [joints(model, 0.2 * math.sin(0.005 * i), r_star - 0.002) for i in range(200)]
    laws = [replace(ControllerGains(), regulator=name)
            for name in ('bang_bang', 'continuous', 'adaptive')]
    both = Controller(model, embedding), Controller(model, embedding, compiled=False)
    compiled_steps = 0
    sizes = set()
    for i, x in enumerate(samples):
        if i % 40 == 0:
            for controller in both:
                controller.gains = laws[i // 40 % 3]
        compiled_steps += both[0].compiled
        sizes.add(len(both[0].memory))
        a, b = (controller.step(x, i * MS) for controller in both)
        assert repr(a) == repr(b), i
    assert compiled_steps == 200 and not both[1].compiled
    assert sizes == {2 + 2, 2 + 2 + 1}   # positions, rates (and the adaptive integral)


@pytest.mark.parametrize(('change', 'match'), [
    ({'energy_lower': 22.0}, 'energy_lower must be < energy_upper'),
    ({'energy_lower': 23.0}, 'energy_lower must be < energy_upper'),
    ({'window_lower': 0.0}, 'window_lower must be < 0'),
    ({'window_upper': 0.0}, 'window_upper must be > 0'),
    ({'kp': math.nan}, 'kp must be finite'),
    ({'kd': -1.0}, 'kd must be in'),
    ({'alpha': math.inf}, 'alpha must be finite'),
    ({'velocity_cutoff_hz': 0.0}, 'velocity_cutoff_hz must be > 0'),
    ({'max_displacement': 0.0}, 'max_displacement must be > 0'),
    ({'state_timeout': -0.1}, 'state_timeout must be in'),
    ({'regulator': 'adaptive_typo'}, 'regulator must be one of'),
    ({'kp': '1'}, 'kp must be a number'),
])
def test_gains_are_validated(change, match):
    with pytest.raises(ParameterError, match=match):
        replace(ControllerGains(), **change)


def test_config_file_holds_the_default_gains():
    # One set of defaults: the node declares ControllerGains() and loads the file on top.
    params = load_parameters(config_file(), 'softleg_controller')
    assert ControllerGains.from_parameters(params) == ControllerGains()
    assert ControllerGains.from_parameters({'kp': 100.0, 'leg.mass': 2.0}).kp == 100.0


def test_controller_from_parameters_is_the_nodes_controller(model, embedding, tmp_path):
    params = load_parameters(config_file(), 'softleg_controller')
    controller = controller_from_parameters(params)
    assert controller.gains == ControllerGains()
    assert controller.model.params == model.params
    assert controller.joint_names == ('joint1', 'joint2')
    # fitted: order 4 over the task's domain (embedding_amplitude 0), test_task_domain_*
    assert params['embedding_amplitude'] == 0.0
    assert controller.embedding == fit_embedding(model, 4, task_domain(model, ControllerGains()))
    assert controller_from_parameters({**params, 'embedding_amplitude': 0.5}).embedding == \
        embedding
    path = embedding.save(tmp_path / 'manifold.json')
    assert controller_from_parameters({**params, 'embedding_file': str(path)}).embedding == \
        embedding
    with pytest.raises(ConfigError, match='fitted for'):
        controller_from_parameters({**params, 'embedding_file': str(path), 'leg.mass': 3.1})



def test_task_domain_is_the_margin_over_the_swing_of_the_band(model):
    # The default band [21, 22] J (absolute): the exact swing normal mode of E+ = 22 J reaches
    # s = normal_mode_reach(22 J) (0.380 rad; between 0.3 rad at 21.155 J, docs/MODEL.md
    # section 3, and the family's end near 0.5 rad); the orbit of that amplitude has 22 J to
    # the reach's stop (1e-4 of E+ - E* = 2.24 J). Domain 1.3 s = 0.494 rad.
    gains = ControllerGains()
    swing = normal_mode_reach(model, 22.0)
    assert 0.3 < swing < 0.45
    assert nnm_family(model, [swing], samples=5)[0].energy == pytest.approx(22.0, abs=2.3e-4)
    assert task_domain(model, gains) == DOMAIN_MARGIN * swing == pytest.approx(0.494, abs=1e-3)
    # The band above the equilibrium: E+ = E* + 2.2366 J is the same 22 J.
    relative = replace(gains, energy_reference='equilibrium',
                       energy_lower=21.0 - model.equilibrium_energy(),
                       energy_upper=22.0 - model.equilibrium_energy())
    assert task_domain(model, relative) == pytest.approx(task_domain(model, gains), abs=1e-9)


def test_task_domain_of_an_amplitude_target_only_where_the_law_targets_it(model):
    target = replace(ControllerGains(), amplitude_target=0.2)
    assert task_domain(model, replace(target, regulator='adaptive')) == DOMAIN_MARGIN * 0.2
    # bang_bang has no such setting: the band's swing, as without a target
    assert task_domain(model, target) == task_domain(model, ControllerGains())
    # adaptive without a target aims at the band: the band's swing
    assert task_domain(model, replace(ControllerGains(), regulator='adaptive')) == \
        task_domain(model, ControllerGains())


def test_task_domain_refuses_a_band_without_swing(model):
    below = replace(ControllerGains(), energy_lower=18.0, energy_upper=19.0)   # E* 19.763 J
    with pytest.raises(ParameterError, match=r'no fit domain from the energy band \(set '
                       r'embedding_amplitude\).*not above the equilibrium energy'):
        task_domain(model, below)
    params = {**load_parameters(config_file(), 'softleg_controller'),
              'energy_lower': 18.0, 'energy_upper': 19.0}
    with pytest.raises(ParameterError, match='set embedding_amplitude'):
        controller_from_parameters(params)
    assert controller_from_parameters({**params, 'embedding_amplitude': 0.3}
                                      ).embedding.amplitude == 0.3


def test_task_domain_of_a_robot_description():
    # The 2-link tentacle from its URDF, its first mode, a band above the equilibrium. The
    # linear mode (v M-orthonormal) of amplitude A on the modal coordinate stores
    # E - E* = (omega A / |v_m|)^2 / 2; at A = 0.05 rad the exact mode of that energy reaches
    # A to the softening, O(A^2) relative (measured 4.6e-6 rad): 5e-5 rad catches any factor.
    from softleg_control.description.tentacle import tentacle_urdf

    params = {'robot_description': tentacle_urdf(2), 'mode': '1',
              'energy_reference': 'equilibrium'}
    model = model_from_parameters(params)
    mode = model.mode(1)
    rise = 0.5 * (mode.frequency * 0.05 / abs(mode.shape[mode.modal])) ** 2
    gains = replace(ControllerGains(), energy_reference='equilibrium', energy_lower=0.5 * rise,
                    energy_upper=rise)
    assert task_domain(model, gains, 1) == pytest.approx(DOMAIN_MARGIN * 0.05, abs=5e-5)
    controller = controller_from_parameters(
        {**params, 'energy_lower': 0.5 * rise, 'energy_upper': rise}, model=model)
    assert controller.embedding.amplitude == task_domain(model, gains, 1)

def test_select_joints_in_any_order_with_extras():
    names = ['extra', 'joint2', 'joint1']
    assert select_joints(names, [9.0, -0.3, 0.4], ('joint1', 'joint2')) == (0.4, -0.3)
    with pytest.raises(StateError, match='missing'):
        select_joints(['joint1', 'extra'], [0.1, 0.2], ('joint1', 'joint2'))
    with pytest.raises(StateError, match='more than once'):
        select_joints(['joint1', 'joint2', 'joint1'], [0.1, 0.2, 0.3], ('joint1', 'joint2'))
    with pytest.raises(StateError, match='2 joint names but 1 positions'):
        select_joints(['joint1', 'joint2'], [0.1], ('joint1', 'joint2'))


def test_step_joint_state_turns_bad_messages_into_the_safe_command(model, embedding):
    controller = Controller(model, embedding)
    x = joints(model, 0.0, model.equilibrium_radius())
    assert controller.step_joint_state(['joint2', 'joint1'], [x[1], x[0]], 0).status is \
        Status.FIRST_SAMPLE
    out = controller.step_joint_state(['joint1'], [x[0]], MS)
    assert out.status is Status.BAD_INPUT and 'missing' in out.reason
    assert controller.step_joint_state(['joint2', 'joint1'], [x[1], x[0]], MS).status is \
        Status.OK
    # in joint order (the fast path) as through select_joints; a length mismatch still refused
    out = controller.step_joint_state(['joint1', 'joint2'], [x[0], x[1], 0.3], 2 * MS)
    assert out.status is Status.BAD_INPUT and '2 joint names but 3 positions' in out.reason
    for names in (['joint1', 'joint2'], ('joint1', 'joint2')):
        ordered, swapped = Controller(model, embedding), Controller(model, embedding)
        outputs = [(ordered.step_joint_state(names, [x[0] + 1e-3 * k, x[1]], k * MS),
                    swapped.step_joint_state(['joint2', 'joint1'], [x[1], x[0] + 1e-3 * k],
                                             k * MS)) for k in range(2)]
        assert [a == b for a, b in outputs] == [True, True]
        assert outputs[-1][0].status is Status.OK


# ------------------------------------------------------------------------- closed loop

def rk4_step(model, state, tau, h):
    f = model.state_derivative
    k1 = f(state, tau)
    k2 = f(state + 0.5 * h * k1, tau)
    k3 = f(state + 0.5 * h * k2, tau)
    k4 = f(state + h * k3, tau)
    return state + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def test_closed_loop_bang_bang_reaches_the_band_and_stays_on_the_manifold(model, embedding):
    """Paper polar model, no dissipation, 1 kHz RK4, zero-order hold of the command.

    The plant receives what the motors do: joint torques ``k * delta`` from the saturated
    displacements, turned into polar torques by ``J^{-T}``:
    ``tau_theta = tau1 + tau2``, ``tau_r = (tau2 - tau1) / (2 b sin(phi / 2))``.
    Start exactly at rest at the equilibrium, no perturbation: there E = 19.76 J < E-, theta = 0
    is in the window and theta_dot = 0, so eq. 3 takes its "otherwise" branch, tau_E = -1, which
    starts the swing by itself.

    E(X, Xdot) is evaluated on the plant's true state: the controller's own value (from
    filtered velocities) lags by ~1 / wc and swings by a few 10 mJ around it. Staying in the
    band is structural, not luck: without dissipation the energy changes by the pump only (and
    the small work of the PD term), which injects, never removes, while the estimate is below
    E-; so the minimum after entry is the entry itself (21.0003 J here; 21.0002-21.0007 J for
    orders 2-6 and amplitudes 0.4-0.6).
    """
    gains = ControllerGains.from_parameters(load_parameters(config_file(), 'softleg_controller'))
    assert (gains.regulator, gains.alpha) == ('bang_bang', 0.5)
    controller = Controller(model, embedding, gains)
    b, k = model.params.link_length, model.params.stiffness
    h = 1e-3
    n = 20_000                           # 20 s
    state = np.array([0.0, model.equilibrium_radius(), 0.0, 0.0])
    energy = np.empty(n)
    radial_error = np.empty(n)
    estimated_energy = np.empty(n)
    for i in range(n):
        theta, r, theta_dot, _ = (float(v) for v in state)
        x1, x2 = model.polar_to_joint(theta, r)
        out = controller.step((x1, x2), i * MS)
        assert out.status is (Status.FIRST_SAMPLE if i == 0 else Status.OK)
        assert not out.saturated
        X, X_dot = embedding(theta, theta_dot)
        energy[i] = model.energy((theta, X), (theta_dot, X_dot))
        radial_error[i] = r - X
        estimated_energy[i] = out.energy
        tau1, tau2 = k * out.d1, k * out.d2
        tau = (tau1 + tau2, (tau2 - tau1) / (2.0 * b * math.sin(0.5 * (x1 - x2))))
        state = rk4_step(model, state, tau, h)

    in_band = (energy >= 21.0) & (energy <= 22.0)
    first = int(np.argmax(in_band))
    # Measured: entry at 9.246 s (the config says ~9 s), r within 0.184 mm RMS of X (~0.2 mm),
    # the estimate within 0.050 J of E(X, Xdot).
    assert in_band[first] and 9.0 <= first * h <= 9.5, f'entered the band at {first * h} s'
    assert in_band[first:].all(), f'left the band: min {energy[first:].min()} J'
    steady = slice(n - 5000, n)          # the last 5 s
    assert math.sqrt(np.mean(radial_error[steady] ** 2)) <= 0.2e-3
    # The controller's estimate: lag of the 20 Hz filter, ~ m r^2 omega^3 A^2 / (2 wc) ~ 0.03 J
    # per swing at A = 0.28 rad; measured 0.050 J at most.
    assert np.all(np.abs(estimated_energy[steady] - energy[steady]) < 0.06)


def _swing_on_the_link_leg(controller, manifold, seconds=20.0):
    """Closed loop on the link-mass leg (RK4, 1 kHz, zero-order hold, no dissipation).

    Returns the RMS over the last 5 s of the distance ``r - X_true(theta, theta_dot)`` [m] to
    the true manifold (order-6 embedding of the simulated leg) and of the commands [rad], and
    the mean true energy [J] there.
    """
    plant = LegModel(LINK_LEG)
    k, b = LINK_LEG.stiffness, LINK_LEG.link_length
    state = np.array([*plant.equilibrium(), 0.0, 0.0])
    n = round(seconds * 1e3)
    distance, command, energy = np.empty(n), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        theta, r, theta_dot, r_dot = (float(v) for v in state)
        x1, x2 = plant.polar_to_joint(theta, r)
        out = controller.step((x1, x2), i * MS)
        distance[i] = r - manifold(theta, theta_dot)[0]
        command[i] = out.command
        energy[i] = plant.energy((theta, r), (theta_dot, r_dot))
        tau1, tau2 = k * out.command[0], k * out.command[1]
        tau = (tau1 + tau2, (tau2 - tau1) / (2.0 * b * math.sin(0.5 * (x1 - x2))))
        state = rk4_step(plant, state, tau, 1e-3)
    last = slice(n - 5000, n)
    return (math.sqrt(np.mean(distance[last] ** 2)), math.sqrt(np.mean(command[last] ** 2)),
            float(np.mean(energy[last])))


def test_knowing_the_links_follows_the_true_manifold_at_a_fraction_of_the_actuation(
        model, embedding, links_model):
    # The paper's efficiency claim, measured: the controller that knows the links (its model
    # and manifold are the simulated leg's) stays on the leg's natural manifold and barely
    # acts; the one that assumes massless links forces the leg onto the massless manifold
    # (about 2.4 mm away) and pays for it in actuation.
    # Same swing for both: the massless controller's band [21, 22] J of its model energy holds
    # the true leg at about 22.0 J (0.30 rad); the informed one gets the band raised by the
    # links' equilibrium energy, E*_links - E*_massless = 20.7210 - 19.7634 = 0.958 J.
    # Its manifold is fitted over 0.35 rad: beyond 0.4 rad the link-mass manifold bends towards
    # the straight leg (r_turn 0.670 m at +0.45 rad, 0.577 m at -0.5 rad) and an order-4
    # polynomial over 0.5 rad misses the 0.3 rad orbits by 3 mm (test_eigenmanifold).
    # Measured: 0.18 mm vs 2.4 mm RMS from the true manifold, commands 0.43 vs 5.0 mrad RMS.
    shift = links_model.equilibrium_energy() - model.equilibrium_energy()
    gains = ControllerGains(energy_lower=21.0 + shift, energy_upper=22.0 + shift)
    truth = fit_embedding(links_model, order=6, amplitude=0.35)
    informed = Controller(links_model, fit_embedding(links_model, order=4, amplitude=0.35), gains)
    known = _swing_on_the_link_leg(informed, truth)
    unknown = _swing_on_the_link_leg(Controller(model, embedding), truth)
    assert known[0] <= 0.3e-3 < 2e-3 < unknown[0]
    assert known[1] <= 0.5 * unknown[1]
    # Both hold the simulated leg at the same true energy (same swing) within 0.1 J.
    assert known[2] == pytest.approx(unknown[2], abs=0.1)



def test_link_leg_with_the_defaults_stays_within_0_3_mm_of_its_true_manifold():
    # Issue 20 item 4. The node's defaults on the link-mass leg: the band [21, 22] J is a swing
    # of 0.292 rad there (E* 20.721 J), the task's domain 1.3 x that = 0.380 rad. The former
    # fixed 0.5 rad bent the order-4 polynomial towards the straight leg (test above): the
    # closed loop ran 0.39 mm from the true manifold (order 6 over 0.35 rad). Measured here:
    # 0.158 mm with the task's domain, 0.389 mm with 0.5 rad (full simulator: BENCHMARKS.md).
    params = {**load_parameters(config_file(), 'softleg_controller'),
              'leg.link_mass': LINK_LEG.link_mass, 'leg.link_inertia': LINK_LEG.link_inertia}
    plant = LegModel(LINK_LEG)
    truth = fit_embedding(plant, order=6, amplitude=0.35)
    controller = controller_from_parameters(params)
    assert controller.embedding.amplitude == pytest.approx(
        DOMAIN_MARGIN * normal_mode_reach(plant, 22.0), rel=1e-12)
    assert controller.embedding.amplitude == pytest.approx(0.380, abs=1e-3)
    assert _swing_on_the_link_leg(controller, truth)[0] <= 0.2e-3
    fixed = controller_from_parameters({**params, 'embedding_amplitude': 0.5})
    assert _swing_on_the_link_leg(fixed, truth)[0] > 0.3e-3

@pytest.mark.parametrize('mode', ['swing', 'radial'])
def test_state_values_are_the_named_values_of_every_kind_of_step(model, mode):
    # state_values reads one flat tuple by index; each entry must be out.value(name): on the
    # first sample (all NaN but status and the zero command), a near-straight leg (SINGULAR,
    # dt and rates known), a repeated stamp, and OK steps of either mode (the modal coordinate
    # changes which X_c are named).
    embedding = fit_embedding(model, order=2, amplitude=0.2 if mode == 'swing' else 0.01,
                              mode=mode)
    controller = Controller(model, embedding)
    r_star = model.equilibrium_radius()
    outputs = [controller.step(joints(model, 0.0, r_star), 0)]
    outputs += [controller.step(joints(model, 0.001 * k, r_star - 1e-4 * k), k * MS)
                for k in range(1, 4)]
    outputs.append(controller.step(joints(model, 0.0, r_star), 3 * MS))
    outputs.append(controller.step((0.02, 0.0), 4 * MS))
    assert [o.status for o in outputs] == [Status.FIRST_SAMPLE] + [Status.OK] * 3 + [
        Status.BAD_STAMP, Status.SINGULAR]
    for out in outputs:
        expected = [out.value(name) for name in controller.state_fields]
        assert np.array_equal(controller.state_values(out), expected, equal_nan=True)
        assert len(expected) == len(set(controller.state_fields)) == 14
