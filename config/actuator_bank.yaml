# The MX-28 actuator bank on the robot: four servos (MX(2.0) firmware, Protocol 2.0) winding the
# cables of the four gripper joints. Read by the actuator_bank node (--params-file) and by the
# tests. Commands and state are joint-equivalent angles (rad, positive = closing).
# Transmission per joint: ticks = zero + ratio * angle / (2 pi / 4096); ratio = servo rad per
# joint-equivalent rad (sign = winding direction; winch and joint have the same moment arm, so
# 1.0 until calibrated), zero = servo ticks at command 0. min/max are the command limits (rad);
# the servos' own position limits are set to the same range at configure.
/**:
  ros__parameters:
    port: /dev/ttyUSB0          # or the udev symlink; see config/udev/99-spot-gripper-ftdi.rules
    baud_rate: 1000000          # the servos must already be set to this rate
    protocol_version: 2.0       # 1.0 for servos still on the legacy firmware
    servo_model: MX-28          # or XM430-W350 (Protocol 2.0): the model number is checked
    latency_timer_ms: 1.0       # with the udev rule; 16.0 without it
    return_delay_us: 0          # servo Return Delay Time (factory 500 us)
    operating_mode: position
    profile_velocity: 0.0       # servo rad/s, 0 = no profile (fastest response); at most 5.52
    profile_acceleration: 0.0   # servo rad/s^2, 0 = none (2.0 only)
    bus_watchdog: 0.1           # s, the servos' own Bus Watchdog (register 98, 20 ms steps,
                                # 0.02..2.54; 0 = off): armed when torque goes on, it stops
                                # every servo by itself once no packet has reached it this long
                                # (the node killed, the Pi's USB glitching): 10 cycles at
                                # update_rate 100 Hz, and at least 3 cycles or the node refuses
                                # to start. A tripped servo holds still, torque on, and refuses
                                # goals until the bank clears it. Protocol 2.0 only: the legacy
                                # firmware (1.0) has no Bus Watchdog; set 0 there (a dead node
                                # then leaves the servos holding their last goal)
    shutdown_on_overload: true  # false lets a sustained grasp keep torque (servo unprotected)
    command_timeout: 0.5        # s without actuator_bank/command -> watchdog_action (0.1..10,
                                # always on; changes at run time)
    watchdog_action: hold       # hold | torque_off
    catch_up_rate: 1.0          # joint-equivalent rad/s (0.05..5; changes at run time): after
                                # a stop (activation, a watchdog hold or trip, a stall of the
                                # node, a reconnect, a recovery, a reset) each servo's goal
                                # starts at its present position and moves towards the commands
                                # at most this fast until it meets them; then commands pass as
                                # they are (undisturbed closed loops on the devices mock drive
                                # the servo at up to about 0.8 rad/s with the shipped PID and
                                # 4 rad/s with the tuned presets: bench/bank_slew.py)
    update_rate: 100.0          # Hz: state read + watchdog
    state_rate: 50.0            # Hz: most actuator_bank/state messages per second (the state
                                # is read every cycle; 0 = publish every cycle)
    diagnostics_period: 1.0
    autostart: false            # true: configure + activate at start (servos powered at once)
    reconnect_period: 1.0
    recovery:                   # a servo hardware error (overload, overheating, ...):
      action: reboot            # reboot | torque_off
      max_attempts: 3           # recoveries within reset_after s; then the servo is given up:
                                # torque off, ERROR on /diagnostics, until an operator re-arms
                                # it (ros2 service call /actuator_bank/<joint>/reset
                                # std_srvs/srv/Trigger, or deactivate + activate); a port that
                                # returns or a command after a watchdog torque off does not
      reset_after: 60.0         # s without a fault after which the count starts again
      boot_timeout: 0.5         # s a rebooted servo may stay silent
    preflight:                  # checked at every activation (lifecycle activate, activate:=true,
                                # experiment --robot, autostart) and by the ~/preflight service
                                # (std_srvs/Trigger): every servo answers with no hardware
                                # error, temperature and voltage inside its limits, its position
                                # inside min..max, the audit passes, one commander; a failed
                                # check refuses the activation, named on the log and /diagnostics
      markers: true             # the markers are part of the setup (the robot, the devices mock):
                                # joint_states fresh, each measured angle within tolerance_deg of
                                # its servo's, exactly one commander; false on a bench without
                                # markers (then at most one commander)
      min_joint_state_rate: 20.0  # Hz (1..1000): slowest joint_states accepted over the last
                                  # second (the markers flowing; 50 Hz is the frame rate)
      tolerance_deg: 5.0        # deg (0.5..45): a zero 57 ticks off, a reversed direction away
                                # from 0, a wrong ratio show as more
      override: false           # bench work only: activate despite failed checks (each logged
                                # as overridden); give it with -p preflight.override:=true
    joints: [left_proximal, left_distal, right_proximal, right_distal]
    left_proximal: {id: 1, ratio: 1.0, zero: 2048, min: -2.618, max: 2.618}
    left_distal: {id: 2, ratio: 1.0, zero: 2048, min: -2.618, max: 2.618}
    right_proximal: {id: 3, ratio: 1.0, zero: 2048, min: -2.618, max: 2.618}
    right_distal: {id: 4, ratio: 1.0, zero: 2048, min: -2.618, max: 2.618}
