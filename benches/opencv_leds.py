"""OpenCV's threshold + connected components on IR frames, timed per frame, for the localization
benchmark. Usage: opencv_leds.py DIR THRESHOLD TRUTH.json ROIS.json REPS
Prints JSON: full_ms and roi_ms per frame (median of the passes, one thread), and each true
LED's distance to the nearest binary centroid (errors, rms_px, max_px)."""
import glob
import json
import sys
import time

import cv2
import numpy as np


def main():
    d, thr, truth_path, rois_path, reps = sys.argv[1:6]
    thr, reps = int(thr), int(reps)
    cv2.setNumThreads(1)
    frames = [cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in sorted(glob.glob(d + "/ir*.pgm"))]
    truth = json.load(open(truth_path))
    rois = json.load(open(rois_path))

    def detect(img):
        # Pixels >= thr, as muralist counts them.
        _, b = cv2.threshold(img, thr - 1, 255, cv2.THRESH_BINARY)
        return cv2.connectedComponentsWithStats(b, connectivity=8)

    # The median over repetitions of the time per frame of a pass over all frames.
    def timed(crop):
        passes = []
        for _ in range(reps):
            t0 = time.perf_counter()
            for f, r in zip(frames, rois):
                detect(crop(f, r))
            passes.append((time.perf_counter() - t0) / len(frames) * 1e3)
        return float(np.median(passes))

    full = timed(lambda f, r: f)
    roi = timed(lambda f, r: f[r[1]:r[3], r[0]:r[2]])
    errs = []
    for f, t in zip(frames, truth):
        n, _, _, cents = detect(f)
        c = cents[1:]
        for p in t:
            errs.append(float(np.min(np.hypot(c[:, 0] - p[0], c[:, 1] - p[1]))))
    errs = np.array(errs)
    print(json.dumps({
        "errors": errs.tolist(),
        "version": cv2.__version__,
        "full_ms": full,
        "roi_ms": roi,
        "rms_px": float(np.sqrt(np.mean(errs ** 2))),
        "max_px": float(np.max(errs)),
    }))


if __name__ == "__main__":
    main()
