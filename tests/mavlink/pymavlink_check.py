"""pymavlink, an independent MAVLink implementation, judges skyfollow's.

Part A: pymavlink is the ground station of `skyfollow serve --mavlink`'s
emulated PX4 vehicle: every message the vehicle sends must parse (CRC,
fields), and the commands pymavlink sends must be understood (arming,
takeoff, the offboard stream rule, velocity setpoints in BODY_NED, MAVLink 1
and 2).

Part B: pymavlink is a relay between `skyfollow fly` and the vehicle, and
parses every packet of a whole flight both ways: fly's heartbeat, commands
and setpoints (frame, type mask, targets) must be what docs/flying.md says.

Usage: pymavlink_check.py --skyfollow BIN
"""

import argparse
import math
import os
import socket
import subprocess
import threading
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav2  # noqa: E402
from pymavlink.dialects.v10 import common as mav1  # noqa: E402

PX4_OFFBOARD = 6
PX4_AUTO, PX4_LOITER, PX4_TAKEOFF = 4, 3, 2
VELOCITY_YAW_RATE_MASK = 0x05C7
from checks import check, finish, free_udp_port  # noqa: E402


def start_serve(binary, mavlink, paused=False):
    cmd = [binary, "serve", "--world", "tiny", "--addr", "127.0.0.1:0", "--seed", "3",
           "--mavlink", mavlink]
    if paused:
        cmd.append("--paused")
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    if not line.startswith("listening on "):
        p.kill()
        raise SystemExit("serve did not start: " + line + p.stderr.read())
    return p, line.split()[-1]


def px4_mode(custom_mode):
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def wait_mode(gcs, wanted, timeout):
    """The vehicle's PX4 mode once its heartbeat says `wanted`, or the last
    one heard when `timeout` seconds pass first."""
    deadline = time.time() + timeout
    mode = None
    while time.time() < deadline:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
        if hb is not None and hb.get_srcSystem() == 1:
            mode = px4_mode(hb.custom_mode)
            if mode == wanted:
                break
    return mode


def part_a(binary):
    print("== A: pymavlink as the ground station of serve --mavlink", flush=True)
    port = free_udp_port()
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % port, source_system=255,
                                     source_component=190)
    serve, _ = start_serve(binary, "udpout:127.0.0.1:%d" % port)
    try:
        seen = {}
        bad = 0
        t_end = time.time() + 3.0
        while time.time() < t_end:
            m = gcs.recv_match(blocking=True, timeout=0.5)
            if m is None:
                continue
            if m.get_type() == "BAD_DATA":
                bad += 1
                continue
            seen.setdefault(m.get_type(), m)
        check(bad == 0, "no BAD_DATA (CRC or unknown id) from the vehicle (%d)" % bad)
        for t in ["HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE", "EXTENDED_SYS_STATE",
                  "SYS_STATUS"]:
            check(t in seen, "vehicle sends %s" % t)
        hb = seen.get("HEARTBEAT")
        if hb is not None:
            check(hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR, "heartbeat type QUADROTOR")
            check(hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4, "heartbeat autopilot PX4")
            check(hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                  "heartbeat custom mode flag")
            check(px4_mode(hb.custom_mode) == (PX4_AUTO, PX4_LOITER),
                  "heartbeat custom_mode is PX4 AUTO.LOITER on the ground: %s"
                  % (px4_mode(hb.custom_mode),))
            check(gcs.mavlink20(), "the vehicle speaks MAVLink 2")
        es = seen.get("EXTENDED_SYS_STATE")
        if es is not None:
            check(es.landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND, "on the ground")
        pos = seen.get("LOCAL_POSITION_NED")
        if pos is not None:
            check(abs(pos.x) < 1e-3 and abs(pos.z) < 1e-3, "local origin at the start point")

        def command(cmd, *p, v1=False):
            params = list(p) + [0.0] * (7 - len(p))
            if v1:
                # The same command as a MAVLink 1 frame, written raw.
                m1 = mav1.MAVLink(None, srcSystem=255, srcComponent=190)
                msg = mav1.MAVLink_command_long_message(1, 1, cmd, 0, *params)
                gcs.write(msg.pack(m1))
            else:
                gcs.mav.command_long_send(1, 1, cmd, 0, *params)
            deadline = time.time() + 3.0
            while time.time() < deadline:
                a = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
                if a is not None and a.command == cmd:
                    return a
            return None

        def ack_is(a, result, what):
            check(a is not None and a.result == result,
                  "%s -> %s (got %s)" % (what, result, None if a is None else a.result))

        a = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_OFFBOARD)
        ack_is(a, mavutil.mavlink.MAV_RESULT_DENIED, "OFFBOARD without a setpoint stream")
        a = command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, v1=True)
        ack_is(a, mavutil.mavlink.MAV_RESULT_ACCEPTED, "arm (sent as MAVLink 1)")
        if a is not None:
            check(a.target_system == 255 and a.target_component == 190,
                  "the ACK is addressed to the sender")
        a = command(mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan,
                    math.nan, math.nan)
        ack_is(a, mavutil.mavlink.MAV_RESULT_ACCEPTED, "takeoff")
        a = command(mavutil.mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1)
        ack_is(a, mavutil.mavlink.MAV_RESULT_UNSUPPORTED, "a command the emulation lacks")
        mode = wait_mode(gcs, (PX4_AUTO, PX4_LOITER), 10.0)
        check(mode == (PX4_AUTO, PX4_LOITER), "takeoff ends in Hold: %s" % (mode,))

        # Stream 1 m/s forward in BODY_NED with yaw rate, 20 Hz, then OFFBOARD.
        stop = threading.Event()

        def stream():
            while not stop.is_set():
                gcs.mav.set_position_target_local_ned_send(
                    0, 1, 1, mavutil.mavlink.MAV_FRAME_BODY_NED, VELOCITY_YAW_RATE_MASK,
                    0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0.0)
                time.sleep(0.05)

        start = gcs.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1.0)
        att = gcs.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
        th = threading.Thread(target=stream)
        th.start()
        time.sleep(1.5)
        a = command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, PX4_OFFBOARD)
        ack_is(a, mavutil.mavlink.MAV_RESULT_ACCEPTED, "OFFBOARD after 1.5 s of setpoints")
        time.sleep(1.5)
        end = None
        for _ in range(50):
            end = gcs.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1.0) or end
        stop.set()
        th.join()
        if start is not None and end is not None and att is not None:
            dx, dy = end.x - start.x, end.y - start.y
            along = dx * math.cos(att.yaw) + dy * math.sin(att.yaw)
            across = -dx * math.sin(att.yaw) + dy * math.cos(att.yaw)
            check(along > 0.8 and abs(across) < 0.2,
                  "BODY_NED vx flew along the heading: %.2f m along, %.2f across" % (along, across))
            check(abs(end.z - start.z) < 0.2, "vz = 0 held the altitude")
        # Setpoints stop: the offboard-loss failsafe switches to Hold.
        mode = wait_mode(gcs, (PX4_AUTO, PX4_LOITER), 5.0)
        check(mode == (PX4_AUTO, PX4_LOITER), "offboard loss falls back to Hold: %s" % (mode,))
    finally:
        serve.kill()
        serve.wait()


def part_b(binary):
    print("== B: pymavlink relaying a whole `fly` flight against serve --mavlink", flush=True)
    fly_port = free_udp_port()
    vehicle_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle_side.bind(("127.0.0.1", 0))
    vehicle_side.settimeout(0.2)
    fly_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fly_side.bind(("127.0.0.1", 0))
    fly_side.settimeout(0.2)
    # Real time, as with SITL: a relay in wall time cannot keep up with a
    # lock-step world that runs many times faster.
    serve, airsim = start_serve(binary,
                                "udpout:127.0.0.1:%d" % vehicle_side.getsockname()[1])
    vehicle_addr = [None]
    from_vehicle, from_fly, bad = [], [], []
    stop = threading.Event()
    p_vehicle = mav2.MAVLink(None)
    p_vehicle.robust_parsing = True
    p_fly = mav2.MAVLink(None)
    p_fly.robust_parsing = True

    def up():
        while not stop.is_set():
            try:
                data, src = vehicle_side.recvfrom(4096)
            except socket.timeout:
                continue
            vehicle_addr[0] = src
            for m in p_vehicle.parse_buffer(data) or []:
                (bad if m.get_type() == "BAD_DATA" else from_vehicle).append(m)
            fly_side.sendto(data, ("127.0.0.1", fly_port))

    def down():
        while not stop.is_set():
            try:
                data, _ = fly_side.recvfrom(4096)
            except socket.timeout:
                continue
            for m in p_fly.parse_buffer(data) or []:
                (bad if m.get_type() == "BAD_DATA" else from_fly).append(m)
            if vehicle_addr[0] is not None:
                vehicle_side.sendto(data, vehicle_addr[0])

    threads = [threading.Thread(target=up), threading.Thread(target=down)]
    for t in threads:
        t.start()
    try:
        fly = subprocess.run(
            [binary, "fly", "--mavlink", "udpin:127.0.0.1:%d" % fly_port, "--arm",
             "--policy", "servo", "--world", "tiny", "--backend", "airsim", "--airsim-addr",
             airsim, "--seed", "3", "--set", "task.max_steps=40", "--json"],
            capture_output=True, text=True, timeout=300)
        check(fly.returncode == 0, "fly completed the flight (rc %d): %s"
              % (fly.returncode, fly.stderr[-2000:] if fly.returncode else ""))
    finally:
        stop.set()
        for t in threads:
            t.join()
        serve.kill()
        serve.wait()
    check(not bad, "every packet of the flight parsed (CRC, ids): %d bad %s" % (len(bad), bad[:3]))
    kinds = {m.get_type() for m in from_fly}
    for t in ["HEARTBEAT", "COMMAND_LONG", "SET_POSITION_TARGET_LOCAL_NED"]:
        check(t in kinds, "fly sends %s" % t)
    hbs = [m for m in from_fly if m.get_type() == "HEARTBEAT"]
    check(all(m.type == mavutil.mavlink.MAV_TYPE_ONBOARD_CONTROLLER
              and m.autopilot == mavutil.mavlink.MAV_AUTOPILOT_INVALID
              and m.get_srcComponent() == 191 for m in hbs),
          "fly's heartbeat: onboard controller, no autopilot, component 191")
    sps = [m for m in from_fly if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    check(all(m.coordinate_frame == mavutil.mavlink.MAV_FRAME_BODY_NED
              and m.type_mask == VELOCITY_YAW_RATE_MASK
              and m.target_system == 1 and m.target_component == 1 for m in sps),
          "every setpoint: BODY_NED, type mask 0x05C7, target 1/1 (%d setpoints)" % len(sps))
    check(any(m.vx > 0.1 for m in sps), "setpoints carry the policy's forward speed")
    check(all(abs(m.vx) <= 3.0 and abs(m.yaw_rate) <= math.radians(90) + 1e-6 for m in sps),
          "setpoints within the default clamps")
    cmds = [(m.command, m.param1, m.param2, m.param3) for m in from_fly
            if m.get_type() == "COMMAND_LONG"]
    arm = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    mode = mavutil.mavlink.MAV_CMD_DO_SET_MODE
    check((arm, 1.0, 0.0, 0.0) in cmds, "fly arms with COMPONENT_ARM_DISARM param1 = 1")
    check((mode, 1.0, 6.0, 0.0) in cmds, "fly asks for OFFBOARD: DO_SET_MODE 1, 6")
    check((mode, 1.0, 4.0, 6.0) in cmds, "fly lands at the end: DO_SET_MODE 1, 4, 6 (AUTO.LAND)")
    first_offboard = next(i for i, m in enumerate(from_fly)
                          if m.get_type() == "COMMAND_LONG" and m.command == mode
                          and m.param2 == 6.0) if (mode, 1.0, 6.0, 0.0) in cmds else None
    if first_offboard is not None:
        before = [m for m in from_fly[:first_offboard]
                  if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
        check(len(before) >= 20, "more than a second of setpoints at 20 Hz before OFFBOARD (%d)"
              % len(before))
    acks = [m for m in from_vehicle if m.get_type() == "COMMAND_ACK"]
    check(acks and all(m.result == mavutil.mavlink.MAV_RESULT_ACCEPTED for m in acks),
          "the vehicle accepted every command of the flight")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skyfollow", required=True)
    args = ap.parse_args()
    part_a(args.skyfollow)
    part_b(args.skyfollow)
    finish("pymavlink")


if __name__ == "__main__":
    main()
