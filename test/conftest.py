"""Shared test set-up: markers, private DDS domains per process, one rclpy context per test.

Fixtures shared by the modules, each built once per session (per pytest-xdist worker; models,
embeddings and bags are read only): ``leg_model``, the default leg of docs/MODEL.md section 3;
``links_model``, the leg with the link masses of section 8, whose facts are known;
``quadruped_model``, the soft quadruped of section 9; ``embedding``, the default leg's;
``quadruped_bag`` and ``quadruped_heave``, two headless quadruped runs. ``model`` is the one a
module tests: the default leg, or the robot its ``robot`` marker names
(``pytestmark = pytest.mark.robot('quadruped')``).

Markers (registered in pyproject.toml): a test or module marked ``ros`` spins real rclpy nodes or
talks DDS (in this process or through console scripts) and asserts nothing about wall-clock time;
``realtime`` marks wall-clock behaviour, run by ``make realtime`` and left out of ``make test``;
``slow`` (beside any kind) a test of tens of CPU seconds, run by ``make slow``, also left out.
:func:`pytest_collection_modifyitems` marks every other test ``unit``, and refuses a test that
takes ``ros_context`` without ``ros`` or ``realtime``.
"""

from __future__ import annotations

import os

import pytest
from ros_helpers import DOMAINS

from softleg_control.models.leg import LegModel, LegParameters
from softleg_control.ros.node_main import use_discovery_profile

# Set before any test imports rclpy: domains of its own for this pytest process (0..232 are
# valid with the default port mapping), discovery kept on this host, the nodes' Fast DDS
# profile for the test's own participants too (as the console scripts load it). The seed is
# the pid, or under pytest-xdist the run's uid its workers share: worker N starts at
# 1 + (seed + N * DOMAINS) % 200 and takes DOMAINS domains from there (ros_helpers.domain_id),
# so two workers of one run never share one.
_RUN = os.environ.get('PYTEST_XDIST_TESTRUNUID')
_WORKER = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw'))
os.environ['ROS_DOMAIN_ID'] = str(
    1 + ((int(_RUN, 16) if _RUN else os.getpid()) + _WORKER * DOMAINS) % 200)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
use_discovery_profile()

KINDS = ('unit', 'ros', 'realtime')
LINKS = LegParameters(link_mass=0.15, link_inertia=0.0015)
"""Link masses [kg] and inertias [kg m^2] of docs/MODEL.md section 8 (the facts quoted there)."""


def pytest_collection_modifyitems(config, items):
    """Mark each test without a kind ``unit``; a test taking ``ros_context`` needs its kind."""
    for item in items:
        if any(item.get_closest_marker(kind) for kind in KINDS):
            continue
        if 'ros_context' in getattr(item, 'fixturenames', ()):
            raise pytest.UsageError(f'{item.nodeid} takes ros_context: mark it ros or realtime')
        item.add_marker(pytest.mark.unit)


@pytest.fixture(scope='session')
def leg_model() -> LegModel:
    """The default leg (docs/MODEL.md section 3: massless links)."""
    return LegModel()


@pytest.fixture(scope='session')
def links_model() -> LegModel:
    """The leg with the link masses :data:`LINKS` (docs/MODEL.md section 8)."""
    return LegModel(LINKS)


@pytest.fixture(scope='session')
def quadruped_model():
    """The soft quadruped with its default parameters (docs/MODEL.md section 9)."""
    from softleg_control.models.quadruped import QuadrupedModel

    return QuadrupedModel()


@pytest.fixture(scope='module')
def model(request):
    """The model of the module's robot: marker ``robot`` (``leg`` unless marked otherwise)."""
    marker = request.node.get_closest_marker('robot')
    return request.getfixturevalue(f'{marker.args[0] if marker else "leg"}_model')


@pytest.fixture(scope='session')
def embedding(leg_model):
    """The default leg's embedding: order 4, fitted over swings of 0.5 rad."""
    from softleg_control.eigenmanifold import fit_embedding

    return fit_embedding(leg_model, order=4, amplitude=0.5)


@pytest.fixture(scope='session')
def quadruped_bag(tmp_path_factory):
    """A headless quadruped bag: 0.1 s at 1 kHz (101 states), the adaptive law on the pitch mode.

    Its target 0.02 rad (the normal mode solved at start and in the summary) rather than the
    default mode, sway, whose normal mode takes several times the CPU to solve. Read only.
    """
    from softleg_sim.tools.experiment_cli import main as experiment

    out = tmp_path_factory.mktemp('quadruped_bag')
    assert experiment(['--backend', 'headless', '--robot', 'quadruped', '--mode', 'pitch',
                       '--duration', '0.1', '--no-figures', '--out', str(out)]) == 0
    (bag,) = [p for p in out.iterdir() if (p / 'metadata.yaml').exists()]
    return bag


@pytest.fixture(scope='session')
def quadruped_heave(tmp_path_factory):
    """The quadruped report's 3 s headless heave run at 0.01 m: the bag of its ``run_mode``.

    Six heave periods of 0.4956 s, the last third (1 s) two of them; the experiment's output
    folder (``summary.json``) is the bag's parent. Read only.
    """
    from report.quadruped_report import run_mode

    return run_mode('heave', tmp_path_factory.mktemp('quadruped_heave'), 3.0, 'headless')


@pytest.fixture
def ros_context():
    """An initialized ``rclpy.Context`` of this test alone, shut down afterwards.

    Destroy every node made in it before the test returns (the helpers in ``ros_helpers`` do),
    or its endpoints linger and answer later tests.
    """
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
