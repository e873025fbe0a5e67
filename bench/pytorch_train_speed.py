#!/usr/bin/python3
"""Training speed of the same network in PyTorch (Python) and in Kestrel's libtorch trainer,
measured alternately in one session so that both see the same machine load.

The network: torchvision's googlenet backbone (aux_logits=False, transform_input=False, its
dropout before the classifier removed, as Kestrel's backbone has none) with PoseNet's head
(FC 2048 -> ReLU -> dropout 0.5 -> xyz 3 / quaternion 4), fed int8 NHWC frames that it
dequantizes and permutes as Kestrel's forward does; the learnable L1 loss on the normalised
quaternion; Adam (1e-4, 0.9, 0.999, 1e-8). Frames are random and already in memory.

  /usr/bin/python3 bench/pytorch_train_speed.py --cpp build/bin/train_speed [--rounds 3]
      [--batch 8] [--size 224] [--threads 2] [--steps 10] [--warmup 2]

Each round runs PyTorch, then the C++ program (bench/trainer/train_speed.cc) with the same
settings; the summary gives the median images/s of each.
"""
import argparse
import json
import statistics
import subprocess
import time

import torch
import torchvision
from torch import nn


class PoseNet(nn.Module):
    def __init__(self, scale, zero_point):
        super().__init__()
        self.scale, self.zero_point = scale, zero_point
        self.backbone = torchvision.models.googlenet(weights=None, aux_logits=False, init_weights=True,
                                                     transform_input=False)
        self.backbone.dropout = nn.Identity()
        self.backbone.fc = nn.Identity()
        self.fc = nn.Linear(1024, 2048)
        self.dropout = nn.Dropout(0.5)
        self.fc_position = nn.Linear(2048, 3)
        self.fc_orientation = nn.Linear(2048, 4)

    def forward(self, frames):  # int8 [B, H, W, C]
        x = ((frames.float() - self.zero_point) * self.scale).permute(0, 3, 1, 2).contiguous()
        x = self.dropout(torch.relu(self.fc(self.backbone(x))))
        return self.fc_position(x), self.fc_orientation(x)


def measure_pytorch(args):
    torch.manual_seed(1)
    model = PoseNet(0.0186584, -14).train()
    sx = nn.Parameter(torch.tensor(0.0))
    sq = nn.Parameter(torch.tensor(-3.0))
    adam = torch.optim.Adam(list(model.parameters()) + [sx, sq], lr=1e-4, betas=(0.9, 0.999), eps=1e-8)
    frames = torch.randint(-128, 128, (args.batch, args.size, args.size, 3), dtype=torch.int8)
    positions = torch.randn(args.batch, 3)
    orientations = nn.functional.normalize(torch.randn(args.batch, 4), dim=-1)

    def step():
        p, q = model(frames)
        q = nn.functional.normalize(q, dim=-1)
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
    return {"engine": "PyTorch (Python)", "seconds_per_step": seconds / args.steps,
            "cpu_seconds_per_step": cpu / args.steps, "images_per_second": args.steps * args.batch / seconds}


def measure_cpp(args):
    command = [args.cpp, "--batch", str(args.batch), "--size", str(args.size), "--threads", str(args.threads),
               "--steps", str(args.steps), "--warmup", str(args.warmup), "--json"]
    return json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cpp", required=True, help="the train_speed program (build/bin/train_speed)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--size", type=int, default=224)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="print every measurement as JSON")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    results = {"PyTorch (Python)": [], "libtorch C++": []}
    for round_index in range(args.rounds):
        for measure in (measure_pytorch, measure_cpp):
            m = measure(args)
            results[m["engine"]].append(m)
            if not args.json:
                print("round %d  %-17s %.3f s/step  %.3f CPU s/step  %.2f images/s" % (
                    round_index + 1, m["engine"], m["seconds_per_step"], m["cpu_seconds_per_step"],
                    m["images_per_second"]), flush=True)
    summary = {engine: statistics.median(m["images_per_second"] for m in ms) for engine, ms in results.items()}
    if args.json:
        print(json.dumps({"settings": vars(args), "measurements": results, "median_images_per_second": summary}, indent=1))
    else:
        print("median images/s (batch %d, %dx%d, %d threads, torch %s): %s" % (
            args.batch, args.size, args.size, args.threads, torch.__version__,
            ", ".join("%s %.2f" % kv for kv in summary.items())))


if __name__ == "__main__":
    main()
