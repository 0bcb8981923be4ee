"""Long tools say what they are doing on a terminal, warn of a poor fit, and keep stdout clean."""

from __future__ import annotations

import json
import os
import pty
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_analysis import write_synthetic_bag

from softleg_control.tools.manifold_cli import main as manifold_main

pytestmark = pytest.mark.unit

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'softleg.yaml'


def _run_on_a_terminal(*argv: str) -> tuple[int, str, str]:
    """Run ``python -m argv...`` with stderr on a pseudo-terminal, stdout on a pipe.

    Returns the exit status, stdout and what reached the terminal (its CR LF as LF).
    """
    master, slave = pty.openpty()
    try:
        child = subprocess.Popen([sys.executable, '-m', *argv], stdout=subprocess.PIPE,
                                 stderr=slave, text=True)
    finally:
        os.close(slave)
    stdout, _ = child.communicate(timeout=600)
    terminal = b''
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:     # EIO: the child closed its end and everything was read
            break
        if not chunk:
            break
        terminal += chunk
    os.close(master)
    return child.returncode, stdout, terminal.decode().replace('\r\n', '\n')


def test_manifold_announces_its_steps_on_a_terminal_and_stdout_stays_json():
    status, stdout, terminal = _run_on_a_terminal(
        'softleg_control.tools.manifold_cli', '--json', '--amplitudes', '0.3')
    assert status == 0, terminal
    assert json.loads(stdout)['mode'] == 1
    assert terminal.splitlines() == [
        'softleg-manifold: fitting the swing embedding of the leg (order 4) ...',
        'softleg-manifold: computing 1 exact normal modes ...']


def test_analyze_announces_its_steps_on_a_terminal_and_stdout_stays_json(tmp_path):
    write_synthetic_bag(tmp_path / 'run', duration=3.0)
    status, stdout, terminal = _run_on_a_terminal(
        'softleg_control.tools.analyze_cli', str(tmp_path / 'run'), '--json', '-')
    assert status == 0, terminal
    assert len(json.loads(stdout)) == 1
    assert terminal.splitlines() == ['softleg-analyze: reading and analysing 1 bag ...']


def test_the_readme_example_warns_of_its_poor_fit_and_the_default_fit_does_not(capsys,
                                                                               tmp_path):
    # README: `softleg-manifold --config my_leg.yaml --stiffness 30.0 --order 6 --amplitude
    # 0.6`, my_leg.yaml a copy of config/softleg.yaml. Its Galerkin residual (2.4) is 65 times
    # the default fit's; along the exact 0.1 rad orbit the embedding misses r by 1.5 mm where r
    # itself moves 1.1 mm (136 % > POOR_FIT 25 %), whereas the default fit's worst orbit is
    # off by 11 % of its excursion.
    config = tmp_path / 'my_leg.yaml'
    shutil.copy(CONFIG, config)
    status = manifold_main(['--config', str(config), '--stiffness', '30.0', '--order', '6',
                            '--amplitude', '0.6'])
    out, err = capsys.readouterr()
    assert status == 0 and 'exact swing normal modes' in out
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith('softleg-manifold: warning: poor fit (order 6, amplitude 0.6, '
                               'Galerkin residual 2.42): along the exact orbit of amplitude ')
    assert 'try a smaller --amplitude or the default order' in lines[0]
    assert manifold_main(['--config', str(config)]) == 0
    out, err = capsys.readouterr()
    assert err == '' and 'exact swing normal modes' in out
