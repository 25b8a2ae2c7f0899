#!/usr/bin/env python3
"""Runs an exported ONNX graph in ONNX Runtime on the sample its export script saved beside it
(``MODEL.check.npz``: the inputs by name and PyTorch's outputs by name) and fails when any output
differs by more than the tolerance.

    check_export.py MODEL.onnx TOLERANCE
"""

import sys
from pathlib import Path

import numpy as np
import onnxruntime


def main():
    model, tolerance = Path(sys.argv[1]), float(sys.argv[2])
    sample = np.load(model.with_suffix(".check.npz"))
    session = onnxruntime.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    inputs = {i.name: sample[i.name] for i in session.get_inputs()}
    names = [o.name for o in session.get_outputs()]
    worst = 0.0
    for name, value in zip(names, session.run(names, inputs)):
        difference = float(np.max(np.abs(value - sample[name])))
        print(f"check_export: {model.name} {name}: max |ONNX Runtime - PyTorch| = {difference:.2e}")
        worst = max(worst, difference)
    if worst > tolerance:
        raise SystemExit(f"check_export: {model.name} differs from PyTorch by {worst:.2e} (tolerance {tolerance:.0e})")


if __name__ == "__main__":
    main()
