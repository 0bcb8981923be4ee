"""Analysis of recorded softleg runs: a bag in, its robot's metrics out (no ROS).

The analysis is split by concern: reading bags (:mod:`~softleg_control.bags.reading`), signal
processing on arrays (:mod:`~softleg_control.bags.signals`), a run's robot and controller
rebuilt from its parameters (:mod:`~softleg_control.bags.runs`), each robot's metrics
(:mod:`~softleg_control.bags.leg_metrics`, :mod:`~softleg_control.bags.quadruped_metrics`,
:mod:`~softleg_control.bags.description_metrics`),
the replay (:mod:`~softleg_control.bags.replay`) and the figures
(:mod:`~softleg_control.bags.figures`). This module picks the metrics of a bag's robot, after
checking that each of its topics came from one publisher (:func:`check_sources`).
"""

from __future__ import annotations

import json
from pathlib import Path

from softleg_control.bags import leg_metrics
from softleg_control.bags.description_metrics import DescriptionMetrics
from softleg_control.bags.leg_metrics import RunMetrics
from softleg_control.bags.quadruped_metrics import QuadrupedMetrics
from softleg_control.bags.reading import Run, load_run, open_bag
from softleg_control.bags.runs import controller_parameters
from softleg_control.errors import RecordingError
from softleg_control.models import companion, robot_class
from softleg_control.topics import DIAGNOSTICS, SOURCES

__all__ = ['analyze_bag', 'check_sources']

Metrics = RunMetrics | QuadrupedMetrics | DescriptionMetrics


def check_sources(path: str | Path) -> None:
    """Refuse a bag any of whose topics but ``/diagnostics`` came from two sources or more.

    The recorder node writes one record per source of each topic on
    :data:`~softleg_control.topics.SOURCES` (:mod:`softleg_control.ros.recorder_node`); a bag
    without them (a headless run's: one process, one source) passes.

    Raises
    ------
    RecordingError
        One line naming the bag, the topic and its sources' publishers; or if a record is not
        the recorder's JSON.
    """
    sources: dict[str, int] = {}
    publishers: dict[str, set[str]] = {}
    with open_bag(path, {SOURCES: 'std_msgs/msg/String'}) as (reader, wanted, _):
        for connection, _, raw in reader.messages(connections=wanted) if wanted else ():
            text = reader.deserialize(raw, connection.msgtype).data
            try:
                record = json.loads(text)
                topic = record['topic']
                named = [record['publisher']] if record['publisher'] else record['publishers']
                names = {str(name) for name in named}
            except (ValueError, TypeError, KeyError) as err:
                raise RecordingError(f'bag {str(path)!r}: {SOURCES} holds {text[:80]!r}, not '
                                     f'a source record ({err})') from err
            if topic != DIAGNOSTICS:
                sources[topic] = sources.get(topic, 0) + 1
                publishers.setdefault(topic, set()).update(names)
    for topic, count in sources.items():
        if count > 1:
            raise RecordingError(
                f'bag {str(path)!r}: {topic} came from {count} sources, not one (publishers '
                f'{", ".join(sorted(publishers[topic]))}): a second publisher, a restarted one or '
                'two runs on one ROS_DOMAIN_ID; not analyzed')


def analyze_bag(path: str | Path, run: Run | None = None) -> Metrics:
    """The metrics of one bag: those of its controller's robot.

    The robot's ``metrics`` part (:func:`softleg_control.models.companion` of the controller
    parameters' :func:`~softleg_control.models.robot_class`: a description's when the
    controller was given a ``robot_description``); a robot without its own is measured on its
    joint states (:func:`softleg_control.bags.leg_metrics.bag_metrics`).

    ``run`` is the bag's :func:`~softleg_control.bags.reading.load_run` if already read.

    Raises
    ------
    RecordingError
        If a topic of the bag came from two sources (:func:`check_sources`).
    """
    check_sources(path)
    run = run if run is not None else load_run(path)
    metrics = companion(robot_class(controller_parameters(run)), 'metrics')
    return (metrics or leg_metrics.bag_metrics)(path, run)
