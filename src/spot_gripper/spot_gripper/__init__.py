"""Core of the SPOT tendon-driven gripper software (pure Python, never imports rclpy).

Modules (see the workspace README and design for the contracts):
``geometry``, ``kinematics``, ``cstm``, ``controllers``, ``maneuvers``, ``plant``,
``phasespace``, ``dynamixel``, ``analysis``, ``bags``, ``cli``; ``config`` finds and validates
parameter files and ``joints`` is the one place that knows the joint names.
"""

__version__ = '0.1.0'
