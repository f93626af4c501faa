"""Commissioning the gripper: the preflight checks, the calibration fit and the LED check.

Pure logic (no ROS, no bus): :mod:`.preflight` turns what the actuator bank and the
estimator report into a checklist before torque; :mod:`.calibration` fits the servos' zero,
direction, ratio and play from marker angles against servo positions; :mod:`.leds` says which
PhaseSpace LEDs arrive, on which body, and which are missing or swapped.
"""
