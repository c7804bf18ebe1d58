"""Hosts for the network tests: Linux network namespaces joined by a bridge, made and removed
by the test (root only). Each host has ``lo`` up, one interface ``eth0`` with its own address
10.231.0.<n>/24 and a multicast route; the bridge lives in a namespace of its own, so nothing
of the machine's own network is touched and no other address is ever used."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Mapping, Sequence

from bento_control.launch.procs import _die_with_parent

SUBNET = "10.231.0"


def cannot_make_namespaces() -> str | None:
    """Why this machine cannot run the tests (one line), or None if it can."""
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs as root)"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    probe = f"bswprobe{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode:
        return f"`ip netns add` failed: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def remove_stale() -> None:
    """Namespaces an earlier test process made and could not remove (it was killed)."""
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    for name in {m.group(0) for m in re.finditer(r"\bbsw(\d+)[a-z]+\b", listed)}:
        pid = int(re.match(r"bsw(\d+)", name).group(1))
        if pid != os.getpid() % 100000 and not any(
                p.isdigit() and int(p) % 100000 == pid for p in os.listdir("/proc")):
            subprocess.run(["ip", "netns", "del", name], capture_output=True)


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


class Hosts:
    """Hosts ``names`` (a, b, c, ...) on one bridge: ``address[name]``, :meth:`popen`."""

    def __init__(self, names: Sequence[str]) -> None:
        remove_stale()
        tag = f"bsw{os.getpid() % 100000}"
        self.ns = {n: f"{tag}{n}" for n in names}
        self.switch = f"{tag}sw"
        self.address = {n: f"{SUBNET}.{i + 1}" for i, n in enumerate(names)}
        self.made: list[str] = []
        try:
            for ns in (self.switch, *self.ns.values()):
                _ip("netns", "add", ns)
                self.made.append(ns)
                _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", self.switch, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip("-n", self.switch, "link", "set", "br0", "up")
            for n, ns in self.ns.items():
                port = f"port_{n}"
                _ip("-n", self.switch, "link", "add", port, "type", "veth", "peer", "name", "eth0",
                    "netns", ns)
                _ip("-n", self.switch, "link", "set", port, "master", "br0", "up")
                _ip("-n", ns, "addr", "add", f"{self.address[n]}/24", "dev", "eth0")
                _ip("-n", ns, "link", "set", "eth0", "up")
                _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "eth0")
        except Exception:
            self.close()
            raise

    def popen(self, host: str, argv: Sequence[str], env: Mapping[str, str],
              **kwargs) -> subprocess.Popen:
        """``argv`` on ``host`` (its network namespace), with ``env``; it dies with this
        process (``ip netns exec`` execs it, keeping the parent-death signal)."""
        return subprocess.Popen(["ip", "netns", "exec", self.ns[host], *argv], env=dict(env),
                                preexec_fn=_die_with_parent, **kwargs)

    def close(self) -> None:
        """Remove every namespace (their interfaces and the bridge go with them)."""
        for ns in reversed(self.made):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        self.made = []

    def __enter__(self) -> Hosts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
