"""The adaptive energy regulator: branches and bounds of the law, the amplitude target.

Also the closed loop against the simulated leg with doubled dissipation, and live parameters on
the node.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from rclpy.parameter import Parameter

from softleg_control.bags.signals import swing_metrics
from softleg_control.control import adaptive
from softleg_control.control.adaptive import adaptive_limit, adaptive_step, energy_target
from softleg_control.control.controller import Controller, ControllerGains
from softleg_control.control.energy_law import Regulator
from softleg_control.control.modal import modal_reach, normal_mode_energy
from softleg_control.control.regulators import REGULATORS
from softleg_control.errors import ParameterError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models.leg import LegModel
from softleg_control.ros.controller_node import ControllerNode
from softleg_sim.tools.studies import (
    band_entry_time,
    closed_loop,
    sample_entry_time,
    swing_energy,
)

WINDOW = (-0.1, 0.1)     # [rad]


def step(energy=21.0, theta=0.0, theta_dot=1.0, dt=1e-3, integral=0.0, target=21.5,
         limit=5.0, kp=2.0, ki=1.5):
    return adaptive_step(energy, theta, theta_dot, dt, integral, target, limit, kp, ki, *WINDOW)


# ----------------------------------------------------------------- the law, branch by branch


def test_unsaturated_step_is_pi_on_the_energy_error():
    # e = 21.5 - 21.0 = 0.5 J: u = u_I + kp e = 1 + 2 * 0.5 = 2 N m; u_I' = 1 + 1.5 * 0.5 * 0.01.
    tau_e, u, integral = step(energy=21.0, integral=1.0, dt=0.01)
    assert (tau_e, u) == (1.0, pytest.approx(2.0, abs=1e-15))
    assert integral == pytest.approx(1.0075, abs=1e-15)


def test_defaults_are_the_documented_ones_and_a_fresh_law_has_no_integral(model):
    # REPORT.md: alpha_max = 10 N m, adaptation_kp = 2 N m/J, adaptation_ki = 1.5 N m/(J s);
    # the gains' ranges reach 1e3 (kp, ki) and 50 N m (alpha_max) inclusive
    gains = ControllerGains(regulator='adaptive')
    assert (gains.alpha_max, gains.adaptation_kp, gains.adaptation_ki) == (10.0, 2.0, 1.5)
    ControllerGains(regulator='adaptive', alpha_max=50.0, adaptation_kp=1e3, adaptation_ki=1e3)
    law = REGULATORS['adaptive'](model=model)
    assert law.state == [0.0]   # the integral u_I
    # first step, e = 21.5 - 21.0 = 0.5 J: u = 0 + kp e = 1 N m exactly (no integral yet)
    _, alpha = law(21.0, 0.0, 1.0, 1e-3, gains)
    assert alpha == 1.0


def test_a_clipped_gain_freezes_the_integral_below_its_bound():
    # limit 0.5 N m, u_I = 0.3, e = 0.5 J: raw = 0.3 + 2 * 0.5 = 1.3 > 0.5, clipped, and e raw =
    # 0.65 > 0 pushes further out: u_I stays 0.3 (integrating would give 0.3 + 1.5 0.5 0.01)
    _, u, integral = step(energy=21.0, integral=0.3, limit=0.5, dt=0.01)
    assert (u, integral) == (0.5, 0.3)


def test_energy_above_the_target_gives_a_negative_gain():
    # e = 21.5 - 23 = -1.5 J, u_I = 0: u = -3 N m (removes energy: theta_dot u tau_E < 0); the
    # integral stays at its floor 0 (it learns the injection against dissipation, >= 0).
    tau_e, u, integral = step(energy=23.0)
    assert u == pytest.approx(-3.0) and tau_e == 1.0 and integral == 0.0
    # Above the floor it integrates down: u_I = 1 - 1.5 * 1.5 * 0.1 = 0.775 N m.
    _, u, integral = step(energy=23.0, integral=1.0, dt=0.1)
    assert u == pytest.approx(-2.0) and integral == pytest.approx(0.775)


@pytest.mark.parametrize(('energy', 'integral', 'expected_u'), [
    (10.0, 0.0, 5.0),     # e = 11.5 J: u_I + kp e = 23 N m > 5: clipped
    (33.0, 0.0, -5.0),    # e = -11.5 J: clipped at -5
])
def test_gain_saturates_at_the_limit(energy, integral, expected_u):
    _, u, _ = step(energy=energy, integral=integral)
    assert u == expected_u


@pytest.mark.parametrize(('energy', 'integral', 'limit', 'expected'), [
    # raw = u_I + kp e, kp = 2; frozen iff |raw| > limit and e raw > 0 (e pushes further).
    (10.0, 4.0, 5.0, 4.0),       # e = 11.5 J, raw = 27 > 5: frozen
    (33.0, 1.0, 5.0, 1.0),       # e = -11.5 J, raw = -22 < -5: frozen
    (21.0, 4.9, 5.0, 4.9),       # e = 0.5 J, raw = 5.9 > 5: frozen
    # clipped, but e pulls back (u_I above a limit lowered live): integrates, then clipped
    (22.0, 8.0, 5.0, 5.0),       # e = -0.5 J, raw = 7 > 5, e raw < 0: 8 - 0.0075 -> 5
    # not clipped: integrates u_I + ki e dt = u_I + 1.5 e 0.01
    (21.6, 4.5, 5.0, 4.5 - 0.0015),     # e = -0.1 J, raw = 4.3
    (21.4, 0.0, 5.0, 0.0015),           # e = 0.1 J, raw = 0.2
    # the floor: integrating down from 0.001 by 0.0015 ends at 0, not below
    (21.6, 0.001, 5.0, 0.0),            # e = -0.1 J, raw = -0.199
])
def test_conditional_integration_freezes_only_against_the_bound(energy, integral, limit,
                                                                 expected):
    _, _, after = step(energy=energy, integral=integral, limit=limit, dt=0.01)
    assert after == pytest.approx(expected, abs=1e-12)


def test_saturated_integral_unwinds_as_soon_as_the_error_turns():
    # u_I = 5 (at the bound), E above the target: e = -0.5 J, raw = 5 - 1 = 4: integrates down.
    _, u, after = step(energy=22.0, integral=5.0, dt=0.1)
    assert u == pytest.approx(4.0)
    assert after == pytest.approx(5.0 - 1.5 * 0.5 * 0.1)


def test_integral_is_kept_within_the_limit():
    # A limit lowered below u_I (alpha_max changed live): u_I is clipped to it at once.
    _, u, after = step(energy=21.5, integral=8.0, limit=2.0)
    assert u == 2.0 and after == 2.0


@pytest.mark.parametrize(('theta', 'theta_dot', 'expected'), [
    (0.0, 1.0, 1.0), (0.05, -0.3, -1.0), (-0.1, 2.0, 1.0), (0.1, -2.0, -1.0),   # in the window
    (0.0, 0.0, 0.0),                                                          # at rest
    (0.1000001, 1.0, 0.0), (-0.1000001, -1.0, 0.0), (0.3, 1.0, 0.0),           # outside
])
def test_push_is_the_sign_of_the_rate_inside_the_closed_window(theta, theta_dot, expected):
    tau_e, u, _ = step(theta=theta, theta_dot=theta_dot)
    assert tau_e == expected
    assert u == pytest.approx(1.0)   # the gain does not depend on the gate: kp e = 2 * 0.5


def test_energy_rate_has_the_sign_of_the_error_when_the_integral_is_zero():
    # theta_dot alpha tau_E = |theta_dot| u inside the window, u = kp e.
    for energy in (19.0, 21.4, 21.6, 25.0):
        for theta_dot in (-2.0, -0.1, 0.1, 2.0):
            tau_e, u, _ = step(energy=energy, theta_dot=theta_dot)
            assert math.copysign(1.0, theta_dot * u * tau_e) == math.copysign(1.0, 21.5 - energy)


def test_limit_is_the_smaller_of_alpha_max_and_the_displacement_share():
    # k max_displacement = 25 * 0.5 = 12.5 N m: energy term displacement u / (2 k) <= 0.25 rad.
    # The leg's reach: a unit modal force is J^T (1, 0) = (1/2, 1/2) N m per joint, a
    # displacement 1 / (2 k) = 0.02 rad; the bound is k max_displacement.
    reach = modal_reach(LegModel())
    assert reach == pytest.approx(0.02, rel=1e-15)
    assert adaptive_limit(10.0, 0.5, reach) == 10.0
    assert adaptive_limit(20.0, 0.5, reach) == pytest.approx(12.5, rel=1e-15)
    assert adaptive_limit(20.0, 0.1, reach) == pytest.approx(2.5, rel=1e-15)


def test_gain_never_exceeds_the_limit_for_random_inputs():
    # Property over 20 random gain sets x 20000 steps: energies far from and near the target,
    # any angle and rate, jittered dt, gains up to 1000; the limit changes every 5000 steps.
    rng = np.random.default_rng(7)
    n = 20000
    for _ in range(20):
        kp, ki = 10.0 ** rng.uniform(-2, 3, size=2)
        energies = np.where(rng.random(n) < 0.5, rng.uniform(0.0, 40.0, n),
                            rng.normal(21.5, 0.3, n))
        thetas, rates = rng.uniform(-1.0, 1.0, n), rng.normal(0.0, 2.0, n)
        dts = rng.uniform(0.0, 0.1, n)
        limits = np.repeat(rng.uniform(0.0, 12.5, n // 5000), 5000)
        integral = 0.0
        for energy, theta, rate, dt, limit in zip(energies.tolist(), thetas.tolist(),
                                                  rates.tolist(), dts.tolist(), limits.tolist(),
                                                  strict=True):
            tau_e, u, integral = adaptive_step(energy, theta, rate, dt, integral, 21.5, limit,
                                               kp, ki, *WINDOW)
            assert abs(u) <= limit and 0.0 <= integral <= limit
            assert tau_e in (-1.0, 0.0, 1.0)


# ----------------------------------------------------------------- targets


def test_band_centre_is_the_default_target():
    gains = ControllerGains(regulator='adaptive', energy_lower=20.0, energy_upper=23.0)
    assert energy_target(gains, None) == 21.5


def test_amplitude_is_converted_through_the_exact_normal_mode(model):
    # Small swings are linear: E - E_eq = 1/2 m r*^2 omega^2 A^2 (kinetic energy at theta = 0
    # of theta = A sin(omega t), massless links), to O(A^4): within 1 % at A = 0.02 rad.
    amplitude = 0.02
    omega = model.linear_frequencies()[0]
    linear = 0.5 * model.params.mass * model.equilibrium_radius() ** 2 * (omega * amplitude) ** 2
    gains = ControllerGains(regulator='adaptive', amplitude_target=amplitude)
    energy = energy_target(gains, model)
    assert energy - model.equilibrium_energy() == pytest.approx(linear, rel=1e-2)
    # The requested amplitudes: the energies of the exact orbits, increasing with the swing.
    energies = [normal_mode_energy(model, a) for a in (0.15, 0.25, 0.35)]
    # (one family solved for all three: another continuation path, the same orbits to 1e-9)
    family = nnm_family(model, [0.15, 0.25, 0.35], 5)
    assert energies == pytest.approx([orbit.energy for orbit in family], rel=1e-9)
    assert energies[0] < energies[1] < energies[2]


def test_amplitude_beyond_the_family_is_rejected_with_the_reason(model):
    # The default leg's swing family ends below 0.7 rad (the knee straightens).
    gains = ControllerGains(regulator='adaptive', amplitude_target=0.8)
    with pytest.raises(ParameterError, match='unreachable.*family ends'):
        energy_target(gains, model)
    with pytest.raises(ParameterError, match='needs the model'):
        energy_target(gains, None)


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('alpha_max', -1.0, 'alpha_max must be in'),
    ('adaptation_kp', math.nan, 'adaptation_kp must be finite'),
    ('adaptation_ki', -0.1, 'adaptation_ki must be in'),
    ('amplitude_target', -0.2, 'amplitude_target must be in'),
    ('amplitude_target', math.inf, 'amplitude_target must be finite'),
])
def test_bad_adaptive_gains_are_rejected(name, value, reason):
    with pytest.raises(ParameterError, match=reason):
        ControllerGains(regulator='adaptive', **{name: value})


def test_adaptive_law_caches_its_target_per_gains_object(model):
    law = REGULATORS['adaptive'](model=model)
    assert isinstance(law, Regulator) and law.law is adaptive.LAW
    # params (E*, u_max, k_P, k_I, window_lower, window_upper)
    band = ControllerGains(regulator='adaptive', alpha_max=20.0)
    assert law.parameters(band) == (21.5, 12.5, 2.0, 1.5, -0.1, 0.1)   # k max_disp. 12.5 N m
    assert law.parameters(band) is law.parameters(band)                # kept per gains object
    swing = replace(band, amplitude_target=0.35, alpha_max=3.0)
    assert law.parameters(swing)[:2] == (normal_mode_energy(model, 0.35), 3.0)
    _, alpha = law(15.0, 0.0, 1.0, 1e-3, swing)
    assert alpha == 3.0


def test_controller_refuses_an_unreachable_amplitude_and_keeps_its_gains(model):
    controller = Controller(model, fit_embedding(model, 4, 0.5),
                            ControllerGains(regulator='adaptive'))
    before = controller.gains
    with pytest.raises(ParameterError, match='unreachable'):
        controller.gains = replace(before, amplitude_target=1.0)
    assert controller.gains is before


# ----------------------------------------------------------------- closed loop


def test_adaptive_law_reaches_the_band_where_the_fixed_law_cannot():
    # Hardware profile with its damping (viscous and Coulomb) doubled, 30 s at 1 kHz from
    # theta = 0.05 rad. The fixed law with the paper's largest alpha (0.9 N m) settles where
    # its injection equals the dissipation, about 20.2 J: it never gets within 0.5 J of E- =
    # 21 J. The adaptive law raises its gain until the energy is in [21, 22] J from 20 s on
    # at every sample (the ripple of the pulsed injection is about +-0.35 J), with |alpha|
    # never above alpha_max = 10 N m.
    fixed = closed_loop({'regulator': 'bang_bang', 'alpha': 0.9}, damping_scale=2.0,
                        duration=30.0)
    assert fixed.status == 'complete'
    assert np.nanmax(fixed.energy[fixed.t > 5.0]) < 20.5
    adaptive = closed_loop({'regulator': 'adaptive'}, damping_scale=2.0, duration=30.0)
    assert adaptive.status == 'complete'
    late = adaptive.t >= 20.0
    assert 21.0 <= np.min(adaptive.energy[late]) and np.max(adaptive.energy[late]) <= 22.0
    assert np.nanmax(np.abs(adaptive.alpha)) <= 10.0


# REPORT.md, dissipation sweep (40 s runs): the adaptive law's swing energy (mean of E per half
# cycle) enters [21, 22] J for good at 2.2, 2.2, 2.2, 3.5 s; E at every sample at 4.3, 1.6,
# 2.8 s and never at x4 (it dips below 21 J once per swing). Entry times do not depend on the
# run's length once the swing stays in the band, so 10 s runs check them (rounded as in the
# table); the gain grows with the damping (mean abs(alpha) 0.70, 1.51, 3.17,
# 6.45 N m over the last 10 of 40 s; 0.49, 1.41, 3.17, 6.13 N m measured over the last 5 of
# 10 s, before the integral has settled at x0.5) and stays below alpha_max = 10 N m.
@pytest.mark.parametrize(('scale', 'swing_entry', 'sample_entry', 'alpha_mean'), [
    (0.5, 2.2, 5.1, 0.49), (1.0, 2.2, 1.6, 1.41), (2.0, 2.2, 2.8, 3.17), (4.0, 3.5, None, 6.13)])
def test_adaptive_law_enters_the_band_at_every_damping_scale(scale, swing_entry, sample_entry,
                                                             alpha_mean):
    trace = closed_loop({'regulator': 'adaptive'}, damping_scale=scale, duration=10.0)
    assert trace.status == 'complete'
    ends, means = swing_energy(trace.t, trace.theta, trace.energy)
    assert round(band_entry_time(ends, means, 21.0, 22.0), 1) == swing_entry
    steady = (trace.t >= 5.0) & np.isfinite(trace.energy)
    energy = trace.energy[steady]
    if sample_entry is None:
        assert np.min(energy) < 21.0 < np.max(energy) < 22.0  # the dip of each swing
    else:
        entry = sample_entry_time(trace.t, trace.energy, 21.0, 22.0)
        assert round(entry, 1) == sample_entry
        after = trace.energy[(trace.t >= entry) & np.isfinite(trace.energy)]
        assert after.size > 4000 and 21.0 <= np.min(after) and np.max(after) <= 22.0
    assert np.mean(np.abs(trace.alpha[steady])) == pytest.approx(alpha_mean, rel=0.02)
    assert np.nanmax(np.abs(trace.alpha)) < 10.0


def test_amplitude_request_is_reached_within_five_percent():
    # Hardware profile, 25 s: the swing settles in ~5 s (REPORT.md); the amplitude is the median
    # half-cycle peak of the last third. The target energy is the model's (massless links), the
    # plant's links weigh 0.15 kg each: 0.7 % low at 0.25 rad in the 40 s study.
    trace = closed_loop({'regulator': 'adaptive', 'amplitude_target': 0.25}, duration=25.0)
    assert trace.status == 'complete'
    assert swing_metrics(trace.t, trace.theta).amplitude == pytest.approx(0.25, rel=0.05)


# ----------------------------------------------------------------- the node


@pytest.mark.ros
def test_node_takes_the_adaptive_regulator_live_and_rejects_bad_values(ros_context):
    node = ControllerNode(context=ros_context)
    try:
        results = node.set_parameters([Parameter('regulator', value='adaptive'),
                                       Parameter('alpha_max', value=4.0),
                                       Parameter('amplitude_target', value=0.25)])
        assert all(result.successful for result in results)
        gains = node.controller.gains
        assert (gains.regulator, gains.alpha_max, gains.amplitude_target) == \
            ('adaptive', 4.0, 0.25)
        for name, value, reason in [('alpha_max', -1.0, 'out of range'),
                                    ('adaptation_ki', math.nan, 'out of range'),
                                    ('adaptation_kp', 'fast',
                                     "parameter 'adaptation_kp' of softleg_controller "
                                     "must be a double, got the string 'fast'"),
                                    ('amplitude_target', 0.9, 'unreachable')]:
            [result] = node.set_parameters([Parameter(name, value=value)])
            assert not result.successful and reason in result.reason, (name, result.reason)
            assert node.controller.gains == gains
    finally:
        node.destroy_node()
