"""``launch/sim.launch.xml`` names only what exists: package, executables, nodes, files, params.

PyPI has no ``launch`` package to run it, so this reads it as XML and checks every name in it:
the package is this one, each ``exec`` an executable of it whose node is the ``name`` given,
each ``$(var ...)`` a declared argument, each file (``$(find-pkg-share softleg)/...``) in the
source tree and, under ``colcon test``, in the install space; each ``<param name>`` is declared
by its node and the parameter file reads as that node's.
"""

from __future__ import annotations

import ast
import importlib
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from softleg_control.config import load_parameters

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'sim.launch.xml'
PACKAGE = ET.parse(ROOT / 'package.xml').getroot().findtext('name')
SHARE = f'$(find-pkg-share {PACKAGE})/'


def _arguments(root) -> dict[str, str]:
    return {arg.get('name'): arg.get('default') for arg in root.iter('arg')}


def _resolve(text: str, arguments: dict[str, str]) -> str:
    """``text`` with every ``$(var NAME)`` replaced by the argument's default."""
    def var(match):
        assert match.group(1) in arguments, f'undeclared launch argument {match.group(1)!r}'
        return arguments[match.group(1)]

    return re.sub(r'\$\(var (\w+)\)', var, text)


def _source_path(text: str) -> Path:
    assert text.startswith(SHARE), f'{text!r} is not a file of the package share'
    return ROOT / text[len(SHARE):]


def _executables() -> dict[str, str]:
    """The package's ROS executables: name -> ``module:main`` of each wrapper.

    The wrappers of ``resource/lib`` (installed to lib/softleg), each importing ``main``.
    """
    executables = {}
    for wrapper in sorted((ROOT / 'resource' / 'lib').iterdir()):
        imports = [node for node in ast.walk(ast.parse(wrapper.read_text()))
                   if isinstance(node, ast.ImportFrom) and node.names[0].name == 'main']
        executables[wrapper.name] = f'{imports[0].module}:main'
    return executables


def test_every_node_is_an_executable_of_the_package_running_the_node_named():
    root = ET.parse(LAUNCH).getroot()
    nodes = list(root.iter('node'))
    assert [node.get('name') for node in nodes] == ['softleg_simulator', 'softleg_controller',
                                                     'softleg_recorder']
    executables = _executables()
    for node in nodes:
        assert node.get('pkg') == PACKAGE
        target = executables[node.get('exec')]
        module = importlib.import_module(target.partition(':')[0])
        assert module.NODE_NAME == node.get('name')


def test_every_file_named_exists_and_reads_as_each_nodes_parameters():
    root = ET.parse(LAUNCH).getroot()
    arguments = _arguments(root)
    files = [_resolve(arguments['params_file'], arguments)]
    files += [_resolve(p.get('from'), arguments) for p in root.iter('param') if p.get('from')]
    assert len(set(files)) == 1
    path = _source_path(files[0])
    assert path.is_file()
    for node in root.iter('node'):
        params = load_parameters(path, node.get('name'))
        assert params, node.get('name')


def test_every_param_set_is_declared_by_its_node():
    from softleg_control.ros.node_main import declared_parameters

    root = ET.parse(LAUNCH).getroot()
    executables = _executables()
    for node in root.iter('node'):
        names = [p.get('name') for p in node.iter('param') if p.get('name')]
        module = importlib.import_module(executables[node.get('exec')].partition(':')[0])
        make_node = next(getattr(module, name) for name in module.__all__
                         if isinstance(getattr(module, name), type))
        creates = 'output' if 'output' in names else ''
        _, declared = declared_parameters(make_node, creates)
        for name in names:
            assert name in declared, (node.get('name'), name)


def test_the_launch_file_and_its_files_are_installed():
    # under `colcon test` (make colcon-test) the install space is on AMENT_PREFIX_PATH
    prefix = next((Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                   if p and (Path(p) / 'share' / 'ament_index' / 'resource_index' / 'packages'
                             / PACKAGE).is_file()), None)
    if prefix is None:
        pytest.skip('softleg is not installed in an ament prefix (run by make colcon-test)')
    share = prefix / 'share' / PACKAGE
    assert (share / 'launch' / LAUNCH.name).read_text() == LAUNCH.read_text()
    root = ET.parse(LAUNCH).getroot()
    arguments = _arguments(root)
    assert (share / _resolve(arguments['params_file'], arguments)[len(SHARE):]).is_file()
    for node in root.iter('node'):
        assert os.access(prefix / 'lib' / PACKAGE / node.get('exec'), os.X_OK)
