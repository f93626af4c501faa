# The recorder node: records the experiment topics into a rosbag2 bag where `ros2 bag` is not
# installed. Where it is (the Pi), `ros2 bag record` of the same topics gives a bag that
# `spot-gripper analyze` reads the same way.
#
#   install/spot_gripper_ros/lib/spot_gripper_ros/recorder --ros-args \
#       --params-file config/recorder.yaml -p output:=bags/straight_hold_pid_1
#
# Every parameter is read-only: set them at start-up. The bag is made when the node starts; a
# bag that cannot be made or written (the disk full) is ERROR on /diagnostics, the bag closed
# with what it held (it reads back), and exit 1 with one line.
/**:
  ros__parameters:
    # Relative names resolve in the node's namespace. An entry may carry its type
    # (`my/topic:std_msgs/msg/Float64`); other topics' types are discovered from the graph.
    topics:
      - joint_states
      - gripper/reference
      - actuator_bank/command
      - actuator_bank/state
      - phasespace/markers
      - spot/base_pose
      - /diagnostics
    output: ""              # bag directory to create; empty: spot_gripper_<date>-<time>
    storage: mcap           # mcap | sqlite3
    reliability: auto       # auto: reliable if every publisher is | best_effort | reliable
    queue_depth: 100        # history depth of each subscription
    case: ""                # label in the bag metadata; analyze groups trials by it
    flush_period: 1.0       # s between pushes of buffered messages to the file
    discovery_period: 0.5   # s between looks for the types of undiscovered topics
    diagnostics_period: 1.0 # s between status messages on /diagnostics (0: none; a failure
                            # is reported all the same)
