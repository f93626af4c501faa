"""What the ``actuator_bank`` node reports: ``/diagnostics`` for the bus and each servo, logs.

:func:`bank_status` is the bank's status (``actuator_bank: bus``): port, connection,
lifecycle state, the command watchdog, the command counters and the Bus Watchdog setting.
:func:`servo_status` is one servo's (``actuator_bank: <joint>``): its fault state,
temperature, voltage, hardware-error bits, torque and bus error counts. Both are built from
what the node and the driver (:mod:`spot_gripper.dynamixel.bank`) know; :func:`log_events`
writes the driver's events to the node's log. Nothing here touches the bus.
"""

from collections.abc import Iterable
from dataclasses import dataclass
import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus

from spot_gripper.dynamixel import control_table as ct
from spot_gripper.dynamixel.bank import GIVEN_UP, RECOVERING, ActuatorBank, BankConfig
from spot_gripper.dynamixel.status import Event, ServoStatus
from spot_gripper.dynamixel.watchdog import CommandWatchdog
from spot_gripper_ros.diagnostics import diagnostic_status
from spot_gripper_ros.suite_description import COMMAND_TOPIC

# Diagnostics warn 10 degC below the servos' factory Temperature Limit (80 degC) and outside
# their factory voltage limits (9.5 ... 16.0 V).
TEMPERATURE_WARN_C = 70.0
VOLTAGE_OK_V = (9.5, 16.0)
# A servo that missed this many reads in a row is reported as not answering.
NOT_ANSWERING_READS = 5


@dataclass
class BankCounters:
    """What the node counts; each only grows."""

    commands: int = 0
    commands_while_inactive: int = 0
    unknown_names: int = 0
    invalid_positions: int = 0
    bus_errors: int = 0
    commands_refused: int = 0  # while more than one publisher is matched
    cycle_stalls: int = 0  # cycles that came far too late (the process stopped)


def bank_status(name: str, config: BankConfig, bank: ActuatorBank | None, *, lifecycle: str,
                autostart: bool, configure_error: str, publishers: int,
                watchdog: CommandWatchdog, watchdog_action: str,
                counters: BankCounters) -> DiagnosticStatus:
    """Return the bank's status.

    ``name`` is the node's name, ``lifecycle`` its state (``active``, ``inactive``,
    ``unconfigured``), ``bank`` the configured driver (None while unconfigured),
    ``configure_error`` the last failed configure, ``publishers`` the commanders matched;
    ``counters`` are the node's counters.
    """
    if bank is None:
        level = DiagnosticStatus.WARN if autostart else DiagnosticStatus.OK
        message = configure_error or 'unconfigured'
    elif not bank.connected:
        level = DiagnosticStatus.ERROR
        message = 'port lost; reconnecting'
    elif publishers > 1:
        level = DiagnosticStatus.ERROR
        message = (f'{publishers} publishers on {COMMAND_TOPIC}: holding position '
                   f'until only one remains')
    elif watchdog.expired:
        level = DiagnosticStatus.WARN
        message = f'command watchdog: {watchdog_action}'
    else:
        level = DiagnosticStatus.OK
        message = lifecycle
    values: dict[str, Any] = {
        'lifecycle': lifecycle,
        'protocol': f'{config.protocol_version}',
        'baud_rate': str(config.baud_rate),
        'commands': str(counters.commands),
        'commands_while_inactive': str(counters.commands_while_inactive),
        'unknown_names': str(counters.unknown_names),
        'invalid_positions': str(counters.invalid_positions),
        'watchdog_expiries': str(watchdog.expiries),
        'bus_errors': str(counters.bus_errors),
        'command_publishers': str(publishers),
        'commands_refused_second_commander': str(counters.commands_refused),
        'cycle_stalls': str(counters.cycle_stalls),
        'bus_watchdog': bus_watchdog_text(config),
    }
    if bank is not None:
        values.update({
            'connected': str(bank.connected).lower(),
            'state_reads': str(bank.state_reads),
            'sync_writes': str(bank.sync_writes),
            'unattributed_crc_errors': str(bank.bus_crc_errors),
            'port_losses': str(bank.port_losses),
            'reconnects': str(bank.reconnects),
        })
    return diagnostic_status(f'{name}: bus', config.port, level, message, values)


def servo_status(name: str, config: BankConfig, servo: ServoStatus,
                 reset_service: str) -> DiagnosticStatus:
    """Return one servo's status; ``reset_service`` is the name of its reset service."""
    errors = servo.error_names(config.protocol_version)
    if servo.state == GIVEN_UP:
        level = DiagnosticStatus.ERROR
        message = (f'given up, torque off: {servo.last_fault}; re-arm with {reset_service} '
                   f'(std_srvs/Trigger) or deactivate and activate')
    elif servo.state == RECOVERING:
        level = DiagnosticStatus.WARN
        message = f'recovering: {servo.last_fault}'
    elif servo.consecutive_failures >= NOT_ANSWERING_READS:
        level = DiagnosticStatus.ERROR
        message = f'not answering ({servo.consecutive_failures} reads)'
    elif errors:
        level = DiagnosticStatus.ERROR
        message = 'hardware error: ' + ', '.join(errors)
    elif servo.consecutive_failures:
        level = DiagnosticStatus.WARN
        message = 'missed a read'
    elif servo.temperature_c >= TEMPERATURE_WARN_C:
        level = DiagnosticStatus.WARN
        message = f'hot: {servo.temperature_c:.0f} degC'
    elif math.isfinite(servo.voltage_v) and \
            not VOLTAGE_OK_V[0] <= servo.voltage_v <= VOLTAGE_OK_V[1]:
        level = DiagnosticStatus.WARN
        message = f'supply {servo.voltage_v:.1f} V outside {VOLTAGE_OK_V} V'
    else:
        level = DiagnosticStatus.OK
        message = 'ok'
    values = {
        'state': servo.state,
        'torque_enabled': str(servo.torque_enabled).lower(),
        'temperature_c': _number(servo.temperature_c),
        'voltage_v': _number(servo.voltage_v),
        'load_fraction': _number(servo.load_fraction),
        'hardware_error': str(servo.hardware_error),
        'hardware_error_names': ','.join(errors),
        'position_ticks': _number(servo.position_ticks),
        'goal_ticks': '' if servo.goal_ticks is None else str(servo.goal_ticks),
        'catching_up': str(servo.catching_up).lower(),
        'timeouts': str(servo.timeouts),
        'crc_errors': str(servo.crc_errors),
        'status_errors': str(servo.status_errors),
        'saturated_commands': str(servo.saturated_commands),
        'faults': str(servo.faults),
        'recoveries': str(servo.recoveries),
        'bus_watchdog_trips': str(servo.bus_watchdog_trips),
        'last_fault': servo.last_fault,
        'model_number': str(servo.model_number),
        'firmware': str(servo.firmware),
    }
    return diagnostic_status(f'{name}: {servo.joint}',
                             f'MX-28 id {servo.servo_id} on {config.port}', level, message,
                             values)


def log_events(logger: Any, events: Iterable[Event]) -> None:
    """Write the driver's events to ``logger`` at their levels."""
    for event in events:  # rclpy ties a severity to each call site: one call per level
        if event.level == 'error':
            logger.error(event.message)
        elif event.level == 'warn':
            logger.warning(event.message)
        else:
            logger.info(event.message)


def bus_watchdog_text(config: BankConfig) -> str:
    """Describe the Bus Watchdog setting for the diagnostics."""
    if config.protocol_version == ct.PROTOCOL_1:
        return ('none: Protocol 1.0 (legacy firmware) has no Bus Watchdog; a dead driver '
                'leaves the servos holding their last goal')
    if not config.bus_watchdog_s:
        return 'off (bus_watchdog: 0)'
    armed_s = ct.bus_watchdog_units(config.bus_watchdog_s) * ct.BUS_WATCHDOG_UNIT_S
    return f'{armed_s:.2f} s: the servos stop if the bus goes silent'


def _number(value: float) -> str:
    return 'nan' if not math.isfinite(value) else f'{value:.3f}'
