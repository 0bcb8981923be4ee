"""``softleg-manifold``: report, JSON, files, overrides and errors, in process and as a script."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.tools.manifold_cli import main

SCRIPT = Path(sys.executable).with_name('softleg-manifold')


def _run(capsys, *args):
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def test_report_shows_the_leg_the_embedding_and_the_mode_table(capsys):
    status, out, err = _run(capsys, '--amplitudes', '0.1', '0.3')
    assert status == 0 and err == ''
    # docs/MODEL.md section 3: r* = 0.65272 m, swing 4.9082 rad/s (1.2801 s);
    # mode of 0.3 rad: 21.155 J, 1.2919 s.
    assert 'theta* = 0.0000000 rad, r* = 0.652716 m' in out
    assert 'swing 4.90822 rad/s (period 1.28013 s)' in out
    assert 'swing embedding: order 4' in out and '<= 0.5^2' in out
    assert 'u^2 theta_dot^2' in out and 'u^3 theta_dot' in out
    rows = [line.split() for line in out.splitlines() if line.startswith('     0.')]
    # amplitude, theta_turn, r_turn, theta_far, energy, period: the symmetric leg's far
    # turning point is the mirror image.
    assert [row[:2] + row[3:6] for row in rows] == [
        ['0.1000', '0.10000', '-0.10000', '19.9175', '1.28180'],
        ['0.3000', '0.30000', '-0.30000', '21.1549', '1.29189']]
    # The error columns are mm and mm/s: below 1 mm for the 4th-order fit; stable modes.
    assert all(float(row[6]) < 1.0 and row[8] == 'yes' for row in rows)


def test_json_is_the_same_report_machine_readable(capsys):
    status, out, _ = _run(capsys, '--json', '--order', '2', '--amplitude', '0.4',
                          '--amplitudes', '0.3')
    assert status == 0
    data = json.loads(out)
    # the fixed interface (issue 19), the same for every robot
    assert set(data) >= {'coordinates', 'equilibrium', 'linear_modes', 'mode',
                         'modal_coordinate', 'normal_modes'}
    assert data['coordinates'] == ['theta', 'r'] and data['model'] == 'leg'
    assert data['parameters'] == LegParameters().__dict__
    assert (data['mode'], data['modal_coordinate']) == (1, 'theta')
    assert data['equilibrium']['coordinates']['theta'] == 0.0
    assert data['equilibrium']['energy'] == pytest.approx(19.7634, abs=5e-5)
    swing, radial = data['linear_modes']
    assert (swing['name'], radial['name']) == ('swing', 'radial')
    assert swing['frequency'] == pytest.approx(4.9082, abs=5e-5)
    assert radial['frequency'] == pytest.approx(12.667, abs=5e-4)
    # M-orthonormal: m r*^2 v_theta^2 = 1, the radial entry 0 (massless links decouple)
    assert swing['shape']['theta'] == pytest.approx(1 / (3.0 ** 0.5 * 0.652716), rel=1e-5)
    assert swing['shape']['r'] == 0.0
    (mode,) = data['normal_modes']
    assert set(mode) >= {'amplitude', 'turn', 'far', 'period', 'energy', 'floquet'}
    assert mode['amplitude'] == mode['turn']['theta'] - data['equilibrium']['coordinates'][
        'theta'] == 0.3
    assert mode['far']['theta'] == pytest.approx(-0.3, abs=1e-12)
    # docs/MODEL.md section 3: 21.15495 J, 1.291888 s.
    assert mode['energy'] == pytest.approx(21.15495, abs=5e-5)
    assert mode['period'] == pytest.approx(1.291888, abs=5e-7)
    emb = Embedding.from_dict(data['embedding'])
    assert emb == fit_embedding(LegModel(), order=2, amplitude=0.4)
    assert mode['x_error'] > 0.0 and mode['x_dot_error'] > 0.0
    # Four Floquet multipliers as [re, im]: the trivial pair near 1, the others on the circle.
    assert len(mode['floquet']) == 4 and mode['stable'] is True
    assert all(abs(complex(*mu) - 1.0) < 1e-4 for mu in mode['floquet'][:2])
    assert all(abs(abs(complex(*mu)) - 1.0) < 1e-6 for mu in mode['floquet'][2:])


def test_link_masses_and_signed_amplitudes(capsys):
    # docs/MODEL.md section 8: the modes through theta = +-0.3 rad, i.e. amplitudes
    # +-0.3 - theta* from the leaning equilibrium theta* = 0.0064179 rad.
    status, out, _ = _run(capsys, '--json', '--link-mass', '0.15', '--link-inertia', '0.0015',
                          '--amplitudes', '0.2935821503', '-0.3064178497')
    assert status == 0
    data = json.loads(out)
    assert data['parameters'] == LegParameters(link_mass=0.15, link_inertia=0.0015).__dict__
    theta_star = data['equilibrium']['coordinates']['theta']
    assert theta_star == pytest.approx(0.0064179, abs=1e-7)
    plus, minus = data['normal_modes']
    assert plus['amplitude'] == 0.2935821503 and minus['amplitude'] == -0.3064178497
    assert plus['turn']['theta'] == pytest.approx(0.3, abs=1e-9)
    assert minus['turn']['theta'] == pytest.approx(-0.3, abs=1e-9)
    for mode in (plus, minus):   # amplitude = turn[modal] - equilibrium[modal], signed
        assert mode['amplitude'] == pytest.approx(mode['turn']['theta'] - theta_star, abs=1e-15)
    for mode, (r_turn, period, energy, far) in ((plus, (0.647624, 1.32758, 22.0207, -0.28800)),
                                                (minus, (0.651225, 1.32837, 22.1292, 0.31198))):
        assert mode['turn']['r'] == pytest.approx(r_turn, abs=5e-7)
        assert mode['period'] == pytest.approx(period, abs=5e-6)
        assert mode['energy'] == pytest.approx(energy, abs=5e-5)
        assert mode['far']['theta'] == pytest.approx(far, abs=5e-6)


def test_radial_mode(capsys):
    # The massless leg's radial mode: theta stays 0, the period tends to 2 pi / 12.667 rad/s.
    status, out, _ = _run(capsys, '--json', '--mode', 'radial', '--amplitude', '0.01',
                          '--amplitudes', '0.001', '--order', '2')
    assert status == 0
    data = json.loads(out)
    (mode,) = data['normal_modes']
    assert (data['mode'], data['modal_coordinate']) == (2, 'r')
    assert mode['turn']['theta'] == pytest.approx(0.0, abs=1e-12)
    assert mode['period'] == pytest.approx(0.49601, abs=5e-5)


def test_config_file_and_flags_set_the_leg(capsys, tmp_path):
    config = tmp_path / 'leg.yaml'
    config.write_text('/**:\n  ros__parameters:\n    leg:\n      mass: 2.5\n'
                      '      stiffness: 20.0\n'
                      'softleg_controller:\n  ros__parameters:\n    leg:\n      gravity: 9.8\n')
    status, out, _ = _run(capsys, '--json', '--config', str(config), '--stiffness', '30.0',
                          '--amplitudes', '0.2')
    assert status == 0
    data = json.loads(out)
    # mass from /**, gravity from the controller's section, stiffness from the flag.
    expected = LegParameters(mass=2.5, stiffness=30.0, gravity=9.8)
    assert data['parameters'] == expected.__dict__
    assert data['config'] == str(config)
    assert data['equilibrium']['coordinates']['r'] == LegModel(expected).equilibrium_radius()


def test_save_and_plot_write_their_files(capsys, tmp_path):
    saved = tmp_path / 'out' / 'embedding.json'
    figure = tmp_path / 'figs' / 'manifold.png'
    status, out, _ = _run(capsys, '--amplitudes', '0.2', '0.4', '--save', str(saved),
                          '--plot', str(figure))
    assert status == 0
    assert f'embedding written to {saved}' in out and f'plot written to {figure}' in out
    assert Embedding.load(saved) == fit_embedding(LegModel(), order=4, amplitude=0.5)
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert figure.stat().st_size > 20_000


@pytest.mark.parametrize('args, message', [
    (['--order', '3'], 'order must be an even integer >= 2, got 3'),
    (['--mass', '-1.0'], 'leg.mass must be > 0'),
    (['--amplitude', 'nan'], 'amplitude must be finite'),
    (['--amplitudes', '0.9'], 'the swing mode: no normal mode of amplitude 0.9 rad'),
    (['--mode', '3'], "no mode 3: a mode is an index 1 .. 2 in ascending linear frequency or "
                      "a declared name; modes: 1 (swing), 2 (radial)"),
    (['--modal-coordinate', 'r'], "modal_coordinate 'r' does not move in mode 1"),
    (['--robot', 'hexapod'], "model must be one of ['description', 'leg', 'quadruped'"),
    (['--amplitudes', '0.0'], 'amplitude must be finite and nonzero, got 0.0'),
    (['--link-mass', '-0.1'], 'leg.link_mass must be >= 0'),
    (['--config', '/nonexistent/leg.yaml'], "config file '/nonexistent/leg.yaml' does not exist"),
    (['--amplitudes', '0.1', '--save', 'embedding.txt'], 'suffix must be'),
])
def test_bad_input_is_a_message_and_status_1(capsys, args, message):
    status, out, err = _run(capsys, *args)
    assert status == 1 and out == ''
    assert err.startswith('softleg-manifold: error: ') and message in err


def test_malformed_flag_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--order', 'four'])
    assert exit_info.value.code == 2
    assert "invalid int value: 'four'" in capsys.readouterr().err


def test_console_script(tmp_path):
    ok = subprocess.run([str(SCRIPT), '--json', '--amplitudes', '0.3'], capture_output=True,
                        text=True, timeout=120, check=False)
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)['normal_modes'][0]['period'] == pytest.approx(1.2919, abs=5e-5)
    bad = subprocess.run([str(SCRIPT), '--stiffness', '0.0'], capture_output=True, text=True,
                         timeout=120, check=False)
    assert bad.returncode == 1
    assert 'leg.stiffness must be > 0' in bad.stderr and 'Traceback' not in bad.stderr
