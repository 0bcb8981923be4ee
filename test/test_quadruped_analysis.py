"""The quadruped's per-run figures in softleg-analyze and softleg-experiment (issue 10).

A short headless heave run on MuJoCo; its figures against the bag's ``/body/odometry`` and
``/feet/contacts`` read here by hand (rosbags' own deserializer, not ``load_body``), the
quadruped report's evaluation of it against them, and the metric functions against synthetic
motions whose values are known in closed form.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from test_analysis import write_synthetic_bag

from report.quadruped_report import evaluate
from softleg_control.bags.analysis import analyze_bag
from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.quadruped_metrics import analyze_quadruped
from softleg_control.bags.reading import load_body, load_run
from softleg_control.bags.runs import run_embedding, run_model
from softleg_control.bags.signals import manifold_deviation, mode_contamination
from softleg_control.models.quadruped import LEG_NAMES
from softleg_control.tools.analyze_cli import main as analyze_main
from softleg_sim.tools.experiment_cli import target_line

DURATION = 3.0
"""Seconds of the heave run (conftest's ``quadruped_heave``)."""


@pytest.fixture(scope='module')
def heave(quadruped_heave):
    """The experiment's output folder and its bag of a 3 s heave run at 0.01 m."""
    return quadruped_heave.parent, quadruped_heave


def by_hand(bag):
    """``t`` [s], ``z`` [m] of the odometry and every foot's ``force_z`` [N] and ``x`` [m]."""
    store = jazzy_typestore()
    t, z, force_z, foot_x = [], [], [], []
    with AnyReader([bag], default_typestore=store) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic == '/body/odometry':
                m = store.deserialize_cdr(raw, connection.msgtype)
                t.append(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)
                z.append(m.pose.pose.position.z)
            elif connection.topic == '/feet/contacts':
                m = store.deserialize_cdr(raw, connection.msgtype)
                values = dict(zip(m.name, m.position, strict=True))
                force_z.append([values[f'{leg}_force_z'] for leg in LEG_NAMES])
                foot_x.append([values[f'{leg}_x'] for leg in LEG_NAMES])
    t = np.array(t)
    return t - t[0], np.array(z), np.array(force_z), np.array(foot_x)


def test_heave_figures_against_the_odometry_by_hand(heave):
    _, bag = heave
    metrics = analyze_bag(bag)
    model = run_model(load_run(bag))
    t, z, force_z, foot_x = by_hand(bag)
    z_star = model.equilibrium()[1]
    assert z_star == pytest.approx(0.652716, abs=5e-7)        # the equilibrium
    u = z - z_star
    # Amplitude: the positive local maxima of z - z* in the last third (t >= 2 s), each one
    # of a half cycle that closes (u < 0 later), their median.
    k = np.flatnonzero((u[1:-1] > u[:-2]) & (u[1:-1] >= u[2:]) & (u[1:-1] > 0.0)) + 1
    k = k[(t[k] >= DURATION * 2 / 3) & np.array([np.any(u[i:] < 0.0) for i in k])]
    assert k.size == 2                                         # two periods of 0.4956 s
    assert metrics.amplitude == pytest.approx(float(np.median(u[k])), rel=0, abs=1e-12)
    assert metrics.amplitude == pytest.approx(0.01, rel=0.05)  # the target, within 5 %
    # Period: upward crossings of z* (linear interpolation) in the last third.
    up = np.flatnonzero((u[:-1] < 0.0) & (u[1:] >= 0.0))
    up = up[t[up] >= DURATION * 2 / 3]
    crossings = t[up] - u[up] * (t[up + 1] - t[up]) / (u[up + 1] - u[up])
    assert metrics.period == pytest.approx(float(np.median(np.diff(crossings))), abs=1e-9)
    # The exact normal mode at 0.01 m: 0.49563 s (REPORT.md; linear 2 pi / 12.667 = 0.49603 s);
    # the run's period within 0.2 % of it.
    assert metrics.exact_period == pytest.approx(0.49563, abs=1e-5)
    assert metrics.period == pytest.approx(metrics.exact_period, rel=2e-3)
    # Feet: the smallest force_z of any foot; the largest drift of a foot's x from its start.
    assert metrics.min_normal_force == float(force_z.min())
    assert 20.0 < metrics.min_normal_force < 29.43           # 12 kg g / 4 = 29.43 N at rest
    assert metrics.slip == float(np.max(np.abs(foot_x - foot_x[0])))
    assert 0.0 < metrics.slip < 1e-3
    # True energy above the equilibrium's: the linear heave mode's 1/2 omega^2 eta^2 at
    # eta = A / Phi_z (M-orthonormal shapes), A half the peak-to-peak z of the last third
    # (the orbit is lopsided: up 0.0098 m, down 0.0109 m), within 4 % (measured 2.9 %: the
    # amplitude still grows over the last second, so its largest swing overstates the mean).
    modes = model.linear_modes()
    j = modes.names.index('heave')
    steady = t >= DURATION * 2 / 3
    eta = 0.5 * (u[steady].max() - u[steady].min()) / modes.shapes[1, j]
    oscillation = metrics.true_energy_mean - model.equilibrium_energy()
    assert oscillation == pytest.approx(0.5 * (modes.frequencies[j] * eta) ** 2, rel=0.04)
    assert metrics.model_energy_mean == pytest.approx(metrics.true_energy_mean, abs=2e-3)
    # Distance to the manifold and contamination: small for the heave mode (REPORT.md: x
    # 0.051 mm, psi 0.008 mrad over the hold).
    assert set(metrics.deviations) == {'x', 'psi'}
    assert 0.0 < metrics.deviations['x'] < 1e-4 and 0.0 < metrics.deviations['psi'] < 1e-4
    assert set(metrics.contamination) == {'sway', 'pitch'}
    assert all(0.0 <= share < 1e-4 for share in metrics.contamination.values())


def test_contamination_of_superposed_linear_modes(heave):
    # Two linear modes of amplitudes a, b: each holds 1/2 omega^2 amplitude^2 at every instant,
    # so the shares are exact whatever the samples.
    model = run_model(load_run(heave[1]))
    modes = model.linear_modes()
    q0 = model.equilibrium()
    t = np.linspace(0.0, 1.3, 701)
    names = list(modes.names)
    i, j = names.index('heave'), names.index('pitch')
    a, b = 0.02, 0.005
    w_i, w_j = modes.frequencies[i], modes.frequencies[j]
    q = q0[:, None] + np.outer(modes.shapes[:, i], a * np.cos(w_i * t)) \
        + np.outer(modes.shapes[:, j], b * np.sin(w_j * t))
    q_dot = np.outer(modes.shapes[:, i], -a * w_i * np.sin(w_i * t)) \
        + np.outer(modes.shapes[:, j], b * w_j * np.cos(w_j * t))
    e_i, e_j = 0.5 * (w_i * a) ** 2, 0.5 * (w_j * b) ** 2
    shares = mode_contamination(model, q, q_dot)
    assert shares['heave'] == pytest.approx(e_i / (e_i + e_j), abs=1e-12)
    assert shares['pitch'] == pytest.approx(e_j / (e_i + e_j), abs=1e-12)
    assert shares['sway'] == pytest.approx(0.0, abs=1e-12)
    pure = mode_contamination(model, q0[:, None] + np.outer(modes.shapes[:, i], [a, -a]),
                              np.zeros((3, 2)))
    assert pure['heave'] == pytest.approx(1.0, abs=1e-12)
    assert math.isnan(mode_contamination(model, q0[:, None], np.zeros((3, 1)))['heave'])


def test_manifold_deviation_is_the_offset_from_the_embedding(heave):
    run = load_run(heave[1])
    model, embedding = run_model(run), run_embedding(run)
    z = model.equilibrium()[1] + 0.01 * np.cos(np.linspace(0.0, 6.0, 50))
    z_dot = 0.1 * np.sin(np.linspace(0.0, 6.0, 50))
    X, X_dot = embedding.reference(z, z_dot)
    q = np.array(X, dtype=float)
    q[0] += 3e-4 * np.sin(np.linspace(0.0, 6.0, 50))        # x off by at most 3e-4 m * 0.9995
    deviations = manifold_deviation(model, embedding, q, np.array(X_dot, dtype=float), 1)
    assert deviations['x'] == pytest.approx(float(np.max(np.abs(q[0] - X[0]))), abs=1e-15)
    assert deviations['x'] == pytest.approx(3e-4, rel=1e-3)
    assert deviations['psi'] == pytest.approx(0.0, abs=1e-15)
    empty = manifold_deviation(model, embedding, q[:, :0], q[:, :0], 1)
    assert all(math.isnan(value) for value in empty.values())


def test_cli_tables_and_json(heave, tmp_path, capsys):
    out, bag = heave
    metrics = analyze_bag(bag)
    assert analyze_main([str(bag), '--json', str(tmp_path / 'm.json')]) == 0
    header, row = capsys.readouterr().out.splitlines()[:2]
    columns = ['run', 'amp', 'period [s]', 'exact [s]', 'E(X) mean [J]', 'E(X) min [J]',
               'E(X) max [J]', 'E true [J]', 'off manifold (max)', 'other modes [%]',
               'min F_n [N]', 'slip [mm]']
    starts = [header.index(name) for name in columns]
    assert starts == sorted(starts) and 'alpha' not in header and '[rad]' not in header
    assert row.split()[:5] == ['heave', 'z', '0.01', 'm', f'{metrics.amplitude:.5f}']
    assert f'x {1e3 * metrics.deviations["x"]:.3f} mm' in row
    assert f'psi {1e3 * metrics.deviations["psi"]:.3f} mrad' in row
    assert row.split()[-2:] == [f'{metrics.min_normal_force:.2f}', f'{1e3 * metrics.slip:.3f}']
    (item,) = json.loads((tmp_path / 'm.json').read_text())
    assert item == dict(json.loads(json.dumps(metrics.to_dict())), robot='quadruped')
    assert item['unit'] == 'm' and item['units'] == {'x': 'm', 'z': 'm', 'psi': 'rad'}
    # The experiment's summary holds the same figures, its table the same row.
    (run,) = json.loads((out / 'summary.json').read_text())['runs']
    assert {key: run[key] for key in item} == item and run['status'] == 'complete'


def test_a_leg_and_a_quadruped_bag_get_a_table_each(heave, tmp_path, capsys):
    write_synthetic_bag(tmp_path / 'swing', duration=6.0)
    assert analyze_main([str(tmp_path / 'swing'), str(heave[1]), '--json', '-']) == 0
    leg, quadruped = json.loads(capsys.readouterr().out)
    assert 'alpha' in leg and 'robot' not in leg and quadruped['robot'] == 'quadruped'
    assert analyze_main([str(tmp_path / 'swing'), str(heave[1])]) == 0
    leg_table, quadruped_table = capsys.readouterr().out.split('\n\n')
    assert 'amp [rad]' in leg_table.splitlines()[0] and 'swing' in leg_table
    assert 'slip [mm]' in quadruped_table.splitlines()[0] and 'heave z' in quadruped_table


def test_a_run_without_a_target(heave):
    # A controller on the energy band (amplitude_target 0): no exact period, the run measured.
    run = load_run(heave[1])
    controller = dict(run.parameters['controller'], amplitude_target=0.0)
    banded = analyze_quadruped(replace(run, parameters=dict(run.parameters,
                                                            controller=controller)),
                               load_body(heave[1]))
    assert banded.label == 'heave energy band' and math.isnan(banded.exact_period)
    assert banded.amplitude == analyze_bag(heave[1]).amplitude      # measured all the same
    assert 'no target' in target_line(banded)


def test_the_reports_evaluate_uses_the_analysis_figures(heave):
    # The report's figures of a run come from softleg_control.bags.analysis, as softleg-analyze's
    # do: the same feet and exact-period values; the 3 s heave run is the report's 35 s one up to
    # 3 s (same start at rest, deterministic), so it reaches the band at the report's 2.22 s.
    _, bag = heave
    assert bag.parts[-2:] == ('heave', 'heave_0.01')   # run_mode's layout
    result, _ = evaluate(bag)
    metrics = analyze_bag(bag)
    assert result.exact_period == metrics.exact_period
    assert (result.min_normal_force, result.slip, result.friction_ratio) == (
        metrics.min_normal_force, metrics.slip, metrics.friction_ratio)
    assert result.reached_at == pytest.approx(2.22, abs=5e-3)
    assert not result.held                 # 3 s cannot hold for 20 s
    assert set(result.deviations) == set(metrics.deviations) == {'x', 'psi'}
