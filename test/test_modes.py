"""Modes by index, the continuation's scale, plug-in models: on models written outside softleg.

The models (:mod:`models_for_tests`) are the Kerschen-Peeters cubic system and an elastic double
pendulum; the truths here are computed independently of the engine: the linear modes by
``scipy.linalg.eigh`` of the hand-derived ``K`` and ``M``, the brake orbits by a scalar secant
search on a Poincare section (the far turning point, ``x1_dot = 0``) integrated by LSODA, the
Floquet multipliers by the variational equations over a whole period with the analytic
Jacobian.
"""

from __future__ import annotations

import json
import math
import sys
import textwrap

import numpy as np
import pytest
import scipy.linalg
from models_for_tests import ElasticDoublePendulum, KerschenParameters, KerschenPeeters
from scipy.integrate import solve_ivp
from scipy.optimize import newton

from softleg_control.control.controller import Controller, ControllerGains, Status
from softleg_control.errors import EmbeddingError, ParameterError
from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.manifold.normal_modes import nnm_family
from softleg_control.models import available_models, build_model, model_class

pytestmark = pytest.mark.unit


class NamedPendulum(ElasticDoublePendulum):
    """The pendulum with mode names by coordinate, as the engine used to derive them."""

    modes = {'first': 0, 'second': 1}


class NamedKerschen(KerschenPeeters):
    """The Kerschen system with the names its shapes tie on (both largest in ``x1``)."""

    modes = {'in_phase': 0, 'out_of_phase': 1}


# ---------------------------------------------------------------- independent truth

def pendulum_frequencies(p) -> np.ndarray:
    """``omega`` [rad/s] of the pendulum linearized at rest, from ``K`` and ``M`` by hand.

    ``M(0) = [[m1 l1^2 + m2 (l1 + l2)^2, m2 (l2^2 + l1 l2)], [., m2 l2^2]]``, ``K`` the Hessian
    of ``V`` at 0: ``[[(m1 + m2) g l1 + m2 g l2 + k1, m2 g l2], [m2 g l2, m2 g l2 + k2]]``.
    """
    g = p.gravity
    mass = np.array([[p.mass1 * p.length1 ** 2 + p.mass2 * (p.length1 + p.length2) ** 2,
                      p.mass2 * (p.length2 ** 2 + p.length1 * p.length2)],
                     [p.mass2 * (p.length2 ** 2 + p.length1 * p.length2),
                      p.mass2 * p.length2 ** 2]])
    stiffness = np.array([[(p.mass1 + p.mass2) * g * p.length1 + p.mass2 * g * p.length2
                           + p.stiffness1, p.mass2 * g * p.length2],
                          [p.mass2 * g * p.length2, p.mass2 * g * p.length2 + p.stiffness2]])
    return np.sqrt(scipy.linalg.eigvalsh(stiffness, mass))


CUBIC = 0.5


def kerschen_rhs(t, y):
    x1, x2, v1, v2 = y
    return [v1, v2, -2.0 * x1 + x2 - CUBIC * x1 ** 3, -2.0 * x2 + x1]


def poincare_orbit(amplitude: float, guess: float):
    """Brake orbit of the Kerschen system through ``x1 = amplitude`` at rest.

    Section: the far turning point ``x1_dot = 0`` (crossed once per half period); the unknown
    ``x2`` at the start makes ``x2_dot`` vanish there too (secant search, LSODA at rtol 1e-13).
    Returns ``(x2_turn, half period [s], state at the far turning point)``.
    """
    def far(x2):
        event = lambda t, y: y[2]   # noqa: E731
        event.terminal, event.direction = True, math.copysign(1.0, amplitude)
        run = solve_ivp(kerschen_rhs, (0.0, 50.0), [amplitude, x2, 0.0, 0.0], method='LSODA',
                        rtol=1e-13, atol=1e-14, events=event)
        return run.t_events[0][0], run.y_events[0][0]

    x2 = newton(lambda x2: far(x2)[1][3], guess, tol=1e-14, maxiter=100)
    half, end = far(x2)
    return x2, half, end


def kerschen_multipliers(amplitude: float, x2: float, period: float) -> np.ndarray:
    """Floquet multipliers over one whole period: the variational equations, LSODA."""
    def variational(t, y):
        x1 = y[0]
        jac = np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
                        [-2.0 - 3.0 * CUBIC * x1 ** 2, 1.0, 0.0, 0.0], [1.0, -2.0, 0.0, 0.0]])
        return np.concatenate([kerschen_rhs(t, y[:4]), (jac @ y[4:].reshape(4, 4)).ravel()])

    run = solve_ivp(variational, (0.0, period), np.concatenate([[amplitude, x2, 0.0, 0.0],
                                                                 np.eye(4).ravel()]),
                    method='LSODA', rtol=1e-13, atol=1e-14)
    return np.linalg.eigvals(run.y[4:, -1].reshape(4, 4))


def nontrivial(multipliers) -> np.ndarray:
    """The two multipliers farthest from 1, sorted by (real, imaginary) part."""
    mu = np.asarray(multipliers)
    rest = mu[np.argsort(np.abs(mu - 1.0))[2:]]
    return rest[np.lexsort((rest.imag, rest.real))]


# ---------------------------------------------------------------- modes by index

def test_double_pendulum_modes_by_index_match_the_hand_linearization():
    model = ElasticDoublePendulum()
    expected = pendulum_frequencies(model.params)   # 4.446568, 14.788781 rad/s
    modes = model.linear_modes()
    np.testing.assert_allclose(modes.frequencies, expected, rtol=1e-12)   # stiffness by FD
    assert modes.names == ('', '') and model.mode().index == 1
    assert model.linear_frequency(2) == model.linear_frequency('2') == modes.frequencies[1]
    # each mode's modal coordinate: the largest share |(M v)_i v_i| (0.699 against 0.301)
    assert model.mode(1).coordinate == 'q1' and model.mode(2).coordinate == 'q2'
    np.testing.assert_allclose(modes.shares.sum(axis=0), 1.0, rtol=1e-12)
    for bad in (0, 3, 'third', 1.5, True):
        with pytest.raises(ParameterError, match=r'no mode .*modes: 1, 2'):
            model.mode(bad)


def test_declared_names_never_share_a_mode():
    # The defect: both shapes are largest in q2 (k1 = 15, k2 = 5 N m/rad), so both modes were
    # named 'second', mode='second' gave the first mode and mode='first' a bare ValueError.
    pendulum = NamedPendulum()
    expected = pendulum_frequencies(pendulum.params)
    assert pendulum.linear_modes().names == ('first', 'second')
    assert pendulum.linear_frequency('second') == pytest.approx(expected[1], rel=1e-9)
    assert pendulum.linear_frequency('first') == pytest.approx(expected[0], rel=1e-9)
    emb = fit_embedding(pendulum, order=2, amplitude=0.05, mode='second')
    assert (emb.mode, emb.frequency) == ('second', pytest.approx(expected[1], rel=1e-9))
    # Kerschen in physical coordinates: both shapes tie in x1; the out-of-phase mode is reached
    kerschen = NamedKerschen()
    assert kerschen.linear_modes().names == ('in_phase', 'out_of_phase')
    assert kerschen.linear_frequency('out_of_phase') == pytest.approx(math.sqrt(3.0), rel=1e-12)
    out, = nnm_family(kerschen, [0.5], mode='out_of_phase', samples=9)
    # its modal coordinate is the declared x2: x1 turns on the other side
    assert out.q_turn[1] == 0.5 and out.q_turn[0] < 0.0
    assert out.period == pytest.approx(2 * math.pi / math.sqrt(3), rel=0.05)


def test_modal_coordinate_is_reported_and_settable():
    model = KerschenPeeters()
    # shares tie (0.5, 0.5) in both modes: the first coordinate by order
    assert model.mode(1).coordinate == model.mode(2).coordinate == 'x1'
    orbit, = nnm_family(model, [0.5], mode=1, modal_coordinate='x2', samples=9)
    assert orbit.modal == 1 and orbit.q_turn[1] == 0.5
    assert orbit.amplitude == orbit.q_turn[1] - model.equilibrium()[1]
    emb = fit_embedding(model, order=2, amplitude=0.2, mode=2, modal_coordinate='x2')
    assert (emb.mode, emb.modal, emb.coordinates) == (2, 1, ('x2', 'x1'))
    with pytest.raises(ParameterError, match="modal_coordinate must be one of.*'x3'"):
        model.mode(1, 'x3')


# ---------------------------------------------------------------- exact orbits

@pytest.mark.parametrize('amplitude', [1.0, -0.7])
def test_kerschen_in_phase_orbits_agree_with_a_poincare_section(amplitude):
    orbit, = nnm_family(KerschenPeeters(), [amplitude], mode=1, samples=9)
    x2, half, end = poincare_orbit(amplitude, orbit.q_turn[1] * (1 + 1e-6))
    assert orbit.q_turn[0] == amplitude
    # both solve to ~1e-13 in the turning point (Newton 1e-12 on DOP853 at rtol 1e-12 against
    # a secant on LSODA at rtol 1e-13): seen 1e-12 relative, periods 1.5e-13
    assert orbit.q_turn[1] == pytest.approx(x2, rel=1e-11, abs=1e-12)
    assert orbit.period == pytest.approx(2.0 * half, rel=1e-12)
    np.testing.assert_allclose(orbit.q_far, end[:2], rtol=1e-11, atol=1e-11)
    # the engine's monodromy composed by time reversal from RK4 over half a period against a
    # whole period of LSODA: seen 1e-9
    np.testing.assert_allclose(nontrivial(orbit.floquet),
                               nontrivial(kerschen_multipliers(amplitude, x2, 2.0 * half)),
                               atol=1e-8)


# Amplitudes of the in-phase orbits of energy 40.973 J and 40.978 J (the independent solver
# above, root of E(A) = V(A, x2(A))); between them, at 40.9748 J, a real pair of multipliers
# leaves the unit circle at +1 (0.99997 +- 0.0076i at 40.973 J; 1.0102 and 0.9899 at 40.978).
STABLE_AMPLITUDE = 2.6579649712589735
UNSTABLE_AMPLITUDE = 2.658036687620401


def test_kerschen_in_phase_mode_loses_stability_between_40_973_and_40_978_joules():
    stable, unstable = nnm_family(KerschenPeeters(), [STABLE_AMPLITUDE, UNSTABLE_AMPLITUDE],
                                  mode=1, samples=5)
    assert stable.energy == pytest.approx(40.973, abs=1e-6)
    assert unstable.energy == pytest.approx(40.978, abs=1e-6)
    assert stable.stable and not unstable.stable
    assert np.max(np.abs(nontrivial(unstable.floquet))) == pytest.approx(1.0102, abs=2e-4)


def test_continuation_reach_does_not_depend_on_units():
    # The same system in metres and in millimetres: 2 m = 2000 mm. With the old step cap
    # (0.05 of the coordinate, 400 steps) the millimetre family ended after 20 mm.
    metres, = nnm_family(KerschenPeeters(), [2.0], mode=1, samples=9)
    millimetres, = nnm_family(KerschenPeeters(KerschenParameters(unit=1e-3)), [2000.0], mode=1,
                              samples=9)
    np.testing.assert_allclose(millimetres.q_turn, 1e3 * metres.q_turn, rtol=1e-10)
    assert millimetres.period == pytest.approx(metres.period, rel=1e-10)
    assert millimetres.energy == pytest.approx(metres.energy, rel=1e-9)


# ---------------------------------------------------------------- controller settings

def test_energy_band_of_any_sign_absolute_or_from_the_equilibrium():
    model = ElasticDoublePendulum()
    rest = model.equilibrium_energy()       # -(m1 + m2) g l1 - m2 g l2 = -14.715 J
    assert rest == pytest.approx(-(2.0 * 0.5 + 0.5) * 9.81, rel=1e-12)
    emb = fit_embedding(model, order=2, amplitude=0.1)
    absolute = ControllerGains(energy_lower=rest + 0.5, energy_upper=rest + 1.0)
    relative = ControllerGains(energy_lower=0.5, energy_upper=1.0,
                               energy_reference='equilibrium')
    outputs = []
    for gains in (absolute, relative):
        controller = Controller(model, emb, gains)
        controller.step((0.05, -0.02), 0)
        outputs.append(controller.step((0.052, -0.021), 1_000_000))
    assert outputs[0].status is Status.OK and outputs[0].tau_E == 1.0   # E below the band
    assert outputs[0].command == outputs[1].command
    with pytest.raises(ParameterError, match="energy_reference must be one of.*'rest'"):
        ControllerGains(energy_reference='rest')


class LimitedPendulum(ElasticDoublePendulum):
    effort_limits = (4.0, 2.0)      # [N m]; k = (15, 5) N m/rad


def test_action_and_displacement_bounds_come_from_the_model_efforts():
    model = LimitedPendulum()
    emb = fit_embedding(model, order=2, amplitude=0.1)
    Controller(model, emb, ControllerGains(alpha=3.9, max_displacement=0.2, alpha_max=3.9))
    with pytest.raises(ParameterError, match=r"alpha = 4.5 N m needs 4.5 N m of joint "
                                             r"'shoulder', beyond its effort 4.0 N m"):
        Controller(model, emb, ControllerGains(alpha=4.5, max_displacement=0.2))
    # k1 = 15 N m/rad: 0.3 rad asks 4.5 N m of the shoulder
    with pytest.raises(ParameterError, match=r"max_displacement = 0.3 rad needs 4.5 N m of "
                                             r"joint 'shoulder'"):
        Controller(model, emb, ControllerGains(alpha=1.0, alpha_max=1.0, max_displacement=0.3))
    # the leg declares none: alpha beyond the old 10 N m cap is accepted
    assert ControllerGains(alpha=20.0).alpha == 20.0


# ---------------------------------------------------------------- plug-ins

@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """A model package outside the tree, registered by a dist-info's entry point."""
    (tmp_path / 'user_robots.py').write_text(textwrap.dedent('''
        from models_for_tests import KerschenPeeters

        class UserRobot(KerschenPeeters):
            name = 'user_robot'
        '''))
    info = tmp_path / 'user_robots-1.0.dist-info'
    info.mkdir()
    (info / 'METADATA').write_text('Metadata-Version: 2.1\nName: user-robots\nVersion: 1.0\n')
    (info / 'entry_points.txt').write_text('[softleg.models]\nuser_robot = user_robots:UserRobot\n'
                                           'broken = user_robots:Missing\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    yield model_class('user_robot')
    sys.modules.pop('user_robots', None)


def test_a_plugin_model_fits_saves_loads_and_is_controlled(plugin, tmp_path):
    assert {'leg', 'quadruped', 'user_robot'} <= set(available_models())
    model = build_model('user_robot', {'unit': 1.0, 'cubic': 0.5})
    assert type(model) is plugin
    emb = fit_embedding(model, order=4, amplitude=0.5, mode=2)
    loaded = Embedding.load(emb.save(tmp_path / 'user.yaml'))
    assert loaded == emb and loaded.fitted_for(model)
    controller = Controller(model, loaded, ControllerGains(energy_lower=0.1, energy_upper=0.2))
    controller.step((0.1, -0.1), 0)
    out = controller.step((0.1001, -0.1001), 1_000_000)
    assert out.status is Status.OK and all(map(math.isfinite, out.command))


def test_unknown_and_broken_models_are_named(plugin):
    with pytest.raises(ParameterError, match=r"model must be one of \[.*'user_robot'.*\], got "
                                             r"'nobody'"):
        model_class('nobody')
    with pytest.raises(ParameterError, match="cannot load the plug-in 'user_robots:Missing'"):
        model_class('broken')
    data = fit_embedding(KerschenPeeters(), order=2, amplitude=0.2).to_dict()
    with pytest.raises(EmbeddingError, match="model must be one of .*got 'kerschen'"):
        Embedding.from_dict(data)


def test_manifold_tool_reports_a_plugin_model_by_index(plugin, capsys):
    from softleg_control.tools.manifold_cli import main

    assert main(['--robot', 'user_robot', '--mode', '2', '--modal-coordinate', 'x2', '--order',
                 '2', '--amplitude', '0.3', '--amplitudes', '0.3', '-0.2', '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    assert data['coordinates'] == ['x1', 'x2'] and data['model'] == 'user_robot'
    assert (data['mode'], data['modal_coordinate']) == (2, 'x2')
    assert data['equilibrium']['energy'] == pytest.approx(0.0, abs=1e-12)
    # unit masses: omega = 1 and sqrt(3) rad/s, shapes (1, 1) / sqrt(2) and (-1, 1) / sqrt(2)
    slow, fast = data['linear_modes']
    assert (slow['frequency'], fast['frequency']) == (pytest.approx(1.0, rel=1e-12),
                                                      pytest.approx(math.sqrt(3.0), rel=1e-12))
    # each shape signed positive on its own modal coordinate (x1: the shares tie)
    assert fast['shape']['x1'] == pytest.approx(-fast['shape']['x2']) == pytest.approx(
        math.sqrt(0.5), rel=1e-9)
    plus, minus = data['normal_modes']
    for entry, amplitude in ((plus, 0.3), (minus, -0.2)):
        assert entry['amplitude'] == entry['turn']['x2'] - data['equilibrium']['coordinates'][
            'x2'] == amplitude
        assert entry['turn']['x1'] * amplitude < 0.0 and len(entry['floquet']) == 4
        # the far turning point is the mirror image (the system is odd: V(-q) = V(q))
        assert entry['far']['x2'] == pytest.approx(-amplitude, rel=1e-9)
