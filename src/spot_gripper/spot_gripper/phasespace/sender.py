"""Sending marker datagrams over UDP (the forwarder's and the emulator's transmit side)."""

from collections.abc import Sequence
import socket

from spot_gripper.phasespace.datagram import MarkerFrame, encode

DEFAULT_PORT = 31535


def parse_destination(text: str) -> tuple[str, int]:
    """Parse ``HOST:PORT`` (or ``PORT`` alone, meaning 127.0.0.1); raise ``ValueError``."""
    host, _, port = str(text).rpartition(':')
    try:
        number = int(port)
    except ValueError:
        raise ValueError(f'destination {text!r}: expected HOST:PORT') from None
    if not 1 <= number <= 65535:
        raise ValueError(f'destination {text!r}: port must be in 1..65535')
    return (host or '127.0.0.1', number)


class DatagramSender:
    """A UDP socket that sends each datagram to every destination.

    A send that fails (nobody listening, a full buffer) is a lost datagram, as on a real
    network: it is counted in :attr:`send_errors`, never raised.
    """

    def __init__(self, destinations: Sequence[tuple[str, int]]) -> None:
        if not destinations:
            raise ValueError('at least one destination (HOST:PORT) is needed')
        self.destinations = [(str(host), int(port)) for host, port in destinations]
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sent = 0
        self.send_errors = 0

    def send_datagram(self, data: bytes) -> None:
        """Send raw bytes (also used to inject malformed datagrams in tests)."""
        for destination in self.destinations:
            try:
                self._socket.sendto(data, destination)
                self.sent += 1
            except OSError:
                self.send_errors += 1

    def send(self, frame: MarkerFrame) -> None:
        """Encode ``frame`` and send it."""
        self.send_datagram(encode(frame))

    def close(self) -> None:
        """Close the socket."""
        self._socket.close()

    def __enter__(self) -> 'DatagramSender':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
