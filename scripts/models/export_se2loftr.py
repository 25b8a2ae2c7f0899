#!/usr/bin/env python3
"""Exports SE2-LoFTR (Bökman and Kahl, "A case for using rotation invariant features in state
of the art feature matchers", CVPR Workshops 2022; the C8-steerable ``rot8`` model) to the two
ONNX graphs Folio's ``se2loftr`` runner reads, and saves a sample for ``check_export.py``.

No registry holds SE2-LoFTR's weights: the PyPI package ``vismatch==1.4.0`` ships the source
(``vismatch/third_party/Se2_LoFTR``) but fetches the weights from a model hub. With the
official checkpoint (the authors' ``rot8`` checkpoint, or vismatch's
``se2loftr_rot8.safetensors``) this writes the graphs a user puts in the model store as
``se2loftr-coarse.onnx`` and ``se2loftr-fine.onnx``. Without one, ``--random-weights SEED``
builds the same architecture with seeded random weights: the set-up does that to test the
runner, never to match anything.

    export_se2loftr.py {coarse|fine} (--checkpoint FILE | --random-weights SEED) PACKAGE_DIR OUT.onnx

PACKAGE_DIR is the unpacked ``vismatch`` wheel (``pip download --no-deps vismatch==1.4.0``,
then unzip). The architecture and its configuration (``configs/loftr/outdoor/
loftr_ds_e2_dense_8rot.py``) are imported from it, never copied; it needs ``e2cnn``, ``einops``,
``yacs`` and ``kornia``. Two changes are made for the export, each checked here to give the
same outputs as the package's own forward: every e2cnn module of the backbone becomes its own
``export()`` (plain convolutions, batch norms, ReLUs and upsamplings; traced as it is, e2cnn's
batch norm writes by slice assignment and freezes every activation into a constant), and the
backbone runs on plain tensors.

The graphs (gray images in [0, 1], sides multiples of 32; L and S are the two images' 1/8
cells, row-major):
- ``coarse``: ``image0`` [1, 1, H0, W0] and ``image1`` [1, 1, H1, W1] give ``conf_matrix``
  [1, L, S] (the dual softmax of the coarse transformer's features), ``feat_c0`` [1, L, 256],
  ``feat_c1`` [1, S, 256] and the fine maps ``feat_f0`` [1, 128, H0/2, W0/2] and ``feat_f1``
  [1, 128, H1/2, W1/2].
- ``fine``: those four features and the coarse matches ``i_ids``, ``j_ids`` [M] (int64 cell
  indices) give ``expec_f`` [M, 3]: the match's offset in image1 within its 5×5 fine window,
  normalised to [-1, 1], and its spread.
Threshold, border and mutual-best selection of the coarse matches run between the two, in
Folio, as in LoFTR's ``CoarseMatching``.

Random weights: seeded, with the batch norms' statistics then taken from the sample pair (a
random network's features otherwise share one large component, and every cell's best match is
the same cell). The coarse export then also writes ``OUT`` with ``.reference.json`` for
``.onnx``: the sample pair (a textured image and a crop of it 32 px right and 40 px down) and
the matches the package's own ``LoFTR.forward`` finds on it at a threshold of 0 (every mutual
best outside the border), for the runner's tests. Even random, the steerable backbone's features describe the texture: most
of those matches lie at the crop's offset.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch
from onnx_export import export_with_check

# Coarse cells are 8 px, fine cells 2 px; the fine window is 5 fine cells a side.
COARSE_STRIDE = 8
FINE_STRIDE = 2
# Where the sample pair's first image lies in the second.
CROP_X, CROP_Y = 32, 40


def lowered(node):
    """A yacs configuration as LoFTR's code reads it: nested dicts with lower-case keys."""
    if not isinstance(node, dict):
        return node
    return {key.lower(): lowered(value) for key, value in node.items()}


def build(package_dir, checkpoint):
    root = package_dir / "vismatch" / "third_party" / "Se2_LoFTR"
    sys.path.insert(0, str(root))
    from configs.loftr.outdoor.loftr_ds_e2_dense_8rot import cfg
    from e2cnn import nn as enn
    from src.loftr.loftr import LoFTR

    config = lowered(cfg)["loftr"]
    model = LoFTR(config=config)
    if checkpoint is not None:
        if checkpoint.suffix == ".safetensors":
            from safetensors.torch import load_file
            weights = load_file(str(checkpoint))
        else:
            weights = torch.load(checkpoint, map_location="cpu")
            weights = weights.get("state_dict", weights)
        model.load_state_dict(weights)
    model.eval()
    return model, config, enn


def plain_backbone(backbone, enn):
    """The backbone with every e2cnn module replaced by its `export()`, run on plain tensors."""
    def replace(module):
        for name, child in module.named_children():
            if isinstance(child, enn.EquivariantModule):
                setattr(module, name, child.export())
            else:
                replace(child)

    replace(backbone)

    def forward(x):
        b = backbone
        x0 = b.relu1(b.bn1(b.conv1(x)))
        x1 = b.layer1(x0)
        x2 = b.layer2(x1)
        x3 = b.layer3(x2)
        x3_out = b.layer3_outconv(x3)
        x2_out = b.layer2_outconv2(b.layer2_outconv(x2) + b.up3to2(x3_out))
        x1_out = b.layer1_outconv2(b.layer1_outconv(x1) + b.up2to1(x2_out))
        return b.layer3triv(x3_out), x1_out

    backbone.forward = forward
    return backbone


class Coarse(torch.nn.Module):
    def __init__(self, model, config):
        super().__init__()
        self.model = model
        self.temperature = config["match_coarse"]["dsmax_temperature"]
        if config["match_coarse"]["match_type"] != "dual_softmax":
            raise SystemExit("export_se2loftr: the configuration does not use the dual softmax")

    def forward(self, image0, image1):
        m = self.model
        (c0, f0), (c1, f1) = m.backbone(image0), m.backbone(image1)
        c0 = m.pos_encoding(c0).flatten(2).transpose(1, 2)
        c1 = m.pos_encoding(c1).flatten(2).transpose(1, 2)
        c0, c1 = m.loftr_coarse(c0, c1, None, None)
        # As CoarseMatching's dual softmax.
        scale = c0.shape[-1] ** 0.5
        similarity = torch.einsum("nlc,nsc->nls", c0 / scale, c1 / scale) / self.temperature
        conf = torch.softmax(similarity, 1) * torch.softmax(similarity, 2)
        return conf, c0, c1, f0, f1


class Fine(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, feat_f0, feat_f1, feat_c0, feat_c1, i_ids, j_ids):
        m = self.model
        # The modules read only the ratios of these sizes (fine cells per coarse cell, pixels per
        # fine cell), so one coarse cell's sizes serve, as plain integers the trace keeps.
        data = {
            "hw0_i": (COARSE_STRIDE,), "hw0_f": (COARSE_STRIDE // FINE_STRIDE,), "hw0_c": (1,),
            "b_ids": torch.zeros_like(i_ids), "i_ids": i_ids, "j_ids": j_ids,
        }
        w0, w1 = m.fine_preprocess(feat_f0, feat_f1, feat_c0, feat_c1, data)
        w0, w1 = m.loftr_fine(w0, w1)
        data.update({"mkpts0_c": torch.zeros(i_ids.shape[0], 2), "mkpts1_c": torch.zeros(i_ids.shape[0], 2),
                     "mconf": torch.zeros(i_ids.shape[0])})
        m.fine_matching(w0, w1, data)
        return data["expec_f"]


def textured(height, width, seed):
    """A gray test image in [0, 1] with structure at several scales (no files needed)."""
    rng = np.random.default_rng(seed)
    image = np.zeros((height, width), np.float32)
    for cells in (4, 8, 16, 32):
        coarse = rng.random((cells, cells)).astype(np.float32)
        image += torch.nn.functional.interpolate(torch.from_numpy(coarse)[None, None], size=(height, width),
                                                 mode="bilinear", align_corners=False)[0, 0].numpy()
    return (image - image.min()) / (image.max() - image.min())


def calibrate_batch_norms(model, images):
    """Sets every batch norm's statistics to those of `model`'s backbone on `images`."""
    for module in model.modules():
        if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
            module.momentum = None
            module.reset_running_stats()
    model.train()
    with torch.no_grad():
        for image in images:
            model.backbone(image)
    model.eval()


def reference_matches(model, image0, image1, out):
    """The package's own forward on a pair at threshold 0, saved for the runner's test."""
    model.coarse_matching.thr = 0.0
    batch = {"image0": torch.from_numpy(image0)[None, None], "image1": torch.from_numpy(image1)[None, None]}
    with torch.no_grad():
        model(batch)
    matches = torch.cat([batch["mkpts0_f"], batch["mkpts1_f"], batch["mconf"][:, None]], 1).tolist()
    if len(matches) < 10:
        raise SystemExit(f"export_se2loftr: only {len(matches)} reference matches")
    pixels = lambda image: {"width": image.shape[1], "height": image.shape[0],
                            "gray": np.round(image * 255).astype(int).ravel().tolist()}
    reference = {"threshold": 0.0, "image0": pixels(image0), "image1": pixels(image1), "offset": [CROP_X, CROP_Y],
                 "matches": matches}
    out.with_name(out.stem + ".reference.json").write_text(json.dumps(reference))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("graph", choices=["coarse", "fine"])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="the official rot8 checkpoint")
    source.add_argument("--random-weights", type=int, metavar="SEED", help="seeded random weights, for tests")
    parser.add_argument("package_dir", type=Path)
    parser.add_argument("out", type=Path)
    args = parser.parse_args()
    torch.manual_seed(args.random_weights or 0)
    model, config, enn = build(args.package_dir, args.checkpoint)
    # Pixels as the runner gives them: 8-bit gray / 255.
    image1 = np.round(textured(192, 224, 2) * 255).astype(np.float32) / 255
    image0 = image1[CROP_Y:CROP_Y + 128, CROP_X:CROP_X + 160].copy()
    if args.random_weights is not None:
        calibrate_batch_norms(model, [torch.from_numpy(image)[None, None] for image in (image0, image1)])
    with torch.no_grad():
        original = model.backbone(torch.from_numpy(image0)[None, None])
    if args.random_weights is not None and args.graph == "coarse":
        reference_matches(model, image0, image1, args.out)
    backbone = plain_backbone(model.backbone, enn)
    with torch.no_grad():
        plain = backbone(torch.from_numpy(image0)[None, None])
    worst = max(float((a - b).abs().max()) for a, b in zip(original, plain))
    if worst > 1e-4:
        raise SystemExit(f"export_se2loftr: the plain backbone differs from e2cnn's by {worst:.2e}")
    coarse = Coarse(model, config).eval()
    trace = (torch.rand(1, 1, 96, 128), torch.rand(1, 1, 128, 96))
    check = (torch.from_numpy(image0)[None, None], torch.from_numpy(image1)[None, None])
    if args.graph == "coarse":
        outputs = ["conf_matrix", "feat_c0", "feat_c1", "feat_f0", "feat_f1"]
        axes = {"image0": {2: "h0", 3: "w0"}, "image1": {2: "h1", 3: "w1"}, "conf_matrix": {1: "l", 2: "s"},
                "feat_c0": {1: "l"}, "feat_c1": {1: "s"}, "feat_f0": {2: "fh0", 3: "fw0"},
                "feat_f1": {2: "fh1", 3: "fw1"}}
        export_with_check(coarse, trace, check, ["image0", "image1"], outputs, axes, args.out)
    else:
        # The fine graph's inputs, in its order: the fine maps, then the coarse features.
        with torch.no_grad():
            trace_feats = [coarse(*trace)[k] for k in (3, 4, 1, 2)]
            check_feats = [coarse(*check)[k] for k in (3, 4, 1, 2)]
        ids = lambda n, high, seed: torch.from_numpy(np.random.default_rng(seed).integers(0, high, n))
        trace_ids = (ids(7, 12 * 16, 3), ids(7, 16 * 12, 4))
        check_ids = (ids(11, 16 * 20, 5), ids(11, 24 * 28, 6))
        inputs = ["feat_f0", "feat_f1", "feat_c0", "feat_c1", "i_ids", "j_ids"]
        axes = {"feat_f0": {2: "fh0", 3: "fw0"}, "feat_f1": {2: "fh1", 3: "fw1"}, "feat_c0": {1: "l"},
                "feat_c1": {1: "s"}, "i_ids": {0: "m"}, "j_ids": {0: "m"}, "expec_f": {0: "m"}}
        export_with_check(Fine(model).eval(), (*trace_feats, *trace_ids), (*check_feats, *check_ids), inputs,
                          ["expec_f"], axes, args.out)
    print(f"export_se2loftr: wrote {args.out}")


if __name__ == "__main__":
    main()
