"""The student BC update of `s2v bench visual` written in PyTorch, for it to compare against.

Same encoders as crates/learn/src/nets/encoders.rs (layer for layer), the same 256x256 ReLU head with
a tanh output scaled to the action bounds (crates/learn/src/nets/visual.rs), the same loss (mean
squared error to a zero target) and torch.optim.Adam with s2v's defaults (lr 3e-4). The input is
the image s2v rendered, read from --input (raw little-endian f32, one [C, H, W] sample, already
scaled to [0, 1]) and repeated over the batch as s2v does.

Two modes: with --serve it builds the model once and then, for each line "N" read on stdin, times
N updates and prints one JSON line, so that s2v can alternate its own runs with these without
paying Python's start-up each time; without it, it prints --repeats such lines and exits.
One untimed update warms up first (and before each served run, as s2v does).

With --channels-last the model and the input are in torch.channels_last (NHWC), the layout s2v's
encoders use on the CPU; without it PyTorch's default (NCHW).

Needs only torch (the Python of .deps/pyvenv-py, from tools/setup.sh).
"""

import argparse
import json
import sys
import time

import torch
import torch.nn as nn


def ceil_half(n):
    return -(-n // 2)


def conv(c_in, c_out, k, stride, pad):
    return [nn.Conv2d(c_in, c_out, k, stride, pad), nn.ReLU()]


def encoder(kind, c, h, w):
    layers = []
    if kind in ("maniskill_rgbd64", "adroit128", "maniskill_panoramic"):
        pools = {"maniskill_rgbd64": 5, "adroit128": 5, "maniskill_panoramic": 4}[kind]
        prev = c
        for i, width in enumerate([16, 16, 32, 64, 128]):
            layers += conv(prev, width, 3, 1, 1)
            if i < pools:
                layers.append(nn.MaxPool2d(2, 2))
            prev = width
        layers += conv(128, 128, 1, 1, 0)
        fh, fw = h, w
        for _ in range(pools):
            fh, fw = fh // 2, fw // 2
        flat = 128 * fh * fw
        tail = [nn.Flatten(), nn.Linear(flat, 256), nn.ReLU()]
    elif kind == "dmc84":
        layers += conv(c, 32, 3, 2, 0)
        for _ in range(3):
            layers += conv(32, 32, 3, 1, 0)
        tail = [nn.Flatten(), nn.Linear(32 * 35 * 35, 256), nn.LayerNorm(256)]
    elif kind == "aac_maniskill":
        prev = c
        for width in [16, 16, 32, 64, 128]:
            layers += conv(prev, width, 3, 2, 1)
            prev = width
        tail = [nn.AdaptiveMaxPool2d(1), nn.Flatten(), nn.Linear(128, 256), nn.ReLU()]
    elif kind == "tiny":
        layers += conv(c, 16, 3, 2, 1)
        layers += conv(16, 32, 3, 2, 1)
        flat = 32 * ceil_half(ceil_half(h)) * ceil_half(ceil_half(w))
        tail = [nn.Flatten(), nn.Linear(flat, 64), nn.ReLU()]
    else:
        raise SystemExit(f"unknown encoder {kind!r}")
    return nn.Sequential(*layers, *tail)


class Policy(nn.Module):
    def __init__(self, kind, c, h, w, action_dim):
        super().__init__()
        self.encoder = encoder(kind, c, h, w)
        out = 64 if kind == "tiny" else 256
        self.head = nn.Sequential(
            nn.Linear(out, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, action_dim)
        )
        # s2v's bench uses [-1, 1] bounds or the task's; the scale is a cost either way.
        self.register_buffer("scale", torch.ones(action_dim))
        self.register_buffer("offset", torch.zeros(action_dim))

    def forward(self, x):
        return torch.tanh(self.head(self.encoder(x))) * self.scale + self.offset


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--encoder", required=True)
    p.add_argument("--input-shape", required=True, help="C,H,W")
    p.add_argument("--input", help="raw f32 [C, H, W] sample; default: uniform [0, 1) noise")
    p.add_argument("--batch", type=int, required=True)
    p.add_argument("--action-dim", type=int, required=True)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--serve", action="store_true")
    p.add_argument("--channels-last", action="store_true", help="NHWC model and input")
    a = p.parse_args()
    if a.threads > 0:
        torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    c, h, w = (int(v) for v in a.input_shape.split(","))
    if a.input:
        with open(a.input, "rb") as f:
            raw = bytearray(f.read())
        if len(raw) != 4 * c * h * w:
            raise SystemExit(f"{a.input}: {len(raw)} bytes, expected {4 * c * h * w} for {c}x{h}x{w} f32")
        sample = torch.frombuffer(raw, dtype=torch.float32).reshape(1, c, h, w)
    else:
        sample = torch.rand(1, c, h, w)
    x = sample.repeat(a.batch, 1, 1, 1)
    target = torch.zeros(a.batch, a.action_dim)
    policy = Policy(a.encoder, c, h, w, a.action_dim)
    if a.channels_last:
        policy = policy.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    opt = torch.optim.Adam(policy.parameters(), lr=3e-4)

    def update():
        loss = (policy(x) - target).square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    def timed(n):
        update()
        start = time.perf_counter()
        for _ in range(n):
            update()
        rate = n / (time.perf_counter() - start)
        print(json.dumps({"torch": torch.__version__, "threads": torch.get_num_threads(), "updates_per_s": rate}),
              flush=True)

    if a.serve:
        print(json.dumps({"ready": True, "torch": torch.__version__, "channels_last": a.channels_last}), flush=True)
        for line in sys.stdin:
            if line.strip():
                timed(int(line))
    else:
        for _ in range(a.repeats):
            timed(a.updates)


if __name__ == "__main__":
    main()
