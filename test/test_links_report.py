"""The link-mass section of REPORT.md: the true leg, turning points, verdicts that can fail."""

import math
from pathlib import Path

import numpy as np
import pytest

from report.links_report import (
    LINK_INERTIA,
    LINK_MASS,
    LinkMetrics,
    cases,
    links_section,
    true_leg,
    turning_points,
)


def test_the_true_leg_adds_the_profiles_links_to_the_legs_own():
    # hardware profile: 0.15 kg, 0.0015 kg m^2 extras on each link of a massless leg.
    assert true_leg({'profile': 'hardware'}).params.link_mass == pytest.approx(0.15)
    both = true_leg({'profile': 'hardware', 'leg.link_mass': 0.05})
    assert both.params.link_mass == pytest.approx(0.2)
    assert true_leg({'profile': 'ideal'}).params.link_mass == 0.0


def test_turning_points_of_an_asymmetric_swing():
    # theta = c + 0.3 sin(w t) + 0.02 sin(2 w t - pi/2): maxima c + 0.3 - 0.02 ... computed
    # here on a fine grid instead of by hand.
    t = np.arange(0.0, 20.0, 1e-3)
    w = 2 * math.pi / 1.3
    theta = 0.0064 + 0.3 * np.sin(w * t) + 0.02 * np.sin(2 * w * t - math.pi / 2)
    forward, backward = turning_points(t, theta, 0.0064)
    assert forward == pytest.approx(theta.max(), abs=1e-6)
    assert backward == pytest.approx(theta.min(), abs=1e-6)
    assert forward - 0.0064 != pytest.approx(0.0064 - backward, abs=1e-3)


def _results(known_distance=0.2e-3, known_pd=0.4e-3):
    by_case = {c.name: c for c in cases()}
    rows = {'ideal-unknown': (2.4e-3, 5e-3, 5e-3), 'ideal-known': (known_distance, known_pd,
                                                                    known_pd),
            'ideal-known-band': (0.13e-3, 0.2e-3, 0.2e-3),
            'hardware-unknown': (2.4e-3, 8e-3, 6e-3), 'hardware-known': (0.23e-3, 7e-3, 3e-3)}
    return [LinkMetrics(by_case[name], d, 0.3e-3, c, p, 22.0, 22.0, 0.29, -0.28, 0.28)
            for name, (d, c, p) in rows.items()]


def test_verdicts_follow_the_numbers():
    text = links_section(_results(), Path('fig.png'))
    assert f'{LINK_MASS:g} kg and {LINK_INERTIA:g} kg m^2' in text
    # ideal: both claims hold; hardware: the total command does not halve (7/8), the PD part
    # does (3/6).
    assert text.count('| reproduced |') == 5 and text.count('**not reproduced**') == 1
    worse = links_section(_results(known_distance=0.5e-3, known_pd=3e-3), Path('fig.png'))
    assert worse.count('**not reproduced**') == 4

