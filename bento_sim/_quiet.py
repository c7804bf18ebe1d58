"""pybullet without its C-level chatter, and its headless clients kept for reuse.

The build banner on import and ``argv[0]=`` on connect are printed from C, so file
descriptors 1 and 2 are pointed at /dev/null around them. A closed arm hands its ``DIRECT``
client back (:func:`release`, after ``resetSimulation``) and the next arm of this process
takes it (:func:`connect`), so a long-lived worker that runs many sessions connects once.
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


#: released DIRECT clients of this process, empty worlds, at most :data:`IDLE_MAX`
_idle: list[bullet_client.BulletClient] = []
IDLE_MAX = 2


def connect(gui: bool = False) -> bullet_client.BulletClient:
    """A physics client (``p.DIRECT`` unless ``gui``): a released one of this process if
    there is one (an empty world: the caller builds its own), else a new one, quietly."""
    while not gui and _idle:
        client = _idle.pop()
        if client._pid == os.getpid():  # a client is not inherited across fork
            return client
    with silenced_fds(1):
        return bullet_client.BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)


def release(client: bullet_client.BulletClient, gui: bool = False) -> None:
    """Empty a client's world and keep it for the next :func:`connect` (GUI clients and
    those beyond :data:`IDLE_MAX` are disconnected)."""
    try:
        if gui or len(_idle) >= IDLE_MAX or client._pid != os.getpid():
            client.disconnect()
            return
        client.resetSimulation()
        _idle.append(client)
    except pybullet.error:  # already disconnected (the physics server is gone)
        pass


__all__ = ["bullet_client", "connect", "pybullet", "release", "silenced_fds"]
