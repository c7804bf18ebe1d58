"""The live view of a session (Foxglove WebSocket): ``bento launch --live``, ``bento-live``."""

#: where the live view listens by default: this host only
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765
