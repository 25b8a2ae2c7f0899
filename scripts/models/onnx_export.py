"""What every export script does once its model is built: trace it to ONNX (opset 17, named and
dynamic axes), run it in PyTorch on a check sample, and save that sample with PyTorch's
outputs beside the model (``MODEL.check.npz``) for ``check_export.py``. The model file appears
only when it is whole (written as ``.partial``, then renamed).
"""

import argparse
from pathlib import Path

import numpy as np
import torch


def export_with_check(model, trace_inputs, check_inputs, input_names, output_names, dynamic_axes, out):
    """Exports `model` traced on `trace_inputs` (a tuple) to `out` and saves `check_inputs`
    with the model's outputs on them. Checking at other sizes than the trace shows a size
    baked into the graph."""
    # A wrapper module is built in training mode, and torch's exporter hands that mode back to
    # every submodule when it is done: batch normalisation would then use batch statistics.
    model.eval()
    with torch.no_grad():
        reference = model(*check_inputs)
    partial = out.with_name(out.name + ".partial")
    torch.onnx.export(model, trace_inputs, str(partial), input_names=input_names, output_names=output_names,
                      dynamic_axes=dynamic_axes, opset_version=17)
    if isinstance(reference, torch.Tensor):
        reference = (reference,)
    sample = {name: value.numpy() for name, value in zip(input_names, check_inputs)}
    sample.update({name: value.numpy() for name, value in zip(output_names, reference)})
    np.savez(out.with_suffix(".check.npz"), **sample)
    partial.rename(out)


def model_from_command_line(description, build, checkpoint_name):
    """The command line of an export script for a network whose weights no registry has:
    ``--checkpoint FILE`` (the official weights, loaded strictly: every layer of the published
    network, nothing else) or ``--random-weights SEED``, then ``OUT.onnx``. Returns the model
    that `build` makes, with those weights, and OUT."""
    parser = argparse.ArgumentParser(description=description)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help=f"the official {checkpoint_name}")
    source.add_argument("--random-weights", type=int, metavar="SEED", help="seeded random weights, for tests")
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    torch.manual_seed(args.random_weights or 0)
    model = build(random_weights=args.checkpoint is None)
    if args.checkpoint is not None:
        model.load_state_dict(torch.load(args.checkpoint, map_location="cpu"))
    return model.eval(), args.out
