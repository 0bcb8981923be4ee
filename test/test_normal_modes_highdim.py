"""Exact normal modes of a model with many stiff modes: the 10-link tentacle (issue 20 item 6).

Its first mode (4.87 rad/s) lies under nine stiffer ones, up to 1294 rad/s: a displacement
``e`` off the linear mode accelerates the joints by up to ``1294^2 e``, against the first
mode's pull of ``4.87^2 A``. The shooter's turning conditions must see the first mode, not the
others' ripple (``softleg_control.manifold.normal_modes``: the modal coordinate seen through the
linear mode).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.manifold.collocation import expm
from softleg_control.manifold.normal_modes import _Shooter
from softleg_control.models.description import load_description


@pytest.fixture(scope='module')
def tentacle():
    return load_description(tentacle_urdf(10))


def test_turning_point_off_the_mode_by_a_difference_step_still_turns_at_half_a_period(
        tentacle):
    mode = tentacle.mode(1)
    shooter = _Shooter(tentacle, mode, True, 0.02)
    # The linear mode at 0.02 of the scale (A = 3.1e-4 rad), joint2 moved by 1e-5 of its
    # scale (1.5e-7 rad): a forward-difference step of the Jacobian. Joint1's acceleration is
    # then dominated by the stiff modes (1.5e-7 rad excites them by up to 1294^2 1.5e-7 =
    # 0.26 rad/s^2 against the pull 4.87^2 3.1e-4 = 7.4e-3 rad/s^2): the old test on joint1
    # refused this start ("not pulled back"), and joint1's velocity has zeros every stiff
    # half-period. Through the linear mode the start is pulled back and the segment ends at
    # the far turning point, half the linear period pi / omega_1 later to first order in A
    # (the cubic correction ~A^2 ~ 1e-7 relative; the stiff ripple shifts it by ~1e-3).
    zeta = shooter.linear_guess(0.02)
    zeta[1] += 1e-5
    t_end, y_end, _ = shooter.segment(zeta)
    assert t_end == pytest.approx(math.pi / mode.frequency, rel=2e-3)
    # It turns where it started, mirrored (the tentacle is symmetric): joint1 near -A.
    start = shooter.start(zeta)
    assert y_end[0] == pytest.approx(-start[0], rel=1e-2)


def test_residual_is_smooth_at_the_difference_step(tentacle):
    # F is linear near the equilibrium: F(z + h e_j) - F(z) = h dF/dz_j + O(h^2). With the
    # event through the linear mode, the differences at steps 1e-7 and 1e-6 (scaled) give
    # the same column to 1e-3 (the integration's rounding, ~1e-11 in F, over 1e-7 steps
    # times |dF/dz| ~ 5); with joint1's own velocity as the event they disagree (its stiff
    # ripple moves the end).
    shooter = _Shooter(tentacle, tentacle.mode(1), True, 0.02)
    zeta = shooter.linear_guess(0.02)
    f0 = shooter.residual(zeta)
    columns = []
    for h in (1e-7, 1e-6):
        step = zeta.copy()
        step[0] += h
        columns.append((shooter.residual(step) - f0) / h)
    scale = np.max(np.abs(columns[1]))
    assert scale > 1.0
    np.testing.assert_allclose(columns[0], columns[1], atol=1e-3 * scale)


def test_batched_exponential_matches_a_rotation_and_a_stiff_oscillator():
    # exp([[0, w], [-w, 0]] t) = [[cos wt, sin wt], [-sin wt, cos wt]]; at w t = 40 (a stiff
    # mode over a Magnus step, in scaled velocities) the scaling takes 2^7 and squares back:
    # rounding ~ 2^7 eps |cos| ~ 3e-14.
    angles = np.array([0.0, 0.3, 40.0])
    generators = np.array([[[0.0, a], [-a, 0.0]] for a in angles])
    expected = np.array([[[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]
                         for a in angles])
    np.testing.assert_allclose(expm(generators), expected, rtol=0.0, atol=1e-13)
