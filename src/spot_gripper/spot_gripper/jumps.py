"""Telling a lone jump in a stream from a new base that persists.

A value from the network (a capture time, a frame number, a stamp) that jumps away from the
stream it belongs to is either a lone outlier (a stray or lying datagram) or the first frame
of a new base (a restarted server, a clock that was stepped). Nothing in one frame tells them
apart; what follows does. :class:`JumpCandidate` holds the jumped frames that continue one
another; the jump is confirmed once ``frames`` of them, spread over at least ``span_s`` of
local time, have come with no frame of the trusted stream in between (the caller clears the
candidate on every such frame). Until then the caller drops and counts them.
"""

from collections.abc import Callable
from typing import Generic, TypeVar

Value = TypeVar('Value')


class JumpCandidate(Generic[Value]):
    """Jumped frames that continue one another: a new base once they persist.

    Parameters
    ----------
    frames
        How many jumped frames in a row confirm the new base (>= 1).
    span_s
        How long (s, local time) those frames must span, so that a burst of datagrams cannot
        confirm a base on its own.

    """

    def __init__(self, frames: int = 5, span_s: float = 0.0) -> None:
        if not (isinstance(frames, int) and frames >= 1):
            raise ValueError(f'frames must be an integer >= 1, got {frames!r}')
        if not span_s >= 0.0:
            raise ValueError(f'span_s must be >= 0 s, got {span_s!r}')
        self.frames = frames
        self.span_s = float(span_s)
        self._values: list[Value] = []
        self._first_time_s = 0.0

    @property
    def values(self) -> list[Value]:
        """Return the jumped frames held, oldest first."""
        return list(self._values)

    def clear(self) -> None:
        """Forget the held frames (a frame of the trusted stream came, or the jump was taken)."""
        self._values.clear()

    def offer(self, value: Value, time_s: float,
              continues: Callable[[Value, Value], bool]) -> bool:
        """Hold one jumped frame; return whether the new base is now confirmed.

        ``continues(previous, value)`` says whether ``value`` follows the last held frame;
        one that does not starts a new candidate. ``time_s`` is the local time of arrival.
        """
        if not (self._values and continues(self._values[-1], value)):
            self._values = []
            self._first_time_s = time_s
        self._values.append(value)
        return (len(self._values) >= self.frames
                and time_s - self._first_time_s >= self.span_s)
