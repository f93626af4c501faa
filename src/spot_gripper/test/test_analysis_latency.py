"""End-to-end latency from the stamps and receive times of a bag."""

import numpy as np
import pytest

from spot_gripper.analysis.latency import (
    bag_latency,
    latency_stats,
    matched_latency,
    stamped_latency,
)
from spot_gripper.bags import BagWriter, joint_state_message


def test_each_hop_of_a_synthetic_pipeline_is_measured(tmp_path):
    # capture -> joint_states 3 ms (+ jitter), joint_states -> command 2 ms; a dropped
    # measurement leaves one command unanswered-for; one command answers nothing recorded.
    rng = np.random.default_rng(3)
    estimate = 0.003 + rng.uniform(0.0, 0.0005, 200)
    with BagWriter(tmp_path / 'pipeline', storage='mcap') as bag:
        bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        bag.add_topic('/actuator_bank/command', 'sensor_msgs/msg/JointState')
        for k in range(200):
            capture = 500.0 + 0.02 * k
            received = capture + estimate[k]
            if k != 50:
                bag.write('/joint_states', int(received * 1e9),
                          joint_state_message(['left_proximal'], [0.0], stamp=capture))
            bag.write('/actuator_bank/command', int((received + 0.002) * 1e9),
                      joint_state_message(['left_proximal'], [0.0], stamp=capture))
    hops = bag_latency(tmp_path / 'pipeline')
    assert set(hops) == {'capture_to_joint_states', 'capture_to_command',
                         'joint_states_to_command'}
    measured = np.delete(estimate, 50)
    assert hops['capture_to_joint_states'].count == 199
    assert hops['capture_to_joint_states'].median_s == pytest.approx(np.median(measured),
                                                                     abs=2e-9)
    assert hops['capture_to_joint_states'].max_s == pytest.approx(measured.max(), abs=2e-9)
    assert hops['joint_states_to_command'].count == 199
    assert hops['joint_states_to_command'].median_s == pytest.approx(0.002, abs=2e-9)
    assert hops['capture_to_command'].median_s == pytest.approx(np.median(estimate) + 0.002,
                                                                abs=2e-9)


def test_unstamped_and_unmatched_messages_do_not_count():
    latency = stamped_latency([0.0, 10.0, 11.0], [5.0, 10.5, 11.25])
    assert np.isnan(latency[0]) and list(latency[1:]) == [0.5, 0.25]
    stats = latency_stats(latency)
    assert stats.count == 2 and stats.median_s == pytest.approx(0.375)
    pairs = matched_latency([1.0, 2.0], [1.1, 2.1], [2.0, 3.0], [2.5, 3.5])
    assert pairs[0] == pytest.approx(0.4) and np.isnan(pairs[1])
    assert latency_stats([]).count == 0
