"""The command watchdog: notice when commands stop arriving.

Time is an argument (seconds on any monotonic clock), so the logic is tested with injected
time. The watchdog arms at the first command after :meth:`CommandWatchdog.reset`: a bank that
has never been commanded holds the position it was activated at, which is already safe.
"""

WATCHDOG_ACTIONS = ('hold', 'torque_off')


class CommandWatchdog:
    """Report, once per silence, that no command has arrived for ``timeout_s``.

    Parameters
    ----------
    timeout_s
        Allowed silence, s; 0 disables the watchdog.

    """

    def __init__(self, timeout_s: float) -> None:
        if not timeout_s >= 0.0:
            raise ValueError(f'command timeout must be >= 0 s, got {timeout_s!r}')
        self.timeout_s = float(timeout_s)
        self._last: float | None = None
        self._expired = False
        self.expiries = 0

    @property
    def armed(self) -> bool:
        """Whether a command has been seen since the last reset."""
        return self._last is not None

    @property
    def expired(self) -> bool:
        """Whether the watchdog has fired and no command has arrived since."""
        return self._expired

    def feed(self, now: float) -> bool:
        """Record a command at ``now``; return True if this ends an expiry (commands resume)."""
        resumed = self._expired
        self._last = now
        self._expired = False
        return resumed

    def reset(self) -> None:
        """Disarm (on activation and deactivation)."""
        self._last = None
        self._expired = False

    def poll(self, now: float) -> bool:
        """Return True exactly once when the silence since the last command passes the timeout."""
        if self.timeout_s == 0.0 or self._last is None or self._expired:
            return False
        if now - self._last > self.timeout_s:
            self._expired = True
            self.expiries += 1
            return True
        return False
