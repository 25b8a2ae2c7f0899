#!/usr/bin/env python3
"""Exports SuperPoint (DeTone, Malisiewicz and Rabinovich, CVPRW 2018) to the ONNX contract
that Folio's ``superpoint`` runner reads, and saves a sample for ``check_export.py``.

No registry holds SuperPoint's weights. With the official checkpoint (Magic Leap's
``superpoint_v1.pth``, from the SuperGlue or SuperPoint repositories, under their licence) this
writes the model a user can put in the model store as ``superpoint.onnx``. Without one,
``--random-weights SEED`` builds the same architecture with seeded random weights: the set-up
does that to test the runner (shapes, coordinate scaling, masks), never to match anything.

    export_superpoint.py (--checkpoint superpoint_v1.pth | --random-weights SEED) OUT.onnx

The architecture is the published one, built here (it is small): a VGG-style encoder of eight
3×3 convolutions (64, 64, 64, 64, 128, 128, 128, 128 channels, ReLU, 2×2 max pooling after the
2nd, 4th and 6th) and two heads on the 1/8 map, each a 3×3 convolution to 256 channels with ReLU
and a 1×1 convolution: 65 keypoint logits (an 8×8 cell and "no keypoint") and 256 descriptor
channels. Layer names follow the official checkpoint (``conv1a`` ... ``convDb``).

The graph takes ``image`` [1, 1, H, W] (gray in [0, 1]; H and W multiples of 8) and gives
``keypoint_logits`` [1, 65, H/8, W/8] and ``descriptors`` [1, 256, H/8, W/8] (raw: the runner
normalises them), dynamic in H and W.
"""

import torch
from onnx_export import export_with_check, model_from_command_line
from torch import nn

ENCODER = [("conv1a", 1, 64), ("conv1b", 64, 64), ("conv2a", 64, 64), ("conv2b", 64, 64),
           ("conv3a", 64, 128), ("conv3b", 128, 128), ("conv4a", 128, 128), ("conv4b", 128, 128)]
POOL_AFTER = {"conv1b", "conv2b", "conv3b"}


class SuperPoint(nn.Module):
    def __init__(self):
        super().__init__()
        for name, cin, cout in ENCODER:
            setattr(self, name, nn.Conv2d(cin, cout, 3, padding=1))
        self.convPa = nn.Conv2d(128, 256, 3, padding=1)
        self.convPb = nn.Conv2d(256, 65, 1)
        self.convDa = nn.Conv2d(128, 256, 3, padding=1)
        self.convDb = nn.Conv2d(256, 256, 1)

    def forward(self, image):
        x = image
        for name, _, _ in ENCODER:
            x = torch.relu(getattr(self, name)(x))
            if name in POOL_AFTER:
                x = torch.max_pool2d(x, 2, 2)
        logits = self.convPb(torch.relu(self.convPa(x)))
        descriptors = self.convDb(torch.relu(self.convDa(x)))
        return logits, descriptors


def main():
    model, out = model_from_command_line(__doc__.splitlines()[0], lambda random_weights: SuperPoint(),
                                         "superpoint_v1.pth")
    outputs = ["keypoint_logits", "descriptors"]
    trace = torch.rand(1, 1, 240, 320)
    check = torch.rand(1, 1, 184, 264, generator=torch.Generator().manual_seed(1))
    export_with_check(model, (trace,), (check,), ["image"], outputs,
                      {name: {2: "h", 3: "w"} for name in ["image", *outputs]}, out)
    print(f"export_superpoint: wrote {out}")


if __name__ == "__main__":
    main()
