"""A real MAVLink ground station (pymavlink) flying `sim`: run by tests/sim.rs.

Usage: pymavlink_gcs.py udpout:127.0.0.1:PORT SPEEDUP

Connect, GUIDED, arm, take off to 2 m, spray on, a velocity leg along the wall, spray off, land,
disarm; positions and acknowledgements are checked at each step. Prints OK and exits 0, or prints
what failed and exits 1. Every wait is bounded; the whole flight is bounded by DEADLINE.
"""

import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

DEADLINE = time.monotonic() + 90.0
mav = mavutil.mavlink


def fail(what):
    print("FAIL: " + what, flush=True)
    sys.exit(1)


class Gcs:
    def __init__(self, address, speedup):
        self.m = mavutil.mavlink_connection(address, source_system=255, source_component=190, dialect="ardupilotmega")
        self.speedup = speedup
        self.last_hb = 0.0
        self.pos = None
        self.hb = None
        self.servo9 = set()

    def heartbeat(self):
        if time.monotonic() - self.last_hb > 0.5:
            self.m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
            self.last_hb = time.monotonic()

    def wait(self, what, pred, secs):
        end = min(time.monotonic() + secs, DEADLINE)
        while time.monotonic() < end:
            self.heartbeat()
            msg = self.m.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            t = msg.get_type()
            if t == "HEARTBEAT" and msg.get_srcSystem() == 1:
                self.hb = msg
            elif t == "LOCAL_POSITION_NED":
                self.pos = msg
            elif t == "SERVO_OUTPUT_RAW":
                self.servo9.add(getattr(msg, "servo9_raw", 0))
            if pred(msg):
                return msg
        fail("timed out waiting for " + what)

    def command(self, cmd, *params):
        p = list(params) + [0.0] * (7 - len(params))
        self.m.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = self.wait("the ack of command %d" % cmd, lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd, 5)
        return ack.result

    def armed(self):
        return self.hb is not None and (self.hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED) != 0


def main():
    address, speedup = sys.argv[1], float(sys.argv[2])
    g = Gcs(address, speedup)
    hb = g.wait("a heartbeat", lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1, 10)
    if hb.type != mav.MAV_TYPE_HEXAROTOR or hb.autopilot != mav.MAV_AUTOPILOT_ARDUPILOTMEGA:
        fail("not an ArduPilot hexacopter: type %d autopilot %d" % (hb.type, hb.autopilot))
    g.m.target_system, g.m.target_component = 1, 1
    if g.m.flightmode != "STABILIZE":
        fail("boots in %s, not STABILIZE" % g.m.flightmode)
    # ArduPilot sends nothing but heartbeats until asked: position and servo outputs at 10 Hz.
    for msg_id in (mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW):
        if g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 100000) != mav.MAV_RESULT_ACCEPTED:
            fail("message interval refused for %d" % msg_id)
    g.wait("a position", lambda m: m.get_type() == "LOCAL_POSITION_NED", 10)
    # pymavlink's own mode change (COMMAND_LONG MAV_CMD_DO_SET_MODE for ArduPilot), confirmed in the heartbeat.
    g.m.set_mode("GUIDED")
    ack = g.wait("the mode ack", lambda m: m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_DO_SET_MODE, 5)
    if ack.result != mav.MAV_RESULT_ACCEPTED:
        fail("GUIDED refused: %d" % ack.result)
    g.wait("GUIDED in the heartbeat", lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.custom_mode == 4, 5)
    if g.m.flightmode != "GUIDED":
        fail("pymavlink sees mode %s" % g.m.flightmode)
    g.m.arducopter_arm()
    ack = g.wait("the arm ack", lambda m: m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_COMPONENT_ARM_DISARM, 5)
    if ack.result != mav.MAV_RESULT_ACCEPTED:
        fail("arming refused: %d" % ack.result)
    g.wait("armed", lambda m: g.armed(), 5)
    if g.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) != mav.MAV_RESULT_ACCEPTED:
        fail("takeoff refused")
    g.wait("2 m up", lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -1.9, 20)
    x0 = g.pos.x
    if g.command(mav.MAV_CMD_DO_SET_SERVO, 9, 1900) != mav.MAV_RESULT_ACCEPTED:
        fail("servo refused")
    # Velocity leg: 0.5 m/s north (along the wall) for 2 wall seconds, streamed at 20 Hz.
    leg_end = time.monotonic() + 2.0
    while time.monotonic() < leg_end:
        # Velocity and yaw (2503): facing the wall (-90 degrees), as ArduPilot needs it said.
        g.m.mav.set_position_target_local_ned_send(
            0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 2503, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, -1.5707963, 0
        )
        g.wait("a position during the leg", lambda m: m.get_type() == "LOCAL_POSITION_NED", 1)
        time.sleep(0.04)
    dx = g.pos.x - x0
    expect = 0.5 * 2.0 * speedup
    if abs(dx - expect) > 0.4 * expect:
        fail("flew %.2f m along the wall, expected about %.2f" % (dx, expect))
    if abs(g.pos.y - 0.675) > 0.1:
        fail("drifted from the standoff: east %.3f" % g.pos.y)
    if g.command(mav.MAV_CMD_DO_SET_SERVO, 9, 1100) != mav.MAV_RESULT_ACCEPTED:
        fail("servo release refused")
    if 1900 not in g.servo9:
        fail("SERVO_OUTPUT_RAW never showed servo 9 pressed: %s" % sorted(g.servo9))
    if g.command(mav.MAV_CMD_NAV_LAND) != mav.MAV_RESULT_ACCEPTED:
        fail("land refused")
    g.wait("disarmed after landing", lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and not g.armed(), 30)
    if g.pos.z < -0.1:
        fail("disarmed at %.2f m up" % -g.pos.z)
    print("OK flew %.2f m, landed at z=%.3f" % (dx, g.pos.z), flush=True)


if __name__ == "__main__":
    main()
