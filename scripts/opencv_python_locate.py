#!/usr/bin/env python3
"""The straightforward OpenCV-Python pipeline that `folio locate` is timed against.

SIFT on the template and on each fragment (inside its alpha mask), FLANN k-d tree matching
with Lowe's ratio test, and a RANSAC similarity fit (estimateAffinePartial2D). Prints one JSON
line per fragment, like `folio locate`. Uses Debian's python3-opencv (OpenCV 4.6).

    opencv_python_locate.py TEMPLATE FRAGMENT [FRAGMENT ...]
"""
import json
import sys
import time

import cv2
import numpy as np


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    template = cv2.imread(argv[1], cv2.IMREAD_GRAYSCALE)
    if template is None:
        print(f"{argv[1]}: not a readable image", file=sys.stderr)
        return 1
    sift = cv2.SIFT_create()
    template_keypoints, template_descriptors = sift.detectAndCompute(template, None)
    matcher = cv2.FlannBasedMatcher(dict(algorithm=1, trees=4), dict(checks=32))
    if template_descriptors is not None:
        matcher.add([template_descriptors])
        matcher.train()
    template_points = np.float32([k.pt for k in template_keypoints])
    for path in argv[2:]:
        started = time.perf_counter()
        image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        line = {"fragment": path, "found": False}
        if template_descriptors is None:
            line["error"] = "the template has no SIFT features"
        elif image is None or image.ndim != 3 or image.shape[2] != 4:
            line["error"] = "not a readable RGBA image"
        else:
            gray = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
            mask = (image[:, :, 3] > 127).astype(np.uint8) * 255
            keypoints, descriptors = sift.detectAndCompute(gray, mask)
            if descriptors is not None and len(keypoints) >= 2:
                pairs = matcher.knnMatch(descriptors, k=2)
                good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < 0.75 * p[1].distance]
                if len(good) >= 4:
                    src = np.float32([keypoints[m.queryIdx].pt for m in good])
                    dst = template_points[[m.trainIdx for m in good]]
                    matrix, inliers = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC)
                    # A fit to coincident points can come back with zero scale: no pose.
                    if matrix is not None and np.hypot(matrix[0, 0], matrix[1, 0]) > 1e-9:
                        line.update(found=True, matrix=[*matrix.tolist(), [0.0, 0.0, 1.0]], inliers=int(inliers.sum()))
        line["ms"] = round((time.perf_counter() - started) * 1000.0, 1)
        print(json.dumps(line))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
