"""The compact EfficientNet matches the published B0 size and adapts to depth inputs."""

from __future__ import annotations

import torch

from viden.models.efficientnet import EfficientNet

B0_PARAMS = 5.29e6  # Tan & Le (2019), Table 2, 1000-class head, RGB input


def n_params(m: torch.nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def test_b0_parameter_count():
    assert abs(n_params(EfficientNet(3, 1000)) - B0_PARAMS) / B0_PARAMS < 0.01


def test_shapes_and_multipliers():
    m = EfficientNet(in_channels=3, num_classes=10, width_mult=0.25, depth_mult=0.34).eval()
    assert m(torch.randn(2, 3, 32, 32)).shape == (2, 10)
    feats = EfficientNet(in_channels=1, width_mult=0.5).eval()
    assert feats.out_dim == 640
    assert feats(torch.randn(2, 1, 64, 64)).shape == (2, 640)
    assert n_params(feats) < n_params(EfficientNet(in_channels=1))


def test_pretrained_path_adapts_the_stem(tmp_path):
    src = EfficientNet(3, 1000, width_mult=0.25, depth_mult=0.34)
    torch.save(src.state_dict(), tmp_path / "b0.pt")
    dst = EfficientNet(1, None, width_mult=0.25, depth_mult=0.34, pretrained_path=str(tmp_path / "b0.pt"))
    torch.testing.assert_close(dst.stem[0].weight, src.stem[0].weight.mean(1, keepdim=True))
    torch.testing.assert_close(dst.blocks[3].project[0].weight, src.blocks[3].project[0].weight)
