#!/usr/bin/env python3
"""Quantizes XFeat's backbone to 8 bits (static, QDQ) for ONNX Runtime on the CPU.

    scripts/models/quantize_xfeat.py REFERENCES SOURCE OUT

Weights int8 per output channel, activations uint8, their ranges calibrated (min-max) on what
Folio shows the network, made from the reference pages under REFERENCES
(``<type>/<name>.png|jpg``), gray, the long side at 1600 px as `folio tear` makes templates:
whole pages at half and quarter size (the template index's smaller sizes; full size is the
same paper at a finer scale), and torn-looking pieces of 120 to 480 px, their outside set to
their mean gray, turned at random on a black canvas that holds them. The input is prepared as
Folio's runner does: gray / 255, the sides padded (edge replicated) to multiples of 32.

The quantized graph is then compared with the fp32 one on pieces and a page it was not
calibrated on: the median cosine between the two graphs' descriptors (one per 8×8 cell) and
the correlation of their keypoint heatmaps must stay above the floors below, or the script
fails. What counts is the localization: ``folio bench`` measures both graphs.
"""

import sys

import cv2
import numpy as np
from quantization import command_line, cpu_session, quantize, reference_pages

PAGE_SIDE = 1600
# The keypoint and heatmap heads: 1×1 convolutions at 1/8 of the resolution, a few percent of
# the work, whose logits 8 bits coarsen most.
KEEP_FLOAT = ("/keypoint_head/", "/heatmap_head/")
CALIBRATION_PAGES = 6
CALIBRATION_PIECES = 24
CHECK_PIECES = 8
# Floors well under what a sound quantization gives and well over a broken one; the measured
# values are printed.
MIN_DESCRIPTOR_COSINE = 0.9
MIN_HEATMAP_CORRELATION = 0.9


def padded(gray):
    """Folio's network input: gray / 255, sides padded (edge replicated) to multiples of 32."""
    h, w = gray.shape
    grown = cv2.copyMakeBorder(gray, 0, -h % 32, 0, -w % 32, cv2.BORDER_REPLICATE)
    return (grown.astype(np.float32) / 255)[None, None]


def page_at(page, scale):
    factor = PAGE_SIDE / max(page.shape) * scale
    return cv2.resize(page, None, fx=factor, fy=factor, interpolation=cv2.INTER_AREA)


def piece(templates, rng):
    """A torn-looking piece of a template (a page at 1600 px), its outside at its mean gray,
    turned on a black canvas."""
    while True:
        page = templates[rng.integers(len(templates))]
        side = int(rng.uniform(120, 480))
        h, w = page.shape
        if h > side and w > side:
            break
    y, x = rng.integers(0, h - side), rng.integers(0, w - side)
    cut = page[y:y + side, x:x + side].copy()
    angles = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(5, 9)))
    radii = rng.uniform(0.3, 0.5, angles.size) * side
    outline = np.stack([side / 2 + radii * np.cos(angles), side / 2 + radii * np.sin(angles)], 1)
    mask = np.zeros_like(cut)
    cv2.fillPoly(mask, [outline.astype(np.int32)], 255)
    cut[mask == 0] = int(cut[mask > 0].mean())
    degrees = rng.uniform(0, 360)
    turn = cv2.getRotationMatrix2D((side / 2, side / 2), degrees, 1.0)
    fit = int(np.ceil(side * (abs(np.cos(np.radians(degrees))) + abs(np.sin(np.radians(degrees))))))
    turn[:, 2] += (fit - side) / 2
    return cv2.warpAffine(cut, turn, (fit, fit))


def descriptor_cosine(a, b):
    a, b = a[0].reshape(a.shape[1], -1), b[0].reshape(b.shape[1], -1)
    cosine = (a * b).sum(0) / np.maximum(np.linalg.norm(a, axis=0) * np.linalg.norm(b, axis=0), 1e-9)
    return float(np.median(cosine))


def heatmap(logits):
    e = np.exp(logits - logits.max(1, keepdims=True))
    return (e / e.sum(1, keepdims=True))[0, :64].ravel()


def main():
    args = command_line(__doc__.splitlines()[0])
    rng = np.random.default_rng(2026)
    pages = reference_pages(args.references, cv2.IMREAD_GRAYSCALE)
    chosen = rng.permutation(len(pages))
    calibration = [padded(page_at(pages[i], scale)) for i in chosen[:CALIBRATION_PAGES // 2] for scale in (0.5, 0.25)]
    templates = [page_at(page, 1.0) for page in pages]
    calibration += [padded(piece(templates, rng)) for _ in range(CALIBRATION_PIECES)]
    check = [padded(piece(templates, rng)) for _ in range(CHECK_PIECES)]
    check.append(padded(page_at(pages[chosen[-1]], 0.5)))
    quantize(args.source, args.out, calibration, symbolic_shapes=False, keep_float=KEEP_FLOAT)
    full, quantized = cpu_session(args.source), cpu_session(args.out)
    for k, x in enumerate(check):
        feats_a, logits_a, _ = full.run(None, {"image": x})
        feats_b, logits_b, _ = quantized.run(None, {"image": x})
        cosine = descriptor_cosine(feats_a, feats_b)
        correlation = float(np.corrcoef(heatmap(logits_a), heatmap(logits_b))[0, 1])
        print(f"check input {k} ({x.shape[3]}×{x.shape[2]}): descriptor cosine median {cosine:.4f}, "
              f"heatmap correlation {correlation:.4f}")
        if cosine < MIN_DESCRIPTOR_COSINE or correlation < MIN_HEATMAP_CORRELATION:
            args.out.unlink(missing_ok=True)
            sys.exit(f"quantize: the 8-bit graph departs from fp32 on check input {k}")


if __name__ == "__main__":
    main()
