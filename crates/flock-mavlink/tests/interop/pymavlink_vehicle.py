#!/usr/bin/env python3
"""A MAVLink vehicle written with pymavlink, an implementation independent of
flock's, for tests/pymavlink_interop.rs.

It listens on 127.0.0.1 (the port is printed as "PORT <n>"), answers the
bridge like a PX4 vehicle (HEARTBEAT, COMMAND_ACK, offboard mode and arming on
request), streams fixed telemetry (LOCAL_POSITION_NED, ATTITUDE_QUATERNION)
for a state given on the command line, and checks every message the bridge
sends: MAVLink 2 framing, ids, targets, units, the SET_ATTITUDE_TARGET type
mask, the neutral setpoints before offboard, and the first flying setpoint
against the quadrotor law of MATH.md section 4 evaluated here, from scratch,
for the telemetry it sent. The attitude comes from pymavlink's own Euler to
rotation matrix conversion (pymavlink.rotmat).

Prints "RESULT <json>" at the end; exits 0 only if every check passed.
Everything is bounded: a 20 s deadline, 10 ms socket timeouts.
"""

import json
import math
import socket
import struct
import sys
import time

from pymavlink import rotmat
from pymavlink.dialects.v20 import common as mavlink2


def f32(x):
    """The single-precision value a MAVLink float field carries."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def quaternion_from_dcm(m):
    """(w, x, y, z) of a body-to-NED rotation matrix (Shepperd's method)."""
    r = [[m.a.x, m.a.y, m.a.z], [m.b.x, m.b.y, m.b.z], [m.c.x, m.c.y, m.c.z]]
    trace = r[0][0] + r[1][1] + r[2][2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = [0.25 * s, (r[2][1] - r[1][2]) / s, (r[0][2] - r[2][0]) / s, (r[1][0] - r[0][1]) / s]
    elif r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2])
        q = [(r[2][1] - r[1][2]) / s, 0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s]
    elif r[1][1] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2])
        q = [(r[0][2] - r[2][0]) / s, (r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1])
        q = [(r[1][0] - r[0][1]) / s, (r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s]
    if q[0] < 0:
        q = [-c for c in q]
    return q


def dcm_from_quaternion(q):
    n = math.sqrt(sum(c * c for c in q))
    w, x, y, z = (c / n for c in q)
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def transpose_times(r, v):
    return [sum(r[i][j] * v[i] for i in range(3)) for j in range(3)]


def expected_setpoint(cfg, position, velocity_ned, q, gamma):
    """The saturated law output (T, w) for the state as sent, at gamma,
    gamma_dot = 0, and no neighbours (v_d = speed, dv_d = 0): MATH.md 4."""
    g, m = cfg["gravity"], cfg["mass"]
    ke, kphi, kpsi = cfg["ke"], cfg["kphi"], cfg["kpsi"]
    d3 = cfg["delta"][2]
    c, radius, scale = cfg["center"], cfg["radius"], cfg["scale"]
    v_d = cfg["speed"]
    r = dcm_from_quaternion(q)
    s = gamma / scale
    p_d = [c[0] + radius * math.sin(s), c[1] + radius * math.cos(s), c[2]]
    dp = [radius / scale * math.cos(s), -radius / scale * math.sin(s), 0.0]
    ddp = [-radius / scale**2 * math.sin(s), -radius / scale**2 * math.cos(s), 0.0]
    v = transpose_times(r, velocity_ned)
    e = transpose_times(r, [position[i] - p_d[i] for i in range(3)])
    t1 = transpose_times(r, dp)
    t2 = transpose_times(r, ddp)
    v_rel = [v[i] - t1[i] * v_d for i in range(3)]
    phi = [v_rel[i] + ke * e[i] - cfg["delta"][i] for i in range(3)]
    down = [r[2][0], r[2][1], r[2][2]]  # R^T e3
    h0 = [g * down[i] - t2[i] * v_d * v_d + ke * v_rel[i] for i in range(3)]
    b = [-h0[i] - e[i] - kphi * phi[i] for i in range(3)]
    thrust = -m * b[2]
    w1 = b[1] / d3
    w2 = -b[0] / d3
    psi = math.atan2(r[1][0], r[0][0])
    theta = -math.asin(max(-1.0, min(1.0, r[2][0])))
    roll = math.atan2(r[2][1], r[2][2])
    err = math.atan2(math.sin(psi - cfg["yaw"]), math.cos(psi - cfg["yaw"]))
    w3 = (-kpsi * err * math.cos(theta) - math.sin(roll) * w2) / math.cos(roll)
    lim = cfg["rate_limit"]
    rates = [max(-lim, min(lim, w)) for w in (w1, w2, w3)]
    thrust = max(0.0, min(cfg["thrust_max"], thrust))
    return thrust, rates, (w1, w2, w3)


def main():
    cfg = json.loads(sys.argv[1])
    failures = []
    checks = {}

    def check(name, ok, detail=""):
        checks[name] = checks.get(name, 0) + 1
        if not ok and len(failures) < 40:
            failures.append(f"{name}: {detail}")

    sysid = cfg["system_id"]
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.robust_parsing = True
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.01)
    print(f"PORT {sock.getsockname()[1]}", flush=True)

    roll, pitch, yaw = cfg["roll"], cfg["pitch"], cfg["yaw_state"]
    dcm = rotmat.Matrix3()
    dcm.from_euler(roll, pitch, yaw)
    q = [f32(c) for c in quaternion_from_dcm(dcm)]
    position = [f32(x) for x in cfg["position"]]
    velocity = [f32(x) for x in cfg["velocity_ned"]]
    rates = [f32(x) for x in cfg["rates"]]
    print("SENT " + json.dumps({"q": q, "position": position, "velocity_ned": velocity}), flush=True)

    hover = cfg["hover_fraction"]
    armed, offboard_mode = False, False
    custom_mode = 4 << 16 | 3 << 24  # PX4 AUTO.LOITER
    bridge = None
    boot = time.monotonic()
    deadline = boot + 20.0
    next_telemetry = boot
    next_heartbeat = boot
    flying_setpoints = []
    neutral = 0
    bridge_heartbeats = 0
    engaged_at = None

    def send(msg):
        if bridge is not None:
            sock.sendto(msg.pack(mav), bridge)

    while time.monotonic() < deadline:
        now = time.monotonic()
        if bridge is not None and now >= next_heartbeat:
            next_heartbeat = now + 0.2
            base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
            )
            send(mav.heartbeat_encode(
                mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base, custom_mode,
                mavlink2.MAV_STATE_ACTIVE if armed else mavlink2.MAV_STATE_STANDBY))
        if bridge is not None and now >= next_telemetry:
            next_telemetry = now + 0.02
            ms = int((now - boot) * 1000)
            send(mav.local_position_ned_encode(ms, *position, *velocity))
            send(mav.attitude_quaternion_encode(ms, *q, *rates))
        try:
            data, source = sock.recvfrom(4096)
        except socket.timeout:
            continue
        if bridge is None:
            bridge = source
        check("mavlink2 framing", data[0] == 0xFD, f"first byte {data[0]:#x}")
        for msg in mav.parse_buffer(data) or []:
            kind = msg.get_type()
            check("sender is the bridge (245/191)",
                  msg.get_srcSystem() == 245 and msg.get_srcComponent() == 191,
                  f"{msg.get_srcSystem()}/{msg.get_srcComponent()}")
            if kind == "HEARTBEAT":
                bridge_heartbeats += 1
                check("bridge heartbeat type", msg.type == mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, msg.type)
                check("bridge heartbeat autopilot", msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID, msg.autopilot)
            elif kind == "COMMAND_LONG":
                check("command target", msg.target_system == sysid and msg.target_component == 1,
                      f"{msg.target_system}/{msg.target_component}")
                result = mavlink2.MAV_RESULT_ACCEPTED
                if msg.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
                    check("interval message id", int(msg.param1) in (31, 32), msg.param1)
                    check("interval of 100 Hz in microseconds", abs(msg.param2 - 1e4) < 1e-3, msg.param2)
                elif msg.command == mavlink2.MAV_CMD_DO_SET_MODE:
                    check("set mode uses the custom mode flag",
                          msg.param1 == mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, msg.param1)
                    check("set mode asks for PX4 offboard (main mode 6)", msg.param2 == 6, msg.param2)
                    check("mode requested after setpoints streamed", neutral >= 50, neutral)
                    offboard_mode = True
                    custom_mode = 6 << 16
                    next_heartbeat = now
                elif msg.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
                    check("arm after offboard", offboard_mode, "")
                    check("arm parameter", msg.param1 == 1.0, msg.param1)
                    armed = msg.param1 == 1.0
                    next_heartbeat = now
                    engaged_at = now
                else:
                    result = mavlink2.MAV_RESULT_UNSUPPORTED
                    check("known command", False, msg.command)
                send(mav.command_ack_encode(msg.command, result))
            elif kind == "SET_ATTITUDE_TARGET":
                check("setpoint target", msg.target_system == sysid and msg.target_component == 1,
                      f"{msg.target_system}/{msg.target_component}")
                check("type mask: attitude ignored, rates and thrust used", msg.type_mask == 128, msg.type_mask)
                rates_sp = [msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate]
                check("thrust normalised to [0, 1]", 0.0 <= msg.thrust <= 1.0, msg.thrust)
                check("rates within the limits",
                      all(abs(w) <= cfg["rate_limit"] + 1e-6 for w in rates_sp), rates_sp)
                is_neutral = rates_sp == [0.0, 0.0, 0.0] and abs(msg.thrust - hover) < 1e-6
                if not (armed and offboard_mode) or (is_neutral and not flying_setpoints):
                    check("neutral setpoint before offboard", is_neutral, f"{msg.thrust} {rates_sp}")
                    neutral += 1
                else:
                    flying_setpoints.append((msg.thrust, rates_sp))
            else:
                check("known message", False, kind)
        if len(flying_setpoints) >= 100:
            break

    check("heard the bridge", bridge is not None, "")
    check("bridge heartbeats", bridge_heartbeats >= 1, bridge_heartbeats)
    check("flew", len(flying_setpoints) >= 100, len(flying_setpoints))
    if flying_setpoints:
        thrust, w, raw = expected_setpoint(cfg, position, velocity, q, 0.0)
        u = min(1.0, max(0.0, hover * thrust / (cfg["mass"] * cfg["gravity"])))
        got_u, got_w = flying_setpoints[0]
        check("first flying thrust = h T / (m g) of the law", abs(got_u - u) < 2e-5, f"{got_u} vs {u}")
        for axis in range(3):
            check(f"first flying rate {axis} = the law's (rad/s, FRD)",
                  abs(got_w[axis] - w[axis]) < 2e-4, f"{got_w[axis]} vs {w[axis]}")
        check("the chosen state keeps the law unsaturated",
              all(abs(x) < cfg["rate_limit"] for x in raw) and 0 < thrust < cfg["thrust_max"], raw)
        checks["expected"] = {"thrust_normalised": u, "rates": w}
        checks["first_flying"] = {"thrust_normalised": got_u, "rates": got_w}
    result = {"ok": not failures, "failures": failures, "checks": checks,
              "neutral": neutral, "flying": len(flying_setpoints)}
    print("RESULT " + json.dumps(result), flush=True)
    sock.close()
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
