"""The transmission between a joint-equivalent angle and an MX-28's position in ticks.

A gripper joint is driven through a winch and a cable-sheath transmission; the controller
commands the CSTM input as a *joint-equivalent* angle (rad). The servo turns ``ratio`` servo
radians per joint-equivalent radian (the sign gives the winding direction) and sits at
``zero`` ticks for command 0::

    ticks = zero + ratio * angle_rad / RAD_PER_TICK

Commands are clamped to the joint's ``[min_rad, max_rad]`` and then to the servo's tick range,
so nothing outside either reaches the wire (``ros2_control``'s ``SimpleTransmission`` does the
same with a reduction and an offset).
"""

from dataclasses import dataclass
import math

from spot_gripper.dynamixel.control_table import RAD_PER_TICK


@dataclass(frozen=True)
class Transmission:
    """Joint-equivalent radians <-> servo ticks for one joint.

    Attributes
    ----------
    ratio
        Servo radians per joint-equivalent radian; negative reverses the direction.
    zero
        Servo ticks at command 0.
    min_rad, max_rad
        Command limits, joint-equivalent radians.
    tick_limits
        The servo's own position range, ticks (inclusive).

    """

    ratio: float
    zero: int
    min_rad: float
    max_rad: float
    tick_limits: tuple[int, int] = (0, 4095)

    def __post_init__(self) -> None:
        if not math.isfinite(self.ratio) or self.ratio == 0.0:
            raise ValueError(f'ratio must be finite and non-zero, got {self.ratio!r}')
        if not (math.isfinite(self.min_rad) and math.isfinite(self.max_rad)) \
                or self.min_rad >= self.max_rad:
            raise ValueError(f'min ({self.min_rad!r}) must be below max ({self.max_rad!r})')
        low, high = self.tick_limits
        if low >= high:
            raise ValueError(f'tick limits {self.tick_limits} are empty')

    def to_ticks(self, angle_rad: float) -> float:
        """Return the (fractional, unclamped) servo ticks for a joint-equivalent angle."""
        return self.zero + self.ratio * angle_rad / RAD_PER_TICK

    def to_joint(self, ticks: float) -> float:
        """Return the joint-equivalent angle (rad) for a servo position in ticks."""
        return (ticks - self.zero) * RAD_PER_TICK / self.ratio

    def velocity_to_joint(self, servo_rad_s: float) -> float:
        """Return joint-equivalent rad/s for a servo shaft speed in rad/s."""
        return servo_rad_s / self.ratio

    def command_ticks(self, angle_rad: float) -> tuple[int, bool]:
        """Return ``(goal ticks, saturated)`` for a command, clamped to both ranges.

        Raises ``ValueError`` for a non-finite command (a NaN must never become a goal).
        """
        if not math.isfinite(angle_rad):
            raise ValueError(f'command must be finite, got {angle_rad!r}')
        clamped = min(max(angle_rad, self.min_rad), self.max_rad)
        ticks = int(round(self.to_ticks(clamped)))
        low, high = self.tick_limits
        limited = min(max(ticks, low), high)
        saturated = clamped != angle_rad or limited != ticks
        return limited, saturated

    def clamp_ticks(self, ticks: float) -> int:
        """Return ``ticks`` rounded and clamped into the command range mapped to ticks."""
        low, high = self.tick_range()
        return int(min(max(round(ticks), low), high))

    def tick_range(self) -> tuple[int, int]:
        """Return the command limits as servo ticks ``(low, high)``, within the servo range."""
        a = int(round(self.to_ticks(self.min_rad)))
        b = int(round(self.to_ticks(self.max_rad)))
        low, high = min(a, b), max(a, b)
        return max(low, self.tick_limits[0]), min(high, self.tick_limits[1])
