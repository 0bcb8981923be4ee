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
    identified_case,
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
    # the energy part: what the PD part leaves of the command (a placeholder, not checked);
    # the dissipation floor 4.9 mrad, above half the hardware-unknown command (4 mrad)
    return [LinkMetrics(by_case[name], d, 0.3e-3, c, p, c - p, 22.0, 22.0, 0.29, -0.28, 0.28,
                        4.9e-3)
            for name, (d, c, p) in rows.items()]


def test_verdicts_follow_the_numbers():
    text = links_section(_results(), Path('fig.png'))
    assert f'{LINK_MASS:g} kg and {LINK_INERTIA:g} kg m^2' in text
    # ideal: both claims hold; hardware: the total command does not halve (7/8), the PD part
    # does (3/6).
    assert text.count('| reproduced |') == 5 and text.count('**not reproduced**') == 1
    assert ('0.5 x the unknown run\'s command is 4.000 mrad, below the informed runs\' floor'
            in text)
    worse = links_section(_results(known_distance=0.5e-3, known_pd=3e-3), Path('fig.png'))
    assert worse.count('**not reproduced**') == 4



def test_the_identified_row_runs_the_identified_leg_and_has_its_verdicts(tmp_path):
    # softleg-identify's file: the leg under /**; the case sets it on the controller alone
    # and raises the band by its rest energy over the massless leg's (19.7634 J)
    from softleg_control.models.leg import LegModel, LegParameters

    leg_file = tmp_path / 'leg.yaml'
    leg_file.write_text('/**:\n  ros__parameters:\n    leg:\n      link_mass: 0.1497\n'
                        '      link_inertia: 0.0016\n      stiffness: 25.01\n')
    case = identified_case(leg_file)
    assert case.profile == 'hardware'
    assert 'controller.leg.link_mass=0.1497' in case.overrides
    assert 'controller.leg.stiffness=25.01' in case.overrides
    assert not any(o.startswith(('simulator.', 'leg.')) for o in case.overrides)
    shift = (LegModel(LegParameters(link_mass=0.1497, link_inertia=0.0016, stiffness=25.01))
             .equilibrium_energy() - LegModel().equilibrium_energy())
    assert f'controller.energy_lower={21.0 + shift:.4f}' in case.overrides
    assert shift > 0.9   # the links' rest energy, about 0.96 J
    results = _results() + [LinkMetrics(case, 0.25e-3, 0.3e-3, 7e-3, 2.9e-3, 6e-3, 22.0,
                                        22.0, 0.29, -0.28, 0.28, 4.9e-3)]
    text = links_section(results, Path('fig.png'))
    assert '| hardware, links identified | 0.250 |' in text
    # 0.25 mm <= 0.3 mm, 7/8 > 0.5 of the command, 2.9/6 <= 0.5 of the PD part
    assert '| hardware: identifying the links, the leg follows its natural manifold' in text
    assert text.count('| reproduced |') == 7 and text.count('**not reproduced**') == 2
    assert '2.900 identified (0.48 x)' in text


def test_the_dissipation_floor_is_reached_by_the_feed_forward_of_the_damping():
    # both joints x_i' = A w cos(w t), viscous damping c, no friction: the power taken is
    # P = c <|x'|^2> = c A^2 w^2 and <|x'|^2> = A^2 w^2, so the floor is
    # P / (k sqrt(2 <|x'|^2>)) = c A w / (k sqrt 2): the RMS of the feed-forward d = c x' / k,
    # which Cauchy-Schwarz makes the smallest
    from report.links_report import dissipation_floor

    a, w, c, k = 0.2, 5.0, 0.05, 25.0
    t = np.linspace(0.0, 2 * math.pi / w, 10000, endpoint=False)   # one period: exact means
    rates = np.column_stack([a * w * np.cos(w * t)] * 2)
    floor = dissipation_floor(rates, {'leg.stiffness': k, 'effects.damping': c,
                                      'effects.coulomb_friction': 0.0})
    feed_forward = c * rates / k
    assert floor == pytest.approx(c * a * w / (k * math.sqrt(2.0)), rel=1e-9)
    assert floor == pytest.approx(math.sqrt(np.mean(feed_forward ** 2)), rel=1e-9)
