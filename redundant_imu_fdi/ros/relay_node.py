"""Pass-through relay ``fdi_relay``: the load benchmark's reference (issue 5).

Same parameters file, same input topics, QoS, callbacks and sample-set assembler
(core.assembly.SampleSetAssembler) as fdi_node; per assembled set it publishes one Imu on
``~/fused_imu`` whose angular_velocity.x is the plain mean of the present rates — no
parity, filter or test. The latency ratio fdi_node / relay_node is then the cost of the
FDI alone, and holds on a noisy machine. A plain (not lifecycle) node: it starts at once.
"""
from __future__ import annotations

import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import Imu

from ..config import ConfigError, FdiConfig
from ..core.assembly import SampleSetAssembler
from . import conversions as conv
from .fdi_node import DESCRIPTIONS, _plain, channel_groups, input_qos

NODE_NAME = "fdi_relay"


class RelayNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        from rcl_interfaces.msg import ParameterDescriptor

        defaults = FdiConfig.defaults().to_ros_parameters()
        for name, value in defaults.items():
            self.declare_parameter(name, value, ParameterDescriptor(
                description=DESCRIPTIONS.get(name, ""), dynamic_typing=True))
        self.config = FdiConfig.from_mapping({n: _plain(self.get_parameter(n).value) for n in defaults})
        cfg = self.config
        self.assembler = SampleSetAssembler(cfg.m, cfg.sample_rate, cfg.sync_tolerance, cfg.sync_wait,
                                            cfg.time_jump_threshold, cfg.saturation_limit)
        self._pub = self.create_publisher(Imu, "~/fused_imu", 10)
        self._msg = Imu()
        self._msg.header.frame_id = cfg.body_frame_id
        self._msg.orientation_covariance[0] = -1.0
        self._msg.linear_acceleration_covariance[0] = -1.0
        qos = input_qos(cfg.input_qos)
        self._subs = [
            self.create_subscription(conv.INPUT_TYPES[kind], topic, self._make_callback(channels, kind), qos)
            for topic, kind, channels in channel_groups(cfg)
        ]

    def _make_callback(self, channels: list[tuple[int, str]], kind: str):
        push, publish = self.assembler.push, self._publish
        if kind == "float64":
            clock = self.get_clock()
            ((i, _),) = channels

            def cb(msg):
                sets = push(i, clock.now().nanoseconds * 1e-9, msg.data)
                if sets:
                    publish(sets)
            return cb
        vector = "angular_velocity" if kind == "imu" else "vector"

        def cb(msg):
            st = msg.header.stamp
            t = st.sec + st.nanosec * 1e-9
            v = getattr(msg, vector)
            for i, field in channels:
                sets = push(i, t, getattr(v, field))
                if sets:
                    publish(sets)
        return cb

    def _publish(self, sets) -> None:
        msg = self._msg
        for s in sets:
            msg.header.stamp = conv.sec_to_stamp(s.stamp)
            msg.angular_velocity.x = float(np.nanmean(s.rates)) if s.present.any() else float("nan")
            self._pub.publish(msg)


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    try:
        node = RelayNode()
    except ConfigError as e:
        print(f"relay_node: bad parameter {e}", file=sys.stderr)
        rclpy.shutdown()
        sys.exit(1)
    executor = SingleThreadedExecutor()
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


if __name__ == "__main__":
    main()
