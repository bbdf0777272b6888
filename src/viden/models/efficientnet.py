"""A compact EfficientNet (Tan & Le, 2019) for the baselines' depth encoders, randomly initialised.

B0 stage table, MBConv blocks with squeeze-and-excitation, swish (SiLU), width / depth multipliers
and an ``in_channels`` argument (1 for a depth frame, C + 1 for a stacked context). No weights are
downloaded; ``pretrained_path`` loads a local state dict of this class (e.g. from an earlier run).
At width = depth = 1, 3 input channels and the 1000-class head it has 5.29 M parameters, the
published B0 figure (checked by ``tests/models/test_efficientnet.py``).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import torch
from torch import Tensor, nn

log = logging.getLogger(__name__)

# expand ratio, kernel, stride, output channels, repeats (EfficientNet-B0)
B0_STAGES = ((1, 3, 1, 16, 1), (6, 3, 2, 24, 2), (6, 5, 2, 40, 2), (6, 3, 2, 80, 3), (6, 5, 1, 112, 3),
             (6, 5, 2, 192, 4), (6, 3, 1, 320, 1))  # fmt: skip


def round_channels(c: float, divisor: int = 8) -> int:
    """Channels scaled by a width multiplier, rounded to a multiple of ``divisor`` (never down by > 10 %)."""
    r = max(divisor, int(c + divisor / 2) // divisor * divisor)
    return r + divisor if r < 0.9 * c else r


def conv_bn(c_in: int, c_out: int, k: int = 1, stride: int = 1, groups: int = 1, act: bool = True) -> nn.Sequential:
    layers = [nn.Conv2d(c_in, c_out, k, stride, k // 2, groups=groups, bias=False), nn.BatchNorm2d(c_out)]
    return nn.Sequential(*layers, nn.SiLU()) if act else nn.Sequential(*layers)


class SqueezeExcite(nn.Module):
    """Channel attention: global pool -> 1x1 conv (squeeze) -> SiLU -> 1x1 conv -> sigmoid gate."""

    def __init__(self, channels: int, squeeze: int):
        super().__init__()
        self.reduce = nn.Conv2d(channels, squeeze, 1)
        self.expand = nn.Conv2d(squeeze, channels, 1)

    def forward(self, x: Tensor) -> Tensor:
        s = x.mean((2, 3), keepdim=True)
        return x * torch.sigmoid(self.expand(nn.functional.silu(self.reduce(s))))


class MBConv(nn.Module):
    """Inverted residual: 1x1 expand -> k x k depthwise (stride) -> SE -> 1x1 project (+ stochastic-depth skip)."""

    def __init__(self, c_in: int, c_out: int, expand: int, k: int, stride: int, drop_path: float):
        super().__init__()
        mid = c_in * expand
        self.expand = conv_bn(c_in, mid) if expand != 1 else nn.Identity()
        self.depthwise = conv_bn(mid, mid, k, stride, groups=mid)
        self.se = SqueezeExcite(mid, max(1, c_in // 4))
        self.project = conv_bn(mid, c_out, act=False)
        self.residual = stride == 1 and c_in == c_out
        self.drop_path = drop_path

    def forward(self, x: Tensor) -> Tensor:
        out = self.project(self.se(self.depthwise(self.expand(x))))
        if not self.residual:
            return out
        if self.training and self.drop_path > 0:
            keep = (torch.rand(x.shape[0], 1, 1, 1, device=x.device) >= self.drop_path).to(x.dtype)
            out = out * keep / (1.0 - self.drop_path)
        return x + out


class EfficientNet(nn.Module):
    """EfficientNet backbone: (B, in_channels, H, W) -> (B, num_classes) logits, or (B, out_dim) features.

    Args:
        in_channels: input channels (3 RGB, 1 depth, C + 1 stacked depth frames).
        num_classes: size of the classification head; ``None`` returns the pooled features.
        width_mult: channel multiplier (1.0 = B0).
        depth_mult: repeat multiplier (1.0 = B0).
        dropout: dropout before the head.
        drop_path: largest stochastic-depth rate (grows linearly with block index).
        pretrained_path: optional local state dict of this class to load (stem adapted to ``in_channels``).
    """

    def __init__(
        self,
        in_channels: int = 3,
        num_classes: int | None = None,
        width_mult: float = 1.0,
        depth_mult: float = 1.0,
        dropout: float = 0.2,
        drop_path: float = 0.2,
        pretrained_path: str | None = None,
    ):
        super().__init__()
        c = round_channels(32 * width_mult)
        self.stem = conv_bn(in_channels, c, 3, 2)
        repeats = [math.ceil(n * depth_mult) for *_, n in B0_STAGES]
        total, idx = sum(repeats), 0
        blocks: list[nn.Module] = []
        for (expand, k, stride, c_out, _), n in zip(B0_STAGES, repeats):
            c_out = round_channels(c_out * width_mult)
            for i in range(n):
                blocks.append(MBConv(c, c_out, expand, k, stride if i == 0 else 1, drop_path * idx / total))
                c, idx = c_out, idx + 1
        self.blocks = nn.Sequential(*blocks)
        self.out_dim = 4 * c
        self.head = conv_bn(c, self.out_dim)
        self.classifier = (
            nn.Sequential(nn.Dropout(dropout), nn.Linear(self.out_dim, num_classes)) if num_classes else None
        )
        if pretrained_path is not None:
            self.load_pretrained(pretrained_path)

    def load_pretrained(self, path: str | Path) -> None:
        """Loads a local state dict; a stem with another number of input channels is averaged and repeated."""
        state = torch.load(path, map_location="cpu", weights_only=True)
        key = "stem.0.weight"
        own = self.state_dict()
        if key in state and state[key].shape[1] != own[key].shape[1]:
            state[key] = state[key].mean(1, keepdim=True).expand_as(own[key]).clone()
        skipped = [k for k in state if k in own and state[k].shape != own[k].shape]
        missing, unexpected = self.load_state_dict({k: v for k, v in state.items() if k not in skipped}, strict=False)
        log.info("EfficientNet: loaded %s (skipped %s, missing %s, unexpected %s)", path, skipped, missing, unexpected)

    def forward(self, x: Tensor) -> Tensor:
        feat = self.head(self.blocks(self.stem(x))).mean((2, 3))  # (B, out_dim)
        return self.classifier(feat) if self.classifier is not None else feat
