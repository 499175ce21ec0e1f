"""MAVProxy, a second real ground station, flying `sim`: run by tests/sim.rs.

Usage: mavproxy_gcs.py MAVPROXY udpout:127.0.0.1:PORT STATE_DIR

Drives MAVProxy's own command line, as a crew member would type it: wait for the vehicle, mode
GUIDED, arm, take off to 2 m (confirmed by LOCAL_POSITION_NED from the streams MAVProxy asks
for), fetch and show parameters, set one, land, and wait for the disarm. Prints OK and exits 0,
or prints what failed (with MAVProxy's last output) and exits 1. Every wait is bounded.
"""

import queue
import re
import subprocess
import sys
import threading
import time

DEADLINE = time.monotonic() + 100.0


def main():
    mavproxy, master, state = sys.argv[1], sys.argv[2], sys.argv[3]
    p = subprocess.Popen(
        [sys.executable, "-u", mavproxy, "--master=" + master, "--state-basedir=" + state,
         "--default-modules=cmdlong,param,mode,arm,rc,link,log"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    lines = queue.Queue()
    seen = []

    def reader():
        for line in p.stdout:
            lines.put(line.rstrip("\n"))

    threading.Thread(target=reader, daemon=True).start()

    def fail(what):
        print("FAIL: " + what + "\n--- MAVProxy said:\n" + "\n".join(seen[-40:]), flush=True)
        p.kill()
        sys.exit(1)

    def expect(pattern, secs, what):
        end = min(time.monotonic() + secs, DEADLINE)
        rx = re.compile(pattern)
        while time.monotonic() < end:
            try:
                line = lines.get(timeout=0.1)
            except queue.Empty:
                continue
            seen.append(line)
            m = rx.search(line)
            if m:
                return m
        fail("timed out waiting for " + what)

    def send(cmd):
        p.stdin.write(cmd + "\n")
        p.stdin.flush()

    expect(r"online system 1|Detected vehicle 1", 20, "the vehicle")
    time.sleep(1.0)  # MAVProxy learns the vehicle type from its heartbeats
    # MAVProxy asks for all streams (REQUEST_DATA_STREAM) every 15 s, and at once when the rate
    # setting changes: ArduPilot sends nothing else until asked.
    send("set streamrate 10")
    send("mode GUIDED")
    expect(r"Mode GUIDED", 10, "GUIDED")
    send("arm throttle")
    expect(r"COMPONENT_ARM_DISARM: ACCEPTED", 10, "the arm ack")
    expect(r"\bARMED", 10, "ARMED")
    send("takeoff 2")
    expect(r"NAV_TAKEOFF: ACCEPTED", 10, "the take-off ack")
    end = time.monotonic() + 25
    z = None
    while time.monotonic() < end:
        send("status LOCAL_POSITION_NED")
        m = expect(r"LOCAL_POSITION_NED \{.*\bz : (-?[0-9.e-]+)", 5, "LOCAL_POSITION_NED (MAVProxy asks for streams)")
        z = float(m.group(1))
        if z < -1.9:
            break
        time.sleep(0.5)
    if z is None or z >= -1.9:
        fail("did not reach 2 m: z = %s" % z)
    send("param fetch")
    m = expect(r"Received (\d+) parameters", 20, "the parameter list")
    if int(m.group(1)) < 50:
        fail("only %s parameters" % m.group(1))
    send("param show GUID_TIMEOUT")
    expect(r"GUID_TIMEOUT\s+3\.0", 5, "GUID_TIMEOUT 3")
    send("param set WP_YAW_BEHAVIOR 0")
    time.sleep(1.0)
    send("param show WP_YAW_BEHAVIOR")
    expect(r"WP_YAW_BEHAVIOR\s+0\.0", 5, "WP_YAW_BEHAVIOR set to 0")
    send("mode LAND")
    expect(r"Mode LAND", 10, "LAND")
    expect(r"\bDISARMED", 40, "the disarm after landing")
    send("status LOCAL_POSITION_NED")
    m = expect(r"LOCAL_POSITION_NED \{.*\bz : (-?[0-9.e-]+)", 5, "the position on the ground")
    if float(m.group(1)) < -0.1:
        fail("disarmed %s m up" % m.group(1))
    send("exit")
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
    print("OK took off to %.2f m, landed and disarmed" % -z, flush=True)


if __name__ == "__main__":
    main()
