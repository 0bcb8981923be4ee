"""Exact normal modes of any model: facts, closure, symmetric vs general path, folds, Floquet."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from softleg_control.errors import NormalModeError, ParameterError
from softleg_control.manifold.embedding import fit_embedding
from softleg_control.manifold.normal_modes import embedding_error, nnm_family
from softleg_control.models.leg import LegModel, LegParameters

FOLDING = LegParameters(stiffness=12.0, rest_knee_angle=2.5)


@pytest.fixture(scope='module')
def link_modes(links_model):
    # docs/MODEL.md section 8 names the modes by their turning points theta = +-0.3 rad: the
    # amplitudes are A = +-0.3 - theta* (theta* = 0.0064179 rad).
    theta_star = links_model.equilibrium()[0]
    return nnm_family(links_model, [0.3 - theta_star, -0.3 - theta_star])


def _integrate(model, orbit, duration, **kwargs):
    start = np.concatenate([orbit.q_turn, np.zeros(orbit.q_turn.size)])
    return solve_ivp(lambda t, y: model.state_derivative(y), (0.0, duration), start,
                     method='DOP853', rtol=1e-12, atol=1e-13, **kwargs)


# --------------------------------------------------------------------------- facts

def test_massless_leg_reproduces_the_reference_mode(leg_model):
    # docs/MODEL.md section 3: the 0.3 rad mode has 21.15495 J and period 1.291888 s.
    (orbit,) = nnm_family(leg_model, [0.3])
    assert orbit.amplitude == 0.3 and orbit.theta_turn == 0.3
    assert orbit.energy == pytest.approx(21.15495, abs=5e-5)
    assert orbit.period == pytest.approx(1.291888, abs=5e-7)
    # The symmetric leg's far turning point is the mirror image.
    assert orbit.theta_far == pytest.approx(-0.3, abs=1e-12)
    assert orbit.r_far == pytest.approx(orbit.r_turn, abs=1e-12)


def test_link_mass_leg_reproduces_the_reference_modes(links_model, link_modes):
    # docs/MODEL.md section 8, to the digits given there (theta* = 0.00641785 rad here: the
    # reference's 0.0064179 to 6e-8).
    assert links_model.equilibrium()[0] == pytest.approx(0.0064179, abs=1e-7)
    plus, minus = link_modes
    assert plus.theta_turn == pytest.approx(0.3, abs=1e-15)
    assert plus.r_turn == pytest.approx(0.647624, abs=5e-7)
    assert plus.period == pytest.approx(1.32758, abs=5e-6)
    assert plus.energy == pytest.approx(22.0207, abs=5e-5)
    assert plus.theta_far == pytest.approx(-0.28800, abs=5e-6)
    assert minus.theta_turn == pytest.approx(-0.3, abs=1e-15)
    assert minus.r_turn == pytest.approx(0.651225, abs=5e-7)
    assert minus.period == pytest.approx(1.32837, abs=5e-6)
    assert minus.energy == pytest.approx(22.1292, abs=5e-5)
    assert minus.theta_far == pytest.approx(0.31198, abs=5e-6)


def test_amplitude_is_measured_from_the_leaning_equilibrium(links_model):
    # A = +0.3 rad is the turning point theta = 0.3064 rad, not the reference mode: its
    # r_turn 0.64772 m is 1e-4 m above the fact's 0.647624 m.
    (orbit,) = nnm_family(links_model, [0.3], samples=5)
    assert orbit.theta_turn == pytest.approx(0.3 + links_model.equilibrium()[0], abs=1e-15)
    assert orbit.r_turn == pytest.approx(0.647722, abs=5e-6)


# --------------------------------------------------------------------------- exact orbits

@pytest.mark.parametrize('leg', ['leg_model', 'links_model'], ids=['massless', 'links'])
def test_orbits_close_and_are_the_integrated_trajectory(request, leg):
    # One full period from the turning point by an independent integration (no symmetry used)
    # returns to the start to 1e-8, and passes through every sample.
    model = request.getfixturevalue(leg)
    for orbit in nnm_family(model, [0.15, -0.4], samples=33):
        sol = _integrate(model, orbit, orbit.period, dense_output=True)
        start = sol.y[:, 0]
        np.testing.assert_allclose(sol.y[:, -1], start, rtol=0.0, atol=1e-8)
        samples = np.concatenate([orbit.q, orbit.q_dot])
        np.testing.assert_allclose(samples, sol.sol(orbit.t), rtol=0.0, atol=1e-8)
        # At rest at both turning points; free motion conserves the turning point's energy.
        np.testing.assert_allclose(orbit.q_dot[:, 0], 0.0, atol=0.0)
        np.testing.assert_allclose(sol.sol(0.5 * orbit.period)[2:], 0.0, atol=1e-8)
        np.testing.assert_allclose(sol.sol(0.5 * orbit.period)[:2], orbit.q_far, atol=1e-8)
        energy = model.energy(tuple(orbit.q), tuple(orbit.q_dot))
        np.testing.assert_allclose(energy, orbit.energy, rtol=0.0, atol=1e-9)


def test_quarter_orbit_shortcut_agrees_with_the_general_path(leg_model):
    amplitudes = [0.1, 0.45, -0.25]
    quick = nnm_family(leg_model, amplitudes, samples=17)
    general = nnm_family(leg_model, amplitudes, samples=17, use_symmetry=False)
    for a, b in zip(quick, general, strict=True):
        # Both solve the same orbit to 1e-12 in the turning point.
        assert a.r_turn == pytest.approx(b.r_turn, abs=1e-11)
        assert a.period == pytest.approx(b.period, abs=1e-10)
        assert a.energy == pytest.approx(b.energy, abs=1e-10)
        np.testing.assert_allclose(a.q_far, b.q_far, atol=1e-10)
        np.testing.assert_allclose(a.q, b.q, atol=1e-9)
        np.testing.assert_allclose(a.q_dot, b.q_dot, atol=1e-9)
        np.testing.assert_allclose(a.floquet[2:], b.floquet[2:], atol=1e-7)


def test_negative_amplitude_is_the_mirror_mode_of_the_symmetric_leg(leg_model):
    plus, minus = nnm_family(leg_model, [0.35, -0.35], samples=9)
    assert minus.theta_turn == -0.35 and minus.r_turn == pytest.approx(plus.r_turn, abs=1e-11)
    np.testing.assert_allclose(minus.theta, -plus.theta, atol=1e-9)
    np.testing.assert_allclose(minus.r, plus.r, atol=1e-9)


def test_link_masses_break_the_mirror(link_modes):
    # Not mirror images: the mode through +0.3 rad turns back at -0.288 rad, the one through
    # -0.3 rad at +0.312 rad, and their energies differ by 22.1292 - 22.0207 = 0.1085 J.
    plus, minus = link_modes
    assert minus.energy - plus.energy == pytest.approx(0.1085, abs=5e-4)
    assert abs(plus.theta_far) < 0.3 < abs(minus.theta_far)


def test_radial_mode_is_a_mode_too(leg_model):
    # The massless leg's radial mode keeps theta = 0 (the reflection maps it onto itself) and
    # tends to the linear radial period at small amplitude (O(A^2): A = 1 mm).
    (orbit,) = nnm_family(leg_model, [0.001], mode='radial', samples=9)
    _, radial = leg_model.linear_frequencies()
    assert orbit.coordinates == ('theta', 'r') and orbit.modal == 1
    assert orbit.r_turn == pytest.approx(0.0, abs=1e-12)        # the first non-modal: theta
    np.testing.assert_allclose(orbit.theta, 0.0, atol=1e-12)
    assert orbit.period == pytest.approx(2.0 * math.pi / radial, rel=1e-4)


def test_record_exposes_coordinates_by_name(leg_model):
    (orbit,) = nnm_family(leg_model, [0.2], samples=9)
    np.testing.assert_array_equal(orbit.theta, orbit.q[0])
    np.testing.assert_array_equal(orbit.r_dot, orbit.q_dot[1])
    assert orbit.t.shape == (9,) and orbit.q.shape == orbit.q_dot.shape == (2, 9)
    assert orbit.t[0] == 0.0 and orbit.t[-1] == orbit.period
    assert orbit.theta_turn == orbit.q_turn[0] and orbit.modal_far == orbit.q_far[0]
    with pytest.raises(AttributeError, match='phi'):
        orbit.phi  # noqa: B018


# --------------------------------------------------------------------------- continuation

def test_family_is_continued_past_its_folds():
    # The crouched leg (docstring of normal_modes): the amplitude rises to 0.8253 rad, falls
    # back to 0.8215 rad and rises again. 0.824 rad is met first on the rise (r_turn 0.608 m);
    # 0.827 rad exists only past both folds, with the leg almost straight (r_turn 0.698 m).
    model = LegModel(FOLDING)
    low, high = nnm_family(model, [0.824, 0.827], samples=9)
    assert low.r_turn == pytest.approx(0.60804, abs=5e-5)
    assert high.r_turn == pytest.approx(0.69784, abs=5e-5)
    for orbit in (low, high):
        end = _integrate(model, orbit, orbit.period).y[:, -1]
        np.testing.assert_allclose(end, [*orbit.q_turn, 0.0, 0.0], atol=1e-8)
    with pytest.raises(NormalModeError, match=r'amplitude 0.84 rad: the family ends after '
                                              r'0.83\d* rad \(its amplitude first folds back at '
                                              r'0.825\d* rad.*straight-leg'):
        nnm_family(model, [0.84])


def test_regulator_call_and_request_order_still_work(leg_model):
    orbits = nnm_family(leg_model, [0.3, 0.1, 0.3], 5)
    assert [o.amplitude for o in orbits] == [0.3, 0.1, 0.3]
    assert orbits[0].energy == orbits[2].energy


@pytest.mark.parametrize('amplitudes', [[0.1, 0.0], [math.nan], [math.inf], ['x'], [True]])
def test_bad_amplitudes_are_a_parameter_error(leg_model, amplitudes):
    with pytest.raises(ParameterError, match='amplitude'):
        nnm_family(leg_model, amplitudes)


def test_unknown_mode_is_a_parameter_error(leg_model):
    with pytest.raises(ParameterError, match="no mode 'heave'"):
        nnm_family(leg_model, [0.1], mode='heave')


# --------------------------------------------------------------------------- Floquet

def _monodromy_by_differences(model, orbit, h=1e-6):
    start = np.concatenate([orbit.q_turn, np.zeros(orbit.q_turn.size)])
    columns = []
    for j in range(start.size):
        ends = []
        for sign in (1.0, -1.0):
            y0 = start.copy()
            y0[j] += sign * h
            ends.append(solve_ivp(lambda t, y: model.state_derivative(y), (0.0, orbit.period),
                                  y0, method='DOP853', rtol=1e-12, atol=1e-13).y[:, -1])
        columns.append((ends[0] - ends[1]) / (2.0 * h))
    return np.array(columns).T


@pytest.mark.parametrize('leg', ['leg_model', 'links_model'], ids=['massless', 'links'])
def test_floquet_multipliers_of_the_conservative_family(request, leg):
    model = request.getfixturevalue(leg)
    for orbit in nnm_family(model, [0.1, 0.3, -0.4], samples=5):
        assert orbit.floquet.shape == (4,) and orbit.floquet.dtype.kind == 'c'
        # Conservative: the non-trivial pair on the unit circle, complex conjugates.
        np.testing.assert_allclose(np.abs(orbit.floquet[2:]), 1.0, atol=1e-6)
        assert orbit.floquet[2] == pytest.approx(np.conj(orbit.floquet[3]), abs=1e-9)
        # The trivial pair: a Jordan block at 1, split by about sqrt(integration error).
        np.testing.assert_allclose(orbit.floquet[:2], 1.0, atol=1e-4)
        assert orbit.stable
    # Independent: the monodromy by central differences of the full-period flow (error ~1e-6).
    expected = np.linalg.eigvals(_monodromy_by_differences(model, orbit))
    nontrivial = expected[np.argsort(np.abs(expected - 1.0))[2:]]
    np.testing.assert_allclose(np.sort_complex(nontrivial), np.sort_complex(orbit.floquet[2:]),
                               atol=1e-5)


# --------------------------------------------------------------------------- embedding error

def test_embedding_error_of_the_link_mass_leg(links_model, link_modes):
    emb = fit_embedding(links_model, order=4, amplitude=0.5)
    deviations = embedding_error(emb, link_modes)
    for orbit, dev in zip(link_modes, deviations, strict=True):
        r, r_dot = emb(orbit.theta, orbit.theta_dot)
        assert dev.x_error == dev.r_error == np.max(np.abs(r - orbit.r))
        assert dev.x_dot_error == dev.r_dot_error == np.max(np.abs(r_dot - orbit.r_dot))
        assert dev.amplitude == orbit.amplitude and dev.energy == orbit.energy
        # The 4th-order fit over 0.5 rad is 3.0 mm (+0.3 rad) and 3.5 mm (-0.3 rad) off the
        # exact orbits (the massless leg's fit: 0.26 mm at 0.3 rad).
        assert 0.0 < dev.x_error < 4e-3
