"""Energy laws (paper eq. 3 branch by branch), gate window, saturation, registry."""

import itertools

import pytest

from softleg_control.control.controller import ControllerGains
from softleg_control.control.regulators import (
    REGULATORS,
    bang_bang,
    continuous,
    in_window,
    saturate,
)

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
    assert continuous(20.5, 2.0, 21.5) == 2.0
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

    from softleg_control.control.regulators import AdaptiveSettings
    from softleg_control.errors import ParameterError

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
