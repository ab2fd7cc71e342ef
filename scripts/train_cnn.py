#!/usr/bin/env python3
"""Trains robotd's object-recognition CNN (iOA section 2.1) on crops robotd rendered.

    robotd dataset --out data/cnn --scenes 6000 --seed 1
    python3 scripts/train_cnn.py --data data/cnn --out models/object-cnn.onnx --seed 1

Reads inputs.npy (N x 5 x 32 x 32 float32: R, G, B, relative depth, mask), labels.npy (N int64)
and classes.json from --data; holds out --val of the crops to report accuracy while training;
writes the network as ONNX at opset 13 (the opsets OpenCV 4.6's DNN module reads), with a
softmax on its output, and a sidecar <out>.json with the class names in output order, the
seed and the validation accuracy. Needs PyTorch, NumPy and onnx (pip install torch onnx).
Reproducible from --seed on the CPU (deterministic algorithms, one thread).
"""

import argparse
import json
import os
import random
import sys

import numpy as np
import torch
from torch import nn


class ObjectNet(nn.Module):
    """Three 3x3 conv blocks (16, 32, 64 channels) with max pooling, then two dense layers."""

    def __init__(self, classes: int):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(5, 16, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),   # 16 x 16
            nn.Conv2d(16, 32, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),  # 8 x 8
            nn.Conv2d(32, 64, 3, padding=1), nn.ReLU(), nn.MaxPool2d(2),  # 4 x 4
        )
        self.head = nn.Sequential(
            nn.Flatten(), nn.Linear(64 * 4 * 4, 128), nn.ReLU(), nn.Dropout(0.3),
            nn.Linear(128, classes),
        )

    def forward(self, x):
        return self.head(self.features(x))


class WithSoftmax(nn.Module):
    """The exported network: class probabilities."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, x):
        return torch.softmax(self.net(x), dim=1)


def augment(x: torch.Tensor, g: torch.Generator) -> torch.Tensor:
    """Training-time variation beyond what the renderer gives: horizontal flips, brightness
    gain, and a random erased square (partial occlusion)."""
    n = x.shape[0]
    flip = torch.rand(n, generator=g) < 0.5
    x = torch.where(flip[:, None, None, None], x.flip(3), x)
    gain = 1.0 + 0.2 * (torch.rand(n, 1, 1, 1, generator=g) - 0.5)
    rgb = (x[:, :3] + 0.5) * gain - 0.5
    x = torch.cat([rgb * x[:, 4:5], x[:, 3:]], dim=1)
    erase = torch.rand(n, generator=g) < 0.3
    for i in torch.nonzero(erase).flatten().tolist():
        s = int(torch.randint(6, 14, (1,), generator=g))
        u = int(torch.randint(0, 32 - s, (1,), generator=g))
        v = int(torch.randint(0, 32 - s, (1,), generator=g))
        x[i, :, v:v + s, u:u + s] = 0.0
    return x


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="directory written by `robotd dataset`")
    ap.add_argument("--out", required=True, help="ONNX file to write (sidecar: same name, .json)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--val", type=float, default=0.1, help="share of crops held out")
    a = ap.parse_args()

    random.seed(a.seed)
    np.random.seed(a.seed)
    torch.manual_seed(a.seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(1)

    try:
        x = np.load(os.path.join(a.data, "inputs.npy"))
        y = np.load(os.path.join(a.data, "labels.npy"))
        with open(os.path.join(a.data, "classes.json")) as f:
            classes = json.load(f)["classes"]
    except (OSError, ValueError, KeyError) as e:
        print(f"error: cannot read the dataset in {a.data}: {e}", file=sys.stderr)
        return 2
    if x.ndim != 4 or x.shape[1:] != (5, 32, 32) or len(x) != len(y) or len(x) == 0:
        print(f"error: {a.data} holds inputs of shape {x.shape} and {len(y)} labels; "
              "expected N x 5 x 32 x 32 and N", file=sys.stderr)
        return 2

    perm = np.random.permutation(len(x))
    n_val = int(len(x) * a.val)
    val, tr = perm[:n_val], perm[n_val:]
    xt, yt = torch.from_numpy(x[tr]), torch.from_numpy(y[tr])
    xv, yv = torch.from_numpy(x[val]), torch.from_numpy(y[val])

    net = ObjectNet(len(classes))
    opt = torch.optim.Adam(net.parameters(), lr=a.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=a.epochs)
    loss_fn = nn.CrossEntropyLoss()
    g = torch.Generator().manual_seed(a.seed)
    acc = 0.0
    for epoch in range(a.epochs):
        net.train()
        order = torch.randperm(len(xt), generator=g)
        total = 0.0
        for b in range(0, len(order), a.batch):
            idx = order[b:b + a.batch]
            xb = augment(xt[idx].clone(), g)
            opt.zero_grad()
            loss = loss_fn(net(xb), yt[idx])
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        sched.step()
        net.eval()
        with torch.no_grad():
            acc = float((net(xv).argmax(1) == yv).float().mean()) if n_val else float("nan")
        print(f"epoch {epoch + 1}/{a.epochs}: loss {total / len(xt):.4f}, "
              f"validation accuracy {acc:.4f}", file=sys.stderr)

    model = WithSoftmax(net).eval()
    dummy = torch.zeros(1, 5, 32, 32)
    tmp = a.out + ".tmp"
    torch.onnx.export(model, dummy, tmp, opset_version=13, input_names=["crops"],
                      output_names=["probabilities"], dynamic_axes={"crops": {0: "n"},
                                                                     "probabilities": {0: "n"}},
                      dynamo=False)
    os.replace(tmp, a.out)
    info = {"classes": classes, "seed": a.seed, "epochs": a.epochs,
            "train_crops": int(len(tr)), "validation_accuracy": round(acc, 4),
            "dataset": os.path.basename(os.path.normpath(a.data)), "torch": torch.__version__}
    side = os.path.splitext(a.out)[0] + ".json"
    with open(side + ".tmp", "w") as f:
        json.dump(info, f, indent=2)
        f.write("\n")
    os.replace(side + ".tmp", side)
    print(f"wrote {a.out} ({os.path.getsize(a.out)} bytes) and {side}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
