"""The quadruped's Eigenmanifolds from the model-generic engine (docs/MODEL.md section 9).

Each mode's Galerkin embedding (orders 2, 4, 6) against its exact normal modes, the Floquet
multipliers, the default run's length against the sway period, saved files, and
``softleg-manifold --robot quadruped --json``.
"""

import json
from dataclasses import asdict

import numpy as np
import pytest

from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.manifold.normal_modes import embedding_error, nnm_family
from softleg_control.models import MODELS
from softleg_control.models.leg import LegParameters
from softleg_control.models.quadruped import QuadrupedModel, QuadrupedParameters
from softleg_control.tools.manifold_cli import main

# Per mode: the fit domain, the closed-loop target amplitude of the issue (sway 0.05 m, heave
# 0.01 m, pitch 0.02 rad), and a bound on the order-4 embedding's largest error along the exact
# orbits of +-target (measured: sway 5.2e-5 m, heave 3e-16 m, pitch 2.6e-6 m).
MODES = {'sway': (0.1, 0.05, 1e-4), 'heave': (0.02, 0.01, 1e-12), 'pitch': (0.04, 0.02, 5e-6)}


pytestmark = pytest.mark.robot('quadruped')


@pytest.fixture(scope='module')
def orbits(model):
    """``{mode: [orbit of +A, orbit of -A]}`` at the experiment's targets; sway's +A alone.

    ``A`` the model's ``runs.amplitudes`` (sway 0.05 m, heave 0.01 m, pitch 0.02 rad). Sway's
    orbits take about 13 CPU s each: its -A, the mirror image, is the slow test's
    (:func:`test_sways_orbit_of_minus_a_is_the_mirror_image_of_plus_a`); pitch's mirror here.
    """
    assert model.runs.amplitudes == {mode: target for mode, (_, target, _) in MODES.items()}
    return {mode: nnm_family(model, [target] if mode == 'sway' else [target, -target],
                             mode=mode)
            for mode, target in model.runs.amplitudes.items()}


def test_registered_under_its_name(model):
    assert isinstance(model, QuadrupedModel)
    assert MODELS['quadruped'].Parameters is QuadrupedParameters


def test_nested_leg_parameters_are_converted():
    # asdict() nests the leg: the saved-embedding form must build the same parameters.
    params = QuadrupedParameters(leg=LegParameters(stiffness=30.0), body_mass=10.0)
    assert QuadrupedParameters(**asdict(params)) == params


@pytest.mark.parametrize('mode', list(MODES))
def test_embedding_converges_to_the_exact_normal_modes(model, orbits, mode):
    fit, target, bound = MODES[mode]
    errors = {order: max(d.x_error for d in embedding_error(
        fit_embedding(model, order=order, amplitude=fit, mode=mode), orbits[mode]))
        for order in (2, 4, 6)}
    assert errors[4] < bound
    if mode == 'heave':
        # z alone: the leg's radial mode, x = psi = 0 by the mirror symmetry at every order.
        assert errors[2] < 1e-12 and errors[6] < 1e-12
    else:
        # Each order at least 10x better than the previous one (measured 19-150x: sway
        # 2.0e-3, 5.2e-5, 2.7e-6 m; pitch 3.9e-4, 2.6e-6, 1.8e-8 m).
        assert errors[6] < errors[4] / 10.0 < errors[2] / 100.0


@pytest.mark.parametrize('mode', list(MODES))
def test_orbits_are_the_named_mode_and_linearly_stable(model, orbits, mode):
    m = model.modal_index(mode)
    omega = model.linear_frequency(mode)
    for orbit in orbits[mode]:
        assert orbit.modal == m
        assert orbit.q_turn[m] == pytest.approx(model.equilibrium()[m] + orbit.amplitude,
                                                abs=1e-12)
        # Small amplitudes: the period within 5 % of the linear one (sway softens most, 3 %).
        assert orbit.period == pytest.approx(2 * np.pi / omega, rel=0.05)
        assert orbit.floquet.shape == (6,)
        assert orbit.stable
        assert np.max(np.abs(orbit.floquet)) < 1.0 + 1e-3
    if mode == 'pitch':
        _mirrored(*orbits[mode])


def _mirrored(plus, minus):
    # The mirror (x, z, psi) -> (-x, z, -psi) maps the orbit of +A onto that of -A.
    assert minus.period == pytest.approx(plus.period, rel=1e-8)
    assert minus.q_turn == pytest.approx(plus.q_turn * [-1, 1, -1], abs=1e-9)


@pytest.mark.slow
def test_sways_orbit_of_minus_a_is_the_mirror_image_of_plus_a(model, orbits):
    # pitch's pair in make test above; the embedding's error along sway's -A as along its +A
    (minus,) = nnm_family(model, [-MODES['sway'][1]], mode='sway')
    _mirrored(orbits['sway'][0], minus)
    embedding = fit_embedding(model, order=4, amplitude=MODES['sway'][0], mode='sway')
    assert max(d.x_error for d in embedding_error(embedding, [minus])) < MODES['sway'][2]


def test_linear_mode_shapes_in_the_orbits(orbits):
    # Section 9: psi / x = -0.8235 rad/m in the sway mode, x / psi = +0.0275 m/rad in pitch.
    sway = orbits['sway'][0]
    assert sway.psi_turn / sway.x_turn == pytest.approx(-0.8235, rel=0.02)
    pitch = orbits['pitch'][0]
    assert pitch.x_turn / pitch.psi_turn == pytest.approx(0.0275, rel=0.02)


def test_the_default_run_holds_its_sway_period_in_the_steady_state(orbits):
    # issue 24 item 9: the default run is long enough for the analysis' period of sway
    import argparse

    from softleg_control.bags.signals import STEADY_FRACTION, upward_period
    from softleg_sim.experiment.runs import build_specs

    args = argparse.Namespace(config='softleg.yaml', duration=None, realtime=False,
                              profile=None, seed=None, set=[], alpha=None, backend='headless',
                              robot='quadruped', mode='sway', amplitude=None)
    (spec,) = build_specs(args)
    assert spec.duration == QuadrupedModel.runs.duration
    (plus,) = orbits['sway']   # the default model's normal mode of the default 0.05 m
    assert plus.amplitude == spec.controller['amplitude_target'] == 0.05
    period = plus.period
    # the period needs two upward crossings in the steady state (the last third): 15 s gave
    # 5 s, under two sway periods (3.67 s), a NaN for some phases; the default gives three
    for duration, defined in ((15.0, False), (spec.duration, True)):
        t = np.arange(0.0, duration, 1e-3)
        steady = t >= duration * (1.0 - STEADY_FRACTION)
        phases = np.linspace(0.0, 2 * np.pi, 13)
        periods = [upward_period(t[steady], np.sin(2 * np.pi * t[steady] / period + phase),
                                 0.05) for phase in phases]
        assert all(np.isfinite(periods)) == defined, (duration, periods)
    assert np.allclose(periods, period, rtol=1e-3)


def test_embedding_round_trips_through_a_file(model, tmp_path):
    embedding = fit_embedding(model, order=4, amplitude=0.04, mode='pitch')
    assert Embedding.load(embedding.save(tmp_path / 'pitch.yaml')) == embedding
    assert Embedding.load(embedding.save(tmp_path / 'pitch.json')).fitted_for(model)


def test_cli_json_has_the_fixed_keys(capsys):
    assert main(['--robot', 'quadruped', '--mode', 'heave', '--amplitudes', '0.01',
                 '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    # heave is the second mode in ascending frequency, its modal coordinate z
    assert data['model'] == 'quadruped' and (data['mode'], data['modal_coordinate']) == (2, 'z')
    assert data['coordinates'] == ['x', 'z', 'psi']
    eq = data['equilibrium']['coordinates']
    assert eq['z'] == pytest.approx(0.652716, abs=5e-7)
    assert data['equilibrium']['energy'] == pytest.approx(79.0537, abs=5e-5)
    assert eq['x'] == pytest.approx(0.0, abs=1e-12) and eq['psi'] == pytest.approx(0.0, abs=1e-12)
    modes = data['linear_modes']
    assert [m['name'] for m in modes] == ['sway', 'heave', 'pitch']
    assert [m['frequency'] for m in modes] == pytest.approx([1.7500, 12.667, 30.891], abs=5e-4)
    (orbit,) = data['normal_modes']
    assert orbit['turn']['z'] == pytest.approx(eq['z'] + 0.01, abs=1e-12)
    assert orbit['amplitude'] == 0.01
    assert len(orbit['floquet']) == 6 and orbit['stable'] is True
    assert Embedding.from_dict(data['embedding']).mode == 'heave'
