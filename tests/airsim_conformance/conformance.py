"""Conformance of `skyfollow serve` with the official AirSim Python client.

Uses airsim 1.8.1 as a user would and checks that the answers make physical
sense in the `hallway` world (a straight 40 m x 3 m x 3 m corridor). Run by
run.sh, which starts the server; exits non-zero if any check fails.
"""

import argparse
import math
import sys
import time

import airsim
import numpy as np

failures = []
passes = []


def check(name, ok, detail=""):
    ok = bool(ok)
    print(("PASS " if ok else "FAIL ") + name + ("" if ok else ": " + str(detail)))
    (passes if ok else failures).append(name)


def vec(v):
    return np.array([v.x_val, v.y_val, v.z_val])


def step(c, vx, vz, yaw_rate, dt):
    """Lock-step: a body-frame move held for dt, then exactly dt of sim time."""
    f = c.moveByVelocityBodyFrameAsync(vx, 0, vz, dt, yaw_mode=airsim.YawMode(True, yaw_rate))
    c.simContinueForTime(dt)
    f.join()
    return f.result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    port = ap.parse_args().port

    c = airsim.MultirotorClient(ip="127.0.0.1", port=port, timeout_value=30)
    c.confirmConnection()
    check("ping", c.ping() is True)
    check("server version", c.getServerVersion() >= 1)

    c.simPause(True)
    check("simIsPause after simPause(True)", c.simIsPause() is True)
    c.reset()
    c.enableApiControl(True)
    check("api control", c.isApiControlEnabled() is True)
    c.armDisarm(True)

    # Scene objects and the person.
    people = c.simListSceneObjects("Person.*")
    check("the person is a scene object Person_1", people == ["Person_1"], people)

    # Pause freezes the person; continue moves them.
    p0 = vec(c.simGetObjectPose("Person_1").position)
    time.sleep(0.3)
    p1 = vec(c.simGetObjectPose("Person_1").position)
    check("pause freezes the person", np.array_equal(p0, p1), (p0, p1))
    c.simContinueForTime(0.5)
    p2 = vec(c.simGetObjectPose("Person_1").position)
    walked = np.linalg.norm(p2 - p1)
    check("simContinueForTime(0.5) moves the person 0.2-1 m", 0.2 < walked < 1.0, walked)
    check("paused again after simContinueForTime", c.simIsPause() is True)

    # Takeoff raises the altitude (NED: z goes down).
    z0 = c.simGetVehiclePose().position.z_val
    c.takeoffAsync().join()
    z1 = c.simGetVehiclePose().position.z_val
    check("takeoff raises altitude by > 1 m", z1 < z0 - 1.0, (z0, z1))
    state = c.getMultirotorState()
    check("landed_state is Flying", state.landed_state == airsim.LandedState.Flying, state.landed_state)

    # One second forward in the body frame moves along the heading.
    pose = c.simGetVehiclePose()
    _, _, yaw = airsim.to_eularian_angles(pose.orientation)
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    a = vec(pose.position)
    check("a move is answered True", step(c, 1.0, 0.0, 0.0, 1.0) is True)
    b = vec(c.simGetVehiclePose().position)
    along = float(np.dot(b - a, heading))
    across = float(np.linalg.norm((b - a) - along * heading))
    check("1 s at 1 m/s moves 0.6-1.05 m along the heading", 0.6 < along < 1.05, along)
    check("and not sideways", across < 0.05, across)

    # The same in real time (unpaused): join waits for the motion to end.
    c.simPause(False)
    a = vec(c.simGetVehiclePose().position)
    t = time.time()
    c.moveByVelocityBodyFrameAsync(1.0, 0, 0, 1.0).join()
    wall = time.time() - t
    b = vec(c.simGetVehiclePose().position)
    c.simPause(True)
    check("an unpaused 1 s move is answered after about 1 s of wall time", 0.8 < wall < 10.0, wall)
    check("and moves forward", float(np.dot(b - a, heading)) > 0.5, b - a)

    # Yaw in degrees: 45 deg/s for 1 s turns right by about 45 degrees.
    _, _, y0 = airsim.to_eularian_angles(c.simGetVehiclePose().orientation)
    f = c.rotateByYawRateAsync(45, 1.0)
    c.simContinueForTime(1.5)
    f.join()
    _, _, y1 = airsim.to_eularian_angles(c.simGetVehiclePose().orientation)
    turned = math.degrees(math.atan2(math.sin(y1 - y0), math.cos(y1 - y0)))
    check("rotateByYawRate(45 deg/s, 1 s) turns right 35-47 degrees", 35 < turned < 47, turned)
    f = c.moveByVelocityBodyFrameAsync(0, 0, 0, 1.0, yaw_mode=airsim.YawMode(False, math.degrees(y0)))
    c.simContinueForTime(3.0)
    f.join()
    _, _, y2 = airsim.to_eularian_angles(c.simGetVehiclePose().orientation)
    check("an absolute yaw_mode turns back to the heading", abs(math.degrees(y2 - y0)) < 5, math.degrees(y2 - y0))

    # moveByVelocityZ holds an altitude (NED z, relative to the start).
    f = c.moveByVelocityZAsync(0, 0, -2.0, 3.0)
    c.simContinueForTime(3.0)
    f.join()
    z = c.simGetVehiclePose().position.z_val
    check("moveByVelocityZ(z=-2) climbs to about 2 m", abs(z + 2.0) < 0.15, z)
    c.hoverAsync().join()

    # simSetVehiclePose: NaN components stay as they are.
    here = c.simGetVehiclePose()
    target = airsim.Pose(airsim.Vector3r(here.position.x_val + 0.5, float("nan"), float("nan")), airsim.Quaternionr(float("nan"), float("nan"), float("nan"), float("nan")))
    c.simSetVehiclePose(target, True)
    there = c.simGetVehiclePose()
    check("simSetVehiclePose moves x only", abs(there.position.x_val - here.position.x_val - 0.5) < 1e-4 and abs(there.position.z_val - here.position.z_val) < 1e-4, there)
    c.simSetTimeOfDay(True)

    # Images: depth of the corridor ahead.
    responses = c.simGetImages([
        airsim.ImageRequest("0", airsim.ImageType.DepthPerspective, True, False),
        airsim.ImageRequest("0", airsim.ImageType.Scene, False, False),
        airsim.ImageRequest("0", airsim.ImageType.Scene),
        airsim.ImageRequest("0", airsim.ImageType.Segmentation, False, False),
    ])
    check("four responses", len(responses) == 4, len(responses))
    d = responses[0]
    depth = airsim.get_pfm_array(d)
    check("depth image is height x width", depth.shape == (d.height, d.width) and d.width > 0, depth.shape)
    check("depth values are finite and positive", bool(np.all(np.isfinite(depth)) and depth.min() > 0.05), depth.min())
    centre = float(depth[d.height // 2, d.width // 2])
    side = float(np.min(depth[d.height // 2, : d.width // 8]))
    check("depth ahead down the corridor is 3-60 m", 3.0 < centre < 60.0, centre)
    check("the side walls are nearer than the far end", side < centre and side < 3.0, (side, centre))
    s = responses[1]
    rgb = np.frombuffer(s.image_data_uint8, np.uint8)
    check("uncompressed scene is h*w*3 bytes", rgb.size == s.height * s.width * 3, rgb.size)
    check("compressed scene is a PNG", bytes(responses[2].image_data_uint8[:4]) == b"\x89PNG", responses[2].image_data_uint8[:8])
    seg = np.frombuffer(responses[3].image_data_uint8, np.uint8).reshape(responses[3].height, responses[3].width, 3)
    colours = {tuple(p) for p in seg.reshape(-1, 3)}
    check("segmentation has a few flat colours", 2 <= len(colours) <= 32, len(colours))
    png = c.simGetImage("0", airsim.ImageType.Scene)
    check("simGetImage returns PNG bytes", png is not None and bytes(png[:4]) == b"\x89PNG")

    # Detections of the person.
    c.simClearDetectionMeshNames("0", airsim.ImageType.Scene)
    c.simAddDetectionFilterMeshName("0", airsim.ImageType.Scene, "Person*")
    c.simSetDetectionFilterRadius("0", airsim.ImageType.Scene, 200 * 100)
    dets = c.simGetDetections("0", airsim.ImageType.Scene)
    names = [x.name for x in dets]
    check("simGetDetections finds Person_1 ahead", names == ["Person_1"], names)
    if dets:
        box = dets[0].box2D
        check("its box lies in the image", 0 <= box.min.x_val < box.max.x_val <= s.width and 0 <= box.min.y_val < box.max.y_val <= s.height,
              (box.min.x_val, box.min.y_val, box.max.x_val, box.max.y_val))

    # A second client at the same time.
    c2 = airsim.MultirotorClient(ip="127.0.0.1", port=port, timeout_value=30)
    check("a second client is served", c2.ping() is True and c2.simIsPause() is True)

    # Fly into a side wall (the corridor is 3 m wide).
    check("no collision yet", c.simGetCollisionInfo().has_collided is False)
    step(c, 0.0, 0.0, 90.0, 1.0)
    step(c, 0.0, 0.0, 0.0, 0.5)
    step(c, 2.0, 0.0, 0.0, 3.0)
    info = c.simGetCollisionInfo()
    check("flying into a wall sets has_collided", info.has_collided is True, info)
    check("the collision names the object", info.object_name != "" and info.time_stamp > 0, info)

    # Land (after the crash the drone is stopped; reset first).
    c.reset()
    c.enableApiControl(True)
    c.takeoffAsync().join()
    f = c.landAsync()
    c.simContinueForTime(5.0)
    f.join()
    check("land comes down to the start height", abs(c.simGetVehiclePose().position.z_val) < 0.1, c.simGetVehiclePose().position)
    check("and the drone counts as landed", c.getMultirotorState().landed_state == airsim.LandedState.Landed)
    f = c.takeoffAsync()
    c.simContinueForTime(5.0)
    f.join()
    check("takeoff after land climbs again", c.simGetVehiclePose().position.z_val < -1.0, c.simGetVehiclePose().position)

    # Reset brings the drone back.
    c.reset()
    home = vec(c.simGetVehiclePose().position)
    check("reset brings the drone back to its start", float(np.linalg.norm(home)) < 1e-3, home)
    check("reset clears the collision", c.simGetCollisionInfo().has_collided is False)
    check("reset lands the drone", c.getMultirotorState().landed_state == airsim.LandedState.Landed)

    # Errors are RPC errors, and the connection survives them.
    try:
        c.client.call("simFlyToTheMoon")
        check("an unknown method raises", False, "no error")
    except Exception as e:  # msgpackrpc.error.RPCError
        check("an unknown method raises", "unknown method" in str(e), e)
    check("the connection survives errors", c.ping() is True)

    print("%d passed, %d failed" % (len(passes), len(failures)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
