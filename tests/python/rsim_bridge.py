"""rSim (RoboCIn's VSS simulator on ODE, `rc-robosim` on PyPI) served
through the FIRASim protocol, in lockstep: every Packet that arrives on the
command port (wheel speeds in rad/s, and a replacement when the referee
places the teams) is applied, the simulator steps one frame, and one
Environment goes back to the vision address.

    python rsim_bridge.py [--commands 127.0.0.1:20011] [--vision 127.0.0.1:10020]
                          [--frame-ms 30] [--step-ms 15] [--idle-s 30]

It prints `ready` once listening, and at the end how many frames it served
and rSim's own stepping cost per frame (CPU time), so a match's speed
through the protocol can be set beside it. It ends after --idle-s seconds
without a packet, or on SIGTERM.

The protobuf messages (schemas/fira_message/) are few and flat, so they are
encoded and decoded here by hand: no protoc, no generated code.
"""

import argparse
import math
import signal
import socket
import struct
import sys
import time

import robosim

TEAM = 5


# --- protobuf wire format -------------------------------------------------

def varint(n):
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def key(field, wire):
    return varint(field << 3 | wire)


def f64(field, x):
    return key(field, 1) + struct.pack("<d", x)


def u32(field, n):
    return key(field, 0) + varint(n)


def sub(field, body):
    return key(field, 2) + varint(len(body)) + body


def fields(buf):
    """(field, wire, value) of a message: ints, doubles (as 8 bytes), bytes."""
    i = 0
    while i < len(buf):
        k, i = read_varint(buf, i)
        field, wire = k >> 3, k & 7
        if wire == 0:
            v, i = read_varint(buf, i)
        elif wire == 1:
            v, i = buf[i:i + 8], i + 8
        elif wire == 2:
            n, i = read_varint(buf, i)
            v, i = buf[i:i + n], i + n
        elif wire == 5:
            v, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wire}")
        yield field, wire, v


def read_varint(buf, i):
    shift = n = 0
    while True:
        b = buf[i]
        i += 1
        n |= (b & 0x7F) << shift
        if not b & 0x80:
            return n, i
        shift += 7


def double(v):
    return struct.unpack("<d", v)[0]


def robot_msg(buf):
    r = {"id": 0, "x": 0.0, "y": 0.0, "orientation": 0.0}
    for f, w, v in fields(buf):
        if f == 1 and w == 0:
            r["id"] = v
        elif w == 1 and f in (2, 3, 4):
            r[("x", "y", "orientation")[f - 2]] = double(v)
    return r


def packet(buf):
    """Commands [(id, yellow, left, right)] and the replacement, if any."""
    commands, ball, robots = [], None, []
    for f, w, v in fields(buf):
        if f == 1 and w == 2:
            for cf, cw, cv in fields(v):
                if cf == 1 and cw == 2:
                    c = {"id": 0, "yellow": False, "left": 0.0, "right": 0.0}
                    for xf, xw, xv in fields(cv):
                        if xf == 1 and xw == 0:
                            c["id"] = xv
                        elif xf == 2 and xw == 0:
                            c["yellow"] = bool(xv)
                        elif xf == 6 and xw == 1:
                            c["left"] = double(xv)
                        elif xf == 7 and xw == 1:
                            c["right"] = double(xv)
                    commands.append(c)
        elif f == 2 and w == 2:
            for rf, rw, rv in fields(v):
                if rf == 1 and rw == 2:
                    b = {"x": 0.0, "y": 0.0, "vx": 0.0, "vy": 0.0}
                    for bf, bw, bv in fields(rv):
                        if bw == 1 and bf in (1, 2, 3, 4):
                            b[("x", "y", "vx", "vy")[bf - 1]] = double(bv)
                    ball = b
                elif rf == 2 and rw == 2:
                    r = {"yellow": False, "position": None}
                    for pf, pw, pv in fields(rv):
                        if pf == 1 and pw == 2:
                            r["position"] = robot_msg(pv)
                        elif pf == 5 and pw == 0:
                            r["yellow"] = bool(pv)
                    robots.append(r)
    return commands, ball, robots


def environment(step, state, field):
    """An Environment of rSim's state: ball (x, y, z, vx, vy), then per robot
    (x, y, theta in degrees, vx, vy, vtheta), blue first."""
    ball = f64(1, state[0]) + f64(2, state[1]) + f64(3, state[2])
    def robots(first, team_field):
        out = b""
        for i in range(TEAM):
            s = state[5 + 6 * (first + i):]
            theta = math.radians(s[2])
            theta = math.atan2(math.sin(theta), math.cos(theta))
            out += sub(team_field, u32(1, i) + f64(2, s[0]) + f64(3, s[1]) + f64(4, theta))
        return out
    frame = sub(1, ball) + robots(TEAM, 2) + robots(0, 3)
    fld = f64(1, field["width"]) + f64(2, field["length"]) + f64(3, field["goal_width"]) + f64(4, field["goal_depth"])
    return u32(1, step) + sub(2, frame) + sub(3, fld)


# --- the bridge ----------------------------------------------------------

def address(text):
    host, port = text.rsplit(":", 1)
    return host, int(port)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--commands", default="127.0.0.1:20011")
    ap.add_argument("--vision", default="127.0.0.1:10020")
    ap.add_argument("--frame-ms", type=float, default=30.0)
    ap.add_argument("--step-ms", type=int, default=15)
    ap.add_argument("--idle-s", type=float, default=30.0)
    args = ap.parse_args()

    steps_per_frame = max(1, round(args.frame_ms / args.step_ms))
    blue = [[0.3 + 0.15 * i, 0.0, 180.0] for i in range(TEAM)]
    yellow = [[-0.3 - 0.15 * i, 0.0, 0.0] for i in range(TEAM)]
    sim = robosim.VSS(1, TEAM, TEAM, args.step_ms, [0.0, 0.0, 0.0, 0.0], blue, yellow)
    field = sim.get_field_params()

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(address(args.commands))
    rx.settimeout(args.idle_s)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vision = address(args.vision)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    print("ready", flush=True)

    wheels = [[0.0, 0.0] for _ in range(2 * TEAM)]  # blue, then yellow
    frames, step_cpu = 0, 0.0
    try:
        while True:
            try:
                data, _ = rx.recvfrom(65536)
            except socket.timeout:
                break
            commands, ball, robots = packet(data)
            for c in commands:
                if c["id"] < TEAM:
                    wheels[c["id"] + (TEAM if c["yellow"] else 0)] = [c["left"], c["right"]]
            if ball is not None or robots:
                state = sim.get_state()
                now_ball = [state[0], state[1], state[3], state[4]]
                pose = lambda k: [state[5 + 6 * k], state[6 + 6 * k], state[7 + 6 * k]]
                now_blue = [pose(i) for i in range(TEAM)]
                now_yellow = [pose(TEAM + i) for i in range(TEAM)]
                if ball is not None:
                    now_ball = [ball["x"], ball["y"], ball["vx"], ball["vy"]]
                for r in robots:
                    p = r["position"]
                    if p is None or p["id"] >= TEAM:
                        continue
                    spot = [p["x"], p["y"], math.degrees(p["orientation"])]
                    (now_yellow if r["yellow"] else now_blue)[p["id"]] = spot
                sim.reset(now_ball, now_blue, now_yellow)
            start = time.process_time()
            for _ in range(steps_per_frame):
                sim.step(wheels)
            step_cpu += time.process_time() - start
            frames += 1
            tx.sendto(environment(frames, sim.get_state(), field), vision)
    except SystemExit:
        pass
    ms = 1000.0 * step_cpu / max(frames, 1)
    print(f"served {frames} frames; rSim stepping {ms:.3f} ms CPU a frame ({steps_per_frame} steps of {args.step_ms} ms)", flush=True)


if __name__ == "__main__":
    main()
