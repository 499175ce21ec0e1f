"""OpenCV's robust line fit (cv2.fitLine, DIST_HUBER) on LiDAR forward-sector points, for the
localization benchmark. Usage: opencv_fitline.py SCANS.json
Prints JSON: per scan [distance, yaw] (yaw = -atan2 of the wall normal, muralist's convention)
and the time per scan."""
import json
import math
import sys
import time

import cv2
import numpy as np


def main():
    cv2.setNumThreads(1)
    scans = [np.array(s, dtype=np.float32) for s in json.load(open(sys.argv[1]))]
    t0 = time.perf_counter()
    fits = [cv2.fitLine(s, cv2.DIST_HUBER, 0, 0.001, 0.001) for s in scans]
    us = (time.perf_counter() - t0) / len(scans) * 1e6
    lines = []
    for f in fits:
        vx, vy, x0, y0 = (float(v) for v in f.flatten())
        nx, ny = -vy, vx
        c = nx * x0 + ny * y0
        if c < 0:
            nx, ny, c = -nx, -ny, -c
        lines.append([c, -math.atan2(ny, nx)])
    print(json.dumps({"version": cv2.__version__, "us_per_scan": us, "lines": lines}))


if __name__ == "__main__":
    main()
