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
from scipy.integrate import solve_ivp

from softleg_control.description.tentacle import tentacle_urdf
from softleg_control.manifold import normal_modes
from softleg_control.manifold.collocation import Collocation, expm, gauss_tableau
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


# --------------------------------------------------------------------------- collocation

def _dop853_path(monkeypatch):
    # The explicit path (DOP853, forward-difference Jacobian, Magnus propagator) on any model.
    monkeypatch.setattr(normal_modes, '_STIFF_RATIO', math.inf)


@pytest.fixture(scope='module')
def five_links():
    return load_description(tentacle_urdf(5))


def test_collocated_jacobian_is_the_derivative_of_the_collocated_residual(five_links):
    # dF/dzeta from the discrete steps' own derivative (Collocation.tangent) against forward
    # differences of F at 1e-6 (truncation ~1e-6 |d2F| ~ 1e-6 relative, rounding ~1e-13 / 1e-6
    # = 1e-7): equal to 1e-5 of the largest entry. The flow's derivative (Magnus) differs by
    # ~40 % here: the method keeps the stiff modes' amplitude, not their phase.
    shooter = _Shooter(five_links, five_links.mode(1), True, 0.04)
    assert shooter.collocation is not None        # omega_max / omega = 445.6 / 6.708 = 66 > 30
    zeta = shooter.linear_guess(0.5)
    f0 = shooter.residual(zeta)
    jac = shooter.jacobian(zeta, f0)
    differences = np.empty_like(jac)
    for j in range(zeta.size):
        step = zeta.copy()
        step[j] += 1e-6
        differences[:, j] = (shooter.residual(step) - f0) / 1e-6
    assert np.max(np.abs(jac)) > 1.0
    np.testing.assert_allclose(jac, differences, rtol=0.0, atol=1e-5 * np.max(np.abs(jac)))


@pytest.mark.slow
def test_collocated_family_is_the_explicit_one(five_links, monkeypatch):
    # The 5-link tentacle's mode 1 at the fit amplitude of bench/bench_tentacle.py (the tip
    # link at 0.1 rad: A = 0.04001 rad on joint1) by both paths: the order-8 collocation at
    # h omega = 0.1 (global error ~ (h omega)^8 / 1e4 ~ 1e-12) against DOP853 at rtol 1e-12.
    # Measured: periods equal to 2.4e-15 relative, positions to 1.3e-13 rad, rates to 3.3e-11
    # rad/s; asserted to 1e-13, 1e-12 rad and 3e-10 rad/s (both paths solve to 1e-12 of the
    # mode's scale, 0.0625 rad).
    amplitude = 0.04000796138537356
    (collocated,) = normal_modes.nnm_family(five_links, [amplitude], samples=9, mode=1)
    _dop853_path(monkeypatch)
    (explicit,) = normal_modes.nnm_family(five_links, [amplitude], samples=9, mode=1)
    assert collocated.period == pytest.approx(explicit.period, rel=1e-13)
    np.testing.assert_allclose(collocated.q_turn, explicit.q_turn, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(collocated.q, explicit.q, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(collocated.q_dot, explicit.q_dot, rtol=0.0, atol=3e-10)
    assert collocated.stable and explicit.stable
    # Both Floquet sets: the conservative orbit's multipliers on the unit circle (the trivial
    # pair only to ~sqrt of the error), the non-trivial ones equal to 1e-6 (measured 5e-7).
    np.testing.assert_allclose(collocated.floquet[2:], explicit.floquet[2:], atol=1e-6)


@pytest.mark.slow
def test_ten_link_family_orbits_are_periodic(tentacle):
    # The tip link at 0.1 rad (A = 0.021976 rad on joint1) and half of it on the other side
    # (each side continued on its own): one period of an independent DOP853 integration
    # (rtol 1e-12) from the turning point at rest returns to it. A free stiff oscillation left
    # by an error e in the turning point would show up as rates of ~omega_max e = 1294 e. The
    # issue asks for rates at the far turning point below 1e-4 of the peak; measured 2e-11 and
    # 8e-11 there, 2e-11 and 2e-10 at the return, positions within 4e-14 rad: asserted to
    # 2e-9 of the peak and 5e-13 rad.
    amplitude = 0.021976188996368846
    orbits = normal_modes.nnm_family(tentacle, [-0.5 * amplitude, amplitude], samples=5, mode=1)
    n = 10
    for orbit in orbits:
        start = np.concatenate([orbit.q_turn, np.zeros(n)])
        half = solve_ivp(lambda t, y: tentacle.state_derivative(y), (0.0, orbit.period), start,
                         method='DOP853', rtol=1e-12, atol=1e-13, t_eval=[0.5 * orbit.period,
                                                                          orbit.period])
        peak = np.max(np.abs(orbit.q_dot))
        assert peak > abs(orbit.amplitude)            # ~ omega_1 |A| = 4.87 |A|
        far, back = half.y[:, 0], half.y[:, 1]
        assert np.max(np.abs(far[n:])) < 2e-9 * peak
        assert np.max(np.abs(back[n:])) < 2e-9 * peak
        np.testing.assert_allclose(far[:n], orbit.q_far, rtol=0.0, atol=5e-13)
        np.testing.assert_allclose(back[:n], orbit.q_turn, rtol=0.0, atol=5e-13)
        assert orbit.stable


def test_gauss_collocation_keeps_a_stiff_oscillation_and_follows_a_slow_one():
    # Two oscillators, omega 1 and 1000 rad/s, one period of the slow one in 64 steps
    # (h omega = 0.098, h omega_stiff = 98). Order 8: the slow one returns to (1, 0) to
    # ~(h omega)^8 / 1e4 (measured 8e-16 in position, 1.8e-14 in rate; asserted 1e-14, 1e-13);
    # |R(i y)| = 1: the stiff one keeps its energy (measured 1.0e-13 relative; 1e-12), its phase
    # is not followed. The Magnus propagator (central differences) follows both phases: Phi
    # over 2 pi is the identity on the slow pair (measured 2.6e-11; 1e-10), cos / sin(1000 2 pi)
    # = 1 / 0 on the stiff one (1.1e-11 / 2.4e-9, rounding of the 6283 rad phase; 1e-10 / 1e-8).
    a, b, c = gauss_tableau(2)
    root = math.sqrt(3.0) / 6.0
    np.testing.assert_allclose(a, [[0.25, 0.25 - root], [0.25 + root, 0.25]], atol=1e-15)
    np.testing.assert_allclose(b, [0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(c, [0.5 - root, 0.5 + root], atol=1e-15)
    omega = np.array([1.0, 1000.0])

    def rates(states):
        q, v = states[:2], states[2:]
        return np.concatenate([v, -(omega ** 2)[:, None] * q])

    collocation = Collocation(rates, np.array([1.0, 1.0, 1000.0, 1000.0]), 4)
    y = np.array([1.0, 1e-3, 0.0, 0.0])
    h = 2.0 * math.pi / 64
    jac = collocation.jacobians(y[:, None])[0]
    guess = np.zeros((4, 4))
    phi = np.eye(4)
    for _ in range(64):
        y_new, z, _ = collocation.step(y, h, jac, guess)
        step, jac = collocation.sensitivity(y, z, h, central=True)
        phi = step @ phi
        guess = collocation.dense(y, z, 1.0 + collocation.c) - y_new[:, None]
        y = y_new
    assert abs(y[0] - 1.0) < 1e-14 and abs(y[2]) < 1e-13
    stiff_energy = (omega[1] ** 2 * y[1] ** 2 + y[3] ** 2) / (omega[1] ** 2 * 1e-6)
    assert stiff_energy == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(phi[[0, 0, 2, 2], [0, 2, 0, 2]], [1.0, 0.0, 0.0, 1.0], atol=1e-10)
    assert phi[1, 1] == pytest.approx(1.0, abs=1e-10)
    assert 1000.0 * phi[1, 3] == pytest.approx(0.0, abs=1e-8)
