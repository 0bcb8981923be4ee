"""Identification: the excitation, the regressor against the plant, the fit on the hardware leg.

The truth is the simulated leg: the default leg of docs/MODEL.md section 3 plus the ``hardware``
profile's unmodelled links (0.15 kg, 0.0015 kg m^2 each), damping 0.19 N m s/rad, Coulomb
friction 0.01 N m, motor lag 10 ms, sensor noise 0.2 mrad and a 14-bit encoder. The identifier
knows none of it: only the prior (the massless default leg) and the bags.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yaml

from softleg_control.config import load_parameters
from softleg_control.errors import IdentificationError
from softleg_control.identification.cli import main as identify_main
from softleg_control.identification.cli import recording_of_bag
from softleg_control.identification.excitation import ExcitationDesign, design_excitation
from softleg_control.identification.excite import prior_excitation, run_excitation
from softleg_control.identification.fit import (
    LegRegressor,
    Recording,
    identify,
    motor_positions,
    smooth_derivatives,
)
from softleg_control.models.leg import LegModel, LegParameters
from softleg_sim.engines.native import JointPlant, PlantEffects
from softleg_sim.profiles import load_profile
from softleg_sim.simulation import Simulation, settings_from_parameters
from softleg_sim.tools.experiment_cli import main as experiment

pytestmark = pytest.mark.unit

TRUTH = LegModel(LegParameters(link_mass=0.15, link_inertia=0.0015))
"""The simulated hardware leg: the default leg with the profile's links (docs/MODEL.md s. 8)."""


def swing_inertia(model: LegModel) -> float:
    """``M_tt`` [kg m^2] at the model's own equilibrium: the swing's effective inertia."""
    return float(model.mass_matrix(model.equilibrium())[0][0])


def excite_and_identify(tmp_path, seconds, *extra, config=None):
    """``softleg-experiment --excite`` on ``hardware``, then ``softleg-identify --report``."""
    out = tmp_path / 'runs'
    assert experiment(['--excite', f'{seconds:g}', '--profile', 'hardware', '--out', str(out),
                       *extra]) == 0
    leg_file = tmp_path / 'leg.yaml'
    argv = [str(out / 'excite'), '--out', str(leg_file), '--report']
    if config is not None:
        argv += ['--config', str(config)]
    return out / 'excite', leg_file, identify_main(argv)


def check_against_truth(leg_file):
    """The issue's accuracy claims on the identified leg of ``leg_file``."""
    leg = load_parameters(leg_file, 'softleg_controller')
    model = LegModel.from_parameters(leg)
    # equilibrium: the joint angles x* within 0.5 % (|x*| = 0.54 rad), r* within 0.5 %
    q = model.equilibrium()
    joints = np.array(model.to_joints(q, np.zeros(2))[0])
    true_joints = np.array(TRUTH.to_joints(TRUTH.equilibrium(), np.zeros(2))[0])
    assert np.linalg.norm(joints - true_joints) <= 5e-3 * np.linalg.norm(true_joints)
    assert q[1] == pytest.approx(TRUTH.equilibrium()[1], rel=5e-3)
    # the lean theta* = 0.0064179 rad is the links' alone: its error is the link mass's,
    # about 2 % with doubled noise (the link mass's standard error, 1.9 %)
    assert q[0] == pytest.approx(0.0064179, rel=3e-2)
    # linear frequencies 4.7789 and 11.628 rad/s (docs/MODEL.md section 8) within 0.5 %
    np.testing.assert_allclose(model.linear_frequencies(), TRUTH.linear_frequencies(),
                               rtol=5e-3)
    np.testing.assert_allclose(TRUTH.linear_frequencies(), (4.7789, 11.628), rtol=1e-4)
    # stiffness within 1 %, the links' effect on the swing inertia within 2 %
    assert model.params.stiffness == pytest.approx(25.0, rel=1e-2)
    assert swing_inertia(model) == pytest.approx(swing_inertia(TRUTH), rel=2e-2)
    effects = settings_from_parameters(load_parameters(leg_file, 'softleg_simulator')).effects
    # viscous damping within 10 %; the motor lag (10 ms) within 10 % too
    assert effects.damping == pytest.approx(0.19, rel=0.1)
    assert effects.motor_time_constant == pytest.approx(0.01, rel=0.1)
    return model, effects


# ----------------------------------------------------------------- the parts


def test_excitation_stays_within_its_bounds_and_off_the_modes():
    design = ExcitationDesign(max_displacement=0.1, max_speed=1.5)
    avoid = (0.76, 1.85)   # the links leg's modes [Hz]
    excitation = design_excitation(design, avoid)
    t = np.arange(0.0, 2 * excitation.period, 1e-4)
    d = excitation.command(t)
    speed = np.abs(np.gradient(d, 1e-4, axis=1)).max()
    assert np.abs(d).max() <= 0.1
    assert speed <= 1.5
    # one bound is nearly reached (0.995 of it): the amplitudes are as large as allowed
    assert max(np.abs(d).max() / 0.1, speed / 1.5) > 0.99
    # the free decay: the motors rest after each segment
    rest = (np.mod(t, excitation.period) >= design.segment)
    assert np.all(d[:, rest] == 0.0)
    swing = [f for f, _, _ in excitation.channels[0]]
    knee = [f for f, _, _ in excitation.channels[1]]
    assert not set(swing) & set(knee)
    for f in swing + knee:
        assert design.band[0] <= f <= design.band[1]
        assert all(abs(f - a) > design.avoid * a for a in avoid)
    # the two directions: (d1 + d2) / 2 carries only the swing harmonics, d1 - d2 the knee's
    spectrum = np.abs(np.fft.rfft(((d[0] + d[1]) / 2)[t < design.segment]))
    frequencies = np.fft.rfftfreq(int(round(design.segment / 1e-4)), 1e-4)
    strongest = frequencies[np.argsort(spectrum)[-3:]]
    assert all(min(abs(f - s) for s in swing) < 0.06 for f in strongest)


def test_bad_excitation_designs_are_refused():
    with pytest.raises(Exception, match='max_displacement'):
        ExcitationDesign(max_displacement=0.0)
    with pytest.raises(Exception, match='leaves'):
        design_excitation(ExcitationDesign(band=(1.0, 1.2)))


def test_motor_lag_is_the_simulators():
    # The plant integrates d_dot = (c - d) / tau_m by RK4 with the command held over each
    # period; motor_positions is the exact discrete solution of the same ODE: they agree to
    # RK4's error, (h / tau)^5 / 120 ~ 1e-3 relative per step at h = tau / 10.
    effects = PlantEffects(motor_time_constant=0.01)
    sim = Simulation(LegParameters(), effects, 1000.0)
    rng = np.random.default_rng(3)
    commands = np.repeat(rng.uniform(-0.02, 0.02, (40, 2)), 25, axis=0)
    motor = []
    for c in commands:
        motor.append(sim.motor)
        sim.set_command(c)
        sim.step()
    expected = motor_positions(commands, np.zeros(2), 1e-3, 0.01)
    np.testing.assert_allclose(motor, expected, atol=1e-7)
    assert np.abs(expected).max() > 0.01
    # an ideal motor (no lag) is at the last command
    np.testing.assert_array_equal(motor_positions(commands, np.zeros(2), 1e-3, 0.0)[1:],
                                  commands[:-1])


def test_zero_phase_derivatives_of_a_sine():
    # x = A sin(w t): x_dot = A w cos(w t), x_ddot = -A w^2 sin(w t); a 10 Hz 4th-order
    # Butterworth run twice passes 2 Hz with a gain 1 / (1 + (2/10)^8) = 1 - 2.6e-6, no phase
    dt, w, amplitude = 1e-3, 2 * math.pi * 2.0, 0.1
    t = np.arange(0.0, 5.0, dt)
    x = amplitude * np.sin(w * t)[:, None]
    smooth, rate, acceleration = smooth_derivatives(x, dt)
    inner = slice(500, -500)
    np.testing.assert_allclose(smooth[inner, 0], x[inner, 0], atol=1e-6)
    np.testing.assert_allclose(rate[inner, 0], amplitude * w * np.cos(w * t[inner]),
                               atol=1e-3 * amplitude * w)
    np.testing.assert_allclose(acceleration[inner, 0], -amplitude * w * w * np.sin(w * t[inner]),
                               atol=1e-3 * amplitude * w * w)


def test_regressor_is_the_plants_equations():
    # At the true parameters the regression rows vanish on the plant's own accelerations
    # (JointPlant.rates, written independently of the regressor): A p = y to rounding.
    leg = LegParameters()
    effects = PlantEffects(damping=0.19, coulomb_friction=0.01, lower_link_mass=0.15,
                           lower_link_inertia=0.0015, upper_link_mass=0.15,
                           upper_link_inertia=0.0015)
    plant = JointPlant(leg, effects, jit=False)
    regressor = LegRegressor(leg, coulomb_speed=effects.coulomb_velocity)
    rng = np.random.default_rng(1)
    x = np.column_stack([0.38 + rng.uniform(-0.3, 0.3, 50), -0.38 + rng.uniform(-0.3, 0.3, 50)])
    v = rng.uniform(-2.0, 2.0, (50, 2))
    d = rng.uniform(-0.2, 0.2, (50, 2))
    a = np.array([plant.rates(False, *xi, *vi, *di, *di)[:2] for xi, vi, di in
                  zip(x, v, d, strict=True)])
    rest = 0.5 * leg.rest_knee_bend
    truth = {'link_mass': 0.15, 'link_inertia': 0.0015, 'stiffness_1': 25.0,
             'spring_moment_1': 25.0 * rest, 'stiffness_2': 25.0,
             'spring_moment_2': -25.0 * rest, 'damping_1': 0.19, 'damping_2': 0.19,
             'friction_1': 0.01, 'friction_2': 0.01}
    matrix, target = regressor.rows(x, v, a, d)
    p = np.array([truth[name] for name in regressor.names])
    np.testing.assert_allclose(matrix @ p, target, atol=1e-12 * np.abs(target).max())
    assert np.abs(target).max() > 1.0
    # and the model of those values predicts the plant's accelerations
    np.testing.assert_allclose(regressor.predicted_acceleration(truth, x, v, d), a, rtol=1e-12,
                               atol=1e-12)


# ----------------------------------------------------------------- the hardware leg


@pytest.fixture(scope='module')
def hardware(tmp_path_factory):
    """One 60 s excitation of the hardware leg, identified by softleg-identify --report."""
    tmp_path = tmp_path_factory.mktemp('identify')
    bag, leg_file, status = excite_and_identify(tmp_path, 60)
    assert status == 0
    return bag, leg_file


def test_hardware_leg_identified_from_one_60_s_excitation(hardware, capsys):
    bag, leg_file = hardware
    model, effects = check_against_truth(leg_file)
    # the links themselves: 0.15 kg and 0.0015 kg m^2 each, within 5 % and 20 %
    assert model.params.link_mass == pytest.approx(0.15, rel=0.05)
    assert model.params.link_inertia == pytest.approx(0.0015, rel=0.2)
    assert model.params.rest_knee_angle == pytest.approx(2.7, abs=1e-3)
    assert effects.coulomb_friction == pytest.approx(0.01, rel=0.5)
    # the file is one every node takes: the controller's leg and the simulator's
    simulator = settings_from_parameters(load_parameters(leg_file, 'softleg_simulator'))
    assert simulator.leg == model.params
    assert simulator.effects.lower_link_mass == 0.0   # the links are in the leg, not extras
    assert (leg_file.with_suffix('.png')).stat().st_size > 10_000


def test_closed_loop_on_the_identified_leg_follows_the_true_manifold(hardware):
    # REPORT "The leg with link masses": alpha 0.5 N m, 20 s, hardware, the informed
    # controller's embedding over 0.35 rad and its band raised by its rest energy; the distance
    # is to the true leg's manifold (report/links_report.py). Unknown links: 2.4 mm.
    from report.links_report import identified_case, measure

    case = identified_case(hardware[1])
    out = hardware[0].parent / 'closed'
    argv = ['--alpha', '0.5', '--duration', '20', '--profile', 'hardware', '--backend',
            'headless', '--out', str(out), '--no-figures']
    for override in case.overrides:
        argv += ['--set', override]
    assert experiment(argv) == 0
    metrics = measure(case, out / 'alpha_0.5', {})
    assert metrics.distance_rms <= 0.3e-3
    assert metrics.amplitude > 0.15   # a swing, not a leg at rest near its manifold


def test_the_scale_comes_from_the_body_mass(hardware):
    # Positions and commands fix the parameters up to a common factor: a body mass prior 10 %
    # high scales every fitted parameter by 1.1 exactly (the least squares is linear in the
    # known mass) and leaves the dynamics, the frequencies, unchanged.
    recording = recording_of_bag(hardware[0])
    nominal = identify([recording], LegRegressor(LegParameters()))
    heavy = identify([recording], LegRegressor(LegParameters(mass=3.3)))
    for name in nominal.names:
        assert heavy.values[name] == pytest.approx(1.1 * nominal.values[name], rel=1e-6)
    assert heavy.lag == pytest.approx(nominal.lag, rel=1e-3)
    np.testing.assert_allclose(heavy.model.linear_frequencies(),
                               nominal.model.linear_frequencies(), rtol=1e-6)


def test_bags_are_stacked(hardware):
    # the same bag twice: the same rows twice, so the same least-squares values, and standard
    # errors smaller by sqrt(2) (twice the independent samples; to 1 %: the degrees of freedom
    # lose the 10 parameters once, not twice)
    recording = recording_of_bag(hardware[0])
    once = identify([recording], LegRegressor(LegParameters()))
    twice = identify([recording, recording], LegRegressor(LegParameters()))
    assert twice.samples == 2 * once.samples
    for name in once.names:
        assert twice.values[name] == pytest.approx(once.values[name], rel=1e-6, abs=1e-12)
        assert twice.errors[name] == pytest.approx(once.errors[name] / math.sqrt(2), rel=1e-2)


def test_joints_wired_the_wrong_way_round_are_refused(hardware):
    recording = recording_of_bag(hardware[0])
    swapped = dataclasses.replace(recording, position=recording.position[:, ::-1],
                                  command=recording.command[:, ::-1])
    with pytest.raises(IdentificationError, match=r'unphysical fit: link_mass = -'):
        identify([swapped], LegRegressor(LegParameters()))


def test_doubled_sensor_noise(tmp_path):
    _, leg_file, status = excite_and_identify(
        tmp_path, 60, '--set', 'simulator.effects.position_noise=0.0004', '--seed', '5')
    assert status == 0
    check_against_truth(leg_file)


def test_stiffness_prior_5_percent_off(tmp_path):
    # the prior (the controller's leg) has k = 26.25 N m/rad: the excitation is designed away
    # from its modes and the identifier starts from it; the truth is 25 N m/rad
    config = tmp_path / 'prior.yaml'
    config.write_text(yaml.safe_dump({'softleg_controller': {'ros__parameters': {
        'leg': {'stiffness': 26.25}}}}))
    _, leg_file, status = excite_and_identify(
        tmp_path, 60, '--set', 'controller.leg.stiffness=26.25', config=config)
    assert status == 0
    check_against_truth(leg_file)


def test_too_short_a_run_is_refused(tmp_path, capsys):
    _, leg_file, status = excite_and_identify(tmp_path, 8)
    assert status == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'too short' in err and '7.00 s' in err
    assert not leg_file.exists()


def test_too_small_an_excitation_is_refused(tmp_path):
    # motors moving 1 mrad: the swing barely leaves the encoder's 0.38 mrad steps
    prior = LegParameters()
    simulator = {'profile': 'hardware', 'seed': 0}
    excitation = prior_excitation(LegModel(prior), ExcitationDesign(max_displacement=0.001))
    run_excitation(simulator, excitation, 20.0, tmp_path / 'small')
    with pytest.raises(IdentificationError, match='excitation is too small'):
        identify([recording_of_bag(tmp_path / 'small')], LegRegressor(prior))


def test_a_fit_the_noise_biases_is_refused(tmp_path, monkeypatch):
    # 20 mrad of sensor noise (a hundred times the profile's) on 12 s: the standard errors
    # refuse it already (k1's is 0.8 % at 10 mrad); with the gates opened the refit with the noise
    # doubled moves k1 by -2.6 % (the equations filtered at the band edge, 3.42 Hz: at 2 mrad
    # k1 comes out 25.017 N m/rad, at 10 mrad 25.05, and passes), more than MAX_NOISE_BIAS
    # (1 %): refused, naming it
    from softleg_control.identification import fit

    simulator = {'profile': 'hardware', 'seed': 0, 'effects.position_noise': 0.02}
    run_excitation(simulator, prior_excitation(LegModel()), 12.0, tmp_path / 'noisy')
    recording = recording_of_bag(tmp_path / 'noisy')
    monkeypatch.setattr(fit, 'MAX_NOISE_SHARE', 1.0)
    monkeypatch.setattr(fit, 'MAX_RELATIVE_ERROR', 0.05)
    with pytest.raises(IdentificationError,
                       match=r'sensor noise biases the fit: with the noise doubled '
                             r'stiffness_1 moves -\d+\.\d+%.*filtered at 3.\d+ Hz'):
        identify([recording], LegRegressor(LegParameters()))


def test_the_band_edge_is_the_commands_highest_line():
    # motor 1 a 1 Hz line, motor 2 lines at 2 and 3 Hz (0.1 Hz resolution over 10 s): the
    # power below 3 Hz (exclusive) is half of motor 2's, below 3.1 Hz all of it, so the edge
    # where 99.9 % lies is the 3 Hz bin itself
    from softleg_control.identification.fit import excited_band

    t = np.arange(0.0, 10.0, 1e-3)
    command = np.column_stack([0.1 * np.sin(2 * np.pi * t),
                               0.05 * (np.sin(4 * np.pi * t) + np.sin(6 * np.pi * t))])
    recording = Recording('lines', t, np.zeros_like(command), command, np.zeros(2))
    assert excited_band([recording]) == pytest.approx(3.0, abs=1e-9)
    still = Recording('still', t, np.zeros_like(command), np.zeros_like(command), np.zeros(2))
    assert excited_band([still]) == 0.0
    # motors at rest: no band to filter the equations at, refused in one line
    with pytest.raises(IdentificationError, match='the motor commands do not move'):
        identify([still], LegRegressor(LegParameters()))


def test_recordings_with_gaps_are_refused():
    t = np.concatenate([np.arange(0.0, 1.0, 1e-3), np.arange(1.5, 2.0, 1e-3)])
    zeros = np.zeros((t.size, 2))
    with pytest.raises(IdentificationError, match='not uniformly spaced'):
        Recording('gappy', t, zeros, zeros, np.zeros(2))


def test_excite_refuses_a_bad_duration(tmp_path, capsys):
    assert experiment(['--excite', '0', '--out', str(tmp_path)]) == 2
    assert '--excite must be > 0 s' in capsys.readouterr().err


def test_profile_is_the_truth_of_these_tests():
    effects = load_profile('hardware')
    assert (effects.lower_link_mass, effects.lower_link_inertia) == (0.15, 0.0015)
    assert (effects.upper_link_mass, effects.upper_link_inertia) == (0.15, 0.0015)
    assert (effects.damping, effects.motor_time_constant) == (0.19, 0.01)
