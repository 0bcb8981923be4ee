"""Every reader checks what it reads: each bad file of issue 22 is one line, never a traceback.

A bag cut short, a garbage or binary ``metadata.yaml``, a JSON-encoded bag, a foreign bag, a
``/joint_states`` of another type, a file that is no bag; a binary parameter file (the tools
and a node); an embedding with a finite absurd coefficient or of 5 MB; parameter files the
nodes refuse given to the headless backend.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from softleg_control.bags.recording import BagWriter
from softleg_control.errors import EmbeddingError, ParameterError
from softleg_control.manifold.embedding import Embedding, fit_embedding
from softleg_control.models.leg import LegModel
from softleg_control.tools.analyze_cli import main as analyze
from softleg_sim.experiment.headless import run_headless
from softleg_sim.experiment.runs import build_specs
from softleg_sim.tools.experiment_cli import _parser
from softleg_sim.tools.experiment_cli import main as experiment

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / 'config' / 'softleg.yaml'


@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    """A 0.5 s headless run's bag (one MCAP chunk of messages)."""
    path = tmp_path_factory.mktemp('good') / 'alpha_0.5'
    (spec,) = build_specs(_parser().parse_args(['--backend', 'headless', '--alpha', '0.5',
                                                '--duration', '0.5']))
    run_headless(spec, path)
    return path


def copy_bag(bag: Path, target: Path) -> Path:
    """``bag`` copied to ``target``, its storage file renamed after the new folder."""
    shutil.copytree(bag, target)
    (target / f'{bag.name}.mcap').rename(target / f'{target.name}.mcap')
    meta = target / 'metadata.yaml'
    meta.write_text(meta.read_text().replace(f'{bag.name}.mcap', f'{target.name}.mcap'))
    return target


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_the_good_bag_reads(good_bag, capsys):
    assert analyze([str(good_bag)]) == 0   # the reference the bad ones are made from
    assert 'alpha = 0.5' in capsys.readouterr().out


@pytest.mark.parametrize('damage, expected', [
    ('truncate', 'cannot read bag'),
    ('garbage', 'metadata.yaml is not YAML at line 3'),
    ('binary', 'metadata.yaml is not text'),
    ('not_rosbag2', 'not a rosbag2 metadata file'),
    ('json', "/joint_states is serialized as 'json', not CDR"),
    ('huge', 'more than rosbag2 writes'),
])
def test_a_damaged_bag_is_one_line(good_bag, tmp_path, capsys, damage, expected):
    bag = copy_bag(good_bag, tmp_path / damage)
    meta, mcap = bag / 'metadata.yaml', bag / f'{damage}.mcap'
    if damage == 'truncate':   # a copy cut short: the end of its one chunk, summary, footer
        mcap.write_bytes(mcap.read_bytes()[:mcap.stat().st_size // 2])
    elif damage == 'garbage':
        meta.write_text('rosbag2_bagfile_information:\n  version: [9\n :: }\n')
    elif damage == 'binary':
        meta.write_bytes(bytes(range(256)) * 8)
    elif damage == 'not_rosbag2':
        meta.write_text('- a list\n- of things\n')
    elif damage == 'json':
        meta.write_text(meta.read_text().replace('serialization_format: cdr',
                                                 'serialization_format: json'))
    else:
        meta.write_text(meta.read_text() + '#' * (17 * 2**20))
    assert analyze([str(bag)]) == 1
    line = one_line(capsys)
    assert expected in line and str(bag) in line


def test_a_joint_state_topic_of_another_type_is_refused(tmp_path, capsys):
    # It used to be decoded as a JointState anyway (struct.error)
    from softleg_control.bags.codec import jazzy_typestore

    store = jazzy_typestore()
    text = store.types['std_msgs/msg/String'](data='not a joint state')
    with BagWriter(tmp_path / 'strings') as bag:
        bag.add_topic('/joint_states', 'std_msgs/msg/String').write_at(
            bytes(store.serialize_cdr(text, 'std_msgs/msg/String')), 1)
    assert analyze([str(tmp_path / 'strings')]) == 1
    line = one_line(capsys)
    assert '/joint_states is std_msgs/msg/String, not sensor_msgs/msg/JointState' in line


def test_a_foreign_bag_and_a_file_that_is_no_bag_are_one_line(tmp_path, capsys):
    with BagWriter(tmp_path / 'foreign') as bag:
        bag.add_topic('/chatter', 'rosgraph_msgs/msg/Clock').write_at(b'\0\1\0\0' + bytes(8), 1)
    assert analyze([str(tmp_path / 'foreign')]) == 1
    assert "has no messages on '/joint_states'" in one_line(capsys)
    assert analyze([str(ROOT / 'README.md')]) == 1
    assert 'README.md' in (line := one_line(capsys)) and 'not a folder' in line


def test_a_binary_parameter_file_is_one_line_in_the_tools_and_a_node(tmp_path, capsys):
    binary = tmp_path / 'params.yaml'
    binary.write_bytes(b'\x89PNG\r\n\x1a\n' + bytes(range(256)))
    assert experiment(['--backend', 'headless', '--config', str(binary), '--out',
                       str(tmp_path / 'out')]) == 2
    assert 'is not a text file' in one_line(capsys)
    done = subprocess.run([sys.executable, '-m', 'softleg_control.ros.controller_node',
                           '--ros-args', '--params-file', str(binary)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 2   # a refused file: the usage status, as the tools'
    assert 'Traceback' not in done.stderr
    assert [line for line in done.stderr.splitlines() if 'is not a text file' in line]


@pytest.mark.parametrize('change, message', [
    (('    kp:', '    kpp:'),
     "unknown parameter 'kpp' of softleg_controller (did you mean 'kp'?)"),
    (('rate: 1000.0', 'rate: 0.001'),
     "parameter 'rate' of softleg_simulator must be in [1, 100000], got 0.001"),
])
def test_the_headless_backend_refuses_what_the_nodes_refuse(tmp_path, capsys, change, message):
    bad = tmp_path / 'bad.yaml'
    text = CONFIG.read_text()
    assert change[0] in text
    bad.write_text(text.replace(change[0], change[1], 1))
    assert experiment(['--backend', 'headless', '--config', str(bad), '--alpha', '0.5',
                       '--duration', '0.05', '--out', str(tmp_path / 'out')]) == 2
    assert message in one_line(capsys)
    assert not (tmp_path / 'out').exists()


def test_the_headless_runs_of_a_sweep_refuse_a_nan_alpha(tmp_path):
    # softleg-sweep's runs take the file's alpha (no --alpha): the controller node refuses NaN
    bad = tmp_path / 'bad.yaml'
    bad.write_text(CONFIG.read_text().replace('alpha: 0.5', 'alpha: .nan', 1))
    args = _parser().parse_args(['--backend', 'headless', '--config', str(bad)])
    args.alpha = None
    with pytest.raises(ParameterError, match='alpha must be finite, got nan'):
        build_specs(args)


@pytest.fixture(scope='module')
def saved_embedding(tmp_path_factory):
    return fit_embedding(LegModel(), 4, 0.5).save(tmp_path_factory.mktemp('e') / 'e.json')


def test_an_embedding_with_an_absurd_coefficient_is_refused(saved_embedding, tmp_path):
    data = json.loads(saved_embedding.read_text())
    assert Embedding.load(saved_embedding).x_coefficients['r'][0] == data['x_coefficients'][
        'r'][0]
    data['x_coefficients']['r'][2] = 1e300   # finite: the old checks let it through
    bad = tmp_path / 'bad.json'
    bad.write_text(json.dumps(data))
    with pytest.raises(EmbeddingError) as err:
        Embedding.load(bad)
    assert 'coefficient of' in str(err.value) and '1e+300' in str(err.value)
    assert '\n' not in str(err.value)


def test_an_embedding_of_5_mb_is_not_read(saved_embedding, tmp_path):
    big = tmp_path / 'big.json'
    big.write_text(saved_embedding.read_text() + ' ' * (5 * 2**20))
    with pytest.raises(EmbeddingError, match='more than an embedding file holds'):
        Embedding.load(big)


# ----------------------------------------------------------------- the bounds at their edge


def test_the_embedding_bounds_at_their_edge(saved_embedding, tmp_path):
    from softleg_control.manifold.embedding import EMBEDDING_FILE_LIMIT, TERM_LIMIT

    # The constant term of X (monomial u^0 x_m_dot^0) reaches exactly its coefficient over the
    # domain: TERM_LIMIT itself is allowed, the next double above it is not.
    data = json.loads(saved_embedding.read_text())
    assert data['x_powers'][0] == [0, 0]
    path = tmp_path / 'edge.json'
    for value, allowed in ((TERM_LIMIT, True), (float(np.nextafter(TERM_LIMIT, np.inf)), False),
                           (-TERM_LIMIT, True)):
        data['x_coefficients']['r'][0] = value
        path.write_text(json.dumps(data))
        if allowed:
            assert Embedding.load(path).x_coefficients['r'][0] == value
        else:
            with pytest.raises(EmbeddingError, match='not a plausible embedding'):
                Embedding.load(path)
    # the file size: EMBEDDING_FILE_LIMIT bytes are read (JSON allows trailing blanks), one
    # more is not
    text = saved_embedding.read_text()
    path.write_text(text + ' ' * (EMBEDDING_FILE_LIMIT - len(text.encode())))
    assert path.stat().st_size == EMBEDDING_FILE_LIMIT
    assert Embedding.load(path) == Embedding.load(saved_embedding)
    path.write_text(text + ' ' * (EMBEDDING_FILE_LIMIT + 1 - len(text.encode())))
    with pytest.raises(EmbeddingError, match='more than an embedding file holds'):
        Embedding.load(path)


def test_the_parameter_file_bound_at_its_edge(tmp_path):
    from softleg_control.config import PARAMETER_FILE_LIMIT, load_parameters, read_parameter_file
    from softleg_control.errors import ConfigError

    text = CONFIG.read_text()
    path = tmp_path / 'padded.yaml'
    path.write_text(text + '#' * (PARAMETER_FILE_LIMIT - len(text.encode())))
    assert path.stat().st_size == PARAMETER_FILE_LIMIT
    assert load_parameters(path, 'softleg_controller') == load_parameters(CONFIG,
                                                                          'softleg_controller')
    path.write_text(text + '#' * (PARAMETER_FILE_LIMIT + 1 - len(text.encode())))
    with pytest.raises(ConfigError, match='more than a parameter file holds'):
        read_parameter_file(path)
