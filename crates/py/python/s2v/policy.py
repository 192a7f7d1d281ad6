"""`load_policy(run_dir)`: an s2v checkpoint as a `torch.nn.Module`, in plain PyTorch.

Why rebuilt here instead of loaded through libtorch: the `s2v` wheel stays free of libtorch;
the checkpoint (safetensors + JSON sidecar, crates/learn/src/core/checkpoint.rs) says everything
needed to rebuild the nets, which mirror crates/learn/src/nets/mod.rs (MLP, tanh-Gaussian head),
nets/encoders.rs (the pixel encoders and their input scaling) and nets/visual.rs (encoder + head).
The module's `forward` is the deterministic action `s2v eval` takes (no gradients), and
`policy.env_kwargs` are the `s2v.make_vec` keywords of the observations it was trained on:
  state SAC teacher   float32 state [N, D] -> tanh(mean) scaled to the action bounds
  DAgger student /    uint8 rgb [N, C, H, W] (+ depth float32 [N, Cd, H, W] metres, as the
  AAC actor           "rgbd" obs modes give it) -> tanh(head) scaled to the bounds
A PPO teacher is refused with what it is (its normalised-state policy is not rebuilt here).
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import numpy as np

DEPTH_CLIP_M = 4.0

_SAFETENSORS_DTYPES = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "I32": np.int32}


def _torch():
    try:
        import torch
    except ImportError as e:  # the package works without torch, except for policies
        raise ImportError(
            "s2v.load_policy needs PyTorch: `pip install torch` (the envs, make/make_vec and "
            "load_runs work without it)"
        ) from e
    return torch


def _sidecar_path(path: Path) -> Path:
    """The sidecar of a run directory, a checkpoints folder, a .json or a .safetensors file."""
    if path.is_dir():
        candidates = [path / "latest.json", path / "checkpoints" / "latest.json"]
    elif path.suffix == ".safetensors":
        candidates = [path.with_suffix(".json")]
    else:
        candidates = [path]
    for c in candidates:
        if c.is_file():
            return c
    raise FileNotFoundError(
        f"no checkpoint at {path} (expected a .json sidecar, a .safetensors file with one "
        "beside it, or a run directory)"
    )


def read_safetensors(path: Path) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """The tensors of a safetensors file as numpy arrays (the format is an 8-byte header
    length, a JSON header, then raw little-endian data), and the names of those of a dtype
    this reader does not convert, with their dtype."""
    data = path.read_bytes()
    if len(data) < 8:
        raise ValueError(f"checkpoint {path} is corrupt: shorter than a safetensors header")
    (n,) = struct.unpack("<Q", data[:8])
    if 8 + n > len(data):
        raise ValueError(
            f"checkpoint {path} is corrupt (truncated?): its header claims {n} bytes, "
            f"the file has {len(data)}"
        )
    try:
        header = json.loads(data[8 : 8 + n])
    except ValueError as e:
        raise ValueError(f"checkpoint {path} is corrupt: header: {e}") from e
    base = 8 + n
    out: dict[str, np.ndarray] = {}
    unreadable: dict[str, str] = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        dtype = _SAFETENSORS_DTYPES.get(info["dtype"])
        if dtype is None:  # not a tensor a policy reads; an error only if one is asked for
            unreadable[name] = info["dtype"]
            continue
        start, end = info["data_offsets"]
        want = int(np.prod(info["shape"], dtype=np.int64)) * np.dtype(dtype).itemsize
        if not (0 <= start <= end and end - start == want and base + end <= len(data)):
            raise ValueError(
                f"checkpoint {path} is corrupt (truncated?): tensor {name!r} of shape "
                f"{tuple(info['shape'])} needs bytes {base + start}..{base + start + want} "
                f"(offsets {start}..{end}), the file has {len(data)} bytes"
            )
        arr = np.frombuffer(data[base + start : base + end], dtype=dtype).reshape(info["shape"])
        out[name] = arr
    return out, unreadable


def _make_modules(torch):
    nn = torch.nn

    class Mlp(nn.Module):
        """crates/learn/src/nets/mod.rs `Mlp`: Linear (+ LayerNorm) + activation, last layer plain."""

        def __init__(self, input_dim: int, output_dim: int, cfg: dict):
            super().__init__()
            acts = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "gelu": nn.GELU}
            if cfg["activation"] not in acts:
                raise ValueError(f"unknown activation {cfg['activation']!r}")
            layers: list[nn.Module] = []
            width = input_dim
            for h in cfg["hidden"]:
                layers.append(nn.Linear(width, h))
                if cfg.get("layer_norm", False):
                    layers.append(nn.LayerNorm(h, eps=1e-5))
                layers.append(acts[cfg["activation"]]())
                width = h
            layers.append(nn.Linear(width, output_dim))
            self.layers = nn.Sequential(*layers)
            self.cfg = cfg

        def forward(self, x):
            return self.layers(x)

        def load(self, prefix: str, tensors: dict, take) -> None:
            i, linear = 0, 0
            mods = list(self.layers)
            while i < len(mods):
                m = mods[i]
                if isinstance(m, nn.Linear):
                    take(m.weight, f"{prefix}.{linear}.weight")
                    take(m.bias, f"{prefix}.{linear}.bias")
                    if i + 1 < len(mods) and isinstance(mods[i + 1], nn.LayerNorm):
                        take(mods[i + 1].weight, f"{prefix}.{linear}.norm.weight")
                        take(mods[i + 1].bias, f"{prefix}.{linear}.norm.bias")
                    linear += 1
                i += 1

    class Encoder(nn.Module):
        """crates/learn/src/nets/encoders.rs `Encoder`: conv (+ReLU) stages, a linear head, then
        LayerNorm (dmc84) or ReLU; DrQ-v2's (drqv2) shifts its input to [-0.5, 0.5] and has no
        linear head (its output is the flattened convs)."""

        def __init__(self, kind: str, c: int, h: int, w: int):
            super().__init__()
            self.kind = kind
            stages: list[nn.Module] = []
            convs: list[nn.Conv2d] = []

            def conv(a, b, k, s, p):
                m = nn.Conv2d(a, b, k, stride=s, padding=p)
                convs.append(m)
                stages.extend([m, nn.ReLU()])

            def expect(eh, ew):
                if (h, w) != (eh, ew):
                    raise ValueError(f"encoder {kind} expects {eh}x{ew} (HxW) images, got {h}x{w}")

            if kind in ("maniskill_rgbd64", "adroit128", "maniskill_panoramic"):
                if kind == "maniskill_rgbd64":
                    expect(64, 64)
                    pools = 5
                elif kind == "adroit128":
                    expect(128, 128)
                    pools = 5
                else:
                    expect(50, 125)
                    pools = 4
                prev = c
                for i, wd in enumerate([16, 16, 32, 64, 128]):
                    conv(prev, wd, 3, 1, 1)
                    if i < pools:
                        stages.append(nn.MaxPool2d(2, 2))
                    prev = wd
                conv(128, 128, 1, 1, 0)
                fh, fw = h, w
                for _ in range(pools):
                    fh, fw = fh // 2, fw // 2
                flat = 128 * fh * fw
            elif kind == "dmc84":
                expect(84, 84)
                conv(c, 32, 3, 2, 0)
                for _ in range(3):
                    conv(32, 32, 3, 1, 0)
                flat = 32 * 35 * 35
            elif kind == "aac_maniskill":
                prev = c
                for wd in [16, 16, 32, 64, 128]:
                    conv(prev, wd, 3, 2, 1)
                    prev = wd
                stages.append(nn.AdaptiveMaxPool2d(1))
                flat = 128
            elif kind == "drqv2":
                if h < 15 or w < 15:
                    raise ValueError(f"encoder drqv2 expects images of at least 15x15 (HxW), got {h}x{w}")
                conv(c, 32, 3, 2, 0)
                for _ in range(3):
                    conv(32, 32, 3, 1, 0)
                flat = 32 * ((h - 3) // 2 + 1 - 6) * ((w - 3) // 2 + 1 - 6)
            elif kind == "tiny":
                conv(c, 16, 3, 2, 1)
                conv(16, 32, 3, 2, 1)
                flat = 32 * math.ceil(math.ceil(h / 2) / 2) * math.ceil(math.ceil(w / 2) / 2)
            else:
                raise ValueError(f"unknown encoder kind {kind!r}")
            self.stages = nn.Sequential(*stages)
            self.convs = convs
            if kind == "drqv2":
                self.out_dim, self.linear = flat, None
            else:
                self.out_dim = 64 if kind == "tiny" else 256
                self.linear = nn.Linear(flat, self.out_dim)
            self.norm = nn.LayerNorm(256, eps=1e-5) if kind == "dmc84" else None

        def forward(self, x):
            if self.linear is None:
                x = x - 0.5
            if x.device.type == "cpu":
                # encoders.rs `channels_last`: the same layout, so the same CPU kernels.
                x = x.contiguous(memory_format=torch.channels_last)
            if self.linear is None:
                return self.stages(x).flatten(1)
            h = self.linear(self.stages(x).flatten(1))
            return self.norm(h) if self.norm is not None else torch.relu(h)

        def load(self, tensors: dict, take) -> None:
            for i, m in enumerate(self.convs):
                take(m.weight, f"encoder.conv{i}.weight")
                take(m.bias, f"encoder.conv{i}.bias")
            if self.linear is not None:
                take(self.linear.weight, "encoder.linear.weight")
                take(self.linear.bias, "encoder.linear.bias")
            if self.norm is not None:
                take(self.norm.weight, "encoder.norm.weight")
                take(self.norm.bias, "encoder.norm.bias")

    class Trunk(nn.Module):
        """visual.rs `Trunk` (DrQ-v2's): linear → LayerNorm → tanh."""

        def __init__(self, inputs: int, features: int):
            super().__init__()
            self.linear = nn.Linear(inputs, features)
            self.norm = nn.LayerNorm(features, eps=1e-5)

        def forward(self, x):
            return torch.tanh(self.norm(self.linear(x)))

        def load(self, take) -> None:
            take(self.linear.weight, "trunk.linear.weight")
            take(self.linear.bias, "trunk.linear.bias")
            take(self.norm.weight, "trunk.norm.weight")
            take(self.norm.bias, "trunk.norm.bias")

    class StateSacPolicy(nn.Module):
        """A state SAC teacher: `forward(state [N, D]) -> action [N, A]` (tanh of the mean)."""

        def __init__(self, sidecar: dict):
            super().__init__()
            net = sidecar["policy"]["network"]
            self.action_dim = sidecar["action_dim"]
            self.actor = Mlp(sidecar["state_dim"], 2 * self.action_dim, net["actor"])
            low, high = np.asarray(sidecar["action_low"]), np.asarray(sidecar["action_high"])
            self.register_buffer("scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
            self.register_buffer("offset", torch.tensor((high + low) / 2.0, dtype=torch.float32))

        def forward(self, state):
            out = self.actor(torch.as_tensor(state, dtype=torch.float32))
            mean = out[..., : self.action_dim]
            return torch.tanh(mean) * self.scale + self.offset

    class VisualPolicyModule(nn.Module):
        """A DAgger student, AAC or DrQ-v2 actor: `forward(rgb, depth=None, state=None) -> action`; rgb
        uint8 [N, C, H, W], depth float32 metres [N, Cd, H, W] (scaled as encoders.rs does);
        state [N, state_dim] for a policy with state input (its first `state_inputs` entries,
        ManiSkill's rgbd-mode state, join the encoder's features as in visual.rs)."""

        def __init__(self, sidecar: dict):
            super().__init__()
            spec = sidecar["policy"]
            pixels, policy = spec["pixels"], spec["policy"]
            cams = max(len(pixels.get("cameras") or []), 1)
            per_frame = 3 * cams + (cams if pixels["depth"] else 0)
            c = per_frame * pixels["frame_stack"]
            self.uses_depth = bool(pixels["depth"])
            self.pixels = pixels
            self.encoder = Encoder(policy["encoder"], c, pixels["height"], pixels["width"])
            self.action_dim = sidecar["action_dim"]
            self.gaussian = bool(spec["gaussian"])
            outputs = 2 * self.action_dim if self.gaussian else self.action_dim
            self.state_inputs = int(spec.get("state_inputs", 0))
            trunk = policy.get("trunk")
            self.trunk = Trunk(self.encoder.out_dim, int(trunk)) if trunk else None
            features = int(trunk) if trunk else self.encoder.out_dim
            self.head = Mlp(features + self.state_inputs, outputs, policy["head"])
            low, high = np.asarray(sidecar["action_low"]), np.asarray(sidecar["action_high"])
            self.register_buffer("scale", torch.tensor((high - low) / 2.0, dtype=torch.float32))
            self.register_buffer("offset", torch.tensor((high + low) / 2.0, dtype=torch.float32))

        def forward(self, rgb, depth=None, state=None):
            if isinstance(rgb, dict):  # an s2v observation dict
                rgb, depth, state = rgb["rgb"], rgb.get("depth"), rgb.get("state")
            x = torch.as_tensor(rgb).to(torch.float32) / 255.0
            if self.uses_depth:
                if depth is None:
                    raise ValueError("this policy was trained on RGBD: pass depth (obs_mode 'rgbd')")
                d = torch.as_tensor(depth, dtype=torch.float32).clamp(0.0, DEPTH_CLIP_M) / DEPTH_CLIP_M
                x = torch.cat([x, d], dim=1)
            features = self.encoder(x)
            if self.trunk is not None:
                features = self.trunk(features)
            if self.state_inputs:
                if state is None:
                    raise ValueError(
                        f"this policy reads the first {self.state_inputs} state entries beside its "
                        "images: pass state (obs_mode 'state+rgbd')"
                    )
                s = torch.as_tensor(state, dtype=torch.float32)[..., : self.state_inputs]
                features = torch.cat([features, s], dim=1)
            out = self.head(features)
            pre = out[..., : self.action_dim] if self.gaussian else out
            return torch.tanh(pre) * self.scale + self.offset

    return StateSacPolicy, VisualPolicyModule


def checkpoint_kinds() -> dict[str, dict[str, str]]:
    """The method table's rows (crates/learn/src/core/record.rs) by the checkpoint kind each
    method writes: `{kind: {name, label, role, checkpoint_kind, checkpoint_holds}}`."""
    from . import _native

    return {row["checkpoint_kind"]: row for row in json.loads(_native.methods_json())}


def _policy_type(sidecar: dict, path: Path) -> str:
    """How the acting policy is rebuilt (`PolicySpec`'s tag): state_sac, state_ppo or visual."""
    policy = sidecar.get("policy")
    if not isinstance(policy, dict) or not isinstance(policy.get("type"), str):
        raise ValueError(f"checkpoint {path}: its sidecar has no policy type")
    return policy["type"]


def load_policy(run_dir: str | Path, device: str = "cpu"):
    """The trained policy of a run directory (or checkpoint path) as a `torch.nn.Module` in
    eval mode, with `.sidecar` (the checkpoint's JSON) and `.task` (the s2v task id)."""
    torch = _torch()
    path = _sidecar_path(Path(run_dir))
    sidecar = json.loads(path.read_text())
    if sidecar.get("format") != "s2v-checkpoint" or sidecar.get("format_version") != 2:
        raise ValueError(
            f"checkpoint {path}: format {sidecar.get('format')!r} v{sidecar.get('format_version')}, "
            "expected 's2v-checkpoint' v2"
        )
    kind = sidecar["kind"]
    weights_name = sidecar["weights"]
    if "/" in weights_name or "\\" in weights_name or weights_name in ("", ".", ".."):
        raise ValueError(f"checkpoint {path} names the file {weights_name!r}, not a plain file name")
    weights = path.parent / weights_name
    if not weights.is_file():
        raise FileNotFoundError(f"checkpoint {path}: its weights file {weights} is missing")
    tensors, unreadable = read_safetensors(weights)
    steps = tensors.get("meta.env_steps")
    if steps is not None and int(steps.reshape(-1)[0]) != sidecar["env_steps"]:
        raise ValueError(
            f"checkpoint {weights}: weights are from env step {int(steps.reshape(-1)[0])}, "
            f"the sidecar says {sidecar['env_steps']}"
        )
    for name, arr in tensors.items():
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise ValueError(f"checkpoint {weights}: tensor {name!r} holds NaN or infinite values")
    kinds = checkpoint_kinds()
    if kind not in kinds:
        raise ValueError(f"checkpoint {path}: unknown kind {kind!r} (known: {', '.join(kinds)})")
    policy_type = _policy_type(sidecar, path)
    StateSacPolicy, VisualPolicyModule = _make_modules(torch)
    if policy_type == "state_sac":
        module = StateSacPolicy(sidecar)
    elif policy_type == "visual":
        module = VisualPolicyModule(sidecar)
    elif policy_type == "state_ppo":
        raise ValueError(
            f"checkpoint {path} holds {kinds[kind]['checkpoint_holds']}; load_policy rebuilds "
            "state SAC and visual policies (a PPO policy's normalised state is not rebuilt here)"
        )
    else:
        raise ValueError(f"checkpoint {path}: unknown policy type {policy_type!r}")

    used: set[str] = set()

    def take(param, name: str) -> None:
        if name in unreadable:
            raise ValueError(f"checkpoint {weights}: tensor {name!r} has dtype {unreadable[name]}")
        if name not in tensors:
            raise ValueError(f"checkpoint {weights}: tensor {name!r} is missing")
        src = tensors[name]
        if tuple(src.shape) != tuple(param.shape):
            raise ValueError(
                f"checkpoint {weights}: tensor {name!r} has shape "
                f"{tuple(src.shape)}, expected {tuple(param.shape)}"
            )
        with torch.no_grad():
            param.copy_(torch.from_numpy(src.copy()))
        used.add(name)

    if policy_type == "state_sac":
        module.actor.load("actor", tensors, take)
    else:
        module.encoder.load(tensors, take)
        if module.trunk is not None:
            module.trunk.load(take)
        module.head.load("head", tensors, take)
    module.sidecar: dict[str, Any] = sidecar
    module.task = sidecar["task_id"]
    module.action_repeat = sidecar["action_repeat"]
    module.env_kwargs = _env_kwargs(sidecar, policy_type)
    # A policy to act with: no gradients, so `policy(obs).numpy()` works as it is.
    module.requires_grad_(False)
    module = module.to(device)
    if torch.device(device).type == "cpu":
        # encoders.rs `channels_last`: conv weights in the layout the Rust side trains with.
        module = module.to(memory_format=torch.channels_last)
    return module.eval()


def _env_kwargs(sidecar: dict, policy_type: str) -> dict[str, Any]:
    """The `make`/`make_vec` keywords whose observations this policy was trained on."""
    if policy_type != "visual":
        return {"obs_mode": "state", "action_repeat": sidecar["action_repeat"]}
    pixels = sidecar["policy"]["pixels"]
    images = "rgbd" if pixels["depth"] else "rgb"
    return {
        "obs_mode": f"state+{images}" if sidecar["policy"].get("state_inputs", 0) else images,
        "size": (pixels["height"], pixels["width"]),
        "cameras": list(pixels["cameras"]) or None,
        "frame_stack": pixels["frame_stack"],
        "action_repeat": pixels["action_repeat"],
        "preset": pixels["preset"],
    }
