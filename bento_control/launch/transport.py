"""Who may join the graph: the DDS transports and discovery of the processes we start (ROS-free).

Measured with the Jazzy wheels' Fast DDS 2.14.5 and rmw_fastrtps 8.4.3, in network
namespaces (test/test_netns.py):

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` only turns multicast off: the participant's
  sockets still listen on every address, so a host that names this one in its
  ``ROS_STATIC_PEERS`` joins the graph; and rmw_fastrtps appends its own shared-memory and
  unrestricted UDP transports to a profile's. **Local** (the default): every participant we
  start (nodes, launcher, verbs, the test process) has UDP on 127.0.0.1 only, discovery
  unicast to this host and no shared memory (``config/fastdds.xml``, why there), with the
  range ``SYSTEM_DEFAULT`` so that rmw adds nothing: nothing listens on another address,
  and the graph is unreachable from outside this host.
* **Network** (``--network``): the whitelist is the interface's address (``--interface``;
  every interface without it) and 127.0.0.1, and the participants use the port base
  :data:`NETWORK_PORT_BASE` instead of ROS 2's 7400. Fast DDS accepts any participant whose
  discovery reaches it — there is no allowlist of peers — so a host with ROS 2's standard
  settings is kept out by the ports: its ``ROS_STATIC_PEERS`` naming this host reach no
  socket. With ``--peers`` discovery is unicast to those hosts only (``LOCALHOST`` range
  plus ``ROS_STATIC_PEERS``: nothing is multicast); without, multicast on the interface.
  Nothing authenticates: a host configured like ours joins (README: no DDS Security).
"""
from __future__ import annotations

import fcntl
import ipaddress
import socket
import struct
from collections.abc import Mapping, MutableMapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from bento_control.paths import share_dir

#: the port base of a ``--network`` graph (ROS 2's is 7400): ports 17400 + 250 x domain + ...
NETWORK_PORT_BASE = 17400
#: the highest domain id whose ports fit below 65536 at that base
NETWORK_MAX_DOMAIN = (65535 - 250 - NETWORK_PORT_BASE) // 250
#: the variables naming a Fast DDS XML profiles file: 2.x (Jazzy's 2.14), 3.x
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
_SIOCGIFADDR = 0x8915


class TransportError(ValueError):
    """A network choice that cannot be made (one line: the interface, peer or domain)."""


@dataclass(frozen=True)
class Network:
    """``--network [--interface IF] [--peers HOST,...]``."""

    interface: str | None = None
    peers: tuple[str, ...] = ()


def local_profile() -> Path:
    """The Fast DDS profile of every participant we start on this host: UDP on 127.0.0.1
    only, discovery unicast to this host, no shared memory (why: ``config/fastdds.xml``)."""
    return share_dir() / "config" / "fastdds.xml"


def own_profile(env: Mapping[str, str]) -> bool:
    """Whether ``env`` names a Fast DDS profiles file other than our local graph's (a lab's
    own file, or a ``--network`` graph's)."""
    return bool({env.get(v) for v in PROFILE_VARS} - {None, "", str(local_profile())})


def _name_profile(env: MutableMapping[str, str], profile: Path) -> None:
    """Name ``profile`` in every one of ``env``'s :data:`PROFILE_VARS`."""
    for v in PROFILE_VARS:
        env[v] = str(profile)


def _use_local_profile(env: MutableMapping[str, str]) -> None:
    """:func:`local_profile` in ``env``, with the range ``SYSTEM_DEFAULT`` (under
    ``LOCALHOST`` rmw_fastrtps would add shared memory and unrestricted UDP to it) and no
    static peers (the profile's discovery is unicast to this host only)."""
    _name_profile(env, local_profile())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
    env.pop("ROS_STATIC_PEERS", None)


def local_environment(env: MutableMapping[str, str]) -> None:
    """Configure ``env`` (a process's own, before ``rclpy.init``, or a child's) like our
    local graph's participants (:func:`local_profile`), unless it names a profiles file of
    its own (:func:`own_profile`; kept with the discovery range it comes with)."""
    if not own_profile(env):
        _use_local_profile(env)


def interface_address(name: str) -> str:
    """The IPv4 address of interface ``name``; TransportError naming it if it has none."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            packed = fcntl.ioctl(s.fileno(), _SIOCGIFADDR,
                                 struct.pack("256s", name.encode()[:15]))
        except OSError as err:
            raise TransportError(f"--interface {name}: no such interface with an IPv4 "
                                 f"address ({err.strerror}; see `ip -4 addr`)") from err
    return socket.inet_ntoa(packed[20:24])


def peer_address(peer: str) -> str:
    """An IPv4 address for a ``--peers`` entry (an address or a host name)."""
    try:
        return str(ipaddress.IPv4Address(socket.gethostbyname(peer)))
    except (OSError, ValueError) as err:
        raise TransportError(f"--peers: cannot resolve {peer!r} to an IPv4 address") from err


def network_profile(addresses: Sequence[str]) -> str:
    """The Fast DDS XML of a ``--network`` graph: UDP on ``addresses`` (every interface if
    empty) and shared memory, port base :data:`NETWORK_PORT_BASE`, our writer defaults."""
    whitelist = "".join(f"<address>{a}</address>" for a in addresses)
    udp = (f"<interfaceWhiteList>{whitelist}</interfaceWhiteList>" if addresses else "")
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- Written by bento launch, network option (bento_control.launch.transport). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor><transport_id>bento_udp</transport_id><type>UDPv4</type>{udp}</transport_descriptor>
      <transport_descriptor><transport_id>bento_shm</transport_id><type>SHM</type></transport_descriptor>
    </transport_descriptors>
    <participant profile_name="bento_network" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>bento_udp</transport_id><transport_id>bento_shm</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <port><portBase>{NETWORK_PORT_BASE}</portBase></port>
      </rtps>
    </participant>
    <data_writer profile_name="bento_default_writer" is_default_profile="true">
      <times><heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod></times>
    </data_writer>
  </profiles>
</dds>
"""


def environment(env: Mapping[str, str], network: Network | None, folder: Path,
                domain_id: int | None = None, own_profile: bool = False) -> dict[str, str]:
    """``env`` for the graph's processes: discovery range, static peers and the Fast DDS
    profile of a local graph (``network`` None) or a networked one (written to ``folder``).
    ``own_profile``: the lab names its own profiles file in ``env``: it is kept."""
    out = dict(env)
    out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    out.pop("ROS_STATIC_PEERS", None)
    if network is None:
        if not own_profile:
            _use_local_profile(out)
        return out
    domain = int(out.get("ROS_DOMAIN_ID", 0) if domain_id is None else domain_id)
    if domain > NETWORK_MAX_DOMAIN:
        raise TransportError(f"--network: domain id {domain} is too high for its port "
                             f"base {NETWORK_PORT_BASE} (at most {NETWORK_MAX_DOMAIN})")
    addresses = list(dict.fromkeys([interface_address(network.interface), "127.0.0.1"])) \
        if network.interface else []
    peers = [peer_address(p) for p in network.peers]
    if peers:
        out["ROS_STATIC_PEERS"] = ";".join(peers)
    else:
        out["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
    folder.mkdir(parents=True, exist_ok=True)
    profile = folder / "fastdds.xml"
    profile.write_text(network_profile(addresses))
    if not own_profile:
        _name_profile(out, profile)
    return out
