"""The excitation node: a designed excitation's motor commands against the simulator node.

:class:`ExcitationNode` answers each ``/joint_states`` message of stamp ``t_k = k T`` (the
simulator's period ``T``) with the excitation's command for ``t_k`` on the command topic, the
lockstep order of every run and of the headless excitation
(:func:`~softleg_control.identification.excite.run_excitation`): the commands come from the
same table (:func:`~softleg_control.identification.excite.excitation_commands`), so a lockstep
run of the simulator node with the same seed gives the headless run's joint states.
``softleg-experiment --excite SECONDS --backend ros`` runs it in place of the controller
(:func:`softleg_sim.experiment.ros_nodes.run_ros`, its ``driver``); the recorder records it.
A state whose stamp is not a step of the table (beyond the run, between two steps) is answered
with the last command of the table and logged once: the simulator is not the one the
excitation was made for.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from softleg_control.bags.codec import JointStateDecoder, MessageEncoder
from softleg_control.ros.input_sources import InputSource, subscribe_with_info
from softleg_control.ros.typestore import RclpyTypestore
from softleg_control.topics import COMMANDS, JOINT_STATES

__all__ = ['ExcitationNode', 'NODE_NAME']

NODE_NAME = 'softleg_excitation'

PUBLISHER_DEPTH = 10
"""History [messages] of the command publisher, the controller's
(:data:`softleg_control.ros.controller_node.PUBLISHER_DEPTH`)."""


class ExcitationNode(Node):
    """Publishes ``commands[k]`` [rad] for the joint state of stamp ``k * period_ns`` [ns].

    Parameters
    ----------
    commands : sequence of sequence of float
        The motor commands of the steps ``0 .. N`` [rad], shape (N + 1, motors).
    period_ns : int
        The simulator's step [ns].
    kwargs
        ``rclpy.node.Node``'s (``context``, ``parameter_overrides``: ``use_sim_time``).
    """

    def __init__(self, commands: Sequence[Sequence[float]], period_ns: int, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._commands = [list(map(float, c)) for c in commands]
        self._period_ns = int(period_ns)
        self._encode = MessageEncoder(RclpyTypestore())
        self._decode = JointStateDecoder(self._encode.typestore)
        self._encode.float64_array(self._commands[0])   # the layout built before the run
        self._publisher = self.create_publisher(Float64MultiArray, COMMANDS, PUBLISHER_DEPTH)
        subscription = subscribe_with_info(self, JointState, JOINT_STATES,
                                           self._on_joint_state, 1, raw=True)
        self.input_source = InputSource(self, subscription.topic_name, False)
        self._warned = False

    def _on_joint_state(self, raw: bytes, info: dict) -> None:
        if not self.input_source.accept(info):
            return
        stamp_ns = self._decode(raw)[0]
        step, rest = divmod(stamp_ns, self._period_ns)
        if rest or not 0 <= step < len(self._commands):
            if not self._warned:
                self._warned = True
                self.get_logger().error(
                    f'joint state stamped {stamp_ns} ns is not a step of the excitation '
                    f'({len(self._commands)} steps of {self._period_ns} ns): holding its last '
                    'command')
            step = len(self._commands) - 1
        self._publisher.publish(self._encode.float64_array(self._commands[step]))

