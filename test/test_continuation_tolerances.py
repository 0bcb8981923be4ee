"""The normal-mode continuation's tolerances, pinned by what they promise: orbits that close.

``normal_modes`` stops Newton on an exact orbit when its last step is below ``_NEWTON_TOL``
(1e-12 of the state's scale), with the shooting integration at rtol 1e-12. Independent truth:
scipy's DOP853 at rtol 1e-13 from the orbit's turning point for one period. The orbits close
to 3e-13 (measured at 0.15, 0.4 and 0.6 rad on the massless leg); a Newton tolerance loosened to
1e-6 leaves 3e-10, to 1e-8 still 3e-13 (Newton's last steps are quadratic), so a bound of 1e-11
holds the tolerance within a factor of 30 of its measured effect and fails a loosened one.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from softleg_control.manifold import normal_modes
from softleg_control.models.leg import LegModel, LegParameters

CLOSURE = 1e-11
"""Largest return error [rad, m, rad/s, m/s] of an exact orbit after one period."""


def closures(model, amplitudes):
    errors = []
    for orbit in normal_modes.nnm_family(model, amplitudes):
        start = np.concatenate([orbit.q_turn, np.zeros(orbit.q_turn.size)])
        sol = solve_ivp(lambda t, y: model.state_derivative(y), (0.0, orbit.period), start,
                        method='DOP853', rtol=1e-13, atol=1e-14)
        errors.append(float(np.max(np.abs(sol.y[:, -1] - start))))
    return errors


@pytest.mark.parametrize('params', [LegParameters(),
                                    LegParameters(link_mass=0.15, link_inertia=0.0015)],
                         ids=['massless', 'link_mass'])
def test_exact_orbits_close_to_the_newton_tolerance(params):
    assert max(closures(LegModel(params), [0.15, 0.4, -0.3])) < CLOSURE


def test_a_loosened_newton_tolerance_is_seen(monkeypatch):
    # the bound is not vacuous: the same orbits with Newton stopped at 1e-6 fail it
    monkeypatch.setattr(normal_modes, '_NEWTON_TOL', 1e-6)
    assert max(closures(LegModel(), [0.15, 0.6])) > CLOSURE
