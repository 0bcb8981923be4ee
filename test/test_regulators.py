"""Energy laws (paper eq. 3 branch by branch), gate window, saturation, registry."""

import itertools

import pytest

from softleg_control.control.adaptive import AdaptiveSettings
from softleg_control.control.bang_bang import bang_bang
from softleg_control.control.controller import ControllerGains
from softleg_control.control.laws import in_window, saturate
from softleg_control.control.modal import normal_mode_reach
from softleg_control.control.regulators import REGULATORS
from softleg_control.errors import ParameterError
from softleg_control.manifold.normal_modes import nnm_family

BAND = (21.0, 22.0)      # [J]
WINDOW = (-0.1, 0.1)     # [rad]


def eq3(energy, theta, theta_dot):
    return bang_bang(energy, theta, theta_dot, *BAND, *WINDOW)


def test_window_is_closed():
    assert in_window(-0.1, *WINDOW) and in_window(0.1, *WINDOW) and in_window(0.0, *WINDOW)
    assert not in_window(-0.1000001, *WINDOW) and not in_window(0.1000001, *WINDOW)


@pytest.mark.parametrize(('energy', 'theta', 'theta_dot', 'expected', 'branch'), [
    # 0: outside the window, whatever the energy and the rate
    (20.0, 0.2, 1.0, 0.0, 'outside window, low energy'),
    (23.0, -0.2, -1.0, 0.0, 'outside window, high energy'),
    # 0: energy in the band (closed), inside the window
    (21.0, 0.0, 1.0, 0.0, 'at E-'),
    (21.5, 0.05, -1.0, 0.0, 'inside the band'),
    (22.0, 0.0, 1.0, 0.0, 'at E+'),
    # 1: E < E- and theta_dot > 0, or E > E+ and theta_dot < 0
    (20.0, 0.0, 1.0, 1.0, 'low energy, moving forward'),
    (23.0, 0.0, -1.0, 1.0, 'high energy, moving backward'),
    # -1: otherwise (in the window, out of the band)
    (20.0, 0.0, -1.0, -1.0, 'low energy, moving backward'),
    (23.0, 0.0, 1.0, -1.0, 'high energy, moving forward'),
    (20.0, 0.0, 0.0, -1.0, 'low energy at rest'),
    (23.0, 0.1, 0.0, -1.0, 'high energy at rest, window edge'),
])
def test_bang_bang_branches_of_eq3(energy, theta, theta_dot, expected, branch):
    assert eq3(energy, theta, theta_dot) == expected, branch


ENERGIES = (0.0, 20.0, 20.999, 21.0, 21.5, 22.0, 22.001, 30.0)
ANGLES = (-0.5, -0.1, -0.05, 0.0, 0.05, 0.1, 0.5)
RATES = (-2.0, -1e-9, 0.0, 1e-9, 2.0)
ALPHA = 0.5


@pytest.mark.parametrize('law', ['bang_bang', 'continuous'])
def test_energy_rate_points_toward_the_band(law):
    # Energy rate of the regulator: theta_dot * alpha * tau_E [W].
    gains = ControllerGains(alpha=ALPHA, regulator=law)
    regulate = REGULATORS[law]()
    for energy, theta, theta_dot in itertools.product(ENERGIES, ANGLES, RATES):
        tau_e, alpha = regulate(energy, theta, theta_dot, 1e-3, gains)
        rate = theta_dot * alpha * tau_e
        if energy < BAND[0]:
            assert rate >= 0.0, (energy, theta, theta_dot)
        if energy > BAND[1]:
            assert rate <= 0.0, (energy, theta, theta_dot)


def test_continuous_law_is_rate_times_distance_to_the_band_centre():
    # tau_E = theta_dot (E_target - E), E_target = (21 + 22) / 2 = 21.5 J.
    gains = ControllerGains(alpha=0.3, regulator='continuous')
    tau_e, alpha = REGULATORS['continuous']()(23.0, 0.4, -1.5, 1e-3, gains)
    assert (tau_e, alpha) == (pytest.approx(-1.5 * (21.5 - 23.0)), 0.3)


def test_bang_bang_law_in_the_registry_uses_the_gains():
    gains = ControllerGains(alpha=0.7, energy_lower=10.0, energy_upper=11.0,
                            window_lower=-0.3, window_upper=0.2)
    law = REGULATORS['bang_bang']()
    assert law(9.0, -0.25, 1.0, 1e-3, gains) == (1.0, 0.7)     # inside the wider window
    assert law(10.5, 0.0, 1.0, 1e-3, gains) == (0.0, 0.7)      # inside the shifted band
    assert law(9.0, 0.25, 1.0, 1e-3, gains) == (0.0, 0.7)      # outside the window


def test_saturate_clips_symmetrically():
    assert saturate(0.3, 0.5) == 0.3
    assert saturate(0.7, 0.5) == 0.5
    assert saturate(-0.7, 0.5) == -0.5
    assert saturate(-0.5, 0.5) == -0.5


def test_each_law_owns_its_settings_and_the_gains_compose_them():
    # The adaptive law's parameters live in its own settings record; ControllerGains is the
    # common settings plus every registered law's, each validated by its range.
    from dataclasses import fields

    own = {spec.name for spec in fields(AdaptiveSettings)}
    assert own == {'alpha_max', 'adaptation_kp', 'adaptation_ki', 'amplitude_target'}
    assert REGULATORS['adaptive'].settings is AdaptiveSettings
    assert REGULATORS['bang_bang'].settings is None
    gains = {spec.name: spec for spec in fields(ControllerGains)}
    assert own <= set(gains)
    for name in own:
        assert gains[name].metadata == next(
            spec.metadata for spec in fields(AdaptiveSettings) if spec.name == name)
    with pytest.raises(ParameterError, match=r'alpha_max must be in \[0.0, 1000000.0\] N m'):
        ControllerGains(alpha_max=2e6)
    with pytest.raises(ParameterError, match='regulator must be one of'):
        ControllerGains(regulator=['adaptive'])


def test_normal_mode_reach_of_the_documented_swing(leg_model):
    # docs/MODEL.md section 3 (independent computation): the swing normal mode of amplitude
    # 0.3 rad has energy 21.155 J. Its reach is that amplitude again: the rounding of the
    # energy (5e-4 J) over dE/dA = 2 (E - E*) / A = 2 * 1.392 / 0.3 = 9.3 J/rad is 5e-5 rad,
    # the iteration's stop (1e-4 of E - E* in energy, half that in amplitude) 2e-5 rad.
    assert normal_mode_reach(leg_model, 21.155) == pytest.approx(0.3, abs=1e-4)


def test_normal_mode_reach_is_the_farther_turning_point_of_an_asymmetric_mode(links_model):
    # The link-mass leg leans: its normal mode through theta* + 0.25 rad turns back at a
    # point not opposite (measured: 0.7 mrad farther, both signs); the reach of that orbit's
    # energy is the farther of the two from theta* (to the iteration's 2e-5 relative: 5e-6
    # rad), not the amplitude it was named by.
    theta_star = float(links_model.equilibrium()[0])
    for amplitude in (0.25, -0.25):
        orbit = nnm_family(links_model, [amplitude], samples=5)[0]
        far = abs(orbit.modal_far - theta_star)
        assert abs(far - 0.25) > 5e-4                        # asymmetric indeed
        assert normal_mode_reach(links_model, orbit.energy) == pytest.approx(
            max(0.25, far), abs=1e-5)


def test_normal_mode_reach_refuses_an_energy_without_swing(leg_model):
    with pytest.raises(ParameterError, match='not above the equilibrium energy 19.76'):
        normal_mode_reach(leg_model, 19.0)
