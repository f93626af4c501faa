"""Core of the SPOT tendon-driven gripper software (pure Python, never imports rclpy).

Modules (the contracts: the workspace README and ``docs/architecture.md``):
``geometry``, ``kinematics``, ``cstm``, ``controllers``, ``maneuvers``, ``plant``,
``phasespace``, ``dynamixel``, ``analysis``, ``bags``, ``cli``; the cores of the nodes:
``marker_estimator`` (the joint estimator's) and ``stepping`` (the mock's lockstep);
``topics`` names the topic graph (standard library only: the launch files read it too),
``stamps`` holds the stamp arithmetic, ``config`` finds and validates parameter files and
``joints`` is the one place that knows the joint names.
"""

__version__ = '0.1.0'
