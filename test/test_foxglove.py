"""Foxglove: the live stream (foxglove-sdk WebSocket, localhost) and the layout against a bag.

The stream test runs a headless run through :class:`LiveView` with a WebSocket client of its
own (``websockets``), subscribed before the run's first step (the view's pacing waits for it):
the description and the transforms arrive, as the bag's bytes decode. Every wait is bounded.
"""

from __future__ import annotations

import json
import re
import struct
import threading
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from websockets.sync.client import connect

from softleg_control.bags.codec import jazzy_typestore
from softleg_control.bags.live import SUBPROTOCOL, LiveView
from softleg_control.bags.visuals import ENERGY_FIELDS
from softleg_control.description.urdf import LEG_LINKS, leg_urdf
from softleg_control.models.leg import LegParameters
from softleg_sim.experiment.headless import run_headless
from softleg_sim.experiment.runs import build_specs
from softleg_sim.tools.experiment_cli import _parser, main

WAIT = 30.0  # s, bound of every wait
UNKNOWN = re.compile(r'Unknown channel ID: (\d+)')


class GatedView(LiveView):
    """A live view whose first paced step waits until the server has the client's subscriptions.

    ``release()`` lets it go whatever happened (the test's ``finally``).
    """

    def __init__(self, topics) -> None:
        super().__init__(port=0, speed=50.0)
        self.subscribed = threading.Event()
        self._waiting = set(topics)

    def on_subscribe(self, topic: str) -> None:
        super().on_subscribe(topic)
        self._waiting.discard(topic)
        if not self._waiting:
            self.subscribed.set()

    def pace(self, t_ns: int) -> None:
        assert self.subscribed.wait(WAIT), 'the client did not subscribe'
        super().pace(t_ns)


def spec(duration: float):
    args = _parser().parse_args(['--backend', 'headless', '--alpha', '0.5',
                                 '--duration', str(duration)])
    return build_specs(args)[0]


def test_the_stream_carries_the_description_and_the_transforms(tmp_path):
    store = jazzy_typestore()
    run = spec(0.2)
    with GatedView(('/robot_description', '/tf')) as view:
        result = {}
        thread = threading.Thread(target=lambda: result.update(
            outcome=run_headless(run, tmp_path / 'bag', live=view)))
        thread.start()
        try:
            # the server leaves the client's close frame unanswered: wait 1 s for it, not 10
            with connect(f'ws://127.0.0.1:{view.port}', subprotocols=[SUBPROTOCOL],
                         open_timeout=WAIT, close_timeout=1.0) as ws:
                assert ws.subprotocol == SUBPROTOCOL
                channels = {}
                while {'/robot_description', '/tf'} - set(channels):
                    msg = json.loads(ws.recv(timeout=WAIT))
                    if msg['op'] == 'advertise':
                        channels |= {c['topic']: c for c in msg['channels']}
                wanted = {i: channels[t] for i, t in enumerate(('/robot_description', '/tf'))}
                for channel in wanted.values():
                    assert channel['encoding'] == 'cdr'
                    assert channel['schemaEncoding'] == 'ros2msg'
                subscriptions = {c['id']: {'id': i, 'channelId': c['id']}
                                 for i, c in wanted.items()}
                ws.send(json.dumps({'op': 'subscribe',
                                    'subscriptions': list(subscriptions.values())}))
                got: dict[str, list] = {'/robot_description': [], '/tf': []}
                while not (got['/robot_description'] and len(got['/tf']) >= 3):
                    frame = ws.recv(timeout=WAIT)
                    if isinstance(frame, str):
                        # the server may take a subscription before it knows an advertised
                        # channel ("Unknown channel ID: N"): subscribe again
                        unknown = UNKNOWN.search(json.loads(frame).get('message', ''))
                        if unknown:
                            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                                subscriptions[int(unknown.group(1))]]}))
                        continue  # else: advertise of later topics
                    if frame[0] != 1:
                        continue
                    subscription, log_time = struct.unpack_from('<IQ', frame, 1)
                    channel = wanted[subscription]
                    got[channel['topic']].append(
                        (log_time, store.deserialize_cdr(frame[13:], channel['schemaName'])))
        finally:
            view.subscribed.set()
            thread.join(WAIT)
    assert not thread.is_alive() and result['outcome'].status == 'complete'
    assert got['/robot_description'][0][1].data == leg_urdf(LegParameters())
    stamps = [t for t, _ in got['/tf']]
    assert stamps == sorted(stamps) and stamps[0] == 0
    for t, msg in got['/tf']:
        assert [(s.header.frame_id, s.child_frame_id) for s in msg.transforms] == list(
            zip(LEG_LINKS[:-1], LEG_LINKS[1:], strict=True))
        assert all(s.header.stamp.sec * 10**9 + s.header.stamp.nanosec == t
                   for s in msg.transforms)


def test_speed_must_be_positive():
    with pytest.raises(ValueError, match='speed must be > 0, got 0'):
        LiveView(port=0, speed=0.0)


LAYOUT = Path(__file__).resolve().parents[1] / 'docs' / 'foxglove' / 'softleg.json'
PATH = re.compile(r'^(/[\w/]+)\.(\w+)\[(\d+)\]$')


@pytest.fixture(scope='module')
def demo_bag(tmp_path_factory):
    """A short run of the demo's backend (the ROS nodes), read back: ``{topic: first message}``."""
    out = tmp_path_factory.mktemp('demo')
    assert main(['--duration', '0.3', '--alpha', '0.5', '--no-figures', '--out', str(out)]) == 0
    first = {}
    store = jazzy_typestore()
    with AnyReader([out / 'alpha_0.5'], default_typestore=store) as reader:
        for connection, _, raw in reader.messages():
            if connection.topic not in first:
                first[connection.topic] = reader.deserialize(raw, connection.msgtype)
    return first


def plotted(layout):
    """Every ``(panel, series, path)`` of the layout's plots (the y and the x expressions)."""
    for panel, config in layout['configById'].items():
        for series in config.get('paths', []):
            for key in ('value', 'xValuePath'):
                if key in series:
                    yield panel, series, series[key]


def test_the_layout_is_an_importable_foxglove_layout():
    layout = json.loads(LAYOUT.read_text())
    assert set(layout) >= {'configById', 'layout'}

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(
            node['second'])

    assert sorted(leaves(layout['layout'])) == sorted(layout['configById'])
    kinds = {panel.partition('!')[0] for panel in layout['configById']}
    assert kinds == {'3D', 'Plot', 'DiagnosticSummary'}


def test_every_plotted_topic_and_field_is_in_a_demo_bag(demo_bag):
    layout = json.loads(LAYOUT.read_text())
    count = 0
    for panel, series, path in plotted(layout):
        match = PATH.match(path)
        assert match, f'{panel}: {path!r}'
        topic, field, index = match.group(1), match.group(2), int(match.group(3))
        assert topic in demo_bag, f'{panel}: {topic} not in the bag'
        msg = demo_bag[topic]
        values = getattr(msg, field)
        assert index < len(values), f'{panel}: {path}'
        if hasattr(msg, 'name'):  # a JointState of named values: y labelled by its name
            name = series['label'] if path == series['value'] else 'theta'  # x: theta
            assert msg.name[index] == name, f'{panel}: {path}'
        else:  # the commands: data = [d1, d2]
            assert series['label'] == f'd{index + 1}'
        count += 1
    assert count == 14
    three_d = layout['configById']['3D!robot']
    assert three_d['topics']['/robot_description']['visible'] is True
    assert '/robot_description' in demo_bag and '/tf' in demo_bag
    frames = {t.header.frame_id for t in demo_bag['/tf'].transforms}
    assert three_d['followTf'] in frames
    diagnostics = layout['configById']['DiagnosticSummary!nodes']['topicToRender']
    assert diagnostics in demo_bag
    energy = [s['label'] for _, s, p in plotted(layout) if p.startswith('/softleg/energy')]
    assert energy == list(ENERGY_FIELDS)  # both energies and the band
