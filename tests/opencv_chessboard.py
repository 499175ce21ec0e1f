"""OpenCV's chessboard calibration on a set of photos, for comparison with `calibrate intrinsics`:
the end-to-end test (tests/it/intrinsics.rs) and the localization benchmark.

Usage: opencv_chessboard.py COLSxROWS SQUARE REPS PHOTO...
findChessboardCorners (default flags), cornerSubPix (half-window 0.4 of the smallest corner
spacing, 2-10 px, as muralist's; 30 iterations or 0.001 px), calibrateCamera (flags 0: fx fy cx
cy k1 k2 p1 p2 k3), one thread. Prints JSON: {"version", "corners": [[[x, y], ...] or null per
photo], "rms", "fx", "fy", "cx", "cy", "dist", "detect_ms" (mean per photo over REPS runs),
"calibrate_ms" (mean over REPS runs)}.
"""
import json
import sys
import time

import cv2
import numpy as np


def main():
    cols, rows = (int(v) for v in sys.argv[1].lower().split("x"))
    square = float(sys.argv[2])
    reps = int(sys.argv[3])
    photos = sys.argv[4:]
    cv2.setNumThreads(1)
    imgs = []
    for p in photos:
        img = cv2.imread(p, cv2.IMREAD_GRAYSCALE)
        if img is None:
            sys.exit(f"cannot read {p}")
        imgs.append(img)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    found = []
    t0 = time.perf_counter()
    for _ in range(reps):
        found = []
        for img in imgs:
            ok, c = cv2.findChessboardCorners(img, (cols, rows))
            if not ok:
                found.append(None)
                continue
            g = c.reshape(rows, cols, 2)
            step = min(np.linalg.norm(np.diff(g, axis=1), axis=2).min(),
                       np.linalg.norm(np.diff(g, axis=0), axis=2).min())
            half = int(min(10, max(2, round(0.4 * step))))
            c = cv2.cornerSubPix(img, c, (half, half), (-1, -1), crit)
            found.append(c)
    t1 = time.perf_counter()
    out = {"version": cv2.__version__,
           "corners": [None if c is None else c.reshape(-1, 2).tolist() for c in found],
           "detect_ms": (t1 - t0) * 1000 / reps / max(1, len(imgs))}
    obj = np.zeros((rows * cols, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    views = [c for c in found if c is not None]
    if len(views) >= 3:
        h, w = imgs[0].shape
        t2 = time.perf_counter()
        for _ in range(reps):
            rms, K, dist, _, _ = cv2.calibrateCamera([obj] * len(views), views, (w, h), None, None)
        t3 = time.perf_counter()
        out.update(rms=rms, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2],
                   dist=dist.flatten().tolist(), calibrate_ms=(t3 - t2) * 1000 / reps)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
