"""DDS isolation for the test run: environment settings and an off-loopback RTPS guard.

:func:`isolate_environment` sets the variables that keep Fast DDS on loopback.
:class:`RtpsGuard` listens (AF_PACKET, needs CAP_NET_RAW, i.e. root) on every network
interface except ``lo`` and records every *outgoing* UDP datagram whose payload starts
with the RTPS magic ``b'RTPS'``: any such packet is DDS traffic leaving loopback.
"""

from __future__ import annotations

import os
import socket
import struct
import threading
import warnings

__all__ = ['RtpsGuard', 'isolate_environment', 'rtps_destination']

_ETH_P_ALL = 0x0003
_ETH_P_IP = 0x0800
_ETH_P_IPV6 = 0x86DD
_PACKET_OUTGOING = 4
_IPPROTO_UDP = 17
_RTPS_MAGIC = b'RTPS'
_UDP_HEADER = 8

# Variables that could add peers or transports beyond loopback.
_REMOVED = (
    'ROS_STATIC_PEERS',
    'ROS_LOCALHOST_ONLY',
    'ROS_DISCOVERY_SERVER',
    'FASTRTPS_DEFAULT_PROFILES_FILE',
    'FASTDDS_DEFAULT_PROFILES_FILE',
)


def isolate_environment(environ: dict[str, str] | os._Environ = os.environ) -> None:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` in ``environ``.

    An existing non-empty ``ROS_DOMAIN_ID`` (the Makefile sets one per run) is kept;
    otherwise it becomes ``pid % 100 + 1`` (1..100 keep Fast DDS port numbers valid).
    """
    environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if not environ.get('ROS_DOMAIN_ID'):
        environ['ROS_DOMAIN_ID'] = str(os.getpid() % 100 + 1)
    for name in _REMOVED:
        environ.pop(name, None)


def rtps_destination(packet: bytes, ethertype: int) -> str | None:
    """Return ``'address:port'`` if ``packet`` is a UDP datagram carrying RTPS, else None.

    Args:
        packet: Network-layer packet (IPv4 or IPv6 header first), as AF_PACKET/SOCK_DGRAM
            delivers it.
        ethertype: Its link-layer protocol number (0x0800 IPv4, 0x86DD IPv6).
    """
    if ethertype == _ETH_P_IP and len(packet) >= 20:
        header_len = (packet[0] & 0x0F) * 4
        fragment_offset = struct.unpack_from('!H', packet, 6)[0] & 0x1FFF
        if packet[9] != _IPPROTO_UDP or fragment_offset:
            return None
        address = socket.inet_ntop(socket.AF_INET, packet[16:20])
    elif ethertype == _ETH_P_IPV6 and len(packet) >= 40:
        # Extension headers are not followed: DDS does not use them.
        header_len = 40
        if packet[6] != _IPPROTO_UDP:
            return None
        address = socket.inet_ntop(socket.AF_INET6, packet[24:40])
    else:
        return None
    udp = packet[header_len:]
    if len(udp) < _UDP_HEADER + len(_RTPS_MAGIC):
        return None
    if udp[_UDP_HEADER : _UDP_HEADER + len(_RTPS_MAGIC)] != _RTPS_MAGIC:
        return None
    port = struct.unpack_from('!H', udp, 2)[0]
    return f'{address}:{port}'


class RtpsGuard:
    """Record RTPS packets sent out of any interface but ``lo`` while it runs."""

    def __init__(self) -> None:
        self.leaks: list[str] = []
        self.interfaces: list[str] = []
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._lock = threading.Lock()

    def start(self) -> RtpsGuard:
        """Open one capture socket per non-loopback interface; warn if none can be opened."""
        for _, name in socket.if_nameindex():
            if name == 'lo':
                continue
            try:
                sock = socket.socket(socket.AF_PACKET, socket.SOCK_DGRAM, socket.htons(_ETH_P_ALL))
                sock.bind((name, 0))
            except OSError as err:
                warnings.warn(f'RTPS guard cannot listen on {name}: {err}', stacklevel=2)
                continue
            sock.settimeout(0.2)
            thread = threading.Thread(target=self._listen, args=(sock, name), daemon=True)
            self.interfaces.append(name)
            self._threads.append(thread)
            thread.start()
        return self

    def _listen(self, sock: socket.socket, name: str) -> None:
        with sock:
            while not self._stop.is_set():
                try:
                    packet, (_, ethertype, pkttype, _, _) = sock.recvfrom(65535)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if pkttype != _PACKET_OUTGOING:
                    continue
                destination = rtps_destination(packet, ethertype)
                if destination is not None:
                    with self._lock:
                        self.leaks.append(f'{name} -> {destination}')

    def stop(self) -> list[str]:
        """Stop listening; return the leaks seen (``'<iface> -> <address>:<port>'``)."""
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        with self._lock:
            return list(self.leaks)
