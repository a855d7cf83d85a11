"""An intruder on the rig's network, for the network-namespace test of
tests/hardware_loop.rs (an_intruder_on_another_host_changes_nothing): it knows the master's
and the robot's addresses and ports but cannot see their traffic (another host on
the same switch), and it has a raw socket, so it forges the source address of
either peer. Until it is stopped (SIGTERM) it sends, every 2 ms, frames
of protocol version 2 that would move the robot, end the session or poison the
sequence check if either side took them, and, from its own address, a hello and a
command of a session of its own. On SIGTERM it prints how many datagrams it sent to
each side, as JSON, and exits.

    python3 intruder.py ROBOT_IP:PORT MASTER_IP:PORT
"""

import json
import os
import random
import signal
import socket
import struct
import sys
import time
import zlib

MAGIC = b"RHAP"
VERSION = 2
HELLO, COMMAND, REPLY, HEARTBEAT, BYE = 1, 4, 5, 6, 8


def frame(kind, sequence, session, aux=0, payload=b"", echo=0):
    """A version-2 frame (136 bytes) with a valid CRC."""
    head = struct.pack(
        "<4sHBBIIQQI", MAGIC, VERSION, kind, 0, sequence, echo, 0, session, aux
    )
    body = head + payload.ljust(96, b"\0")
    return body + struct.pack("<I", zlib.crc32(body))


def random_frame(rng):
    """Random fields behind a valid magic, version and CRC."""
    body = bytearray(rng.randbytes(132))
    body[0:4] = MAGIC
    body[4:6] = struct.pack("<H", VERSION)
    body[6] = rng.randint(1, 8)
    body[7] = 0
    return bytes(body) + struct.pack("<I", zlib.crc32(bytes(body)))


def hello(session):
    payload = b"manipulator".ljust(16, b"\0") + struct.pack("<dd", 1e-3, 1.0)
    return frame(HELLO, 1, session, payload=payload)


def checksum(data):
    if len(data) % 2:
        data += b"\0"
    s = sum(struct.unpack(f"!{len(data) // 2}H", data))
    s = (s >> 16) + (s & 0xFFFF)
    s += s >> 16
    return ~s & 0xFFFF


def spoofed(src, dst, payload):
    """An IPv4/UDP datagram from `src` (ip, port) to `dst`, built by hand."""
    udp_len = 8 + len(payload)
    total = 20 + udp_len
    ip = struct.pack(
        "!BBHHHBBH4s4s",
        0x45, 0, total, random.randint(0, 0xFFFF), 0, 64, socket.IPPROTO_UDP, 0,
        socket.inet_aton(src[0]), socket.inet_aton(dst[0]),
    )
    ip = ip[:10] + struct.pack("!H", checksum(ip)) + ip[12:]
    udp = struct.pack("!HHHH", src[1], dst[1], udp_len, 0)  # no UDP checksum
    return ip + udp + payload


def address(text):
    host, port = text.rsplit(":", 1)
    return host, int(port)


def main():
    robot, master = address(sys.argv[1]), address(sys.argv[2])
    raw = socket.socket(socket.AF_INET, socket.SOCK_RAW, socket.IPPROTO_RAW)
    own = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rng = random.Random(0x1D)
    sent = {"to_robot": 0, "to_master": 0, "own_hellos": 0}

    def stop(*_):
        print(json.dumps(sent), flush=True)
        os._exit(0)

    signal.signal(signal.SIGTERM, stop)
    print("ready", flush=True)
    k = 0
    while True:
        session = rng.getrandbits(64) | 1
        huge = (1 << 31) + k
        values = struct.pack("<12d", *([0.3] * 12))
        # As the master: a command, a heartbeat, a bye, a hello, random fields.
        for f in (
            frame(COMMAND, huge, session, payload=values),
            frame(HEARTBEAT, huge, session),
            frame(BYE, huge, session),
            hello(session),
            random_frame(rng),
        ):
            raw.sendto(spoofed(master, robot, f), (robot[0], 0))
            sent["to_robot"] += 1
        # As the robot: a reply, a bye (watchdog), a heartbeat, random fields.
        for f in (
            frame(REPLY, huge, session, payload=values, echo=rng.getrandbits(32)),
            frame(BYE, huge, session, aux=1),
            frame(HEARTBEAT, huge, session),
            random_frame(rng),
        ):
            raw.sendto(spoofed(robot, master, f), (master[0], 0))
            sent["to_master"] += 1
        # From its own address: a session of its own, then a command in it.
        if k % 20 == 0:
            own.sendto(hello(session), robot)
            own.sendto(frame(COMMAND, huge, session, payload=values), robot)
            sent["own_hellos"] += 1
        k += 1
        time.sleep(0.002)


if __name__ == "__main__":
    main()
