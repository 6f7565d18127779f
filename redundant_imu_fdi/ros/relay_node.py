"""
Pass-through relay ``fdi_relay``: the load benchmark's reference.

Same parameters file, same input topics, QoS, callbacks and sample-set assembler
(core.assembly.SampleSetAssembler) as fdi_node; per assembled set it publishes one Imu on
``~/fused_imu`` whose angular_velocity.x is the plain mean of the present rates — no
parity, filter or test. The latency ratio fdi_node / relay_node is then the cost of the
FDI alone, and holds on a noisy machine. A plain (not lifecycle) node: it starts at once.
``fast_io`` chooses its input and output paths as it does fdi_node's (ros/fast_io.py).
"""
from __future__ import annotations

import sys
import threading

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

from . import conversions as conv
from . import fast_io
from .fdi_node import make_executor
from .inputs import channel_groups, input_qos, message_callback
from .names import check_topics
from .parameters import NodeParameters
from ..config import ConfigError, FdiConfig, unknown_parameters_error
from ..core.assembly import SampleSetAssembler

NODE_NAME = 'fdi_relay'


class RelayNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        params = NodeParameters(self)  # fdi_node's declarations (params_spec)
        unknown = set(self._parameter_overrides) - set(self._parameters)
        if unknown:  # refused as fdi_node refuses them
            raise unknown_parameters_error(unknown)
        self.config = FdiConfig.from_mapping(params.mapping())
        check_topics(self.config, self.get_name(), self.get_namespace())
        cfg = self.config
        self.assembler = SampleSetAssembler(
            cfg.m,
            cfg.sample_rate,
            cfg.sync_tolerance,
            cfg.sync_wait,
            cfg.time_jump_threshold,
            cfg.saturation_limit,
        )
        self._pub = self.create_publisher(Imu, '~/fused_imu', 10)
        # the Imu the relay publishes (frame, covariance[0] = -1 flags); with fast_io
        # serialized once and patched per set: the same per-epoch work as fdi_node's
        frame = cfg.body_frame_id
        self._serialize = (fast_io.FusedImuSerializer(frame) if cfg.fast_io
                           else lambda r: conv.fused_imu_msg(r, frame))
        self._bad_messages = 0
        push, publish = self.assembler.push, self._publish

        def process(i: int, stamp: float, value: float) -> None:  # per sample: locals only
            sets = push(i, stamp, value)
            if sets:
                publish(sets)
        self._process = process
        qos = input_qos(cfg.input_qos, cfg.sample_rate)
        self._inputs = fast_io.InputLoop(self, threading.Lock())  # fdi_node's input thread
        # the gyros: its assembler's m
        for topic, kind, channels in channel_groups(cfg, accel=False):
            msgtype = conv.INPUT_TYPES[kind]
            if cfg.fast_io:
                self._inputs.subscribe(msgtype, topic, self._make_callback(channels, kind), qos)
            else:
                self.create_subscription(msgtype, topic, message_callback(
                    kind, channels, self._process, self.get_clock()), qos)
        self._inputs.start()  # nothing to start without fast_io

    def _make_callback(self, channels: list[tuple[int, str]], kind: str):
        """fdi_node's raw input path (fast_io.raw_input_callback) into the assembler alone."""
        msgtype = conv.INPUT_TYPES[kind]

        def decode(data):
            try:
                return deserialize_message(data, msgtype)
            except Exception as e:  # noqa: BLE001
                self._bad_messages += 1
                self.get_logger().error(
                    f'undecodable {kind} message dropped: {e}', throttle_duration_sec=5.0
                )
                return None

        return fast_io.raw_input_callback(kind, channels, self._process, decode, self.get_clock())

    def destroy_node(self) -> None:
        self._inputs.stop()
        super().destroy_node()

    def _publish(self, sets) -> None:
        out = _RelayResult()
        for s in sets:
            out.stamp = s.stamp
            out.fused_rate[0] = float(np.nanmean(s.rates)) if s.present.any() else float('nan')
            self._pub.publish(self._serialize(out))


class _RelayResult:
    """What FusedImuSerializer reads: the relay's mean in x, zero covariance."""

    def __init__(self) -> None:
        self.stamp = 0.0
        self.fused_rate = np.zeros(3)
        self.fused_covariance = np.zeros(9)


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    try:
        node = RelayNode()
    except ConfigError as e:
        print(f'relay_node: bad parameter {e}', file=sys.stderr)
        rclpy.shutdown()
        sys.exit(1)
    if node.config.fast_io:
        fast_io.tune_interpreter()  # as fdi_node's main() does
    executor = make_executor()  # fdi_node's: both nodes spin alike
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == '__main__':
    main()
