"""docs/NODES.md and docs/CLI.md are what docs/generate.py makes of today's code."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope='module')
def generate():
    spec = importlib.util.spec_from_file_location('softleg_docs_generate',
                                                  ROOT / 'docs' / 'generate.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_nodes_md_lists_every_declared_parameter(generate):
    text = generate.nodes_markdown()
    assert (ROOT / 'docs' / 'NODES.md').read_text() == text, \
        'docs/NODES.md is out of date: run python docs/generate.py'
    # The generator reads the nodes, not a list of its own: a parameter of each node's
    # declarations, its type and range as the descriptor gives them, are in the table.
    assert '| `kp` | double | `400.0` | - | [0, 100000] | no |' in text
    assert '| `cpu_latency_us` | integer | `-1` |' in text
    assert '| `output` | string | `\'\'` |' in text


def test_cli_md_holds_every_tools_help(generate):
    text = generate.cli_markdown()
    assert (ROOT / 'docs' / 'CLI.md').read_text() == text, \
        'docs/CLI.md is out of date: run python docs/generate.py'
    for script, *_ in generate.console_scripts():
        if script not in {node[0] for node in generate.NODES}:
            assert f'## `{script}`' in text and f'usage: {script}' in text, script


def test_the_check_fails_on_a_stale_file(generate, tmp_path, monkeypatch, capsys):
    stale = tmp_path / 'CLI.md'
    stale.write_text('stale\n')
    monkeypatch.setattr(generate, 'CLI_MD', stale)
    monkeypatch.setattr(generate, 'ROOT', tmp_path)
    monkeypatch.setattr(generate, 'NODES_MD', tmp_path / 'NODES.md')
    assert generate.main(['--check']) == 1
    assert 'out of date: NODES.md, CLI.md' in capsys.readouterr().err
