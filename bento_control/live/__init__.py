"""The live view of a session (Foxglove WebSocket): ``bento launch --live``, ``bento-live``
(where it listens by default: :data:`bento_control.graph.nodes.LIVE_HOST`, ``LIVE_PORT``)."""

import ipaddress
import socket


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
