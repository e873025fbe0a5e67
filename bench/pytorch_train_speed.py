#!/usr/bin/python3
"""Training speed of the same network in PyTorch (Python) and in Kestrel's libtorch trainer,
measured alternately in one session so that both see the same machine load.

The network is Kestrel's (trainer/model/googlenet_spec.cc, posenet.cc), written again here in
PyTorch: GoogLeNet in torchvision's layout (conv-BN(eps 1e-3)-ReLU, the "5x5" branches 3x3,
ceil-mode pools) with every channel count scaled by the width multiplier and rounded to a
multiple of 4; at width 1 it is torchvision's googlenet backbone (checked: same parameter
count). Heads: PoseNet's (FC 2048 -> ReLU -> dropout 0.5 -> xyz 3 / quaternion 4) or the LSTM
head (two LSTM cells of 64, position and orientation, dropout 0.5 on their outputs). Frames are
int8 NHWC in memory, dequantized and permuted as Kestrel's forward does; the learnable L1 loss
on the normalised quaternion over every step; Adam (1e-4, 0.9, 0.999, 1e-8).

Configurations (--configs):
  small  width 0.25, 96 x 96, LSTM head, 4 windows of 20 frames (the `cpu` preset's step)
  full   width 1, 224 x 224, FC head, batch 8 (the paper's network)

  /usr/bin/python3 bench/pytorch_train_speed.py --cpp build/bin/train_speed [--rounds 3]
      [--configs small full] [--threads 1 2] [--steps 10] [--warmup 2]
      [--variants channels-last bf16] [--json]

Each round runs, for every configuration and thread count, PyTorch and then the C++ program
(bench/trainer/train_speed.cc) with the same settings; --variants adds PyTorch runs with
channels-last tensors and/or bf16 autocast (this CPU's AVX512-BF16). The summary gives the
median images/s of each and the C++ trainer's ratio to PyTorch.
"""
import argparse
import contextlib
import json
import statistics
import subprocess
import time

import torch
import torchvision
from torch import nn

CONFIGS = {
    "small": {"width": 0.25, "size": 96, "head": "lstm", "length": 20, "batch": 4},
    "full": {"width": 1.0, "size": 224, "head": "fc", "length": 1, "batch": 8},
}


def scaled(channels, width):
    return max(4, int(round(channels * width / 4.0)) * 4)


class ConvBnRelu(nn.Sequential):
    def __init__(self, cin, cout, kernel, stride=1, padding=0):
        super().__init__(nn.Conv2d(cin, cout, kernel, stride, padding, bias=False),
                         nn.BatchNorm2d(cout, eps=1e-3), nn.ReLU(inplace=True))


class Inception(nn.Module):
    def __init__(self, cin, b1, b2r, b2, b3r, b3, b4):
        super().__init__()
        self.branch1 = ConvBnRelu(cin, b1, 1)
        self.branch2 = nn.Sequential(ConvBnRelu(cin, b2r, 1), ConvBnRelu(b2r, b2, 3, padding=1))
        self.branch3 = nn.Sequential(ConvBnRelu(cin, b3r, 1), ConvBnRelu(b3r, b3, 3, padding=1))
        self.branch4 = nn.Sequential(nn.MaxPool2d(3, 1, 1, ceil_mode=True), ConvBnRelu(cin, b4, 1))
        self.channels = b1 + b2 + b3 + b4

    def forward(self, x):
        return torch.cat([self.branch1(x), self.branch2(x), self.branch3(x), self.branch4(x)], 1)


class GoogLeNet(nn.Module):
    """googlenet_spec.cc's stages."""

    def __init__(self, width):
        super().__init__()
        c = lambda n: scaled(n, width)
        layers = [ConvBnRelu(3, c(64), 7, 2, 3), nn.MaxPool2d(3, 2, ceil_mode=True), ConvBnRelu(c(64), c(64), 1),
                  ConvBnRelu(c(64), c(192), 3, padding=1), nn.MaxPool2d(3, 2, ceil_mode=True)]
        cin = c(192)
        blocks = [(64, 96, 128, 16, 32, 32), (128, 128, 192, 32, 96, 64), "pool3",
                  (192, 96, 208, 16, 48, 64), (160, 112, 224, 24, 64, 64), (128, 128, 256, 24, 64, 64),
                  (112, 144, 288, 32, 64, 64), (256, 160, 320, 32, 128, 128), "pool4",
                  (256, 160, 320, 32, 128, 128), (384, 192, 384, 48, 128, 128)]
        for block in blocks:
            if block == "pool3":
                layers.append(nn.MaxPool2d(3, 2, ceil_mode=True))
            elif block == "pool4":
                layers.append(nn.MaxPool2d(2, 2, ceil_mode=True))
            else:
                inception = Inception(cin, *(c(n) for n in block))
                cin = inception.channels
                layers.append(inception)
        self.layers = nn.Sequential(*layers)
        self.features = cin

    def forward(self, x):
        return self.layers(x).mean((2, 3))


def check_against_torchvision():
    ours = sum(p.numel() for p in GoogLeNet(1.0).parameters())
    reference = torchvision.models.googlenet(weights=None, aux_logits=False, init_weights=False)
    theirs = sum(p.numel() for name, p in reference.named_parameters() if not name.startswith("fc."))
    if ours != theirs:
        raise SystemExit("GoogLeNet(1.0) has %d parameters, torchvision's backbone %d" % (ours, theirs))


class PoseNet(nn.Module):
    def __init__(self, config, scale, zero_point):
        super().__init__()
        self.scale, self.zero_point, self.head = scale, zero_point, config["head"]
        self.backbone = GoogLeNet(config["width"])
        self.dropout = nn.Dropout(0.5)
        features = self.backbone.features
        if self.head == "fc":
            self.fc = nn.Linear(features, 2048)
            self.fc_position, self.fc_orientation = nn.Linear(2048, 3), nn.Linear(2048, 4)
        else:
            self.position_cell, self.orientation_cell = nn.LSTMCell(features, 64), nn.LSTMCell(features, 64)
            self.fc_position, self.fc_orientation = nn.Linear(64, 3), nn.Linear(64, 4)

    def forward(self, frames, memory_format):  # int8 [B, L, H, W, C]
        batch, length = frames.shape[:2]
        x = ((frames.flatten(0, 1).float() - self.zero_point) * self.scale).permute(0, 3, 1, 2)
        features = self.backbone(x.contiguous(memory_format=memory_format)).view(batch, length, -1)
        if self.head == "fc":
            x = self.dropout(torch.relu(self.fc(features)))
            return self.fc_position(x), self.fc_orientation(x)
        positions, orientations, p_state, q_state = [], [], None, None
        for step in range(length):
            p_state = self.position_cell(features[:, step], p_state)
            q_state = self.orientation_cell(features[:, step], q_state)
            positions.append(self.fc_position(self.dropout(p_state[0])))
            orientations.append(self.fc_orientation(self.dropout(q_state[0])))
        return torch.stack(positions, 1), torch.stack(orientations, 1)


def measure_pytorch(config, threads, args, variant):
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    memory_format = torch.channels_last if variant == "channels-last" else torch.contiguous_format
    model = PoseNet(config, 0.0186584, -14).to(memory_format=memory_format).train()
    sx = nn.Parameter(torch.tensor(0.0))
    sq = nn.Parameter(torch.tensor(-3.0))
    adam = torch.optim.Adam(list(model.parameters()) + [sx, sq], lr=1e-4, betas=(0.9, 0.999), eps=1e-8)
    shape = (config["batch"], config["length"])
    frames = torch.randint(-128, 128, shape + (config["size"], config["size"], 3), dtype=torch.int8)
    positions = torch.randn(shape + (3,))
    orientations = nn.functional.normalize(torch.randn(shape + (4,)), dim=-1)

    def step():
        autocast = torch.autocast("cpu", dtype=torch.bfloat16) if variant == "bf16" else contextlib.nullcontext()
        with autocast:
            p, q = model(frames, memory_format)
        p, q = p.float(), nn.functional.normalize(q.float(), dim=-1)
        lx = (p - positions).abs().sum(-1).mean()
        lq = (q - orientations).abs().sum(-1).mean()
        loss = lx * torch.exp(-sx) + sx + lq * torch.exp(-sq) + sq
        adam.zero_grad()
        loss.backward()
        adam.step()

    for _ in range(args.warmup):
        step()
    cpu_start, start = time.process_time(), time.perf_counter()
    for _ in range(args.steps):
        step()
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    images = args.steps * config["batch"] * config["length"]
    engine = "PyTorch" + ("" if variant is None else " " + variant)
    return {"engine": engine, "seconds_per_step": seconds / args.steps, "cpu_seconds_per_step": cpu / args.steps,
            "images_per_second": images / seconds}


def measure_cpp(config, threads, args):
    command = [args.cpp, "--batch", str(config["batch"]), "--size", str(config["size"]), "--width",
               str(config["width"]), "--head", config["head"], "--sequence-length", str(config["length"]),
               "--threads", str(threads), "--steps", str(args.steps), "--warmup", str(args.warmup), "--json"]
    run = subprocess.run(command, capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit("%s failed (exit %d): %s" % (" ".join(command), run.returncode, run.stderr.strip()))
    return json.loads(run.stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cpp", required=True, help="the train_speed program (build/bin/train_speed)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--configs", nargs="+", choices=sorted(CONFIGS), default=["small", "full"])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--variants", nargs="*", choices=["channels-last", "bf16"], default=[],
                        help="also time PyTorch with channels-last tensors and/or bf16 autocast")
    parser.add_argument("--json", action="store_true", help="print every measurement as JSON")
    args = parser.parse_args()
    check_against_torchvision()

    # Each: (config, threads) -> one measurement.
    measures = [lambda c, t, v=v: measure_pytorch(c, t, args, v) for v in [None] + args.variants]
    measures.append(lambda c, t: measure_cpp(c, t, args))
    results = {}
    for round_index in range(args.rounds):
        for name in args.configs:
            for threads in args.threads:
                for measure in measures:
                    m = measure(CONFIGS[name], threads)
                    results.setdefault((name, threads), {}).setdefault(m["engine"], []).append(m)
                    if not args.json:
                        print("round %d  %-5s %d thread(s)  %-21s %.3f s/step  %.3f CPU s/step  %7.1f images/s" % (
                            round_index + 1, name, threads, m["engine"], m["seconds_per_step"],
                            m["cpu_seconds_per_step"], m["images_per_second"]), flush=True)

    summary = []
    for (name, threads), engines in results.items():
        medians = {e: statistics.median(m["images_per_second"] for m in ms) for e, ms in engines.items()}
        summary.append({"config": name, "threads": threads, "median_images_per_second": medians,
                        "cpp_over_pytorch": medians["libtorch C++"] / medians["PyTorch"]})
    if args.json:
        print(json.dumps({"settings": vars(args), "configs": CONFIGS, "torch": torch.__version__, "summary": summary,
                          "measurements": [{"config": k[0], "threads": k[1], "engines": v}
                                           for k, v in results.items()]}, indent=1))
        return
    print("\nmedian images/s over %d rounds (torch %s, %d steps after %d warm-up):" % (
        args.rounds, torch.__version__, args.steps, args.warmup))
    for row in summary:
        engines = ", ".join("%s %.1f" % kv for kv in row["median_images_per_second"].items())
        print("  %-5s %d thread(s): %s; C++ / PyTorch %.2f" % (row["config"], row["threads"], engines,
                                                             row["cpp_over_pytorch"]))


if __name__ == "__main__":
    main()
