"""No run destroys another's data; a full disk is one line; what reached the disk is kept.

Each scenario of issue 22 is reproduced as it happens: a bag directory made by another process
under the run's name, ``--overwrite`` over a folder holding someone's files, a sweep failing
over an earlier sweep's summary, a run killed with SIGKILL (its parameters must survive
``--recover``), a disk that fills up (``RLIMIT_FSIZE`` in a subprocess, SIGXFSZ ignored: every
write past the limit fails with EFBIG as on a full disk, no root needed).
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from softleg_control.bags.reading import load_run
from softleg_control.bags.recording import BagWriter, recover, remove_bag
from softleg_control.errors import OutputError, RecordingError
from softleg_control.tools.output import write_text
from softleg_sim.experiment.headless import run_headless
from softleg_sim.experiment.runs import build_specs
from softleg_sim.tools import experiment_cli
from softleg_sim.tools.experiment_cli import _parser, main

ROOT = Path(__file__).resolve().parent.parent


def spec(*args):
    (only,) = build_specs(_parser().parse_args(['--backend', 'headless', '--alpha', '0.5',
                                                *args]))
    return only


def someone_elses_bag(path: Path) -> dict[str, bytes]:
    """A bag another process wrote at ``path``: its files' bytes."""
    with BagWriter(path) as bag:
        bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock').write_at(b'\0\1\0\0' + bytes(8), 1)
    return {p.name: p.read_bytes() for p in path.iterdir()}


def files(path: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in path.iterdir()}


# ----------------------------------------------------------------- no run touches another's


def test_a_run_refuses_a_bag_another_process_made_and_leaves_it(tmp_path):
    # The race of two runs into one --out: the other process made alpha_0.5 after this one's
    # check. The run must refuse at its os.mkdir and remove nothing (it used to rmtree it).
    path = tmp_path / 'alpha_0.5'
    before = someone_elses_bag(path)
    with pytest.raises(RecordingError, match='exists already'):
        run_headless(spec('--duration', '0.05'), path)
    assert files(path) == before


def test_overwrite_replaces_only_a_bag_and_refuses_a_folder_with_other_files(tmp_path, capsys):
    args = ['--backend', 'headless', '--alpha', '0.5', '--duration', '0.05', '--no-figures',
            '--out', str(tmp_path)]
    assert main(args) == 0
    notes = tmp_path / 'alpha_0.5' / 'notes.txt'
    notes.write_text('mine')
    kept = files(tmp_path / 'alpha_0.5')
    capsys.readouterr()
    assert main(args + ['--overwrite']) == 2
    err = capsys.readouterr().err
    assert 'not bags, left alone' in err and err.count('\n') == 1
    assert files(tmp_path / 'alpha_0.5') == kept
    notes.unlink()
    assert main(args + ['--overwrite']) == 0   # a bag of its own files only: replaced
    assert load_run(tmp_path / 'alpha_0.5').t_ns.size == 51
    with pytest.raises(RecordingError, match='not a bag'):
        remove_bag(tmp_path)   # the sweep's folder holds summary.json: never removed as a bag
    assert (tmp_path / 'summary.json').exists()


def test_a_failing_sweep_keeps_the_earlier_summary_and_figures(tmp_path, monkeypatch, capsys):
    args = ['--backend', 'headless', '--alpha', '0.5', '--duration', '0.05', '--out',
            str(tmp_path)]
    assert main(args) == 0
    summary = (tmp_path / 'summary.json').read_bytes()
    figures = files(tmp_path / 'figures')
    assert 'energy.png' in figures

    def failing(*args, **kwargs):
        raise RecordingError('the disk went away')

    monkeypatch.setattr(experiment_cli, 'run_headless', failing)
    assert main(['--backend', 'headless', '--alpha', '0.7', '--duration', '0.05', '--out',
                 str(tmp_path)]) == 1
    assert 'the disk went away' in capsys.readouterr().err
    assert (tmp_path / 'summary.json').read_bytes() == summary
    assert files(tmp_path / 'figures') == figures
    assert not [p for p in tmp_path.rglob('.*tmp*')]   # no temporary file left


def test_an_atomic_write_that_fails_leaves_the_earlier_file_and_no_other(tmp_path, monkeypatch):
    path = write_text(tmp_path / 'summary.json', '{"old": 1}\n')

    def full(self, data, *args, **kwargs):   # half the bytes reach the disk, then ENOSPC
        with open(self, 'w') as stream:
            stream.write(data[:len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, 'write_text', full)
    with pytest.raises(OutputError) as err:
        write_text(path, '{"new": 2}\n')
    line = str(err.value)
    assert str(path) in line and 'No space left on device' in line and 'free' in line
    assert '\n' not in line
    assert path.read_text() == '{"old": 1}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['summary.json']


# ----------------------------------------------------------------- a killed run keeps its data


def _experiment(args, limit: int | None = None, **kwargs) -> subprocess.Popen:
    """``softleg-experiment ARGS`` in a subprocess, its file size limited to ``limit`` bytes."""
    prelude = ''
    if limit is not None:
        prelude = (f'import resource, signal; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); '
                   f'resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit})); ')
    code = prelude + ('import sys; from softleg_sim.tools.experiment_cli import main; '
                      f'sys.exit(main({list(args)!r}))')
    return subprocess.Popen([sys.executable, '-c', code], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def test_a_killed_run_keeps_its_parameters_through_recover(tmp_path):
    # SIGKILL in the middle of an endless headless run (--duration 0): no metadata.yaml; the
    # parameters were written at the start of the MCAP file, so the recovered bag has them.
    out = tmp_path / 'out'
    run = _experiment(['--backend', 'headless', '--alpha', '0.7', '--duration', '0', '--out',
                       str(out), '--set', 'simulator.initial.theta=0.12'])
    mcap = out / 'alpha_0.7' / 'alpha_0.7.mcap'
    deadline = time.monotonic() + 300
    while not (mcap.exists() and mcap.stat().st_size > 3_000_000):   # three chunks on disk
        assert run.poll() is None, run.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.2)
    run.send_signal(signal.SIGKILL)
    run.communicate()
    assert not (out / 'alpha_0.7' / 'metadata.yaml').exists()
    counts = recover(out / 'alpha_0.7', tmp_path / 'recovered')
    assert counts['/joint_states'] > 1000
    parameters = load_run(tmp_path / 'recovered').parameters
    assert parameters['run']['alpha'] == 0.7
    assert parameters['controller']['alpha'] == 0.7
    assert parameters['simulator']['initial.theta'] == 0.12


@pytest.mark.ros
def test_a_recorder_killed_before_its_first_flush_leaves_a_bag_with_its_parameters(tmp_path):
    # SIGKILL as soon as the recorder says it records, its flush timer an hour away, nothing
    # publishing: the file holds the header, the run's parameters and the topics (it was a
    # 0-byte .mcap), and --recover makes a valid bag of it: every topic, no message, the
    # parameters in its metadata.yaml.
    import yaml
    from ros_helpers import domain_id
    from rosbags.highlevel import AnyReader

    from softleg_control.bags.recording import DEFAULT_TOPICS
    from softleg_control.topics import SOURCES

    bag, params = tmp_path / 'killed', tmp_path / 'recorder.yaml'
    params.write_text(yaml.safe_dump({'softleg_recorder': {'ros__parameters': {
        'output': str(bag), 'flush_period': 3600.0,
        'custom_data': ['softleg.run={"alpha": 0.7}']}}}))
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'softleg_control.ros.recorder_node', '--ros-args',
         '--params-file', str(params)], cwd=ROOT, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env=dict(os.environ, ROS_DOMAIN_ID=domain_id(7)))
    try:
        lines = []
        while not any('recording 5 topics' in line for line in lines):
            lines.append(recorder.stdout.readline())
            assert lines[-1] or recorder.poll() is None, lines
        recorder.send_signal(signal.SIGKILL)
    finally:
        recorder.kill()
        recorder.communicate()
    assert not (bag / 'metadata.yaml').exists()
    assert (bag / 'killed.mcap').stat().st_size > 0
    counts = recover(bag, tmp_path / 'recovered')
    # subscribed or added at start-up: the five default topics, the sources and the leg's
    # visuals (no controller parameters in custom_data: no energy), none with a message
    topics = sorted([*DEFAULT_TOPICS, SOURCES, '/robot_description', '/tf'])
    assert counts == dict.fromkeys(topics, 0)
    information = yaml.safe_load((tmp_path / 'recovered' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert information['custom_data'] == {'softleg.run': '{"alpha": 0.7}'}
    assert sorted(t['topic_metadata']['name']
                  for t in information['topics_with_message_count']) == topics
    with AnyReader([tmp_path / 'recovered']) as reader:
        assert sorted(c.topic for c in reader.connections) == topics   # summary, index read
        assert list(reader.messages()) == []


def test_recover_refuses_bytes_that_are_no_mcap(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'bag.mcap').write_bytes(b'PK\x03\x04 this is a zip, not a bag' * 10)
    with pytest.raises(RecordingError, match='not an MCAP file'):
        recover(tmp_path / 'bag', tmp_path / 'out')
    assert not (tmp_path / 'out').exists()
    done = subprocess.run([sys.executable, '-m', 'softleg_control.ros.recorder_node',
                           '--recover', str(tmp_path / 'bag'), str(tmp_path / 'out')],
                          cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 1
    assert done.stderr.count('\n') == 1 and 'not an MCAP file' in done.stderr


# ----------------------------------------------------------------- a full disk


def test_a_full_disk_stops_a_headless_run_with_one_line_and_keeps_what_reached_it(tmp_path):
    # Files limited to 2 MB: the bag of a 30 s run (about 1 MB of messages a simulated second)
    # cannot fit. One line naming the bag and the free space, exit 1, no traceback; the chunks
    # written before are recovered with the run's parameters; no 0-byte file anywhere.
    out = tmp_path / 'out'
    warm = _experiment(['--backend', 'headless', '--alpha', '0.5', '--duration', '0.01',
                        '--no-figures', '--out', str(tmp_path / 'warm')])
    assert warm.wait(timeout=600) == 0   # numba's cache filled without the limit
    warm.communicate()
    run = _experiment(['--backend', 'headless', '--alpha', '0.5', '--duration', '30', '--out',
                       str(out)], limit=2_000_000)
    stdout, stderr = run.communicate(timeout=600)
    assert run.returncode == 1, (stdout, stderr)
    assert 'Traceback' not in stderr
    (line,) = [text for text in stderr.splitlines() if text.strip()]
    bag = out / 'alpha_0.5'
    assert str(bag) in line and 'File too large' in line and 'free' in line
    assert not (bag / 'metadata.yaml').exists()
    assert not [p for p in out.rglob('*') if p.is_file() and p.stat().st_size == 0]
    assert not (out / 'summary.json').exists()
    counts = recover(bag, tmp_path / 'recovered')
    assert counts['/joint_states'] >= 1000
    assert load_run(tmp_path / 'recovered').parameters['run']['alpha'] == 0.5


def test_a_full_disk_at_the_summary_keeps_the_bags_and_says_so(tmp_path, monkeypatch, capsys):
    # The runs fit, the summary does not: one line on it, the complete bags stay, exit 1.
    real = os.replace

    def full(source, target):
        if Path(target).name == 'summary.json':
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(source, target)

    monkeypatch.setattr(os, 'replace', full)
    assert main(['--backend', 'headless', '--alpha', '0.5', '--duration', '0.05',
                 '--no-figures', '--out', str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert 'summary.json' in err and 'No space left on device' in err
    assert err.strip().count('\n') == 0
    assert load_run(tmp_path / 'alpha_0.5').t_ns.size == 51
    assert sorted(p.name for p in tmp_path.iterdir()) == ['alpha_0.5']


def test_a_sweep_point_never_removes_a_folder_that_is_no_bag_of_its_own(tmp_path):
    from softleg_sim.tools.sweep import run_point

    bag = tmp_path / 'bags' / 'point'
    bag.mkdir(parents=True)
    (bag / 'notes.txt').write_text('mine')
    with pytest.raises(RecordingError, match='not a bag a softleg run wrote'):
        run_point(spec('--duration', '0.05'), bag)
    assert (bag / 'notes.txt').read_text() == 'mine'
    run_point(spec('--duration', '0.05'), tmp_path / 'bags' / 'other')
    before = files(tmp_path / 'bags' / 'other')
    # a bag of its own files only (a run cut off, a sweep started again): replaced
    assert run_point(spec('--duration', '0.05'), tmp_path / 'bags' / 'other')['steps'] == 51
    assert files(tmp_path / 'bags' / 'other').keys() == before.keys()
