#!/usr/bin/env python3
"""A complete maglev controller in Python, written from docs/PROTOCOL.md alone: the handshake,
the setup, the documented law of both models (paper PI, EMS state feedback, the lateral and yaw
law with the guideway fit), and the shutdown, over iceoryx2 or over UDP. Over iceoryx2 it needs
`pip install iceoryx2==0.10.0`; over UDP nothing but the standard library.

    maglev-plant run --controller external --run-id lab1 &
    python3 examples/python/controller.py --run-id lab1

    maglev-plant run --controller udp --listen 127.0.0.1:47100 &
    python3 examples/python/controller.py --udp 127.0.0.1:47100

`--contract FILE` (the output of `maglev-plant contract --json`) checks every layout below
against the plant's before attaching, and takes the layout hash from it.
"""

import argparse
import ctypes as C
import json
import os
import socket
import struct
import sys
import time

PROTOCOL_VERSION = 4
LAYOUT_HASH = 0x7C89C8E07B714483
MAX_MAGNETS = 32
HANDSHAKE_MAGIC = int.from_bytes(b"MAGLEVH1", "little")
HELLO, READY, ADMITTED = 0, 1, 1
SHUTDOWN_SEQ = 2**64 - 1
DATAGRAM_MAGIC = int.from_bytes(b"MGLV", "little")
UDP_HELLO, UDP_WELCOME, UDP_SETUP, UDP_STATE, UDP_COMMAND, UDP_DIRECTIVE = range(1, 7)
MAX_DATAGRAM = 1400
HEADER = struct.Struct("<IIQHHI")   # DatagramHeader: magic, protocol, layout_hash, kind, count, length
LAW_PAPER_PI, LAW_EMS = 0, 1
LATERAL_ABSOLUTE = 1
MIN_GAP_M = 1e-4
U64, U32, F64 = C.c_uint64, C.c_uint32, C.c_double


def message(name, fields):
    """A #[repr(C)] message with the type name iceoryx2 checks."""
    return type(name, (C.Structure,), {"_fields_": fields,
                                       "type_name": classmethod(lambda cls: "maglev::" + name)})


Hello = message("Hello", [("magic", U64), ("layout_hash", U64), ("protocol", U32),
                          ("kind", U32), ("pid", U64)])
Welcome = message("Welcome", [("magic", U64), ("layout_hash", U64), ("protocol", U32),
                              ("accepted", U32), ("controller_pid", U64)])
MagnetSample = message("MagnetSample", [(n, F64) for n in (
    "gap_z_m", "gap_z_rate_m_per_s", "current_a", "offset_y_m", "offset_y_rate_m_per_s")])
CarSample = message("CarSample", [(n, F64) for n in (
    "lateral_m", "lateral_rate_m_per_s", "yaw_rad", "yaw_rate_rad_per_s",
    "vertical_m", "vertical_rate_m_per_s", "pitch_rad", "pitch_rate_rad_per_s")])
StateSample = message("StateSample", [("seq", U64), ("t_sim_s", F64), ("sent_ns", U64),
                                      ("next_ns", U64), ("magnets", U32), ("_reserved", U32), ("car", CarSample),
                                      ("magnet", MagnetSample * MAX_MAGNETS)])
Command = message("Command", [("answers_seq", U64), ("received_ns", U64), ("sent_ns", U64),
                              ("magnets", U32), ("_reserved", U32), ("lateral_force_n", F64),
                              ("yaw_moment_nm", F64), ("voltage_v", F64 * MAX_MAGNETS)])
ControllerSetup = message("ControllerSetup", [
    ("period_s", F64), ("magnets", U32), ("levitation_law", U32), ("lateral_reference", U32),
    ("_reserved", U32)] + [(n, F64) for n in (
        "supply_limit_v", "voltage0_v", "gamma_z0", "gap_z0_m", "kp", "ki", "k_gap_v_per_m",
        "k_gap_rate_v_s_per_m", "k_flux_v_m_per_a", "k_integral_v_per_m_s", "lateral_static_n",
        "lateral_gain_n_per_m", "lateral_rate_gain_n_s_per_m", "yaw_scale_m", "yaw_gain",
        "yaw_rate_gain", "gap_y0_m")] + [("offset_m", F64 * MAX_MAGNETS), ("groups", U32),
                                         ("_reserved_groups", U32)])
DatagramHeader = message("DatagramHeader", [("magic", U32), ("protocol", U32), ("layout_hash", U64),
                                            ("kind", C.c_uint16), ("count", C.c_uint16), ("length", U32)])
MESSAGES = [Hello, Welcome, MagnetSample, CarSample, StateSample, Command, ControllerSetup,
            DatagramHeader]


def check_contract(path):
    """Every field of every message where the plant has it; returns the plant's layout hash."""
    contract = json.load(open(path))
    assert contract["protocol_version"] == PROTOCOL_VERSION, contract["protocol_version"]
    layouts = {l["name"]: l for l in contract["layouts"]}
    for m in MESSAGES:
        l = layouts[m.__name__]
        assert C.sizeof(m) == l["size"] and C.alignment(m) == l["align"], m.__name__
        ours = [(n, getattr(m, n).offset) for n, _ in m._fields_]
        theirs = [(f["name"], f["offset"]) for f in l["fields"]]
        assert ours == theirs, f"{m.__name__}: {ours} != {theirs}"
    return int(contract["layout_hash"], 16)


def now_ns():
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def fit(d):
    """The rigid-body fit over offsets d: their mean, the pitch (yaw) weights, the centred offsets."""
    mean = sum(d) / len(d)
    spread = sum((x - mean) ** 2 for x in d)
    scale = max(x * x for x in d)
    ok = spread > 1e-12 * scale
    return mean, [(x - mean) / spread if ok else 0.0 for x in d], [x - mean if ok else 0.0 for x in d]


class Law:
    """docs/PROTOCOL.md, "The law, from the setup alone", step by step."""

    def __init__(self, s):
        self.s, self.k = s, s.magnets
        d = [s.offset_m[i] for i in range(self.k)]
        self.mean, self.w, self.c = fit(d)
        self.n = self.k // s.groups       # magnets per group (one rigid frame each)
        if s.groups == 1:
            self.gw, self.gc = self.w, self.c
        else:                             # each group's own fit (docs/PROTOCOL.md)
            self.gw, self.gc = [], []
            for g in range(s.groups):
                _, w, c = fit(d[g * self.n:(g + 1) * self.n])
                self.gw += w
                self.gc += c
        self.pi = [0.0] * self.k          # paper: one integral per magnet
        self.s_h = [0.0] * s.groups       # EMS: heave and pitch integrals, per group
        self.s_p = [0.0] * s.groups

    def paper(self, m, cmd):
        s, lim = self.s, self.s.supply_limit_v
        for i in range(self.k):
            h = m[i].gap_z_m
            h = h if (h == h and abs(h) != float("inf") and h > MIN_GAP_M) else MIN_GAP_M
            e = s.gamma_z0 - m[i].current_a / h
            e = e if (e == e and abs(e) != float("inf")) else 0.0
            tentative = self.pi[i] + e * s.period_s
            v = s.voltage0_v + s.kp * e + s.ki * tentative
            push = s.ki * e
            if (v > lim and push > 0.0) or (v < -lim and push < 0.0):
                v = s.voltage0_v + s.kp * e + s.ki * self.pi[i]
            else:
                self.pi[i] = tentative
            cmd.voltage_v[i] = min(max(v, -lim), lim)

    def ems(self, m, cmd):
        for g in range(self.s.groups):
            self.ems_group(g, m, cmd)

    def ems_group(self, g, m, cmd):
        s, lim = self.s, self.s.supply_limit_v
        lowest, highest, pitch_e, saturated = float("inf"), float("-inf"), 0.0, False
        for i in range(g * self.n, (g + 1) * self.n):
            e, rate, cur = m[i].gap_z_m - s.gap_z0_m, m[i].gap_z_rate_m_per_s, m[i].current_a
            if all(x == x and abs(x) != float("inf") for x in (e, rate, cur)):
                flux = cur / max(m[i].gap_z_m, MIN_GAP_M) - s.gamma_z0
            else:
                e, rate, flux = 0.0, 0.0, 0.0
            lowest, highest = min(lowest, e), max(highest, e)
            pitch_e += self.gw[i] * e
            integral = self.s_h[g] + self.gc[i] * self.s_p[g]
            u = s.voltage0_v - (s.k_gap_v_per_m * e + s.k_gap_rate_v_s_per_m * rate
                                + s.k_flux_v_m_per_a * flux + s.k_integral_v_per_m_s * integral)
            v = min(max(u, -lim), lim)
            cmd.voltage_v[i] = v
            saturated = saturated or abs(v) >= lim
        if not saturated:
            self.s_h[g] += s.period_s * 0.5 * (lowest + highest)
            self.s_p[g] += s.period_s * pitch_e

    def update(self, x, cmd):
        s, m = self.s, x.magnet
        (self.ems if s.levitation_law == LAW_EMS else self.paper)(m, cmd)
        for i in range(self.k, MAX_MAGNETS):
            cmd.voltage_v[i] = 0.0
        if s.lateral_reference == LATERAL_ABSOLUTE:
            u, ur = x.car.lateral_m, x.car.lateral_rate_m_per_s
            th, thr = x.car.yaw_rad, x.car.yaw_rate_rad_per_s
        else:
            total = total_rate = th = thr = 0.0
            for i in range(self.k):
                delta = m[i].offset_y_m - s.gap_y0_m
                total += delta
                total_rate += m[i].offset_y_rate_m_per_s
                th += self.w[i] * delta
                thr += self.w[i] * m[i].offset_y_rate_m_per_s
            u = total / self.k - self.mean * th
            ur = total_rate / self.k - self.mean * thr
        cmd.lateral_force_n = s.lateral_static_n - (s.lateral_gain_n_per_m * u
                                                    + s.lateral_rate_gain_n_s_per_m * ur)
        cmd.yaw_moment_nm = -s.yaw_scale_m * (s.yaw_gain * th + s.yaw_rate_gain * thr)
        cmd.magnets = self.k
        cmd.answers_seq = x.seq


def wire_len(msg):
    """The bytes of a message that travel over UDP: a sample's and a command's per-magnet
    arrays are cut after entry `magnets`."""
    if isinstance(msg, StateSample):
        return StateSample.magnet.offset + C.sizeof(MagnetSample) * msg.magnets
    if isinstance(msg, Command):
        return Command.voltage_v.offset + C.sizeof(F64) * msg.magnets
    return C.sizeof(msg)


class UdpLink:
    """docs/PROTOCOL.md, "Over UDP": a socket connected to the plant (the kernel drops anyone
    else's datagrams), every datagram a header and one message."""

    def __init__(self, addr, layout_hash):
        host, _, port = addr.rpartition(":")
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET,
                                  socket.SOCK_DGRAM)
        self.sock.connect((host.strip("[]"), int(port)))
        self.hash, self.timeout = layout_hash, None

    def send(self, kind, msg):
        body = bytes(msg)[:wire_len(msg)]
        try:
            self.sock.send(HEADER.pack(DATAGRAM_MAGIC, PROTOCOL_VERSION, self.hash, kind, 0,
                                       len(body)) + body)
        except (BlockingIOError, ConnectionRefusedError):
            pass                          # lost, as a datagram may be

    def recv(self, timeout):
        """(kind, count, body) of the next well-formed datagram, or None (timeout 0: no wait)."""
        if timeout != self.timeout:       # a system call: only when it changes
            self.sock.settimeout(timeout if timeout > 0 else 0.0)
            self.timeout = timeout
        try:
            d = self.sock.recv(MAX_DATAGRAM + 1)
        except (BlockingIOError, socket.timeout, ConnectionRefusedError):
            return None
        if len(d) < HEADER.size or len(d) > MAX_DATAGRAM:
            return None
        magic, protocol, layout_hash, kind, count, length = HEADER.unpack_from(d)
        if (magic != DATAGRAM_MAGIC or protocol != PROTOCOL_VERSION or layout_hash != self.hash
                or length != len(d) - HEADER.size):
            return None
        return kind, count, d[HEADER.size:]


def parse(cls, body):
    """A message from its (possibly cut) bytes; None if they are not one whole."""
    if len(body) > C.sizeof(cls):
        return None
    m = cls.from_buffer_copy(body.ljust(C.sizeof(cls), b"\0"))
    if hasattr(m, "magnets") and cls in (StateSample, Command) and (
            m.magnets > MAX_MAGNETS or wire_len(m) != len(body)):
        return None
    return m


def serve_udp(args, layout_hash):
    link, me = UdpLink(args.udp, layout_hash), os.getpid()
    deadline = time.monotonic() + args.connect_timeout_s
    welcome = None
    while welcome is None:                # Hello until the Welcome for this process
        link.send(UDP_HELLO, Hello(HANDSHAKE_MAGIC, layout_hash, PROTOCOL_VERSION, HELLO, me))
        got = link.recv(0.02)
        if got and got[0] == UDP_WELCOME:
            w = parse(Welcome, got[2])
            if w and w.magic == HANDSHAKE_MAGIC and w.controller_pid == me:
                welcome = w
        if welcome is None and time.monotonic() > deadline:
            sys.exit(f"py-controller: no plant answered at {args.udp}")
    if welcome.accepted != ADMITTED:
        print(f"py-controller: refused by the plant (code {welcome.accepted}; its layout "
              f"{welcome.layout_hash:016x})", file=sys.stderr)
        sys.exit(3)
    setup = None
    while setup is None:                  # "ready" until the setup (this example carries out
        link.send(UDP_HELLO, Hello(HANDSHAKE_MAGIC, layout_hash, PROTOCOL_VERSION, READY, me))
        got = link.recv(0.02)             # no fault directives, so it counts none)
        if got and got[0] == UDP_SETUP:
            setup = parse(ControllerSetup, got[2])
        elif time.monotonic() > deadline:
            sys.exit("py-controller: admitted but no setup came")

    law, cmd, quiet_since = Law(setup), Command(), time.monotonic()
    while True:
        newest = None
        while True:                       # the newest sample waiting, as over iceoryx2
            got = link.recv(0)
            if got is None:
                break
            if got[0] == UDP_STATE:
                x = parse(StateSample, got[2])
                if x is not None and (newest is None or newest.seq != SHUTDOWN_SEQ):
                    newest = x
        if newest is None:
            if time.monotonic() - quiet_since > args.silence_s:
                sys.exit(f"py-controller: no sample for {args.silence_s} s; the plant is gone")
            continue
        received = now_ns()
        if newest.seq == SHUTDOWN_SEQ:
            break
        law.update(newest, cmd)
        cmd.received_ns, cmd.sent_ns = received, now_ns()
        link.send(UDP_COMMAND, cmd)
        quiet_since = time.monotonic()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    how = ap.add_mutually_exclusive_group(required=True)
    how.add_argument("--run-id", help="a plant on this machine, over iceoryx2")
    how.add_argument("--udp", metavar="ADDR:PORT", help="a plant over UDP (no iceoryx2 needed)")
    ap.add_argument("--contract", help="maglev-plant contract --json output to check against")
    ap.add_argument("--plant-pid", type=int, help="obey only a plant with this pid")
    ap.add_argument("--connect-timeout-s", type=float, default=10.0)
    ap.add_argument("--silence-s", type=float, default=5.0, help="exit after this long unfed")
    ap.add_argument("--wait", default="spin")   # accepted as the plant passes it; always spins
    ap.add_argument("--core", type=int)
    args = ap.parse_args()
    layout_hash = check_contract(args.contract) if args.contract else LAYOUT_HASH
    if args.core is not None:
        os.sched_setaffinity(0, {args.core})
    if args.udp:
        return serve_udp(args, layout_hash)
    import iceoryx2 as iox2               # over iceoryx2 only: UDP needs none of it

    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(f"mglv_{args.run_id}_")
    node = (iox2.NodeBuilder.new().name(iox2.NodeName.new("py-controller")).config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.HandleTerminationRequests)
            .create(iox2.ServiceType.Ipc))
    deadline = time.monotonic() + args.connect_timeout_s

    def open_service(channel, payload):
        name = iox2.ServiceName.new(f"maglev/{args.run_id}/{channel}")
        while True:
            try:
                return node.service_builder(name).publish_subscribe(payload).open()
            except Exception:
                if time.monotonic() > deadline:
                    sys.exit(f"py-controller: no plant serves run {args.run_id}")
                time.sleep(0.005)

    hello_pub = open_service("hello", Hello).publisher_builder().create()
    welcome_sub = open_service("welcome", Welcome).subscriber_builder().create()
    me = os.getpid()
    welcome = plant = None
    while welcome is None:
        hello_pub.send_copy(Hello(HANDSHAKE_MAGIC, layout_hash, PROTOCOL_VERSION, HELLO, me))
        for _ in range(10):
            got = welcome_sub.receive()
            if got is not None:
                w, sender = got.payload().contents, got.header.node_id
                if (w.magic == HANDSHAKE_MAGIC and w.controller_pid == me and
                        (args.plant_pid is None or sender.pid(iox2.ServiceType.Ipc) == args.plant_pid)):
                    welcome, plant = Welcome.from_buffer_copy(w), sender.value
                    break
            time.sleep(0.001)
        if welcome is None and time.monotonic() > deadline:
            sys.exit("py-controller: no plant answered")
    if welcome.accepted != ADMITTED:
        print(f"py-controller: refused by the plant (code {welcome.accepted}; its layout "
              f"{welcome.layout_hash:016x})", file=sys.stderr)
        sys.exit(3)

    setup_sub = open_service("setup", ControllerSetup).subscriber_builder().create()
    state_sub = open_service("state", StateSample).subscriber_builder().create()
    command_pub = open_service("command", Command).publisher_builder().create()
    hello_pub.send_copy(Hello(HANDSHAKE_MAGIC, layout_hash, PROTOCOL_VERSION, READY, me))
    setup = None
    while setup is None:
        got = setup_sub.receive()
        if got is not None and got.header.node_id.value == plant:
            setup = ControllerSetup.from_buffer_copy(got.payload().contents)
        elif time.monotonic() > deadline:
            sys.exit("py-controller: admitted but no setup came")
        else:
            time.sleep(0.0002)

    law, cmd, quiet_since = Law(setup), Command(), time.monotonic()
    while True:
        got = state_sub.receive()
        if got is None:
            if time.monotonic() - quiet_since > args.silence_s:
                sys.exit(f"py-controller: no sample for {args.silence_s} s; the plant is gone")
            continue
        received = now_ns()
        if got.header.node_id.value != plant:
            continue
        x = got.payload().contents
        if x.seq == SHUTDOWN_SEQ:
            break
        law.update(x, cmd)
        cmd.received_ns, cmd.sent_ns = received, now_ns()
        command_pub.send_copy(cmd)
        quiet_since = time.monotonic()


if __name__ == "__main__":
    main()
