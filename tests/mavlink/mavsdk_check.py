"""MAVSDK, the MAVLink SDK behind QGroundControl-style tools, flies the
emulated PX4 vehicle of `skyfollow serve --mavlink`: it must find the
autopilot, arm, take off, enter offboard and fly velocity setpoints, and
read its telemetry (armed, flight mode, in air, position and attitude).

The `mavsdk` PyPI package (4.x) is the native MAVSDK C++ library with a
ctypes API, so this is MAVSDK's own MAVLink implementation, not Python's.

Usage: mavsdk_check.py --skyfollow BIN
"""

import argparse
import math
import subprocess
import time

from mavsdk import Autopilot, ComponentType, Configuration, ConnectionResult, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.offboard import Offboard, VelocityBodyYawspeed
from mavsdk.plugins.telemetry import FlightMode, Telemetry

from checks import check, finish, free_udp_port


def wait_for(what, cond, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return True
        time.sleep(0.1)
    return False


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skyfollow", required=True)
    args = ap.parse_args()
    port = free_udp_port()
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    check(mavsdk.add_any_connection("udpin://127.0.0.1:%d" % port) == ConnectionResult.SUCCESS,
          "MAVSDK listens on udpin://127.0.0.1:%d" % port)
    # Real time (no --paused): MAVSDK is a real-time client, as with SITL.
    serve = subprocess.Popen(
        [args.skyfollow, "serve", "--world", "simple", "--addr", "127.0.0.1:0", "--seed", "2",
         "--mavlink", "udpout:127.0.0.1:%d" % port],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = serve.stdout.readline()
        check(line.startswith("listening on "), "serve started: " + line.strip())
        system = mavsdk.first_autopilot(15.0)
        check(system is not None, "MAVSDK found the autopilot")
        if system is None:
            return
        print("MAVSDK %s; autopilot type %s" % (mavsdk.version(), system.autopilot_type()))
        check(system.autopilot_type() == Autopilot.PX4, "MAVSDK sees a PX4 autopilot")
        telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
        check(wait_for("on the ground", lambda: not telemetry.in_air(), 5.0), "telemetry: on the ground")
        check(not telemetry.armed(), "telemetry: disarmed")

        action.arm()
        check(wait_for("armed", telemetry.armed, 5.0), "action.arm(); telemetry: armed")
        action.takeoff()
        check(wait_for("in air", telemetry.in_air, 10.0), "action.takeoff(); telemetry: in air")
        check(wait_for("hold", lambda: telemetry.flight_mode() == FlightMode.HOLD, 15.0),
              "the takeoff ends in HOLD (%s)" % telemetry.flight_mode())
        def altitude():
            return -telemetry.position_velocity_ned().position.down_m

        # MIS_TAKEOFF_ALT is above the start point, where the drone's centre
        # rests 0.25 m (its radius) above the floor: 1.25 m puts it at the
        # start altitude of eval, 1.5 m.
        check(wait_for("altitude", lambda: abs(altitude() - 1.25) < 0.1, 3.0),
              "telemetry: altitude %.2f m (MIS_TAKEOFF_ALT 1.25 m: the start altitude 1.5 m less the 0.25 m the drone rests at)"
              % altitude())

        # PX4 enables offboard after more than a second of setpoints.
        offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        time.sleep(1.5)
        offboard.start()
        check(wait_for("offboard", lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 5.0),
              "offboard.start(); telemetry: OFFBOARD")
        start = telemetry.position_velocity_ned().position
        yaw0 = telemetry.attitude_euler().yaw_deg
        offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0))
        time.sleep(2.0)
        end = telemetry.position_velocity_ned().position
        yaw = math.radians(yaw0)
        dn, de = end.north_m - start.north_m, end.east_m - start.east_m
        along = dn * math.cos(yaw) + de * math.sin(yaw)
        check(along > 1.0, "1 m/s forward for 2 s moved %.2f m along the heading" % along)
        offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0))
        time.sleep(2.0)
        turned = (telemetry.attitude_euler().yaw_deg - yaw0 + 540) % 360 - 180
        check(turned > 30, "30 deg/s yaw speed for 2 s turned %.1f deg" % turned)
        offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        offboard.stop()
        check(wait_for("hold", lambda: telemetry.flight_mode() == FlightMode.HOLD, 5.0),
              "offboard.stop(); telemetry: HOLD (%s)" % telemetry.flight_mode())
        action.land()
        check(wait_for("landed", lambda: not telemetry.in_air(), 15.0), "action.land(); on the ground")
        check(wait_for("disarmed", lambda: not telemetry.armed(), 10.0),
              "disarmed after landing")
    finally:
        serve.kill()
        serve.wait()
        mavsdk.destroy()
    finish("MAVSDK")


if __name__ == "__main__":
    main()
