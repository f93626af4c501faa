"""End-to-end latency from a bag: capture -> joint estimate -> command -> servo.

Every hop of the pipeline keeps the PhaseSpace capture time in ``header.stamp``
(``docs/architecture.md``, "Stamps"): the bridge stamps ``phasespace/markers`` with it, the
estimator copies it to ``joint_states``, the controller stamps ``actuator_bank/command`` with
the measurement it answers. A bag holds each message's receive time too, so for each topic
``receive_time - stamp`` is the time from capture to that message reaching the recorder, and
matching a command to the measurement with the same stamp gives the controller's share.

Hops reported by :func:`bag_latency` (when the topics are in the bag):

``capture_to_markers``
    ``phasespace/markers`` receive time - stamp (the bridge).
``capture_to_joint_states``
    ``joint_states`` receive time - stamp (bridge + estimator).
``joint_states_to_command``
    command receive time - receive time of the measurement it answers (the controller).
``capture_to_command``
    ``actuator_bank/command`` receive time - stamp: end to end, capture to servo command.
``capture_to_servo_state``
    ``actuator_bank/state`` receive time - stamp, if the actuator bank stamps its state with
    the capture time of the command it applied (otherwise this is its own read latency).

The recorder's clock and the stamping clock must be the same (or synchronised) for the
``capture_to_*`` figures to mean anything; ``joint_states_to_command`` uses receive times only.
Times in seconds.
"""

from collections.abc import Sequence
from dataclasses import asdict, dataclass
import math
from typing import TypeAlias

import numpy as np

from spot_gripper.bags import BagReader, BagSource, opened_bag, read_stamp_topics
from spot_gripper.topics import (
    COMMAND_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    SERVO_STATE_TOPIC,
)

#: A series of times in seconds: a sequence or a 1-D array.
Seconds: TypeAlias = Sequence[float] | np.ndarray

#: (hop name, topic) of the hops measured as receive time - stamp.
STAMPED_HOPS: tuple[tuple[str, str], ...] = (
    ('capture_to_markers', MARKERS_TOPIC),
    ('capture_to_joint_states', JOINT_STATES_TOPIC),
    ('capture_to_command', COMMAND_TOPIC),
    ('capture_to_servo_state', SERVO_STATE_TOPIC),
)


@dataclass(frozen=True)
class LatencyStats:
    """Distribution of one hop's latency, s (NaN fields when there are no samples)."""

    count: int
    median_s: float
    p95_s: float
    p99_s: float
    max_s: float
    mean_s: float

    def as_dict(self) -> dict[str, float | int]:
        """Return the statistics as a plain dictionary."""
        return asdict(self)


def latency_stats(latencies_s: Seconds) -> LatencyStats:
    """Return the distribution of the finite values of ``latencies_s``."""
    values = np.asarray(latencies_s, dtype=np.float64)
    values = values[np.isfinite(values)]
    if not values.size:
        return LatencyStats(0, math.nan, math.nan, math.nan, math.nan, math.nan)
    p50, p95, p99 = np.percentile(values, [50.0, 95.0, 99.0])
    return LatencyStats(int(values.size), float(p50), float(p95), float(p99),
                        float(values.max()), float(values.mean()))


def stamped_latency(stamps_s: Seconds, receive_times_s: Seconds) -> np.ndarray:
    """Return ``receive_time - stamp`` per message (NaN where a message was not stamped)."""
    stamps = np.asarray(stamps_s, dtype=np.float64)
    received = np.asarray(receive_times_s, dtype=np.float64)
    latency = received - stamps
    latency[~(stamps > 0.0)] = np.nan
    return latency


def matched_latency(cause_stamps_s: Seconds, cause_receive_s: Seconds,
                    effect_stamps_s: Seconds, effect_receive_s: Seconds,
                    tolerance_s: float = 1e-6) -> np.ndarray:
    """Return, per effect message, its receive time minus that of the cause with its stamp.

    A command carries the stamp of the measurement it answers; matching stamps (within
    ``tolerance_s``) pairs them. Unmatched effects give NaN.
    """
    cause_stamps = np.asarray(cause_stamps_s, dtype=np.float64)
    cause_receive = np.asarray(cause_receive_s, dtype=np.float64)
    effect_stamps = np.asarray(effect_stamps_s, dtype=np.float64)
    effect_receive = np.asarray(effect_receive_s, dtype=np.float64)
    out = np.full(len(effect_stamps), np.nan)
    if not len(cause_stamps) or not len(effect_stamps):
        return out
    order = np.argsort(cause_stamps, kind='stable')
    sorted_stamps = cause_stamps[order]
    index = np.clip(np.searchsorted(sorted_stamps, effect_stamps), 0, len(sorted_stamps) - 1)
    best = index.copy()
    left = np.clip(index - 1, 0, len(sorted_stamps) - 1)
    closer_left = (np.abs(sorted_stamps[left] - effect_stamps)
                   < np.abs(sorted_stamps[index] - effect_stamps))
    best[closer_left] = left[closer_left]
    matched = np.abs(sorted_stamps[best] - effect_stamps) <= tolerance_s
    out[matched] = effect_receive[matched] - cause_receive[order][best[matched]]
    return out


def bag_latency(bag: BagSource, measured_topic: str = JOINT_STATES_TOPIC,
                command_topic: str = COMMAND_TOPIC) -> dict[str, LatencyStats]:
    """Return ``{hop: LatencyStats}`` for every hop whose topics are in the bag."""
    hops: dict[str, LatencyStats] = {}
    renamed = {JOINT_STATES_TOPIC: measured_topic, COMMAND_TOPIC: command_topic}
    with opened_bag(bag) as reader:
        present = [(hop, renamed.get(topic, topic)) for hop, topic in STAMPED_HOPS
                   if _has_messages(reader, renamed.get(topic, topic))]
        series = read_stamp_topics(reader, [topic for _, topic in present])
        for hop, topic in present:
            hops[hop] = latency_stats(stamped_latency(*series[topic]))
        if measured_topic in series and command_topic in series:
            hops['joint_states_to_command'] = latency_stats(matched_latency(
                *series[measured_topic], *series[command_topic]))
    return hops


def _has_messages(reader: BagReader, topic: str) -> bool:
    resolved = reader.find_topic(topic)
    return resolved is not None and reader.message_counts.get(resolved, 0) > 0
