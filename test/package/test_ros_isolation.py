"""The DDS isolation settings and the off-loopback RTPS detector."""

from __future__ import annotations

import os
import socket
import struct

from ros_isolation import isolate_environment, rtps_destination


def _udp(payload: bytes, dst_port: int = 7400) -> bytes:
    return struct.pack('!HHHH', 40000, dst_port, 8 + len(payload), 0) + payload


def _ipv4(udp: bytes, dst: str, *, protocol: int = 17, fragment_offset: int = 0) -> bytes:
    header = struct.pack(
        '!BBHHHBBH4s4s',
        0x45, 0, 20 + len(udp), 1, fragment_offset, 1, protocol, 0,
        socket.inet_aton('192.0.2.2'), socket.inet_aton(dst),
    )  # fmt: skip
    return header + udp


def _ipv6(udp: bytes, dst: str) -> bytes:
    header = struct.pack('!IHBB', 6 << 28, len(udp), 17, 1)
    return header + socket.inet_pton(socket.AF_INET6, 'fd00::2') + socket.inet_pton(
        socket.AF_INET6, dst
    ) + udp


def test_rtps_destination_finds_rtps_over_udp() -> None:
    rtps = b'RTPS\x02\x03\x01\x0f' + bytes(12)
    assert rtps_destination(_ipv4(_udp(rtps, 7400), '239.255.0.1'), 0x0800) == '239.255.0.1:7400'
    assert rtps_destination(_ipv6(_udp(rtps, 7412), 'ff02::1'), 0x86DD) == 'ff02::1:7412'


def test_rtps_destination_ignores_other_traffic() -> None:
    rtps = b'RTPS' + bytes(16)
    assert rtps_destination(_ipv4(_udp(b'\x12\x34 dns query'), '192.0.2.1'), 0x0800) is None
    assert rtps_destination(_ipv4(_udp(rtps), '192.0.2.1', protocol=6), 0x0800) is None
    assert rtps_destination(_ipv4(_udp(rtps), '192.0.2.1', fragment_offset=185), 0x0800) is None
    assert rtps_destination(_ipv4(_udp(rtps), '192.0.2.1'), 0x0806) is None
    assert rtps_destination(b'\x45\x00', 0x0800) is None


def test_environment_is_isolated() -> None:
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 1 <= int(os.environ['ROS_DOMAIN_ID']) <= 232
    assert 'ROS_STATIC_PEERS' not in os.environ


def test_isolate_environment_keeps_a_given_domain_and_drops_peers() -> None:
    env = {'ROS_DOMAIN_ID': '17', 'ROS_STATIC_PEERS': '192.0.2.9', 'ROS_LOCALHOST_ONLY': '0'}
    isolate_environment(env)
    assert env == {'ROS_DOMAIN_ID': '17', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    fresh: dict[str, str] = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    isolate_environment(fresh)
    assert fresh['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert 1 <= int(fresh['ROS_DOMAIN_ID']) <= 100


def test_rtps_guard_listens_on_every_other_interface(rtps_guard) -> None:
    others = sorted(name for _, name in socket.if_nameindex() if name != 'lo')
    assert sorted(rtps_guard.interfaces) == others
