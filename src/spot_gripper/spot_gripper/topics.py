"""The vocabulary of the topic graph, once: topic names, message types, the enumerations.

Standard library only, and importing nothing of the core: the launch files reach it through
:mod:`spot_gripper_ros.suite_description` (which re-exports every name here) in the Python that
``ros2 launch`` runs on the Pi (no numpy, scipy or yaml), and the core (bags, analysis, the
command-line defaults, the laws, the plant, the maneuvers) imports the same names, so a topic,
a type or a choice is spelled in one place. The topic graph and each topic's publishers and
subscribers are in ``docs/architecture.md`` ("Topic graph"); every ``header.stamp`` on these
topics is the PhaseSpace capture time of the frame it derives from ("Stamps"), converted by
:mod:`spot_gripper.stamps`.
"""

#: Topic names as the nodes give them (relative names resolve in the node's namespace).
MARKERS_TOPIC = 'phasespace/markers'
JOINT_STATES_TOPIC = 'joint_states'
BASE_POSE_TOPIC = 'spot/base_pose'
REFERENCE_TOPIC = 'gripper/reference'
COMMAND_TOPIC = 'actuator_bank/command'
SERVO_STATE_TOPIC = 'actuator_bank/state'
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'
#: Messages a reader on the loop (the estimator's markers, the controller's joint_states, the
#: mock's commands) keeps while its node is busy: 30 frames, 125 ms at 240 Hz, so a stall of a
#: process of about 100 ms drops no frame (rclpy's ``qos_profile_sensor_data`` keeps 5,
#: 21 ms). Best effort and volatile like that profile, so the readers match the same writers.
LOOP_QUEUE_DEPTH = 30
#: The controller's ON/OFF switch (its ``~/enable``) as the maneuver calls it.
ENABLE_SERVICE = 'joint_controller/enable'
#: The actuator bank's operator reset of one servo given up (``{joint}``: the joint's name).
SERVO_RESET_SERVICE = '~/{joint}/reset'
#: The controller's operator re-arm of one joint its supervisor tripped (``{joint}``).
REARM_SERVICE = '~/{joint}/rearm'
#: The actuator bank's preflight: the checklist before torque, without activating.
PREFLIGHT_SERVICE = '~/preflight'

#: Message and service types, as ``ros2 topic info`` spells them.
JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
MARKERS_TYPE = 'sensor_msgs/msg/PointCloud2'
POSE_TYPE = 'geometry_msgs/msg/PoseStamped'
DIAGNOSTICS_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
ENABLE_TYPE = 'std_srvs/srv/SetBool'
SERVO_RESET_TYPE = 'std_srvs/srv/Trigger'
REARM_TYPE = 'std_srvs/srv/Trigger'
PREFLIGHT_TYPE = 'std_srvs/srv/Trigger'
#: The types inside a stamped message: its ``header`` and the header's ``stamp``.
HEADER_TYPE = 'std_msgs/msg/Header'
TIME_TYPE = 'builtin_interfaces/msg/Time'

#: What an experiment records (``config/recorder.yaml``'s ``topics``; a test keeps them equal).
RECORDED_TOPICS = (JOINT_STATES_TOPIC, REFERENCE_TOPIC, COMMAND_TOPIC, SERVO_STATE_TOPIC,
                   MARKERS_TOPIC, BASE_POSE_TOPIC, DIAGNOSTICS_TOPIC)
#: Message type of each topic of the graph.
TOPIC_TYPES: dict[str, str] = {
    MARKERS_TOPIC: MARKERS_TYPE,
    JOINT_STATES_TOPIC: JOINT_STATE_TYPE,
    BASE_POSE_TOPIC: POSE_TYPE,
    REFERENCE_TOPIC: JOINT_STATE_TYPE,
    COMMAND_TOPIC: JOINT_STATE_TYPE,
    SERVO_STATE_TOPIC: JOINT_STATE_TYPE,
    DIAGNOSTICS_TOPIC: DIAGNOSTICS_TYPE,
    CLOCK_TOPIC: CLOCK_TYPE,
}

#: The joint control laws (``config/controllers/<law>.yaml``; ``controllers.LAWS`` builds them).
CONTROLLERS: tuple[str, ...] = ('none', 'pid', 'indirect', 'l1')
#: Arm configurations of the simulated robot (the paper's Sec. V.B.1 cases).
ARMS: tuple[str, ...] = ('straight', 'bent', 'moving')
#: The paper's Table 2 references.
MANEUVERS: tuple[str, ...] = ('hold', 'sine')
#: How the mock keeps time: real, ``/clock`` at a real-time factor, or lockstep.
TIME_MODES: tuple[str, ...] = ('real', 'sim', 'lockstep')
