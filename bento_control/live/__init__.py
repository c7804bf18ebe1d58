"""The live view of a session (Foxglove WebSocket): ``bento launch --live``, ``bento-live``."""

import ipaddress
import socket

#: where the live view listens by default: this host only
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765


def loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address) is this host only; False if it cannot be
    resolved (the caller then warns, as for any other address)."""
    try:
        return ipaddress.ip_address(host).is_loopback  # an address, IPv6 too
    except ValueError:
        pass
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False
