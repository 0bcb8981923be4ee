"""Analysis: metrics on synthetic signals with known values, bags written here, replay, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from softleg_control.bags.codec import (
    JointStateDecoder,
    MessageEncoder,
    decode_float64_array,
    jazzy_typestore,
)
from softleg_control.bags.figures import write_figures
from softleg_control.bags.leg_metrics import analyze
from softleg_control.bags.reading import CUSTOM_KEYS, load_run, run_parameters
from softleg_control.bags.recording import KNOWN_TOPICS, BagWriter
from softleg_control.bags.replay import replay
from softleg_control.bags.signals import (
    half_cycle_peaks,
    injected_energy,
    swing_metrics,
    tracking_error,
    zero_crossings,
)
from softleg_control.control.controller import (
    controller_from_parameters,
)
from softleg_control.errors import RecordingError
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.tools.analyze_cli import main as analyze_main

MODEL = LegModel(LegParameters())
RATE = 1000.0  # [Hz]
NAMES = ('joint1', 'joint2')
STATE_NAMES = ('theta', 'r', 'theta_dot', 'r_dot', 'X_r', 'X_dot_r', 'energy', 'tau_E', 'alpha',
               'tau_theta', 'tau_r', 'd1', 'd2', 'status')


def growing_swing(t, amplitude=0.3, period=1.3, tau=2.0):
    """Swing theta = A (1 - exp(-t / tau)) sin(2 pi t / T); 90 % of A at t = tau ln 10."""
    return amplitude * (1.0 - np.exp(-t / tau)) * np.sin(2 * np.pi * t / period)


def test_zero_crossings_of_a_sine_are_at_multiples_of_half_the_period():
    t = np.arange(0.0, 10.0, 1e-3)
    times, directions = zero_crossings(t, np.sin(2 * np.pi * (t - 0.1) / 2.0))
    # crossings at 0.1 + k (upward for even k); the first sample (t = 0) is below zero
    np.testing.assert_allclose(times, 0.1 + np.arange(10), atol=1e-9)
    assert list(directions) == [1, -1] * 5


def test_hysteresis_ignores_noise_around_zero():
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 10.0, 1e-3)
    x = np.sin(2 * np.pi * t / 2.0) + rng.normal(0.0, 0.01, t.size)
    assert zero_crossings(t, x)[0].size > 20  # noise makes many raw crossings
    times, _ = zero_crossings(t, x, hysteresis=0.05)
    assert times.size == 9  # 1, 2, ..., 9 s (t = 0 is the start, not a crossing)
    np.testing.assert_allclose(times, np.arange(1, 10), atol=0.02)


def test_half_cycle_peaks_of_a_sine():
    t = np.arange(0.0, 10.0, 1e-3)
    times, peaks = half_cycle_peaks(t, 0.3 * np.sin(2 * np.pi * (t - 0.1) / 2.0))
    np.testing.assert_allclose(peaks, 0.3, atol=1e-7)  # 1 ms samples: 0.3 (1 - cos(pi 1e-3))
    np.testing.assert_allclose(times, 0.6 + np.arange(9), atol=1e-3)


def test_swing_metrics_of_a_growing_swing():
    t = np.arange(0.0, 30.0, 1e-3)
    metrics = swing_metrics(t, growing_swing(t))
    # steady state t >= 20 s: envelope 0.3 (1 - exp(-10)) = 0.29999
    assert metrics.amplitude == pytest.approx(0.3, abs=1e-4)
    assert metrics.period == pytest.approx(1.3, abs=1e-4)
    # the envelope is sampled at the peaks, every T/2 = 0.65 s: within a quarter period
    assert metrics.transient_time == pytest.approx(2.0 * math.log(10.0), abs=0.33)
    assert metrics.half_cycles == 15  # 10 s / 0.65 s


def test_swing_metrics_with_sensor_noise():
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 30.0, 1e-3)
    metrics = swing_metrics(t, growing_swing(t) + rng.normal(0.0, 1e-3, t.size))
    # the peak of a noisy half cycle is biased up by about 3 sigma
    assert metrics.amplitude == pytest.approx(0.3, abs=5e-3)
    assert metrics.period == pytest.approx(1.3, abs=2e-3)
    assert metrics.transient_time == pytest.approx(2.0 * math.log(10.0), abs=0.33)


def test_swing_metrics_of_a_decaying_swing_and_of_no_swing():
    t = np.arange(0.0, 30.0, 1e-3)
    decaying = (0.1 + 0.4 * np.exp(-t / 2.0)) * np.sin(2 * np.pi * t / 1.3)
    metrics = swing_metrics(t, decaying)
    assert metrics.amplitude == pytest.approx(0.1, abs=1e-4)
    # 0.1 + 0.4 exp(-t/2) = 0.11 at t = 2 ln 40 = 7.38 s
    assert metrics.transient_time == pytest.approx(2.0 * math.log(40.0), abs=0.33)
    still = swing_metrics(t, np.full(t.size, 0.01))
    assert math.isnan(still.period) and still.half_cycles == 0
    assert still.amplitude == pytest.approx(0.01)


def test_tracking_error_and_injected_energy():
    t = np.arange(0.0, 2 * np.pi, 1e-3)
    rms, worst = tracking_error(0.65 + 1e-3 * np.sin(t), np.full(t.size, 0.65))
    assert rms == pytest.approx(1e-3 / math.sqrt(2), rel=1e-3)  # RMS of a sine
    assert worst == pytest.approx(1e-3, rel=1e-6)
    # int_0^2pi cos^2 = pi; the rectangle rule errs by O(dt)
    assert injected_energy(t, np.cos(t), np.cos(t)) == pytest.approx(math.pi, abs=1e-2)
    with_gaps = np.where(t < np.pi, np.cos(t), np.nan)  # no torque after pi
    assert injected_energy(t, np.cos(t), with_gaps) == pytest.approx(math.pi / 2, abs=1e-2)


def write_synthetic_bag(path, duration=15.0, tracking=1e-3, custom_data=None):
    """A bag of a swing theta = growing_swing(t) at the equilibrium leg length, 1 kHz.

    With r constant the knee bend is constant, so x1_dot = x2_dot = theta_dot exactly; the
    controller state's X is r - tracking sin(2 pi t) (RMS tracking / sqrt 2, max tracking), its
    energy 21.5 + 0.2 sin(2 pi t) J, its energy action alpha tau_E = 0.5 N m.
    """
    encoder = MessageEncoder()
    n = int(duration * RATE)
    t = np.arange(n) / RATE
    theta = growing_swing(t)
    theta_dot = np.gradient(theta, t)
    r = np.full(n, MODEL.equilibrium_radius())
    x1, x2 = MODEL.polar_to_joint(theta, r)
    with BagWriter(path, custom_data=custom_data) as bag:
        js = bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
        state = bag.add_topic('/softleg_controller/state', KNOWN_TOPICS['/joint_states'])
        for k in range(n):
            t_ns = k * 1_000_000
            js.write(encoder.joint_state(t_ns, NAMES, (x1[k], x2[k]),
                                         (theta_dot[k], theta_dot[k]), (0.0, 0.0)), t_ns)
            values = dict.fromkeys(STATE_NAMES, 0.0)
            values.update(theta=theta[k], r=r[k], theta_dot=theta_dot[k],
                          X_r=r[k] - tracking * math.sin(2 * math.pi * t[k]), alpha=0.5,
                          tau_E=1.0, energy=21.5 + 0.2 * math.sin(2 * math.pi * t[k]))
            state.write(encoder.joint_state(t_ns, STATE_NAMES, list(values.values())), t_ns)
    return t, theta, theta_dot


def test_analyze_a_bag_of_known_swing(tmp_path):
    path = tmp_path / 'alpha_0.5'
    custom = {CUSTOM_KEYS['run']: json.dumps({'alpha': 0.5})}
    t, theta, theta_dot = write_synthetic_bag(path, custom_data=custom)
    run = load_run(path)
    assert run.t_ns.size == t.size and run.position.shape == (t.size, 2)
    metrics = analyze(run, MODEL)
    assert metrics.label == 'alpha = 0.5 N m' and metrics.alpha == 0.5
    assert metrics.samples == 15000
    assert metrics.amplitude == pytest.approx(0.3 * (1 - math.exp(-5.0)), abs=2e-3)
    assert metrics.period == pytest.approx(1.3, abs=1e-3)
    assert metrics.transient_time == pytest.approx(2.0 * math.log(10.0), abs=0.33)
    # the steady state [10, 15] s holds 5 periods of the 1 s tracking sine
    assert metrics.tracking_rms == pytest.approx(1e-3 / math.sqrt(2), rel=1e-2)
    assert metrics.tracking_max == pytest.approx(1e-3, rel=1e-3)
    assert metrics.tracking_source == 'controller'
    assert (metrics.tracking_coordinate, metrics.tracking_unit) == ('r', 'm')
    # work of alpha tau_E = 0.5 N m: 0.5 (theta(15) - theta(0)) by the rectangle rule
    assert metrics.energy_injected == pytest.approx(0.5 * theta[-1], abs=1e-3)
    # model energy: the controller's E(X, Xdot), 21.5 + 0.2 sin over whole periods
    assert metrics.model_energy_source == 'controller'
    assert metrics.model_energy_mean == pytest.approx(21.5, abs=1e-4)
    assert metrics.model_energy_min == pytest.approx(21.3, abs=1e-6)
    assert metrics.model_energy_max == pytest.approx(21.7, abs=1e-6)
    # without the simulator's parameters the true energy is unknown, not guessed
    assert math.isnan(metrics.true_energy_mean)


@pytest.mark.parametrize('links', [0.0, 0.15])
def test_true_energy_is_the_simulated_legs_own(tmp_path, links):
    # The bag names the simulator's leg and profile: the true energy is that leg's mechanical
    # energy of the measured state, links (profile extras) included: for the ideal profile with
    # the extras as leg links, LegModel(link_mass=...) of the same state, evaluated here.
    simulator = {'profile': 'ideal', 'effects.lower_link_mass': links,
                 'effects.upper_link_mass': links}
    custom = {CUSTOM_KEYS['simulator']: json.dumps(simulator)}
    t, theta, theta_dot = write_synthetic_bag(tmp_path / 'run', custom_data=custom)
    metrics = analyze(load_run(tmp_path / 'run'), MODEL)
    truth = LegModel(LegParameters(link_mass=links))
    expected = truth.energy((theta, np.full(t.size, MODEL.equilibrium_radius())),
                            (theta_dot, np.zeros(t.size)))[t >= 10.0]
    assert metrics.true_energy_min == pytest.approx(expected.min(), rel=1e-12)
    assert metrics.true_energy_max == pytest.approx(expected.max(), rel=1e-12)
    assert metrics.true_energy_mean == pytest.approx(expected.mean(), rel=1e-6)


def test_bag_without_joint_states_or_with_other_joints_is_refused(tmp_path):
    with BagWriter(tmp_path / 'empty') as bag:
        bag.add_topic('/clock', KNOWN_TOPICS['/clock'])
    with pytest.raises(RecordingError, match="no messages on '/joint_states'"):
        load_run(tmp_path / 'empty')
    write_synthetic_bag(tmp_path / 'run', duration=0.1)
    with pytest.raises(RecordingError, match=r"joints \['knee'\] not in"):
        load_run(tmp_path / 'run', joint_names=('joint1', 'knee'))
    with pytest.raises(RecordingError, match='cannot read bag'):
        load_run(tmp_path / 'nothing')
    with pytest.raises(RecordingError, match='not a JSON object'):
        run_parameters({CUSTOM_KEYS['run']: '[1, 2]'})


def closed_loop_bag(path, steps=3000, perturb=0.0):
    """Joint states of the polar model under the controller, with the commands it sent.

    The plant is the paper's polar model integrated by explicit Euler at 1 kHz with the joint
    torques k * d mapped back to polar torques; good enough to excite every branch of the
    controller. ``perturb`` is added to the last recorded command.
    """
    encoder = MessageEncoder()
    controller = controller_from_parameters({}, model=MODEL)   # the node's defaults, as replayed
    theta, r, theta_dot, r_dot = 0.05, MODEL.equilibrium_radius(), 0.0, 0.0
    dt = 1.0 / RATE
    k_spring = MODEL.params.stiffness
    with BagWriter(path) as bag:
        js = bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
        cmd = bag.add_topic('/motor_displacement_controller/commands',
                            KNOWN_TOPICS['/motor_displacement_controller/commands'])
        for k in range(steps):
            t_ns = k * 1_000_000
            x1, x2 = MODEL.polar_to_joint(theta, r)
            js.write(encoder.joint_state(t_ns, NAMES, (x1, x2)), t_ns)
            out = controller.step((x1, x2), t_ns)
            d = (out.command[0], out.command[1] + (perturb if k == steps - 1 else 0.0))
            cmd.write(encoder.float64_array(d), t_ns)
            # polar generalized torques of the joint torques k d: (J^T)^-1 (k d)
            jac = np.asarray(MODEL.jacobian(x1, x2), dtype=float)
            tau_theta, tau_r = np.linalg.solve(jac.T, k_spring * np.asarray(d))
            acc = MODEL.acceleration((theta, r), (theta_dot, r_dot), (tau_theta, tau_r))
            theta_dot += dt * float(acc[0])
            r_dot += dt * float(acc[1])
            theta += dt * theta_dot
            r += dt * r_dot


def test_replay_reproduces_the_commands_and_detects_a_difference(tmp_path):
    closed_loop_bag(tmp_path / 'run')
    result = replay(load_run(tmp_path / 'run'))
    assert result.reference == 'commands'
    assert result.steps == result.compared == 3000
    assert result.max_abs_difference == 0.0  # the same core on the same inputs: bit for bit
    assert result.reproduced

    closed_loop_bag(tmp_path / 'changed', perturb=1e-6)
    result = replay(load_run(tmp_path / 'changed'))
    assert result.max_abs_difference == pytest.approx(1e-6, rel=1e-6)
    assert not result.reproduced


def test_figures_are_written(tmp_path):
    write_synthetic_bag(tmp_path / 'a', duration=3.0)
    write_synthetic_bag(tmp_path / 'b', duration=3.0, tracking=2e-3)
    runs = [load_run(tmp_path / 'a'), load_run(tmp_path / 'b')]
    written = write_figures(runs, tmp_path / 'figures')
    assert sorted(p.name for p in written) == [
        'energy.png', 'fig4_a.png', 'fig4_b.png', 'fig5a_cartesian.png', 'fig5b_manifold.png']
    for path in written:
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10_000


def test_cli_table_json_and_replay(tmp_path, capsys):
    write_synthetic_bag(tmp_path / 'swing', duration=6.0)
    closed_loop_bag(tmp_path / 'loop', steps=500)
    assert analyze_main([str(tmp_path / 'swing'), '--json', str(tmp_path / 'm.json')]) == 0
    out = capsys.readouterr().out
    assert 'amp [rad]' in out and 'swing' in out
    (item,) = json.loads((tmp_path / 'm.json').read_text())
    assert item['name'] == 'swing' and item['period'] == pytest.approx(1.3, abs=1e-3)
    assert item['alpha'] is None  # not in the bag: NaN in Python, null in JSON

    assert analyze_main([str(tmp_path / 'loop'), '--replay', '--json', '-']) == 0
    (item,) = json.loads(capsys.readouterr().out)
    assert item['replay']['reproduced'] and item['replay']['compared'] == 500
    assert item['replay']['max_abs_difference'] == 0.0  # bit for bit, as the module claims

    # the synthetic bag's controller state holds d = 0, which no controller computed
    assert analyze_main([str(tmp_path / 'swing'), '--replay']) == 3
    assert capsys.readouterr().out.split()[-1] == 'NO'
    assert analyze_main([str(tmp_path / 'missing')]) == 1
    assert 'cannot read bag' in capsys.readouterr().err


@pytest.mark.parametrize('little_endian', [True, False])
def test_fast_decoders_agree_with_rosbags(little_endian):
    store = jazzy_typestore()
    types = store.types
    rng = np.random.default_rng(3)
    decode = JointStateDecoder(store)
    for names in (['joint1', 'joint2'], ['a', 'bb', 'ccc'], ['a', 'bb', 'ccc'], [], ['x']):
        n = len(names)
        msg = types['sensor_msgs/msg/JointState'](
            header=types['std_msgs/msg/Header'](
                stamp=types['builtin_interfaces/msg/Time'](sec=12, nanosec=345), frame_id='f'),
            name=names, position=rng.normal(size=n), velocity=rng.normal(size=n),
            effort=rng.normal(size=n) if n != 1 else np.empty(0))
        raw = store.serialize_cdr(msg, 'sensor_msgs/msg/JointState',
                                  little_endian=little_endian)
        stamp, got_names, position, velocity, effort = decode(raw)
        assert stamp == 12_000_000_345 and list(got_names) == names
        assert list(position) == list(msg.position) and list(velocity) == list(msg.velocity)
        assert list(effort) == list(msg.effort)
    dim = types['std_msgs/msg/MultiArrayDimension'](label='joints', size=2, stride=2)
    for dims in ([], [dim]):
        msg = types['std_msgs/msg/Float64MultiArray'](
            layout=types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0),
            data=np.array([0.125, -3.5]))
        raw = store.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray',
                                  little_endian=little_endian)
        assert decode_float64_array(raw, store) == (0.125, -3.5)


def test_replay_compares_with_the_controller_state_or_refuses(tmp_path):
    # no command topic: the replay is compared with d1, d2 of the controller state by stamp;
    # the synthetic state holds d = 0 where the controller commands d != 0 after its first step
    write_synthetic_bag(tmp_path / 'state_only', duration=0.5)
    result = replay(load_run(tmp_path / 'state_only'))
    assert result.reference == 'state' and result.compared == 500
    assert result.max_abs_difference > 1e-6 and not result.reproduced
    encoder = MessageEncoder()
    with BagWriter(tmp_path / 'joints_only') as bag:
        js = bag.add_topic('/joint_states', KNOWN_TOPICS['/joint_states'])
        for k in range(10):
            js.write(encoder.joint_state(k * 1_000_000, NAMES, (0.7, -0.7)), 0)
    with pytest.raises(RecordingError, match='nothing to compare the replay with'):
        replay(load_run(tmp_path / 'joints_only'))


def test_run_labels_follow_what_each_law_declares(monkeypatch):
    # the label is read off the law's record, not its name: a law of gain alpha by alpha, a
    # swing-targeting law by its target, any other by its band (a plug-in's too)
    from types import SimpleNamespace

    from softleg_control.bags.runs import run_label
    from softleg_control.control import regulators
    from softleg_control.control.energy_law import EnergyLaw

    def run(**controller):
        return SimpleNamespace(name='bag', parameters={'controller': controller})

    assert run_label(run(regulator='bang_bang', alpha=0.5)) == 'alpha = 0.5 N m'
    assert (run_label(run(regulator='adaptive', energy_lower=21.0, energy_upper=22.0))
            == 'adaptive, band [21.0, 22.0] J')
    plugin = EnergyLaw(regulators.REGULATORS['bang_bang'].function, lambda *a: (), torques=())
    monkeypatch.setitem(regulators.REGULATORS, 'plug_in', plugin)
    assert (run_label(run(regulator='plug_in', energy_lower=1.0, energy_upper=2.0))
            == 'plug_in, band [1.0, 2.0] J')
    assert run_label(SimpleNamespace(name='bag', parameters={})) == 'bag'
