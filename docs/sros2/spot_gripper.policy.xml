<?xml version="1.0" encoding="UTF-8"?>
<!-- Generated from spot_gripper_ros/interface.py by
     python -m spot_gripper_ros.generated; a test fails when it is stale.
     One enclave per node; each may publish and subscribe to its own topics
     only. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/spot_gripper/phasespace_bridge">
      <profiles>
        <profile ns="/" node="phasespace_bridge">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>phasespace/markers</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/joint_estimator">
      <profiles>
        <profile ns="/" node="joint_estimator">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>joint_states</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>spot/base_pose</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/clock</topic>
            <topic>parameter_events</topic>
            <topic>phasespace/markers</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/joint_controller">
      <profiles>
        <profile ns="/" node="joint_controller">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>actuator_bank/command</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/clock</topic>
            <topic>actuator_bank/state</topic>
            <topic>gripper/reference</topic>
            <topic>joint_states</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
            <service>~enable</service>
            <service>~left_proximal/rearm</service>
            <service>~left_distal/rearm</service>
            <service>~right_proximal/rearm</service>
            <service>~right_distal/rearm</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/actuator_bank">
      <profiles>
        <profile ns="/" node="actuator_bank">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>actuator_bank/state</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
            <topic>~transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>actuator_bank/command</topic>
            <topic>joint_states</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
            <service>~left_proximal/reset</service>
            <service>~left_distal/reset</service>
            <service>~right_proximal/reset</service>
            <service>~right_distal/reset</service>
            <service>~preflight</service>
            <service>~change_state</service>
            <service>~get_available_states</service>
            <service>~get_available_transitions</service>
            <service>~get_state</service>
            <service>~get_transition_graph</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/mock_hardware">
      <profiles>
        <profile ns="/" node="mock_hardware">
          <topics publish="ALLOW">
            <topic>/clock</topic>
            <topic>/diagnostics</topic>
            <topic>actuator_bank/state</topic>
            <topic>parameter_events</topic>
            <topic>phasespace/markers</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>actuator_bank/command</topic>
            <topic>gripper/reference</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/maneuver">
      <profiles>
        <profile ns="/" node="maneuver">
          <topics publish="ALLOW">
            <topic>gripper/reference</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/clock</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
          <services request="ALLOW">
            <service>joint_controller/enable</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/recorder">
      <profiles>
        <profile ns="/" node="recorder">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>parameter_events</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/diagnostics</topic>
            <topic>actuator_bank/command</topic>
            <topic>actuator_bank/state</topic>
            <topic>gripper/reference</topic>
            <topic>joint_states</topic>
            <topic>parameter_events</topic>
            <topic>phasespace/markers</topic>
            <topic>spot/base_pose</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/spot_gripper/ros2_bag_record">
      <profiles>
        <profile ns="/" node="ros2_bag_record">
          <topics publish="ALLOW">
            <topic>parameter_events</topic>
            <topic>rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/diagnostics</topic>
            <topic>actuator_bank/command</topic>
            <topic>actuator_bank/state</topic>
            <topic>gripper/reference</topic>
            <topic>joint_states</topic>
            <topic>parameter_events</topic>
            <topic>phasespace/markers</topic>
            <topic>spot/base_pose</topic>
          </topics>
          <services reply="ALLOW">
            <service>~describe_parameters</service>
            <service>~get_parameter_types</service>
            <service>~get_parameters</service>
            <service>~get_type_description</service>
            <service>~list_parameters</service>
            <service>~set_parameters</service>
            <service>~set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
