"""Keeping the CPUs out of deep idle states while a real-time session runs (Linux PM QoS).

A CPU that idles in a deep C-state (or, in a VM, halts its vCPU) takes tens to hundreds of
µs to wake, on every hop of the command path. Writing a 32-bit 0 to ``/dev/cpu_dma_latency``
asks the kernel for no wake-up latency — idle CPUs poll instead — for as long as the file
stays open (the kernel's PM QoS interface, ``Documentation/power/pm_qos_interface.rst``;
``cyclictest`` does the same). Root only by default; elsewhere :func:`hold` returns None
and the session runs as before.
"""
from __future__ import annotations

import logging
import os
import struct
from pathlib import Path

log = logging.getLogger(__name__)

DEVICE = Path("/dev/cpu_dma_latency")


class Hold:
    """An open ``/dev/cpu_dma_latency`` holding ``latency_us``; :meth:`release` (or the
    process's end) lets the CPUs idle as before. Use as a context manager."""

    def __init__(self, fd: int, latency_us: int) -> None:
        self.fd, self.latency_us = fd, latency_us

    def release(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def __enter__(self) -> Hold:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def hold(latency_us: int = 0, device: str | os.PathLike = DEVICE) -> Hold | None:
    """Ask for at most ``latency_us`` µs of CPU wake-up latency until released; None (and a
    debug line) where the device is missing or not writable."""
    try:
        fd = os.open(device, os.O_WRONLY | os.O_CLOEXEC)
    except OSError as err:
        log.debug("cannot hold %s: %s", device, err)
        return None
    try:
        os.write(fd, struct.pack("i", int(latency_us)))
    except OSError as err:
        os.close(fd)
        log.debug("cannot write %s: %s", device, err)
        return None
    return Hold(fd, int(latency_us))


def current(device: str | os.PathLike = DEVICE) -> int | None:
    """The latency (µs) the kernel holds now, from every holder (None if unreadable)."""
    try:
        data = Path(device).read_bytes()
    except OSError:
        return None
    return struct.unpack("i", data[:4])[0] if len(data) >= 4 else None
