"""OpenCV's ArUco detection and solvePnP on one photo, for comparison with muralist's.

Usage: opencv_aruco.py PHOTO INTRINSICS.json MARKERS.txt
Prints JSON: {"version": ..., "markers": {id: [[x, y] x4]}, "rvec": [...], "tvec": [...],
"detect_ms": ..., "pnp_ms": ...}. Corners refined with CORNER_REFINE_SUBPIX; the pose from
SOLVEPNP_ITERATIVE on every listed marker's four corners (top-left, top-right, bottom-right,
bottom-left, the marker upright on the wall).
"""
import json
import sys
import time

import cv2
import numpy as np


def main():
    photo, intr_path, markers_path = sys.argv[1:4]
    img = cv2.imread(photo, cv2.IMREAD_GRAYSCALE)
    if img is None:
        sys.exit(f"cannot read {photo}")
    k = json.load(open(intr_path))
    K = np.array([[k["fx"], 0, k["cx"]], [0, k["fy"], k["cy"]], [0, 0, 1]], dtype=np.float64)
    dist = np.array((k.get("dist", []) + [0.0] * 5)[:5], dtype=np.float64)
    listed = {}
    for line in open(markers_path):
        line = line.split("#")[0].split()
        if len(line) == 4:
            listed[int(line[0])] = tuple(float(v) for v in line[1:])
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50), params)
    t0 = time.perf_counter()
    corners, ids, _ = det.detectMarkers(img)
    t1 = time.perf_counter()
    out = {"version": cv2.__version__, "markers": {}}
    obj, pix = [], []
    if ids is not None:
        for c, i in zip(corners, ids.flatten()):
            c = c.reshape(4, 2)
            out["markers"][str(int(i))] = c.tolist()
            if int(i) in listed:
                x, y, s = listed[int(i)]
                h = s / 2
                obj += [[x - h, y + h, 0], [x + h, y + h, 0], [x + h, y - h, 0], [x - h, y - h, 0]]
                pix += c.tolist()
    t2 = time.perf_counter()
    if len(obj) >= 4:
        ok, rvec, tvec = cv2.solvePnP(
            np.array(obj, dtype=np.float64), np.array(pix, dtype=np.float64), K, dist,
            flags=cv2.SOLVEPNP_ITERATIVE)
        out["rvec"] = rvec.flatten().tolist()
        out["tvec"] = tvec.flatten().tolist()
    t3 = time.perf_counter()
    out["detect_ms"] = (t1 - t0) * 1000
    out["pnp_ms"] = (t3 - t2) * 1000
    print(json.dumps(out))


if __name__ == "__main__":
    main()
