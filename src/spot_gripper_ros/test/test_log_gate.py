"""The gate in front of a throttled log call: shut only while the logger would stay quiet."""

import time

import rclpy
from rclpy.context import Context
from rclpy.node import Node

from spot_gripper_ros import log_gate as module
from spot_gripper_ros.log_gate import LogGate, log_gate


def test_the_gate_opens_a_period_after_the_call_that_logged(monkeypatch):
    now = [1_000_000_000_000]
    monkeypatch.setattr(module.time, 'time_ns', lambda: now[0])
    gate = LogGate(5.0)
    assert gate.open()                 # nothing logged yet
    gate.record(False)                 # the logger stayed quiet: still open
    now[0] += 1
    assert gate.open()
    gate.record(True)                  # logged at the check just made
    logged_at = now[0]
    for later_ns in (0, 1, 1_000_000_000, 4_999_999_999):
        now[0] = logged_at + later_ns
        assert not gate.open()
    now[0] = logged_at + 5_000_000_000
    assert gate.open()


def test_a_gated_call_site_logs_when_the_throttled_logger_alone_logs():
    context = Context()
    rclpy.init(context=context)
    try:
        node = Node('log_gate_probe', context=context)
        logger = node.get_logger()
        ungated, gated = [], []
        for burst in range(2):
            if burst:
                time.sleep(1.1)        # past the period: each logs once more
            for _ in range(20):        # well within the period
                ungated.append(bool(logger.warning('ungated', throttle_duration_sec=1.0)))
                gate = log_gate(node, 'site', 1.0)
                logged = False
                if gate.open():
                    logged = bool(logger.warning('gated', throttle_duration_sec=1.0))
                    gate.record(logged)
                gated.append(logged)
        assert log_gate(node, 'site', 1.0) is gate   # one gate per owner and site
        assert gated == ungated
        assert [i for i, logged in enumerate(gated) if logged] == [0, 20]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
