"""The Eigenmanifold: Galerkin embedding, its files, and the exact swing normal modes."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from softleg_control.errors import EmbeddingError, NormalModeError, ParameterError, StateError
from softleg_control.manifold.embedding import (
    Embedding,
    _quarter_disk_quadrature,
    fit_embedding,
    x_dot_powers,
    x_powers,
)
from softleg_control.manifold.normal_modes import embedding_error, nnm_family
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.models.quadruped import QuadrupedModel


@pytest.fixture(scope='module')
def model():
    return LegModel(LegParameters())


@pytest.fixture(scope='module')
def embeddings(model):
    return {order: fit_embedding(model, order=order, amplitude=0.5) for order in (2, 4, 6)}


# --------------------------------------------------------------------------- basis and call

def test_basis_has_the_symmetric_monomials_up_to_the_order():
    assert x_powers(4) == ((0, 0), (2, 0), (0, 2), (4, 0), (2, 2), (0, 4))
    assert x_dot_powers(4) == ((1, 1), (3, 1), (1, 3))
    # Parity 1 (an X odd in u): odd i plus the constant, which the mirror maps onto itself.
    assert x_powers(4, 1) == ((0, 0), (1, 0), (3, 0), (1, 2))
    # Even/even monomials of total degree <= n: (n/2 + 1)(n/2 + 2)/2; odd/odd: (n/2)(n/2 + 1)/2.
    for order in (2, 6, 10):
        h = order // 2
        assert len(x_powers(order)) == (h + 1) * (h + 2) // 2
        assert len(x_dot_powers(order)) == h * (h + 1) // 2


def test_call_evaluates_the_polynomials_for_floats_and_arrays(embeddings):
    emb = embeddings[4]
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.5, 0.5, 40)
    theta_dot = rng.uniform(-2.5, 2.5, 40)
    # Direct sums over the monomials (independent of the Horner tables).
    assert emb.x_powers == x_powers(4) and emb.x_dot_powers == x_dot_powers(4)
    r_sum = sum(c * theta ** p * theta_dot ** q
                for c, (p, q) in zip(emb.x_coefficients['r'], x_powers(4), strict=True))
    rd_sum = sum(c * theta ** p * theta_dot ** q
                 for c, (p, q) in zip(emb.x_dot_coefficients['r'], x_dot_powers(4), strict=True))
    r, r_dot = emb(theta, theta_dot)
    np.testing.assert_allclose(r, r_sum, rtol=1e-14, atol=0)
    np.testing.assert_allclose(r_dot, rd_sum, rtol=1e-12, atol=1e-15)
    r1, rd1 = emb(float(theta[0]), float(theta_dot[0]))
    assert type(r1) is float and type(rd1) is float
    assert r1 == pytest.approx(r[0], abs=1e-15) and rd1 == pytest.approx(r_dot[0], abs=1e-15)
    r2, rd2 = emb(theta[:, None], theta_dot[None, :5])
    assert r2.shape == rd2.shape == (40, 5)


def test_embedding_is_even_even_and_odd_odd(embeddings):
    rng = np.random.default_rng(4)
    theta = rng.uniform(0.01, 0.5, 30)
    theta_dot = rng.uniform(0.01, 2.5, 30)
    for emb in embeddings.values():
        r, r_dot = emb(theta, theta_dot)
        for s_theta, s_rate in ((-1, 1), (1, -1), (-1, -1)):
            r_m, r_dot_m = emb(s_theta * theta, s_rate * theta_dot)
            np.testing.assert_array_equal(r_m, r)
            np.testing.assert_array_equal(r_dot_m, s_theta * s_rate * r_dot)
        assert np.all(r_dot != 0.0)


def test_non_finite_input_is_refused(embeddings):
    emb = embeddings[4]
    with pytest.raises(StateError, match='finite'):
        emb(math.nan, 0.0)
    with pytest.raises(StateError, match='finite'):
        emb(np.array([0.1, np.inf]), 0.0)


# --------------------------------------------------------------------------- the fit

def test_fit_starts_at_the_equilibrium_and_shortens_the_leg_with_rate(model, embeddings):
    # At the equilibrium the manifold passes through r* (residual O(A^2) of the domain-wide fit:
    # the constant term absorbs part of the quadratic ones; below 1 mm for A = 0.5 rad).
    for emb in embeddings.values():
        r, r_dot = emb(0.0, 0.0)
        assert r == pytest.approx(model.equilibrium_radius(), abs=1e-3)
        assert r_dot == 0.0
    emb = fit_embedding(model, order=4, amplitude=0.01)
    assert emb(0.0, 0.0)[0] == pytest.approx(model.equilibrium_radius(), abs=1e-8)
    omega, _ = model.linear_frequencies()
    assert emb.frequency == omega
    assert emb.parameters == model.params and emb.fitted_for(model)
    assert (emb.model, emb.mode, emb.coordinates) == ('leg', 'swing', ('theta', 'r'))
    assert emb.modal_equilibrium == 0.0


def test_residual_falls_with_order(embeddings):
    residuals = [embeddings[order].residual for order in (2, 4, 6)]
    assert residuals[0] > 2.0 * residuals[1] > 4.0 * residuals[2] > 0.0


def _deviation_along_trajectory(model, emb, amplitude):
    """Max |X - r|, |Xdot - r_dot| [m, m/s] over one linear period from a manifold state."""
    r0, rd0 = emb(amplitude, 0.0)
    period = 2.0 * math.pi / model.linear_frequencies()[0]
    sol = solve_ivp(lambda t, y: model.state_derivative(y), (0.0, period),
                    [amplitude, r0, 0.0, rd0], method='DOP853', rtol=1e-10, atol=1e-12,
                    dense_output=True)
    theta, r, theta_dot, r_dot = sol.sol(np.linspace(0.0, period, 400))
    x, x_dot = emb(theta, theta_dot)
    return np.max(np.abs(x - r)), np.max(np.abs(x_dot - r_dot))


def test_manifold_is_nearly_invariant_under_the_model(model, embeddings):
    # Started on the fitted surface, the free leg stays on it to within a millimetre for the
    # 4th-order fit (independent of the fit: integration of LegModel.state_derivative); the
    # 2nd-order fit drifts by more than twice as much.
    for amplitude in (0.2, 0.4):
        dev = {order: _deviation_along_trajectory(model, embeddings[order], amplitude)
               for order in (2, 4)}
        assert dev[4][0] < 1e-3
        assert dev[2][0] > 2.0 * dev[4][0]


@pytest.mark.parametrize('order', [3, 0, -2, 2.0, True, '4'])
def test_bad_order_is_a_parameter_error(model, order):
    with pytest.raises(ParameterError, match='order'):
        fit_embedding(model, order=order)


@pytest.mark.parametrize('amplitude', [0.0, -0.1, math.nan, math.inf, 'big'])
def test_bad_amplitude_is_a_parameter_error(model, amplitude):
    with pytest.raises(ParameterError, match='amplitude'):
        fit_embedding(model, amplitude=amplitude)


def test_domain_too_large_for_the_leg_is_an_embedding_error(model):
    # At 1.5 rad the polynomial is driven through the straight leg.
    with pytest.raises(EmbeddingError, match='amplitude 1.5 rad') as error:
        fit_embedding(model, order=4, amplitude=1.5)
    # The amplitude step is bisected down to A / 64 before giving up: the last step tried,
    # from the amplitude reached to the target that failed, is 1.5 / 64 = 0.0234 rad (both
    # printed to 4 digits: 0.8672 -> 0.8906 rad, so to within 1e-4 rad).
    reached, target = (float(v) for v in re.search(
        r'reached ([0-9.]+) rad\): at ([0-9.]+) rad', str(error.value)).groups())
    assert target - reached == pytest.approx(1.5 / 64, abs=1e-4)


# --------------------------------------------------------------------------- files

@pytest.mark.parametrize('name', ['emb.yaml', 'emb.yml', 'sub/dir/emb.json'])
def test_save_load_round_trip(embeddings, tmp_path, name):
    for emb in embeddings.values():
        path = emb.save(tmp_path / name)
        loaded = Embedding.load(path)
        assert loaded == emb
        assert loaded(0.3, 1.0) == emb(0.3, 1.0)


def _saved(emb, tmp_path, edit, suffix='.yaml'):
    data = emb.to_dict()
    edit(data)
    path = tmp_path / f'bad{suffix}'
    path.write_text(json.dumps(data) if suffix == '.json' else yaml.safe_dump(data))
    return path


@pytest.mark.parametrize('edit, match', [
    (lambda d: d.update(version=4), 'unknown embedding version 4'),
    (lambda d: d.update(format='other'), 'not a softleg embedding'),
    (lambda d: d['x_coefficients']['r'].pop(), '6 monomials need 6 coefficients, got 5'),
    (lambda d: d['x_dot_coefficients']['r'].__setitem__(1, math.nan), 'finite'),
    (lambda d: d['x_coefficients']['r'].__setitem__(0, 'a'), 'finite'),
    (lambda d: d['x_coefficients'].update(z=[0.0] * 6), 'must map each of'),
    (lambda d: d['x_coefficients'].pop('r'), 'must map each of'),   # a coordinate missing
    (lambda d: d.update(model='tripod'), 'model must be one of'),
    (lambda d: d.update(mode='heave'), r"mode must be an index >= 1 or one of \['swing', "),
    (lambda d: d.update(mode=0), 'mode must be an index >= 1'),
    (lambda d: d.update(modal=2), r'modal must be an index in 0 \.\. 1, got 2'),
    (lambda d: d.update(coordinates=['r', 'theta']), 'the modal one first'),
    (lambda d: d.update(modal_equilibrium=math.inf), 'modal_equilibrium'),
    (lambda d: d['x_powers'].__setitem__(1, [1, 1]), 'j even'),
    (lambda d: d.update(order=5), 'even integer'),
    (lambda d: d.update(amplitude=-1.0), 'amplitude'),
    (lambda d: d.pop('residual'), "missing \\['residual'\\]"),
    (lambda d: d.update(extra=1), "unknown \\['extra'\\]"),
    (lambda d: d['parameters'].update(mass=-3.0), 'leg.mass'),
    (lambda d: d['parameters'].update(colour=1.0), 'embedding parameters'),
    (lambda d: d.update(x_powers=[[0, 0]] * 6), 'distinct monomials'),
    (lambda d: d['x_powers'].__setitem__(5, [2, 4]), 'not allowed'),     # i + j = 6 > order 4
    (lambda d: d['x_dot_powers'].__setitem__(0, [1, -1]), 'not allowed'),   # j < 0, j odd
])
def test_bad_files_are_rejected_naming_the_problem(embeddings, tmp_path, edit, match):
    path = _saved(embeddings[4], tmp_path, edit)
    with pytest.raises(EmbeddingError, match=match):
        Embedding.load(path)


def test_unreadable_files_are_rejected(embeddings, tmp_path):
    with pytest.raises(EmbeddingError, match='suffix'):
        embeddings[4].save(tmp_path / 'emb.txt')
    with pytest.raises(EmbeddingError, match='could not read'):
        Embedding.load(tmp_path / 'missing.yaml')
    broken = tmp_path / 'broken.json'
    broken.write_text('{"format": ')
    with pytest.raises(EmbeddingError, match='could not read'):
        Embedding.load(broken)
    listed = tmp_path / 'list.yaml'
    listed.write_text('- 1\n- 2\n')
    with pytest.raises(EmbeddingError, match='mapping'):
        Embedding.load(listed)


# --------------------------------------------------------------------------- exact normal modes

FAMILY = (0.1, 0.2, 0.3, 0.4, 0.5)


@pytest.fixture(scope='module')
def family(model):
    return nnm_family(model, FAMILY)


def _integrate(model, state, duration, **kwargs):
    return solve_ivp(lambda t, y: model.state_derivative(y), (0.0, duration), state,
                     method='DOP853', rtol=1e-12, atol=1e-13, **kwargs)


def test_normal_mode_reproduces_the_reference_facts(model, family):
    # docs/MODEL.md section 3 (independent computation), to 5 significant digits.
    orbit = family[2]
    assert orbit.amplitude == 0.3
    assert orbit.energy == pytest.approx(21.155, abs=5e-4)
    assert orbit.period == pytest.approx(1.2919, abs=5e-5)


def test_small_normal_mode_is_the_linear_mode(model):
    # Period and r_turn deviate from the linear ones by O(A^2): at 0.1 rad by 1.7e-3 s and
    # 1.6e-4 m (family fixture), so at 0.01 rad by ~2e-5 s and ~2e-6 m.
    (orbit,) = nnm_family(model, [0.01])
    omega, _ = model.linear_frequencies()
    assert orbit.period == pytest.approx(2.0 * math.pi / omega, abs=5e-5)
    assert orbit.r_turn == pytest.approx(model.equilibrium_radius(), abs=5e-6)


def test_exact_orbits_close_on_themselves(model, family):
    # Integrate one full period from the turning point (not using the quarter-orbit symmetry
    # the family is built with) and come back to the start to 1e-8.
    for orbit in family:
        start = [orbit.amplitude, orbit.r_turn, 0.0, 0.0]
        end = _integrate(model, start, orbit.period).y[:, -1]
        np.testing.assert_allclose(end, start, rtol=0.0, atol=1e-8)


def test_sampled_orbit_is_the_integrated_trajectory(model, family):
    for orbit in family[::2]:
        sol = _integrate(model, [orbit.amplitude, orbit.r_turn, 0.0, 0.0], orbit.period,
                         dense_output=True)
        samples = np.array([orbit.theta, orbit.r, orbit.theta_dot, orbit.r_dot])
        np.testing.assert_allclose(samples, sol.sol(orbit.t), rtol=0.0, atol=1e-8)
        assert orbit.t[0] == 0.0 and orbit.t[-1] == orbit.period
        # Free motion conserves energy; the orbit's energy is that of its turning point.
        energy = model.energy((orbit.theta, orbit.r), (orbit.theta_dot, orbit.r_dot))
        np.testing.assert_allclose(energy, orbit.energy, rtol=0.0, atol=1e-9)


def test_family_grows_in_energy_and_period_with_amplitude(family):
    energies = [orbit.energy for orbit in family]
    periods = [orbit.period for orbit in family]
    assert np.all(np.diff(energies) > 0.0) and np.all(np.diff(periods) > 0.0)


def test_results_follow_the_order_of_the_request(model, family):
    orbits = nnm_family(model, [0.3, 0.1, 0.3], samples=9)
    assert [o.amplitude for o in orbits] == [0.3, 0.1, 0.3]
    assert orbits[0].r_turn == pytest.approx(family[2].r_turn, abs=1e-11)
    assert orbits[0].t.shape == (9,)


# Amplitudes are signed (a mode through the turning point theta* + A): only 0 and non-numbers
# are refused.
@pytest.mark.parametrize('amplitudes', [[0.1, 0.0], [math.nan], ['x']])
def test_bad_amplitudes_are_a_parameter_error(model, amplitudes):
    with pytest.raises(ParameterError, match='amplitude'):
        nnm_family(model, amplitudes)


def test_too_few_samples_is_a_parameter_error(model):
    with pytest.raises(ParameterError, match='samples'):
        nnm_family(model, [0.1], samples=4)


def test_family_end_is_a_clear_error(model):
    # The default leg straightens at the swing's extremes beyond ~0.69 rad.
    with pytest.raises(NormalModeError, match=r'amplitude 0.8 rad.*ends after 0.6\d* rad.*'
                                              r'straightens'):
        nnm_family(model, [0.2, 0.8])


# --------------------------------------------------------------------------- embedding error

def test_embedding_error_measures_the_deviation_along_each_orbit(family, embeddings):
    # Independent of embedding_error's own evaluation: the polynomial summed monomial by
    # monomial over the orbit samples, against the orbit's r and r_dot.
    emb = embeddings[4]
    deviations = embedding_error(emb, family)
    assert [d.amplitude for d in deviations] == list(FAMILY)
    for orbit, dev in zip(family, deviations, strict=True):
        theta, theta_dot = orbit.theta, orbit.theta_dot
        r = sum(c * theta ** i * theta_dot ** j
                for c, (i, j) in zip(emb.x_coefficients['r'], emb.x_powers, strict=True))
        r_dot = sum(c * theta ** i * theta_dot ** j
                    for c, (i, j) in zip(emb.x_dot_coefficients['r'], emb.x_dot_powers,
                                         strict=True))
        assert dev.r_error == pytest.approx(np.max(np.abs(r - orbit.r)), rel=1e-9, abs=1e-15)
        assert dev.r_dot_error == pytest.approx(np.max(np.abs(r_dot - orbit.r_dot)), rel=1e-9,
                                                abs=1e-15)
        assert dev.energy == orbit.energy


def test_embedding_orders_are_as_close_to_the_exact_orbits_as_documented(family, embeddings):
    # Fitted over 0.5 rad, compared with the exact orbits of amplitude <= 0.4 rad; the figures
    # the README and the docstrings quote, to the digits quoted (measured: 1.894, 0.327,
    # 0.0833 mm; rates 20.6, 3.53, 0.856 mm/s).
    inner = [orbit for orbit in family if orbit.amplitude <= 0.4]
    worst = {order: (max(d.r_error for d in embedding_error(emb, inner)),
                     max(d.r_dot_error for d in embedding_error(emb, inner)))
             for order, emb in embeddings.items()}
    assert worst[2][0] == pytest.approx(1.89e-3, abs=5e-6)
    assert worst[4][0] == pytest.approx(0.327e-3, abs=5e-7)
    assert worst[6][0] == pytest.approx(0.0833e-3, abs=5e-8)
    assert worst[2][1] > 5.0 * worst[4][1] > 20.0 * worst[6][1]


# --------------------------------------------------------------------------- other legs

def test_fit_reaches_large_domains_by_continuation_in_amplitude():
    # k = 20 N m/rad puts the radial mode near twice the swing frequency (8.94 vs 4.21 rad/s):
    # Newton from the linear solution straightens the leg over 0.5 rad, continuation in the
    # amplitude gets there, and the fit still follows the exact orbits (1.3 mm at 0.4 rad).
    model = LegModel(LegParameters(stiffness=20.0))
    emb = fit_embedding(model, order=4, amplitude=0.5)
    (dev,) = embedding_error(emb, nnm_family(model, [0.4]))
    assert dev.r_error < 2e-3


def test_family_does_not_jump_to_another_branch():
    # The stiff leg's family ends at 0.4986 rad where the knee straightens (r_turn 0.698 m);
    # a coarse step would land on another orbit family (r_turn 0.658 m at 0.5 rad, 1.5 cm below
    # the branch): the pseudo-arclength continuation follows the branch to its end instead.
    model = LegModel(LegParameters(stiffness=40.0))
    (orbit,) = nnm_family(model, [0.48])
    assert orbit.r_turn > 0.68
    with pytest.raises(NormalModeError,
                       match=r'amplitude 0.5 rad: the family ends after 0.498\d* rad.*straight'):
        nnm_family(model, [0.4, 0.5])


# --------------------------------------------------------------------------- any model

# The order-4 swing embedding of the default massless leg over 0.5 rad as the leg-only engine of
# the first release computed it (coefficients of x_powers(4) and x_dot_powers(4)): the general
# engine, with the declared theta -> -theta symmetry, must reproduce them.
FIRST_RELEASE_ORDER_4 = {
    'x': (0.6528002483781203, -0.007753042200135751, 0.005335771181193184,
          0.13369447007861823, -0.012520123083185375, -0.00027249589070684285),
    'x_dot': (-0.2624916910364064, 1.0664580957233363, 0.004120185628481199),
    'residual': 0.037311639663744484,
}


@pytest.fixture(scope='module')
def link_leg():
    return LegModel(LegParameters(link_mass=0.15, link_inertia=0.0015))


@pytest.fixture(scope='module')
def link_embeddings(link_leg):
    return {order: fit_embedding(link_leg, order=order, amplitude=0.35) for order in (2, 4, 6)}


def test_massless_leg_keeps_the_first_release_coefficients(embeddings):
    emb = embeddings[4]
    np.testing.assert_allclose(emb.x_coefficients['r'], FIRST_RELEASE_ORDER_4['x'],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(emb.x_dot_coefficients['r'], FIRST_RELEASE_ORDER_4['x_dot'],
                               rtol=0, atol=1e-12)
    assert emb.residual == pytest.approx(FIRST_RELEASE_ORDER_4['residual'], rel=1e-12)


def test_version_1_files_still_load(embeddings, tmp_path):
    # The first release's layout: one 'leg' mapping, coefficient lists for r alone.
    emb = embeddings[4]
    old = {'format': 'softleg-embedding', 'version': 1, 'order': 4, 'amplitude': 0.5,
           'frequency': emb.frequency, 'residual': FIRST_RELEASE_ORDER_4['residual'],
           'leg': {'mass': 3.0, 'link_length': 0.35, 'stiffness': 25.0,
                   'rest_knee_angle': 2.7, 'gravity': 9.81},
           'x_powers': [list(p) for p in x_powers(4)],
           'x_coefficients': list(FIRST_RELEASE_ORDER_4['x']),
           'x_dot_powers': [list(p) for p in x_dot_powers(4)],
           'x_dot_coefficients': list(FIRST_RELEASE_ORDER_4['x_dot'])}
    path = tmp_path / 'v1.yaml'
    path.write_text(yaml.safe_dump(old))
    loaded = Embedding.load(path)
    assert loaded.parameters == LegParameters() and loaded.mode == 'swing'
    theta, theta_dot = np.linspace(-0.4, 0.4, 9), np.linspace(-1.0, 2.0, 9)
    for a, b in zip(loaded(theta, theta_dot), emb(theta, theta_dot), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_reference_is_the_full_vector_in_model_order(embeddings):
    emb = embeddings[4]
    (theta, r), (theta_dot, r_dot) = emb.reference(0.2, -1.0)
    assert (theta, theta_dot) == (0.2, -1.0)
    assert (r, r_dot) == emb(0.2, -1.0)
    X, X_dot = emb.reference(np.array([0.1, 0.2]), np.array([0.5, 0.0]))
    assert X.shape == X_dot.shape == (2, 2)
    np.testing.assert_array_equal(X[1], emb(np.array([0.1, 0.2]), np.array([0.5, 0.0]))[0])


def test_link_masses_give_an_asymmetric_basis_centred_on_the_leaning_equilibrium(
        link_leg, link_embeddings):
    # No declared symmetry: every power of u = theta - theta* is fitted, and the odd ones are
    # not zero; the polynomial is centred on theta* = 0.0064179 rad (docs/MODEL.md section 8).
    emb = link_embeddings[4]
    assert link_leg.symmetry is None
    assert emb.modal_equilibrium == link_leg.equilibrium()[0]
    assert (1, 0) in emb.x_powers and (0, 1) in emb.x_dot_powers
    odd = [c for (i, _), c in zip(emb.x_powers, emb.x_coefficients['r'], strict=True) if i % 2]
    assert min(abs(c) for c in odd) > 1e-4
    u = np.linspace(0.05, 0.3, 6)
    rate = np.linspace(0.2, 1.5, 6)
    r_plus, rd_plus = emb(emb.modal_equilibrium + u, rate)
    r_minus, _ = emb(emb.modal_equilibrium - u, rate)
    assert np.min(np.abs(r_plus - r_minus)) > 1e-4
    # Time reversal holds for every conservative model: X even, Xdot odd in theta_dot, exactly.
    r_back, rd_back = emb(emb.modal_equilibrium + u, -rate)
    np.testing.assert_array_equal(r_back, r_plus)
    np.testing.assert_array_equal(rd_back, -rd_plus)


def _deviation_of_the_flow(model, emb, theta0, periods=1.0):
    """Max |X - r| [m] over ``periods`` linear periods of the free flow from a manifold state."""
    (_, r0), (_, rd0) = emb.reference(theta0, 0.0)
    period = 2.0 * math.pi / model.linear_frequencies()[0]
    sol = solve_ivp(lambda t, y: model.state_derivative(y), (0.0, periods * period),
                    [theta0, r0, 0.0, rd0], method='DOP853', rtol=1e-10, atol=1e-12,
                    dense_output=True)
    theta, r, theta_dot, _ = sol.sol(np.linspace(0.0, periods * period, 400))
    return float(np.max(np.abs(emb(theta, theta_dot)[0] - r)))


def test_link_mass_manifold_is_nearly_invariant_and_improves_with_order(link_leg,
                                                                        link_embeddings):
    # Independent of the fit: integrate the model from a state on the polynomial surface and
    # measure how far the leg leaves it; both turning directions, since the manifold is
    # asymmetric.
    residuals = [link_embeddings[order].residual for order in (2, 4, 6)]
    assert residuals[0] > 2.0 * residuals[1] > 4.0 * residuals[2] > 0.0
    for theta0 in (-0.25, 0.25):
        dev = {order: _deviation_of_the_flow(link_leg, link_embeddings[order], theta0)
               for order in (2, 4)}
        assert dev[4] < 1e-3
        assert dev[2] > 2.0 * dev[4]


def test_link_mass_embedding_round_trips_through_a_file(link_embeddings, tmp_path):
    emb = link_embeddings[4]
    loaded = Embedding.load(emb.save(tmp_path / 'link.json'))
    assert loaded == emb
    data = json.loads((tmp_path / 'link.json').read_text())
    assert data['version'] == 3 and data['coordinates'] == ['theta', 'r']
    assert (data['mode'], data['modal']) == ('swing', 0)
    assert data['parameters']['link_mass'] == 0.15


def test_link_mass_embedding_is_within_a_millimetre_of_the_exact_orbits(link_leg,
                                                                       link_embeddings):
    # Orders 2, 4, 6 fitted over 0.35 rad about theta*; exact orbits through the turning
    # points theta = +-0.1, +-0.2, +-0.3 rad (amplitude A = theta_turn - theta*). Measured:
    # order 2 up to 1.34 mm, order 4 up to 0.21 mm, order 6 up to 0.04 mm.
    theta_star = link_leg.equilibrium()[0]
    orbits = nnm_family(link_leg, [turn - theta_star for turn in
                                   (0.1, 0.2, 0.3, -0.1, -0.2, -0.3)])
    worst = {order: max(d.x_error for d in embedding_error(emb, orbits))
             for order, emb in link_embeddings.items()}
    assert worst[4] <= 1e-3
    assert worst[2] > 2.0 * worst[4] > 4.0 * worst[6] > 0.0


def test_an_embedding_is_immutable_and_refuses_a_negative_residual(embeddings):
    # a fitted embedding is shared by the controller and its JSON file: it cannot be changed,
    # and a copy with a residual below zero (a squared norm) is refused
    with pytest.raises(dataclasses.FrozenInstanceError):
        embeddings[4].order = 6
    with pytest.raises(EmbeddingError, match=r'residual must be >= 0, got -1\.0'):
        dataclasses.replace(embeddings[4], residual=-1.0)


def test_quarter_disk_quadrature_integrates_area_and_second_moment():
    # over u, v > 0, u^2 + v^2 <= 1: area pi/4; int u^2 = int_0^{pi/2} cos^2 int_0^1 rho^3
    # = (pi/4)(1/4) = pi/16 (rho^3 cos^2: inside the rule's exact degrees for n = 4)
    u, v, weights = _quarter_disk_quadrature(4)
    assert np.all((u > 0) & (v > 0) & (u * u + v * v <= 1.0))
    assert weights.sum() == pytest.approx(math.pi / 4, rel=1e-15)
    assert weights @ (u * u) == pytest.approx(math.pi / 16, rel=1e-14)


def _newton_steps(monkeypatch):
    """Record the largest entry of every Newton step of the fits that follow (a list)."""
    solve, steps = np.linalg.solve, []

    def recording(a, b):
        step = solve(a, b)
        if np.ndim(a) == 2 and np.ndim(b) == 1:   # the Galerkin system, not a batched solve
            steps.append(float(np.max(np.abs(step))))
        return step

    monkeypatch.setattr(np.linalg, 'solve', recording)
    return steps


def _assert_quadratic(steps):
    # Newton's method with the exact Jacobian converges quadratically: in each stage of the
    # continuation (a stage ends at its first step <= 1e-10) the last step is within a factor
    # 10 of the square of the one before (measured 0.04-4), or at round-off (below 1e-14 on
    # coefficients of order 1). A wrong Jacobian term converges linearly, to the same root:
    # then the last step is far above that square (measured 8e5 times it for a wrong sign of
    # one rate term).
    ends = [i for i, s in enumerate(steps) if s <= 1e-10]
    assert ends and ends[-1] == len(steps) - 1
    for i in ends:
        assert steps[i] <= max(10.0 * steps[i - 1] ** 2, 1e-14)


def test_newton_converges_quadratically_for_the_leg(model, monkeypatch):
    # The leg's accelerations depend on the rates (Coriolis terms), so every velocity term of
    # the Jacobian is exercised: orders 2 then 4, 7 + 4 steps.
    steps = _newton_steps(monkeypatch)
    fit_embedding(model, order=4, amplitude=0.5)
    _assert_quadratic(steps)


def test_quadruped_sway_has_two_coordinates_with_the_mirror_parities(monkeypatch):
    # Two non-modal coordinates (z, psi): the Jacobian's blocks and the finite-difference rows
    # of each, and the partition of the unknowns, are used beyond the leg's one coordinate.
    # The mirror (x, z, psi) -> (-x, z, -psi) flips the modal x: Z is even in u, Psi odd (plus
    # its constant), Zdot odd, Psidot even in u (docs/MODEL.md section 9).
    quadruped = QuadrupedModel()
    steps = _newton_steps(monkeypatch)
    emb = fit_embedding(quadruped, order=4, amplitude=0.1, mode='sway')
    _assert_quadratic(steps)
    assert emb.coordinates == ('x', 'z', 'psi')
    for powers, table, z_parity in ((emb.x_powers, emb.x_coefficients, 0),
                                    (emb.x_dot_powers, emb.x_dot_coefficients, 1)):
        for (i, j), c_z, c_psi in zip(powers, table['z'], table['psi'], strict=True):
            if i % 2 != z_parity:
                assert c_z == 0.0
            if i % 2 == z_parity and (i, j) != (0, 0):
                assert c_psi == 0.0
    # The linear mode shape: psi / x = -0.8235 rad/m (section 9); the order-4 polynomial's
    # u coefficient at A = 0.1 m carries a 0.2 % nonlinear correction (measured -0.8249).
    assert emb.x_coefficients['psi'][emb.x_powers.index((1, 0))] == pytest.approx(
        -0.8235, rel=0.005)
    assert emb.fitted_for(quadruped)
    # The fit is nearly invariant: its residual is that of the order-4 polynomial (measured
    # 0.0124), far below the order-2 one (0.476).
    assert emb.residual < 0.02
