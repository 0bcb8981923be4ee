"""Start-up: exec to the first answer of the controller and the simulator, against a bare node.

``python bench/bench_startup.py [--runs 5] [--only bare,controller,...]``.

Each target is started as a fresh ``python`` process (``sys.executable -c ...``, as its console
script would be) and timed from just before ``Popen`` to the first message it sends that this
process hears (``time.monotonic``), best of ``--runs``. The children write and read bytecode
(``PYTHONDONTWRITEBYTECODE`` dropped, as ``make test`` does): an installed package has its
``.pyc`` files, and without them every softleg module would compile at every start. One untimed
run of each target comes first (it writes them, and the controller's embedding cache), one more
under ``python -X importtime`` last (the modules it imported by its first answer, one line per
module):

- ``bare``: a bare rclpy node with the controller's wiring and no softleg code (init, one
  subscription to ``/joint_states``, one publisher of ``Float64MultiArray``, the events
  executor), answering every joint state with two zeros: the floor;
- ``controller``: ``softleg-controller`` with its defaults: the embedding fitted at start and
  cached (``embedding_cache``), so from the second run on loaded from the user cache;
- ``controller-fit``: the same with ``embedding_cache:=false``, fitting at every start;
- ``controller-file``: the same with a saved embedding (``embedding_file``, written by this
  script with :meth:`Embedding.save` first), no fit at start;
- ``controller-python``: ``controller-file`` with numba blocked (its import fails, as in an
  install without it): the Python step (with numba, the first answers are the Python step's
  too, while the compiled one loads in a thread);
- ``simulator``: ``softleg-simulator`` in realtime mode with ``wait_for_subscribers:=0``, so it
  publishes its first joint state as soon as it is up;
- ``simulator-lockstep``: its defaults (lockstep: the first state once this process's
  subscription and publisher are matched, then :data:`START_SETTLE` more).

Every process, this one too, runs with the nodes' Fast DDS discovery profile
(:func:`~softleg_control.ros.node_main.use_discovery_profile`), so discovery is the same for
all. For the controllers and the bare node this process publishes a joint state of the leg at rest
every :data:`PERIOD` (stamps 1 ms apart) until the command comes; for the simulators it answers
each joint state with a zero command. The ratio is each target's best over the bare node's
best in the same run.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault('ROS_DOMAIN_ID', str(170 + os.getpid() % 30))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
import verdict
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from softleg_control.ros.node_main import use_discovery_profile  # noqa: E402
from softleg_control.topics import COMMANDS, JOINT_STATES  # noqa: E402
from softleg_sim.ros.simulator_node import START_SETTLE  # noqa: E402

PERIOD = 0.005
"""Interval [s] between two joint states sent to a controller or the bare node."""

TIMEOUT = 120.0
"""Longest wait [s] for a first answer (a loaded machine)."""

BARE = f'''
import rclpy
import rclpy.executors
import rclpy.task
from rclpy.experimental import EventsExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
rclpy.init()
node = rclpy.create_node('bare_echo')
pub = node.create_publisher(Float64MultiArray, {COMMANDS!r}, 10)
answer = Float64MultiArray(data=[0.0, 0.0])
node.create_subscription(JointState, {JOINT_STATES!r}, lambda msg: pub.publish(answer), 1)
executor = EventsExecutor()
executor.add_node(node)
never = rclpy.task.Future()
try:
    while rclpy.ok():
        executor.spin_until_future_complete(never, timeout_sec=1.0)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''

CONTROLLER = 'import sys; from softleg_control.ros.controller_node import main; sys.exit(main())'
SIMULATOR = 'import sys; from softleg_sim.ros.simulator_node import main; sys.exit(main())'

BLOCK_NUMBA = '''
import sys
class _Blocked:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('numba', 'llvmlite'):
            raise ImportError(f'{name} blocked by bench_startup')
sys.meta_path.insert(0, _Blocked())
'''


def targets(embedding_file: str) -> dict[str, tuple[str, list[str], bool]]:
    """Name -> (``-c`` code, ROS arguments, whether it answers joint states)."""
    saved = ['-p', f'embedding_file:={embedding_file}']
    return {
        'bare': (BARE, [], True),
        'controller': (CONTROLLER, [], True),
        'controller-fit': (CONTROLLER, ['-p', 'embedding_cache:=false'], True),
        'controller-file': (CONTROLLER, saved, True),
        'controller-python': (BLOCK_NUMBA + CONTROLLER, saved, True),
        'simulator': (SIMULATOR, ['-p', 'mode:=realtime', '-p', 'wait_for_subscribers:=0'],
                      False),
        'simulator-lockstep': (SIMULATOR, [], False),
    }


def rest_state() -> JointState:
    """The leg's joint angles at its equilibrium (the controller answers it normally)."""
    from softleg_control.models.leg import LegModel, LegParameters

    model = LegModel(LegParameters())
    x1, x2 = model.polar_to_joint(0.0, model.equilibrium_radius())
    return JointState(name=['joint1', 'joint2'], position=[x1, x2])


class Driver:
    """The bench's node: sends joint states or answers them, and notes the first message.

    Each run has topics of its own (``/bench_startup_<k>/...``, the child's remapped to them),
    so that nothing a previous child sent is taken for the next one's answer.
    """

    def __init__(self) -> None:
        self.node = rclpy.create_node('bench_startup')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.state = rest_state()
        self.runs = 0

    def time_one(self, code: str, ros_args: list[str], answers: bool,
                 python_options: tuple[str, ...] = ()) -> tuple[float, str]:
        """Seconds from exec to the first message heard from the process ``code`` starts.

        Also returns what the process wrote on stderr (``python_options`` such as
        ``-X importtime`` go before ``-c``).
        """
        self.runs += 1
        prefix = f'/bench_startup_{os.getpid()}_{self.runs}'
        states, commands = prefix + JOINT_STATES, prefix + COMMANDS
        first: list[float] = []
        node = self.node
        if answers:
            state_pub = node.create_publisher(JointState, states, 10)
            heard = node.create_subscription(
                Float64MultiArray, commands, lambda msg: first or first.append(time.monotonic()),
                10)
            publisher, subscription = state_pub, heard
        else:
            command_pub = node.create_publisher(Float64MultiArray, commands, 10)
            zero = Float64MultiArray(data=[0.0, 0.0])

            def on_state(msg: JointState) -> None:
                first or first.append(time.monotonic())
                command_pub.publish(zero)
            publisher = command_pub
            subscription = node.create_subscription(JointState, states, on_state, 10)
        argv = [sys.executable, *python_options, '-c', code, '--ros-args',
                '-r', f'{JOINT_STATES}:={states}', '-r', f'{COMMANDS}:={commands}', *ros_args]
        errors = tempfile.TemporaryFile('w+')
        start = time.monotonic()
        env = {name: value for name, value in os.environ.items()
               if name != 'PYTHONDONTWRITEBYTECODE'}
        process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=errors, env=env)
        k = 0
        try:
            while not first:
                if process.poll() is not None:
                    errors.seek(0)
                    raise RuntimeError(f'{code[:40]!r}... exited with {process.returncode}: '
                                       f'{errors.read()[-500:]}')
                if time.monotonic() - start > TIMEOUT:
                    raise RuntimeError(f'no answer within {TIMEOUT} s')
                if answers:
                    k += 1
                    self.state.header.stamp.sec, self.state.header.stamp.nanosec = divmod(
                        k * 1_000_000, 1_000_000_000)
                    state_pub.publish(self.state)
                self.executor.spin_once(timeout_sec=PERIOD)
            seconds = first[0] - start
        finally:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
            node.destroy_publisher(publisher)
            node.destroy_subscription(subscription)
        errors.seek(0)
        with errors:
            return seconds, errors.read()


def module_count(importtime: str) -> int:
    """Modules a process imported: the lines of its ``-X importtime`` report (stderr)."""
    return sum(line.startswith('import time:') and 'cumulative' not in line
               for line in importtime.splitlines())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--runs', type=int, default=5, help='runs per target (best kept)')
    parser.add_argument('--only', default='', help='comma-separated target names')
    args = parser.parse_args(argv)
    use_discovery_profile()   # the nodes' Fast DDS profile, for this process and the bare node
    rclpy.init()
    with tempfile.TemporaryDirectory() as tmp:
        from softleg_control.manifold.embedding import fit_embedding
        from softleg_control.models.leg import LegModel, LegParameters

        path = Path(tmp) / 'leg.yaml'
        fit_embedding(LegModel(LegParameters()), 4, 0.5).save(path)
        chosen = targets(str(path))
        if args.only:
            chosen = {name: chosen[name] for name in args.only.split(',')}
        driver = Driver()
        best: dict[str, float] = {}
        for name, (code, ros_args, answers) in chosen.items():
            driver.time_one(code, ros_args, answers)   # untimed: bytecode and caches written
            times = [driver.time_one(code, ros_args, answers)[0] for _ in range(args.runs)]
            best[name] = min(times)
            _, report = driver.time_one(code, ros_args, answers, ('-X', 'importtime'))
            modules = module_count(report)
            median = sorted(times)[len(times) // 2]
            print(f'{name:20s} best {best[name]:6.3f} s  median {median:6.3f} s  '
                  f'modules {modules:5d}', flush=True)
        driver.node.destroy_node()
    rclpy.try_shutdown()
    load = os.getloadavg()
    if 'bare' in best:
        ratios = ', '.join(f'{name} {seconds / best["bare"]:.2f}x' for name, seconds
                           in best.items() if name != 'bare')
        print(f'against bare ({best["bare"]:.3f} s): {ratios}; target <= 2x')
    if 'simulator-lockstep' in best:
        print(f'(simulator-lockstep includes START_SETTLE = {START_SETTLE} s after matching)')
    print(f'load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {args.runs} runs per target')
    return 0 if math.isfinite(sum(best.values())) else 1


if __name__ == '__main__':
    sys.exit(verdict.run(main))
