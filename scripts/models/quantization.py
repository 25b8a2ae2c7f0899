"""What the 8-bit quantization scripts share: the reference pages they compose calibration
inputs from, and ONNX Runtime's static quantization as Folio uses it (QDQ, weights int8 per
output channel, activations uint8, ranges calibrated min-max on the inputs given).
"""

import argparse
import tempfile
from pathlib import Path

import cv2
import onnx
import onnxruntime as ort
from onnx import version_converter
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process


def command_line(description):
    """The quantization scripts' arguments: REFERENCES (the reference pages' folder), SOURCE
    (the fp32 graph) and OUT."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("references", type=Path)
    parser.add_argument("source", type=Path)
    parser.add_argument("out", type=Path)
    return parser.parse_args()


def reference_pages(folder, flags=cv2.IMREAD_COLOR):
    """The pages under `folder` (``<type>/<name>.png|jpg``), read with OpenCV's `flags`."""
    pages = [cv2.imread(str(p), flags) for p in sorted(folder.glob("*/*")) if p.suffix in {".png", ".jpg"}]
    pages = [p for p in pages if p is not None]
    if not pages:
        raise SystemExit(f"quantize: no reference pages under {folder}")
    return pages


class _Feeds(CalibrationDataReader):
    def __init__(self, inputs, name):
        self.feeds = iter([{name: x} for x in inputs])

    def get_next(self):
        return next(self.feeds, None)


def quantize(source, out, calibration_inputs, opset=None, symbolic_shapes=True, keep_float=()):
    """Writes `source` quantized to `out`, its activation ranges taken from
    `calibration_inputs` (arrays for the graph's one input). `opset` raises the graph's opset
    first (per-channel weight scales need 13); `symbolic_shapes=False` skips the symbolic shape
    inference, which fails on some graphs with dynamic sides; nodes whose names start with one
    of `keep_float` stay in floating point."""
    with tempfile.TemporaryDirectory() as scratch:
        prepared = Path(scratch) / "prepared.onnx"
        if opset is not None:
            raised = Path(scratch) / "raised.onnx"
            onnx.save(version_converter.convert_version(onnx.load(str(source)), opset), str(raised))
            source = raised
        quant_pre_process(str(source), str(prepared), skip_symbolic_shape=not symbolic_shapes)
        name = cpu_session(prepared).get_inputs()[0].name
        nodes = [n.name for n in onnx.load(str(prepared)).graph.node]
        excluded = [n for n in nodes if n.startswith(tuple(keep_float))] if keep_float else []
        quantize_static(str(prepared), str(out), _Feeds(calibration_inputs, name),
                        quant_format=QuantFormat.QDQ, activation_type=QuantType.QUInt8,
                        weight_type=QuantType.QInt8, per_channel=True, nodes_to_exclude=excluded)


def cpu_session(path, threads=2):
    """An ONNX Runtime session of the graph at `path` on `threads` CPU threads."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
