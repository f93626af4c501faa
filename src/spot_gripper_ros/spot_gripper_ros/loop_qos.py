"""The QoS of a reader on the loop: ``qos_profile_sensor_data`` with a deeper queue.

Best effort, volatile, keep last :data:`spot_gripper.topics.LOOP_QUEUE_DEPTH` (rclpy's sensor
profile keeps 5 messages, 21 ms at 240 Hz: a process stalled longer loses frames). The depth
does not take part in matching, so these readers match every writer the sensor profile does.
"""

from rclpy.qos import QoSProfile, qos_profile_sensor_data

from spot_gripper.topics import LOOP_QUEUE_DEPTH

#: the profile of the estimator's markers, the controller's joint_states, the mock's commands
LOOP_QOS = QoSProfile(history=qos_profile_sensor_data.history, depth=LOOP_QUEUE_DEPTH,
                      reliability=qos_profile_sensor_data.reliability,
                      durability=qos_profile_sensor_data.durability)
