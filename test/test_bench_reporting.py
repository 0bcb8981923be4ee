"""``make bench``'s reporting: a failed bench in one line, the load beside every verdict."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

BENCH = Path(__file__).resolve().parents[1] / 'bench'

FAILING = """
import sys
import verdict


def main():
    print('measuring')
    raise RuntimeError('the simulator did not complete its 10 s run\\nlog line 1\\nlog line 2')


if __name__ == '__main__':
    sys.exit(verdict.run(main))
"""
MISSING = """
import sys
import verdict


def main():
    print(f'rate 5 steps/s  target >= 10  {verdict.verdict(False)}')
    return 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
"""
PASSING = """
import sys
import verdict


def main():
    print(f'rate 50 steps/s  target >= 10  {verdict.verdict(True)}')
    return 0


if __name__ == '__main__':
    sys.exit(verdict.run(main))
"""


def _module(name: str):
    """``bench/NAME.py`` imported (bench/ is not a package: its scripts run as files)."""
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location(name, BENCH / f'{name}.py')
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(BENCH))
    return module


@pytest.fixture
def fake_benches(tmp_path, monkeypatch):
    """A folder of three fake benches (failing, missing, passing) beside a copy of verdict.py."""
    shutil.copy(BENCH / 'verdict.py', tmp_path / 'verdict.py')
    for name, text in (('fail', FAILING), ('miss', MISSING), ('pass', PASSING)):
        (tmp_path / f'bench_{name}.py').write_text(text)
    monkeypatch.setenv('TMPDIR', str(tmp_path))
    return tmp_path


def test_a_failed_bench_is_one_line_and_status_2_a_missed_one_status_1(fake_benches, capfd,
                                                                       monkeypatch):
    run = _module('run')
    # The summary's load: 5.0 on 2 cores is busy, so the misses are put down to the load.
    monkeypatch.setattr(os, 'getloadavg', lambda: (5.0, 5.0, 5.0))
    monkeypatch.setattr(os, 'cpu_count', lambda: 2)
    assert run.main([], folder=fake_benches) == 2
    out, err = capfd.readouterr()
    log = Path(fake_benches) / 'softleg-bench_fail.log'
    assert err.splitlines() == [
        'bench_fail: failed: RuntimeError: the simulator did not complete its 10 s run '
        f'(full message in {log})']
    assert log.read_text() == ('the simulator did not complete its 10 s run\nlog line 1\n'
                               'log line 2\n')
    assert 'Traceback' not in out + err
    lines = out.splitlines()
    # Each fake's own verdict carries the load of the moment (the real one, in its process).
    assert any(line.startswith('rate 5 steps/s  target >= 10  MISSED') and 'load ' in line
               for line in lines)
    assert any(line.startswith('rate 50 steps/s  target >= 10  ok (load ') for line in lines)
    assert 'missed a target at load 5.0 (targets are for a quiet machine): bench_miss' in lines
    assert ('failed (nothing measured; the reason is above): bench_fail (status 2)'
            in lines)
    # Only misses: status 1, as before.
    assert run.main(['miss', 'pass'], folder=fake_benches) == 1
    assert run.main(['pass'], folder=fake_benches) == 0


@pytest.mark.parametrize('load, passed, word', [
    (0.5, True, 'ok (load 0.5)'),
    (5.0, True, 'ok (load 5.0)'),
    (1.5, False, 'MISSED (load 1.5)'),
    (2.5, False, 'MISSED at load 2.5 (targets are for a quiet machine)'),
])
def test_the_verdict_names_the_load_and_blames_it_above_the_core_count(monkeypatch, load,
                                                                       passed, word):
    verdict = _module('verdict')
    monkeypatch.setattr(os, 'getloadavg', lambda: (load, 0.0, 0.0))
    monkeypatch.setattr(os, 'cpu_count', lambda: 2)
    assert verdict.verdict(passed) == word
