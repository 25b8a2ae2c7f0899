#!/usr/bin/env python3
"""Exports SuperGlue (Sarlin, DeTone, Malisiewicz and Rabinovich, CVPR 2020) to the ONNX
contract that Folio's ``superglue`` runner reads, and saves a sample for ``check_export.py``.

No registry holds SuperGlue's weights. With the official checkpoint (Magic Leap's
``superglue_indoor.pth`` or ``superglue_outdoor.pth``, from the SuperGlue repository, under its
licence) this writes the model a user can put in the model store as ``superglue.onnx``.
Without one, ``--random-weights SEED`` builds the same architecture with seeded random weights:
the set-up does that to test the runner (shapes, normalisation, dustbins), never to match
anything.

    export_superglue.py (--checkpoint superglue_outdoor.pth | --random-weights SEED) OUT.onnx

The architecture is the published one for SuperPoint's 256-value descriptors, built here: a
keypoint encoder (an MLP of 1-D convolutions 3 → 32 → 64 → 128 → 256 → 256 with batch norm and
ReLU between, over x, y and the detection score), an attentional graph network of 18 layers
alternating self- and cross-attention (4 heads; each layer's message passes an MLP 512 → 512 →
256 and is added to the descriptors), a final 1×1 projection, descriptor similarities divided
by 16, and 100 Sinkhorn iterations of optimal transport with a learned dustbin score, in log
space. Parameter names follow the official checkpoint (``kenc``, ``gnn``, ``final_proj``,
``bin_score``).

The graph takes ``keypoints0`` [1, M, 2] and ``keypoints1`` [1, N, 2], pixel positions already
normalised as SuperGlue does ((p − size / 2) / (0.7 · max(width, height))), ``scores0`` [1, M]
and ``scores1`` [1, N] (detection scores) and ``descriptors0`` [1, M, 256], ``descriptors1``
[1, N, 256] (unit length). It gives ``log_assignment`` [1, M + 1, N + 1], the log of the
optimal transport plan (the last row and column are "unmatched"), dynamic in M and N.
"""

import copy

import torch
from onnx_export import export_with_check, model_from_command_line
from torch import nn

DIM = 256
KEYPOINT_ENCODER = [32, 64, 128, 256]
LAYERS = ["self", "cross"] * 9
HEADS = 4
SINKHORN_ITERATIONS = 100


def mlp(channels):
    layers = []
    for i in range(1, len(channels)):
        layers.append(nn.Conv1d(channels[i - 1], channels[i], kernel_size=1, bias=True))
        if i < len(channels) - 1:
            layers.append(nn.BatchNorm1d(channels[i]))
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class KeypointEncoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.encoder = mlp([3, *KEYPOINT_ENCODER, DIM])
        nn.init.constant_(self.encoder[-1].bias, 0.0)

    def forward(self, keypoints, scores):
        return self.encoder(torch.cat([keypoints.transpose(1, 2), scores.unsqueeze(1)], dim=1))


class MultiHeadedAttention(nn.Module):
    def __init__(self):
        super().__init__()
        self.dim = DIM // HEADS
        self.merge = nn.Conv1d(DIM, DIM, kernel_size=1)
        self.proj = nn.ModuleList([copy.deepcopy(self.merge) for _ in range(3)])

    def forward(self, query, key, value):
        query, key, value = [layer(x).reshape(1, self.dim, HEADS, -1)
                             for layer, x in zip(self.proj, (query, key, value))]
        scores = torch.einsum("bdhn,bdhm->bhnm", query, key) / self.dim ** 0.5
        message = torch.einsum("bhnm,bdhm->bdhn", torch.softmax(scores, dim=-1), value)
        return self.merge(message.reshape(1, self.dim * HEADS, -1))


class AttentionalPropagation(nn.Module):
    def __init__(self):
        super().__init__()
        self.attn = MultiHeadedAttention()
        self.mlp = mlp([DIM * 2, DIM * 2, DIM])
        nn.init.constant_(self.mlp[-1].bias, 0.0)

    def forward(self, x, source):
        return self.mlp(torch.cat([x, self.attn(x, source, source)], dim=1))


class AttentionalGNN(nn.Module):
    def __init__(self):
        super().__init__()
        self.layers = nn.ModuleList([AttentionalPropagation() for _ in LAYERS])
        self.names = LAYERS

    def forward(self, desc0, desc1):
        for layer, name in zip(self.layers, self.names):
            src0, src1 = (desc1, desc0) if name == "cross" else (desc0, desc1)
            desc0, desc1 = desc0 + layer(desc0, src0), desc1 + layer(desc1, src1)
        return desc0, desc1


def log_optimal_transport(scores, alpha):
    """Sinkhorn in log space with a dustbin row and column of score `alpha`; the sizes come from
    the tensor's shape so that the graph stays dynamic in M and N."""
    ones_m = torch.ones_like(scores[0, :, 0])
    ones_n = torch.ones_like(scores[0, 0, :])
    m, n = ones_m.sum(), ones_n.sum()
    bins0 = alpha * torch.ones_like(scores[:, :, :1])
    bins1 = alpha * torch.ones_like(scores[:, :1, :])
    corner = alpha.reshape(1, 1, 1)
    couplings = torch.cat([torch.cat([scores, bins0], -1), torch.cat([bins1, corner], -1)], 1)
    norm = -(m + n).log()
    log_mu = torch.cat([norm * ones_m, (n.log() + norm).reshape(1)])[None]
    log_nu = torch.cat([norm * ones_n, (m.log() + norm).reshape(1)])[None]
    u, v = torch.zeros_like(log_mu), torch.zeros_like(log_nu)
    for _ in range(SINKHORN_ITERATIONS):
        u = log_mu - torch.logsumexp(couplings + v.unsqueeze(1), dim=2)
        v = log_nu - torch.logsumexp(couplings + u.unsqueeze(2), dim=1)
    return couplings + u.unsqueeze(2) + v.unsqueeze(1) - norm


class SuperGlue(nn.Module):
    def __init__(self):
        super().__init__()
        self.kenc = KeypointEncoder()
        self.gnn = AttentionalGNN()
        self.final_proj = nn.Conv1d(DIM, DIM, kernel_size=1, bias=True)
        self.register_parameter("bin_score", nn.Parameter(torch.tensor(1.0)))

    def forward(self, keypoints0, keypoints1, scores0, scores1, descriptors0, descriptors1):
        desc0 = descriptors0.transpose(1, 2) + self.kenc(keypoints0, scores0)
        desc1 = descriptors1.transpose(1, 2) + self.kenc(keypoints1, scores1)
        desc0, desc1 = self.gnn(desc0, desc1)
        mdesc0, mdesc1 = self.final_proj(desc0), self.final_proj(desc1)
        scores = torch.einsum("bdn,bdm->bnm", mdesc0, mdesc1) / DIM ** 0.5
        return log_optimal_transport(scores, self.bin_score)


def sample_inputs(m, n, seed):
    generator = torch.Generator().manual_seed(seed)
    keypoints = [torch.rand(1, k, 2, generator=generator) - 0.5 for k in (m, n)]
    scores = [torch.rand(1, k, generator=generator) for k in (m, n)]
    descriptors = [nn.functional.normalize(torch.randn(1, k, DIM, generator=generator), dim=-1) for k in (m, n)]
    return (*keypoints, *scores, *descriptors)


def build(random_weights):
    model = SuperGlue()
    if random_weights:
        # Random batch-norm statistics too, so that the test graph exercises them.
        for module in model.modules():
            if isinstance(module, nn.BatchNorm1d):
                module.running_mean.uniform_(-0.1, 0.1)
                module.running_var.uniform_(0.5, 1.5)
    return model


def main():
    model, out = model_from_command_line(__doc__.splitlines()[0], build, "superglue_outdoor.pth")
    names = ["keypoints0", "keypoints1", "scores0", "scores1", "descriptors0", "descriptors1"]
    axes = {"keypoints0": {1: "m"}, "scores0": {1: "m"}, "descriptors0": {1: "m"},
            "keypoints1": {1: "n"}, "scores1": {1: "n"}, "descriptors1": {1: "n"},
            "log_assignment": {1: "m1", 2: "n1"}}
    export_with_check(model, sample_inputs(200, 300, 0), sample_inputs(97, 143, 1), names, ["log_assignment"],
                      axes, out)
    print(f"export_superglue: wrote {out}")


if __name__ == "__main__":
    main()
