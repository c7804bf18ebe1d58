"""pybullet without its C-level chatter: the build banner on import, ``argv[0]=`` on connect.

Both are printed from C, so file descriptors 1 and 2 are pointed at /dev/null around them.
"""
from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def silenced_fds(*fds: int):
    """Redirect the given OS-level file descriptors to /dev/null inside the block."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(null, fd)
        yield
    finally:
        for fd, old in zip(fds, saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(null)


with silenced_fds(1, 2):
    import pybullet  # noqa: E402
    from pybullet_utils import bullet_client  # noqa: E402


def connect(gui: bool = False) -> bullet_client.BulletClient:
    """A new physics client (``p.DIRECT`` unless ``gui``), without the connect chatter."""
    with silenced_fds(1):
        return bullet_client.BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)


__all__ = ["bullet_client", "connect", "pybullet", "silenced_fds"]
