"""ROS 2 nodes of the SPOT tendon-driven gripper.

Each executable module (``phasespace_bridge``, ``joint_estimator``, ``joint_controller``,
``actuator_bank``, ``mock_hardware``, ``maneuver``, ``recorder``) holds one thin Node that
converts messages to plain values and calls :mod:`spot_gripper`. Shared helpers:
:mod:`.messages` (every message conversion), :mod:`.node_main` (the one ``main()`` pattern),
:mod:`.processes` (starting and stopping node processes), :mod:`.testing` (test probes).
"""
